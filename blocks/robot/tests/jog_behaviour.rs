//! JOG behaviours one at a time: the minimum-norm solution against an SVD pseudo-inverse,
//! joint-limit landing and re-enable, non-finite inputs, RESET / ENABLE / intStop, and the
//! block through the test harness with the shipped robot files.

mod common;
use nalgebra::{DMatrix, Matrix6, SMatrix, SVector};
use rexy_robot::jog::{AnyJog, JogCore, JogInput, JogMode, JogParams, Status, err};
use rexy_runtime::testing::Harness;
use rexy_runtime::{ParamValue, Value};

use common::input;

#[test]
fn min_norm_equals_svd_pseudo_inverse_in_every_mode() {
    let robot = common::shipped("iiwa7");
    let q = [0.3, -0.5, 0.2, 1.1, -0.4, 0.7, 0.1];
    let dx = [0.1, -0.2, 0.05, 0.3, -0.1, 0.2];
    for mode in [JogMode::World, JogMode::Tool, JogMode::WorldTool] {
        for m in 1..=6 {
            let jog = AnyJog::new(&robot, JogParams { ctrl_dofs: m, mode, ..JogParams::default() }).unwrap();
            let (dq, t) = jog.min_norm(&q, &dx[..m], &[]).unwrap();
            // Reference: J_e^b from the kinematics, rotated into the jog frame, SVD pinv.
            let kin = rexy_robot::kin::AnyKin::new(&robot).unwrap();
            let mut jv = vec![0.0; 42];
            kin.fk_jac_slice(&q, &mut jv).unwrap();
            let j = DMatrix::from_column_slice(6, 7, &jv);
            let rt = t.r.transpose();
            let mut jf = j.clone();
            if mode == JogMode::Tool {
                jf.view_mut((0, 0), (3, 7))
                    .copy_from(&(DMatrix::from_column_slice(3, 3, rt.as_slice()) * j.view((0, 0), (3, 7))));
            }
            if mode != JogMode::World {
                jf.view_mut((3, 0), (3, 7))
                    .copy_from(&(DMatrix::from_column_slice(3, 3, rt.as_slice()) * j.view((3, 0), (3, 7))));
            }
            let jm = jf.rows(0, m).into_owned();
            let reference = jm.pseudo_inverse(1e-12).unwrap() * DMatrix::from_column_slice(m, 1, &dx[..m]);
            for k in 0..7 {
                assert!(
                    (dq[k] - reference[k]).abs() < 1e-10,
                    "{mode:?} m={m} joint {k}: {} vs {}",
                    dq[k],
                    reference[k]
                );
            }
        }
    }
}

#[test]
fn user_mode_uses_p_times_jacobian() {
    let robot = common::shipped("robin2");
    let q = [0.2, 0.3, -0.4, 0.5, 0.1, -0.3, 0.2, 0.1];
    let p = Matrix6::<f64>::from_fn(|i, k| if i == k { 1.0 } else { 0.1 * ((i + 2 * k) as f64).sin() });
    let jog = AnyJog::new(&robot, JogParams { ctrl_dofs: 4, mode: JogMode::User, ..JogParams::default() }).unwrap();
    let dx = [0.01, 0.02, -0.01, 0.1];
    let (dq, _) = jog.min_norm(&q, &dx, p.as_slice()).unwrap();
    let kin = rexy_robot::kin::AnyKin::new(&robot).unwrap();
    let mut jv = vec![0.0; 48];
    kin.fk_jac_slice(&q, &mut jv).unwrap();
    let jp = DMatrix::from_column_slice(6, 6, p.as_slice()) * DMatrix::from_column_slice(6, 8, &jv);
    let v = jp.rows(0, 4) * DMatrix::from_column_slice(8, 1, &dq);
    for r in 0..4 {
        assert!((v[r] - dx[r]).abs() < 1e-12);
    }
}

