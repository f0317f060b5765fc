//! Scene extensions: the frame chain JOG's outputs produce composes to `T_eb`; critFcn's
//! cylinders sit on the obstacle axes.

mod common;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rexy_robot::scene::{critfcn_scene, jog_scene};
use rexy_runtime::scene::SceneItem;
use rexy_runtime::testing::Harness;
use rexy_runtime::{ParamValue, Value};

fn iso(translation: &[f64; 3], rotation: &[f64; 4]) -> Isometry3<f64> {
    let q = UnitQuaternion::from_quaternion(Quaternion::new(rotation[3], rotation[0], rotation[1], rotation[2]));
    Isometry3::from_parts(Translation3::new(translation[0], translation[1], translation[2]), q)
}

#[test]
fn jog_frames_chain_from_world_to_tool_equals_t_eb() {
    for robot in ["snake9", "gantry6p", "robin2"] {
        let dir = common::robot_dir(robot);
        let s = |f: &str| ParamValue::Str(dir.join(f).to_string_lossy().into_owned());
        let n = common::shipped(robot).joints();
        let params = [
            ("numOfJoints", ParamValue::Int(n as i64)),
            ("DHpar_CSVfile", s("dh.csv")),
            ("baseEndEffComp_CSVfile", s("comp.csv")),
            ("jointsLimit", s("limits.csv")),
        ];
        let mut h = Harness::new::<rexy_robot::Jog>(&params, 0.001).unwrap();
        let q: Vec<f64> = (0..n).map(|i| 0.1 * (i as f64 + 1.0).sin()).collect();
        h.set_vector("Q_init", &q);
        h.step();
        let outputs: Vec<Value> = (0..h.spec.outputs.len()).map(|i| h.output(h.spec.outputs[i].name).clone()).collect();
        let mut items = Vec::new();
        jog_scene("JOG", &outputs, &mut items);
        assert_eq!(items.len(), n + 2, "base, {n} joints, tool");
        let mut names = vec!["world".to_string()];
        let mut pose = Isometry3::identity();
        for item in &items {
            let SceneItem::Frame { parent, child, translation, rotation } = item else { panic!("{item:?}") };
            assert_eq!(parent, names.last().unwrap(), "frames form one chain");
            names.push(child.clone());
            pose *= iso(translation, rotation);
        }
        assert_eq!(names[1], "base");
        assert_eq!(names[2], "joint_1");
        assert_eq!(names.last().unwrap(), "tool");
        let Value::Matrix(t) = h.output("T_eb") else { panic!() };
        let m = pose.to_homogeneous();
        assert!((m - t).norm() < 1e-12, "{robot}: chain {m} vs T_eb {t}");
    }
}

#[test]
fn critfcn_cylinders_follow_obstacle_def() {
    let mut def = nalgebra::DMatrix::<f64>::zeros(2, 16);
    for (c, v) in [0.1, 0.2, 0.3, 0.0, 1.0, 0.0, 0.12].iter().enumerate() {
        def[(0, c)] = *v;
    }
    for (c, v) in [0.0, 0.0, 0.0, 0.0, 0.0, -2.0, 0.2].iter().enumerate() {
        def[(1, c)] = *v;
    }
    let outputs = [
        Value::Real(0.0),
        Value::Vector(nalgebra::DVector::zeros(8)),
        Value::Real(1.0),
        Value::Matrix(def),
        Value::Int(0),
    ];
    let mut items = Vec::new();
    critfcn_scene("crit", &outputs, &mut items);
    assert_eq!(items.len(), 2);
    for (item, axis) in items.iter().zip([Vector3::y(), -Vector3::z()]) {
        let SceneItem::Cylinder { rotation, frame, .. } = item else { panic!() };
        assert_eq!(frame, "world");
        let z = iso(&[0.0; 3], rotation).rotation * Vector3::z();
        assert!((z - axis).norm() < 1e-12, "{z} vs {axis}");
    }
    let SceneItem::Cylinder { center, diameter, .. } = &items[0] else { panic!() };
    assert_eq!((*center, *diameter), ([0.1, 0.2, 0.3], 0.12));
}
