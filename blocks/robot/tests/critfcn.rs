//! critFcn: the joint-limit objective of eq. (10) and its gradient, the cylinder-obstacle
//! objective (grows with the links' distance from the cylinders) and its finite-difference
//! gradient, checked against finite differences of `W` itself.

mod common;
use nalgebra::{DMatrix, Vector3};
use rexy_robot::critfcn::segment_line_distance;
use rexy_runtime::testing::Harness;
use rexy_runtime::{ParamValue, Value};

fn harness(robot: &str, obstacles: i64) -> Harness {
    let dir = common::robot_dir(robot);
    let s = |f: &str| ParamValue::Str(dir.join(f).to_string_lossy().into_owned());
    let n = rexy_robot::model::load(&dir.join("dh.csv"), None, None).unwrap().joints() as i64;
    let p = vec![
        ("numOfJoints", ParamValue::Int(n)),
        ("DHpar_CSVfile", s("dh.csv")),
        ("baseEndEffComp_CSVfile", s("comp.csv")),
        ("jointsLimit", s("limits.csv")),
        ("numOfObstacles", ParamValue::Int(obstacles)),
    ];
    let mut h = Harness::new::<rexy_robot::CritFcn>(&p, 0.02).unwrap();
    h.set_real("limitAvoidance_gain", 1.0);
    h.set_real("ObstacleAvoidance_gain", 1.0);
    h
}

fn w_at(h: &mut Harness, q: &[f64]) -> f64 {
    h.set_vector("Q", q);
    h.step();
    h.real("critFcn_W")
}

#[test]
fn joint_limit_objective_is_eq_10() {
    let mut h = harness("iiwa7", 0);
    let robot = common::shipped("iiwa7");
    let lim = robot.limits.unwrap();
    let q = [0.3, -0.5, 0.2, 1.1, -0.4, 0.7, 0.1];
    let w = w_at(&mut h, &q);
    let n = 7.0;
    let expect: f64 =
        -lim.iter().zip(q).map(|(l, qi)| ((qi - 0.5 * (l.qmin + l.qmax)) / (l.qmax - l.qmin)).powi(2)).sum::<f64>()
            / (2.0 * n);
    assert!((w - expect).abs() < 1e-15);
    let g = h.vector("critFcn_dW_dQ").to_vec();
    for i in 0..7 {
        let mut qp = q;
        let mut qm = q;
        qp[i] += 1e-6;
        qm[i] -= 1e-6;
        let fd = (w_at(&mut harness("iiwa7", 0), &qp) - w_at(&mut harness("iiwa7", 0), &qm)) / 2e-6;
        assert!((g[i] - fd).abs() < 1e-8, "joint {i}: {} vs {fd}", g[i]);
    }
    // Weights: joint 1 only.
    h.set_vector("jointsLimitWeight", &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    h.set_vector("Q", &q);
    h.step();
    assert!(h.vector("critFcn_dW_dQ")[1..].iter().all(|g| *g == 0.0));
    assert!(h.vector("critFcn_dW_dQ")[0] < 0.0, "q1 above mid-range: the gradient points down");
}

#[test]
fn segment_to_axis_distance() {
    let c = Vector3::zeros();
    let u = Vector3::z();
    let d = segment_line_distance(&Vector3::new(1.0, 0.0, 0.0), &Vector3::new(1.0, 2.0, 5.0), &c, &u);
    assert!((d - 1.0).abs() < 1e-15);
    let d = segment_line_distance(&Vector3::new(-1.0, 0.5, 3.0), &Vector3::new(1.0, 0.5, -2.0), &c, &u);
    assert!((d - 0.5).abs() < 1e-15, "crosses over the axis at distance 0.5: {d}");
}

#[test]
fn obstacle_objective_grows_with_distance_and_its_gradient_matches() {
    let mut h = harness("robin2", 1);
    h.set_real("limitAvoidance_gain", 0.0);
    // A vertical inlet pipe beside the robot, weight on every link.
    let mut def = DMatrix::<f64>::zeros(1, 16);
    for (c, v) in [0.45, 0.25, 0.0, 0.0, 0.0, 1.0, 0.1].iter().enumerate() {
        def[(0, c)] = *v;
    }
    for k in 7..16 {
        def[(0, k)] = 0.01;
    }
    h.set("obstacleDef", Value::Matrix(def.clone()));
    let q = [0.2, 0.3, -0.4, 0.5, 0.1, -0.3, 0.2, 0.1];
    let w = w_at(&mut h, &q);
    assert!(w < 0.0);
    let clear = h.real("minClearance");
    assert!(clear > 0.0 && clear.is_finite());
    let g = h.vector("critFcn_dW_dQ").to_vec();
    assert!(g.iter().any(|x| x.abs() > 1e-6));
    for i in 0..8 {
        let mut qp = q;
        let mut qm = q;
        qp[i] += 1e-5;
        qm[i] -= 1e-5;
        let fd = (w_at(&mut h, &qp) - w_at(&mut h, &qm)) / 2e-5;
        assert!((g[i] - fd).abs() < 1e-5 * (1.0 + fd.abs()), "joint {i}: {} vs {fd}", g[i]);
    }
    // A small step along the gradient raises W and the clearance.
    let qs: Vec<f64> =
        q.iter().zip(&g).map(|(qi, gi)| qi + 1e-3 * gi / g.iter().map(|x| x * x).sum::<f64>().sqrt()).collect();
    let w2 = w_at(&mut h, &qs);
    assert!(w2 > w, "{w2} > {w}");
    // The scene copy of the obstacles.
    let Value::Matrix(out) = h.output("obstacles") else { panic!() };
    assert_eq!(*out, def);
    // Moving the cylinder further away raises W.
    def[(0, 0)] = 1.5;
    h.set("obstacleDef", Value::Matrix(def));
    assert!(w_at(&mut h, &q) > w);
}

#[test]
fn non_finite_input_keeps_last_good_outputs() {
    let mut h = harness("iiwa7", 0);
    let w = w_at(&mut h, &[0.1; 7]);
    let w2 = w_at(&mut h, &[f64::NAN; 7]);
    assert_eq!(h.int("iE"), 1);
    assert_eq!(w, w2);
}