#[test]
fn joint_lands_on_its_limit_stops_and_backs_out() {
    let robot = common::shipped("iiwa7");
    let mut jog = JogCore::<7>::new(&robot, JogParams { ctrl_dofs: 6, ..JogParams::default() }).unwrap();
    let qmax3 = jog.qmax[3];
    let q0 = SVector::<f64, 7>::from([0.1, 0.4, 0.0, qmax3 - 0.05, 0.2, -0.5, 0.1]);
    jog.set_q(&q0);
    // A twist that, at q0, is joint 4's own motion: drives it into qmax.
    let mut j = SMatrix::<f64, 6, 7>::zeros();
    jog.kin.fk_jac(&q0, &mut j);
    let twist: Vec<f64> = (j.column(3) * 1.0).iter().copied().collect();
    let mut stopped = false;
    let mut reached = false;
    for _ in 0..2000 {
        let o = *jog.step(&input(&twist), 0.01);
        assert!(o.q[3] <= qmax3, "joint 4 passed its limit: {} > {qmax3}", o.q[3]);
        reached |= o.status == Status::JointLimitReached;
        if o.status == Status::JointLimitStop {
            assert_eq!(o.joint, 4);
            assert_eq!(o.joints_limit_stop[3], 1.0);
            assert_eq!(o.dq.norm(), 0.0);
            assert_eq!(o.q[3], qmax3, "it lands exactly on the limit");
            stopped = true;
            break;
        }
    }
    assert!(reached && stopped);
    let q_stop = *jog.q();
    for _ in 0..10 {
        assert_eq!(jog.step(&input(&twist), 0.01).status, Status::JointLimitStop);
    }
    assert_eq!(*jog.q(), q_stop);
    let back: Vec<f64> = twist.iter().map(|v| -v).collect();
    let o = *jog.step(&input(&back), 0.01);
    assert!(o.dq[3] < 0.0, "a command away from the limit moves again");
    assert_eq!(o.joints_limit_stop, [0.0; 7]);
    let o = *jog.step(&input(&back), 0.01);
    assert!(o.q[3] < qmax3);
}

