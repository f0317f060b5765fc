//! Scene extensions: JOG's recorded outputs (`Q`, `DHpar`, `baseEndEffComp`) become the
//! robot's frames (`world` -> `base` -> `joint_1` ... `joint_n` -> `tool`); critFcn's
//! `obstacles` output becomes cylinders in `world`. They run on the logger's thread.

use crate::kin::{AnyKin, Frame};
use crate::model::{Compensation, DhRow, JointType, Pose, Robot};
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use rexy_runtime::Value;
use rexy_runtime::scene::SceneItem;

/// Height drawn for the (infinite) obstacle cylinders, m.
pub const CYLINDER_HEIGHT: f64 = 4.0;

fn quat(r: &nalgebra::Matrix3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    [q.i, q.j, q.k, q.w]
}

fn frame_item(parent: &str, child: String, f: &Frame) -> SceneItem {
    SceneItem::Frame { parent: parent.to_string(), child, translation: [f.p[0], f.p[1], f.p[2]], rotation: quat(&f.r) }
}

/// The robot described by JOG's `DHpar` (n x 5) and `baseEndEffComp` (2 x 6) outputs.
pub fn robot_from_tables(dh: &nalgebra::DMatrix<f64>, comp: &nalgebra::DMatrix<f64>) -> Option<Robot> {
    if dh.ncols() != 5 || comp.shape() != (2, 6) {
        return None;
    }
    let rows = (0..dh.nrows())
        .map(|i| DhRow {
            d: dh[(i, 0)],
            a: dh[(i, 1)],
            alpha: dh[(i, 2)],
            theta: dh[(i, 3)],
            kind: if dh[(i, 4)] != 0.0 { JointType::Prismatic } else { JointType::Revolute },
            label: format!("joint_{}", i + 1),
        })
        .collect();
    let pose = |r: usize| Pose {
        xyz: [comp[(r, 0)], comp[(r, 1)], comp[(r, 2)]],
        zyx: [comp[(r, 3)], comp[(r, 4)], comp[(r, 5)]],
    };
    Some(Robot { dh: rows, comp: Compensation { base: pose(0), end_eff: pose(1) }, limits: None })
}

/// JOG's scene: `world -> base -> joint_1 -> ... -> joint_n -> tool`, each frame in its parent.
pub fn jog_scene(_block: &str, outputs: &[Value], out: &mut Vec<SceneItem>) {
    use crate::block::{COMP, DHPAR, Q};
    let (Some(Value::Vector(q)), Some(Value::Matrix(dh)), Some(Value::Matrix(comp))) =
        (outputs.get(Q.index()), outputs.get(DHPAR.index()), outputs.get(COMP.index()))
    else {
        return;
    };
    let Some(robot) = robot_from_tables(dh, comp) else {
        return;
    };
    let Some(kin) = AnyKin::new(&robot) else {
        return;
    };
    let n = robot.joints();
    let mut frames = vec![Frame::identity(); n + 2];
    if !kin.frames_slice(q.as_slice(), &mut frames) {
        return;
    }
    let inv = |f: &Frame| Frame { r: f.r.transpose(), p: -(f.r.transpose() * f.p) };
    out.push(frame_item("world", "base".into(), &frames[0]));
    for i in 1..=n {
        let parent = if i == 1 { "base".to_string() } else { format!("joint_{}", i - 1) };
        out.push(frame_item(&parent, format!("joint_{i}"), &inv(&frames[i - 1]).mul(&frames[i])));
    }
    let last = if n == 0 { "base".to_string() } else { format!("joint_{n}") };
    out.push(frame_item(&last, "tool".into(), &inv(&frames[n]).mul(&frames[n + 1])));
}

/// critFcn's scene: one cylinder per `obstacles` row, in `world`.
pub fn critfcn_scene(block: &str, outputs: &[Value], out: &mut Vec<SceneItem>) {
    let Some(Value::Matrix(def)) = outputs.get(crate::critfcn::OBSTACLES.index()) else {
        return;
    };
    if def.ncols() < crate::critfcn::OBSTACLE_COLS {
        return;
    }
    for o in 0..def.nrows() {
        let u = Vector3::new(def[(o, 3)], def[(o, 4)], def[(o, 5)]);
        if u.norm() == 0.0 {
            continue;
        }
        let rot = UnitQuaternion::rotation_between(&Vector3::z(), &u)
            .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI));
        out.push(SceneItem::Cylinder {
            id: format!("{block}/obstacle_{}", o + 1),
            frame: "world".into(),
            center: [def[(o, 0)], def[(o, 1)], def[(o, 2)]],
            rotation: [rot.i, rot.j, rot.k, rot.w],
            diameter: def[(o, 6)],
            height: CYLINDER_HEIGHT,
            color: [1.0, 0.5, 0.1, 0.5],
        });
    }
}
