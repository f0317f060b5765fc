//! Forward kinematics and the geometric Jacobian against independent means: finite differences
//! of FK on every shipped robot (prismatic joints, nine joints, compensation), and a hand-written
//! 2-link planar arm whose pose and Jacobian are known in closed form.

mod common;
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use rexy_robot::kin::{AnyKin, Frame, Kin};
use rexy_robot::model::{Compensation, DhRow, JointType, Pose, Robot};

use common::shipped;

pub const ROBOTS: &[&str] = &["industrial6", "iiwa7", "robin1", "robin2", "gantry6p", "snake9"];

/// Finite-difference Jacobian (central, step h) of `T_e^b` with respect to `q`.
fn fd_jacobian(kin: &AnyKin, q: &[f64], h: f64) -> Vec<[f64; 6]> {
    let n = q.len();
    let fk = |q: &[f64]| {
        let mut j = vec![0.0; 6 * n];
        kin.fk_jac_slice(q, &mut j).unwrap()
    };
    (0..n)
        .map(|i| {
            let mut qp = q.to_vec();
            let mut qm = q.to_vec();
            qp[i] += h;
            qm[i] -= h;
            let (tp, tm) = (fk(&qp), fk(&qm));
            let v = (tp.p - tm.p) / (2.0 * h);
            let dr: Matrix3<f64> = (tp.r - tm.r) / (2.0 * h);
            let w = dr * fk(q).r.transpose(); // skew(omega)
            [
                v[0],
                v[1],
                v[2],
                0.5 * (w[(2, 1)] - w[(1, 2)]),
                0.5 * (w[(0, 2)] - w[(2, 0)]),
                0.5 * (w[(1, 0)] - w[(0, 1)]),
            ]
        })
        .collect()
}

#[test]
fn jacobian_matches_finite_differences_on_every_shipped_robot() {
    let mut seed = 12345u64;
    let mut rnd = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    for name in ROBOTS {
        let robot = shipped(name);
        let kin = AnyKin::new(&robot).unwrap();
        let n = robot.joints();
        for _ in 0..20 {
            let q: Vec<f64> = (0..n).map(|_| 1.5 * rnd()).collect();
            let mut jac = vec![0.0; 6 * n];
            kin.fk_jac_slice(&q, &mut jac).unwrap();
            let fd = fd_jacobian(&kin, &q, 1e-6);
            for c in 0..n {
                for r in 0..6 {
                    let (a, b) = (jac[c * 6 + r], fd[c][r]);
                    assert!((a - b).abs() < 1e-7, "{name}: J[{r}][{c}] = {a}, finite differences {b}");
                }
            }
        }
    }
}

#[test]
fn shipped_robots_have_the_documented_joint_types() {
    assert_eq!(shipped("gantry6p").dh.iter().filter(|r| r.kind == JointType::Prismatic).count(), 3);
    assert_eq!(shipped("snake9").joints(), 9);
    assert_eq!(shipped("iiwa7").joints(), 7);
    assert_eq!(shipped("robin1").joints(), 6);
    assert_eq!(shipped("robin2").joints(), 8);
}

fn row(d: f64, a: f64, alpha: f64, kind: JointType) -> DhRow {
    DhRow { d, a, alpha, theta: 0.0, kind, label: String::new() }
}

#[test]
fn planar_two_link_closed_form() {
    let (l1, l2) = (0.7, 0.4);
    let robot = Robot {
        dh: vec![row(0.0, l1, 0.0, JointType::Revolute), row(0.0, l2, 0.0, JointType::Revolute)],
        comp: Compensation::default(),
        limits: None,
    };
    let kin = Kin::<2>::new(&robot).unwrap();
    let (q1, q2) = (0.3, -0.8);
    let mut j = SMatrix::<f64, 6, 2>::zeros();
    let t = kin.fk_jac(&SVector::from([q1, q2]), &mut j);
    let x = l1 * q1.cos() + l2 * (q1 + q2).cos();
    let y = l1 * q1.sin() + l2 * (q1 + q2).sin();
    assert!((t.p - Vector3::new(x, y, 0.0)).norm() < 1e-14);
    let expect = SMatrix::<f64, 6, 2>::from_row_slice(&[
        -y,
        -l2 * (q1 + q2).sin(),
        x,
        l2 * (q1 + q2).cos(),
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        1.0,
        1.0,
    ]);
    assert!((j - expect).norm() < 1e-14);
}

#[test]
fn prismatic_joint_moves_along_its_axis_and_compensation_applies() {
    let robot = Robot {
        dh: vec![row(0.5, 0.0, std::f64::consts::FRAC_PI_2, JointType::Prismatic)],
        comp: Compensation {
            base: Pose { xyz: [1.0, 2.0, 3.0], zyx: [std::f64::consts::FRAC_PI_2, 0.0, 0.0] },
            end_eff: Pose { xyz: [0.0, 0.0, 0.1], zyx: [0.0, 0.0, 0.0] },
        },
        limits: None,
    };
    let kin = Kin::<1>::new(&robot).unwrap();
    let mut j = SMatrix::<f64, 6, 1>::zeros();
    let t: Frame = kin.fk_jac(&SVector::from([0.25]), &mut j);
    // Base z is world z; the joint slides 0.75 m up; the tool offset is along the rotated z
    // (after Rx(pi/2): -y of frame 0, which is +x in the world after Rz(pi/2)).
    assert!((t.p - Vector3::new(1.1, 2.0, 3.75)).norm() < 1e-12, "{}", t.p);
    assert!((j.column(0) - SVector::<f64, 6>::from([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])).norm() < 1e-14);
}

mod no_panic {
    use proptest::prelude::*;
    use rexy_robot::model;
    use std::path::Path;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 2000, failure_persistence: None, ..ProptestConfig::default() })]
        /// Any text, however malformed, gives a model or an error: never a panic.
        #[test]
        fn robot_files_never_panic(text in "(#|d|a|alpha|theta|type|joint|qmin|qmax|dqmax|frame|base|endEff|x|y|z|gamma|beta|R|P|é|\"|,|\n|\r|0|-1|1e9|inf|NaN| |\\.){0,60}") {
            let p = Path::new("f.csv");
            let _ = model::parse_dh(p, &text, Some(2));
            let _ = model::parse_limits(p, &text, None);
            let _ = model::parse_comp(p, &text);
        }
    }
}