#[test]
fn non_finite_inputs_stop_keep_q_and_set_ie() {
    let robot = common::shipped("industrial6");
    let mut jog = JogCore::<6>::new(&robot, JogParams { optimize: true, ..JogParams::default() }).unwrap();
    jog.set_q(&SVector::from([0.1, -0.3, 0.4, 0.2, 0.7, 0.1]));
    let dx = [0.05, 0.0, 0.0, 0.0, 0.0, 0.0];
    let g = [0.0; 6];
    for _ in 0..5 {
        jog.step(&JogInput { dw_dq: &g, ..input(&dx) }, 0.01);
    }
    let q_good = *jog.q();
    let cases: [(JogInput<'_>, i64); 3] = [
        (JogInput { dw_dq: &g, ..input(&[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]) }, err::DX_NOT_FINITE),
        (JogInput { dw_dq: &[0.0, f64::INFINITY, 0.0, 0.0, 0.0, 0.0], ..input(&dx) }, err::GRADIENT_NOT_FINITE),
        (JogInput { dw_dq: &g, critfcn_w: f64::NAN, ..input(&dx) }, err::GRADIENT_NOT_FINITE),
    ];
    for (inp, code) in cases {
        let o = *jog.step(&inp, 0.01);
        assert_eq!(o.ie, code);
        assert_eq!(o.status, Status::InputFault);
        assert_eq!(o.dq.norm(), 0.0);
        assert_eq!(o.q, q_good);
        assert!(o.x.iter().all(|v| v.is_finite()));
    }
    let o = *jog.step(&JogInput { dw_dq: &g, ..input(&dx) }, 0.01);
    assert_eq!(o.ie, err::NONE);
    assert!(o.dq.norm() > 0.0);
    // A non-finite Q_init at RESET keeps the last good Q.
    let o = *jog.step(&JogInput { reset: true, q_init: &[f64::NAN; 6], dw_dq: &g, ..input(&dx) }, 0.01);
    assert_eq!(o.ie, err::Q_INIT_NOT_FINITE);
    assert!(o.q.iter().all(|v| v.is_finite()));
}

#[test]
fn reset_enable_and_int_stop() {
    let robot = common::shipped("industrial6");
    let mut jog = JogCore::<6>::new(&robot, JogParams::default()).unwrap();
    let q_init = [0.1, -0.3, 0.4, 0.2, 0.7, 0.1];
    let dx = [0.0, 0.05, 0.0, 0.0, 0.0, 0.0];
    let o = *jog.step(&JogInput { q_init: &q_init, ..input(&dx) }, 0.01);
    // The first step takes Q_init and computes dQ there; the next integrates it.
    assert_eq!(o.q, SVector::from(q_init));
    assert!(o.dq.norm() > 0.0);
    let expect: SVector<f64, 6> = SVector::from(q_init) + o.dq * 0.01;
    let o = *jog.step(&input(&dx), 0.01);
    assert!((o.q - expect).norm() < 1e-15);
    let o = *jog.step(&JogInput { enable: false, ..input(&dx) }, 0.01);
    assert_eq!(o.status, Status::Disabled);
    assert_eq!(o.dq.norm(), 0.0);
    let before = *jog.q();
    let o = *jog.step(&JogInput { int_stop: true, ..input(&dx) }, 0.01);
    assert!(o.dq.norm() > 0.0, "dQ is still computed");
    assert_eq!(*jog.q(), before, "but Q is not integrated");
    let o = *jog.step(&JogInput { reset: true, q_init: &q_init, ..input(&dx) }, 0.01);
    assert_eq!(o.q, SVector::from(q_init));
    assert_eq!(o.dq.norm(), 0.0);
}

#[test]
fn velocity_limit_scales_dx_and_names_the_joint() {
    let robot = common::shipped("iiwa7");
    let mut jog = JogCore::<7>::new(&robot, JogParams::default()).unwrap();
    jog.set_q(&SVector::from([0.3, -0.5, 0.2, 1.1, -0.4, 0.7, 0.1]));
    let dx = [3.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let o = *jog.step(&input(&dx), 0.001);
    assert_eq!(o.status, Status::VelocityLimited);
    assert!(o.factor < 1.0 && o.factor > 0.0);
    let i = o.joint - 1;
    assert!((o.dq[i].abs() - jog.dqmax[i]).abs() < 1e-12, "the limiting joint runs at its dqmax");
}

#[test]
fn damped_least_squares_stays_finite_and_limited_at_an_exact_singularity() {
    let robot = common::shipped("industrial6");
    let params = JogParams { dls_lambda: 0.1, dls_sigma: 0.1, check_singularity: false, ..JogParams::default() };
    let mut jog = JogCore::<6>::new(&robot, params).unwrap();
    jog.set_q(&SVector::from([0.0, -0.3, 0.3, 0.0, 0.0, 0.0])); // q5 = 0: wrist singular
    let o = *jog.step(&input(&[0.0, 0.0, 0.0, 0.2, 0.3, 0.1]), 0.01);
    assert!(o.dq.iter().all(|v| v.is_finite()));
    assert!(o.dq.norm() > 0.0);
    for i in 0..6 {
        assert!(o.dq[i].abs() <= jog.dqmax[i]);
    }
}

fn block_params(robot: &str, extra: &[(&str, ParamValue)]) -> Vec<(&'static str, ParamValue)> {
    let dir = common::robot_dir(robot);
    let s = |f: &str| ParamValue::Str(dir.join(f).to_string_lossy().into_owned());
    let n = rexy_robot::model::load(&dir.join("dh.csv"), None, None).unwrap().joints() as i64;
    let mut v: Vec<(&'static str, ParamValue)> = vec![
        ("numOfJoints", ParamValue::Int(n)),
        ("DHpar_CSVfile", s("dh.csv")),
        ("baseEndEffComp_CSVfile", s("comp.csv")),
        ("jointsLimit", s("limits.csv")),
    ];
    for (k, val) in extra {
        let k: &'static str = Box::leak(k.to_string().into_boxed_str());
        v.push((k, val.clone()));
    }
    v
}

#[test]
fn jog_block_through_the_harness() {
    let params = block_params("iiwa7", &[("numOfCtrDoFs", ParamValue::Int(3))]);
    let mut h = Harness::new::<rexy_robot::Jog>(&params, 0.001).unwrap();
    h.set_vector("Q_init", &[0.3, -0.5, 0.2, 1.1, -0.4, 0.7, 0.1]);
    h.set_vector("dX", &[0.0, 0.0, 0.1, 0.0, 0.0, 0.0]);
    h.set_bool("ENABLE", true);
    let z0 = {
        h.step();
        h.vector("X")[2]
    };
    for _ in 0..100 {
        h.step();
    }
    let z1 = h.vector("X")[2];
    assert!((z1 - z0 - 0.1 * 0.1).abs() < 1e-4, "moved up 1 cm in 0.1 s: {}", z1 - z0);
    assert_eq!(h.int("iE"), 0);
    assert_eq!(h.int("iStatus"), 0);
    let Value::Matrix(dh) = h.output("DHpar") else { panic!() };
    assert_eq!(dh.shape(), (7, 5));
    assert_eq!(dh[(2, 0)], 0.4);
    let Value::Matrix(t) = h.output("T_eb") else { panic!() };
    assert!((t[(2, 3)] - z1).abs() < 1e-15);
    let Value::Matrix(l) = h.output("jointsLimits") else { panic!() };
    assert!((l[(6, 1)] - 175f64.to_radians()).abs() < 1e-12);
}

#[test]
fn jog_block_rejects_bad_parameters_and_files() {
    let e = Harness::new::<rexy_robot::Jog>(&block_params("iiwa7", &[("numOfJoints", ParamValue::Int(6))]), 0.001)
        .err()
        .unwrap();
    assert!(e.to_string().contains("7 joint rows, but numOfJoints is 6"), "{e}");
    assert!(e.to_string().contains("dh.csv:"), "{e}");
    let e = Harness::new::<rexy_robot::Jog>(&block_params("robin1", &[("JOGmode", ParamValue::Int(7))]), 0.001)
        .err()
        .unwrap();
    assert!(e.to_string().contains("JOGmode"), "{e}");
    let mut p = block_params("robin1", &[]);
    p[0] = ("numOfJoints", ParamValue::Int(3));
    p[1] =
        ("DHpar_CSVfile", ParamValue::Str(common::robot_dir("robin1").join("nope.csv").to_string_lossy().into_owned()));
    let e = Harness::new::<rexy_robot::Jog>(&p, 0.001).err().unwrap();
    assert!(e.to_string().contains("cannot read"), "{e}");
}

/// A `Q_init` outside the joint limits (a robot switched on past a soft limit) must not make
/// `Q` jump onto the limit in one sample: that would be an arbitrarily large joint velocity.
/// The joint may only move back inside, at most `dqmax · Ts` per sample, never further out.
#[test]
fn q_init_outside_the_limits_never_jumps() {
    let robot = common::shipped("iiwa7");
    let mut jog = JogCore::<7>::new(&robot, JogParams::default()).unwrap();
    let (qmax, dqmax) = (jog.qmax, jog.dqmax);
    let q_init = [0.1, 0.4, 0.0, qmax[3] + 0.5, 0.2, -0.5, 0.1];
    let ts = 0.01;
    let mut prev: Option<SVector<f64, 7>> = None;
    for k in 0..400 {
        // Push joint 4 outwards for a while, then back inwards.
        let mut j = SMatrix::<f64, 6, 7>::zeros();
        jog.kin.fk_jac(jog.q(), &mut j);
        let sign = if k < 100 { 1.0 } else { -1.0 };
        let twist: Vec<f64> = (j.column(3) * sign).iter().copied().collect();
        let inp = JogInput { q_init: &q_init, ..input(&twist) };
        let o = *jog.step(&inp, ts);
        if let Some(p) = prev {
            for i in 0..7 {
                let step = (o.q[i] - p[i]).abs();
                assert!(
                    step <= dqmax[i] * ts * (1.0 + 1e-12),
                    "sample {k}, joint {}: Q moved {step} in one sample (limit {})",
                    i + 1,
                    dqmax[i] * ts
                );
            }
            assert!(o.q[3] <= p[3].max(qmax[3]), "joint 4 moved further out");
        }
        prev = Some(o.q);
    }
    assert!(jog.q()[3] <= qmax[3], "commanded back, joint 4 is inside again");
}
