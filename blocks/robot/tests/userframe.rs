//! The built-in user frames against finite differences: ROBIN 1's laser spot on a plane
//! (`P_user · J_e^b · dQ` = the spot's velocity in plane coordinates) and ROBIN 2's pipe
//! coordinates (along, around, away from the axis, heading), then ROBIN 1 jogged end to end.

mod common;
use nalgebra::{Matrix3, Matrix6, SMatrix, SVector, Vector3};
use rexy_robot::jog::{JogCore, JogMode, JogParams};
use rexy_robot::kin::Kin;
use rexy_robot::userframe::{UserFrame, laser_spot};

const H: f64 = 1e-6;

fn plane_for<const N: usize>(
    kin: &Kin<N>,
    q: &SVector<f64, N>,
) -> (UserFrame, Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    // A plane 0.4 m in front of the laser, tilted against the beam.
    let t = kin.fk(q);
    let ze = t.r.column(2).into_owned();
    let o = t.p + ze * 0.4;
    let n = (-ze + Vector3::new(0.2, -0.1, 0.15)).normalize();
    let x0 = n.cross(&Vector3::new(0.3, 1.0, 0.2)).normalize();
    let f = UserFrame::laser_plane(o.into(), n.into(), x0.into()).unwrap();
    let UserFrame::LaserPlane { o, x, z } = f else { unreachable!() };
    (f, o, x, z)
}

#[test]
fn robin1_laser_spot_matrix_matches_finite_differences() {
    let robot = common::shipped("robin1");
    let kin = Kin::<6>::new(&robot).unwrap();
    let q = SVector::<f64, 6>::from([0.1, -0.2, 0.15, 0.3, -0.1, 0.2]);
    let (f, o, x, z) = plane_for(&kin, &q);
    let y = z.cross(&x);
    let mut j = SMatrix::<f64, 6, 6>::zeros();
    let t = kin.fk_jac(&q, &mut j);
    let pj = f.p(&t, &Matrix6::zeros()) * j;
    let coords = |q: &SVector<f64, 6>| {
        let (p, _) = laser_spot(&kin.fk(q), &o, &z).unwrap();
        Vector3::new(x.dot(&(p - o)), y.dot(&(p - o)), z.dot(&(p - o)))
    };
    assert!(coords(&q)[2].abs() < 1e-12, "the spot lies on the plane");
    for i in 0..6 {
        let mut qp = q;
        let mut qm = q;
        qp[i] += H;
        qm[i] -= H;
        let fd = (coords(&qp) - coords(&qm)) / (2.0 * H);
        for r in 0..3 {
            assert!((pj[(r, i)] - fd[r]).abs() < 1e-7, "row {r}, joint {i}: {} vs {}", pj[(r, i)], fd[r]);
        }
        assert!(pj.fixed_rows::<3>(3).column(i).norm() == 0.0);
    }
}

#[test]
fn robin2_pipe_matrix_matches_finite_differences() {
    let robot = common::shipped("robin2");
    let kin = Kin::<8>::new(&robot).unwrap();
    let (c, a) = (Vector3::new(0.05, -0.02, 0.1), Vector3::new(0.1, 0.05, 1.0).normalize());
    let f = UserFrame::pipe(c.into(), a.into()).unwrap();
    let q = SVector::<f64, 8>::from([0.3, 0.3, -0.6, 0.9, 0.2, 0.4, -0.3, 0.1]);
    let mut j = SMatrix::<f64, 6, 8>::zeros();
    let t = kin.fk_jac(&q, &mut j);
    let pj = f.p(&t, &Matrix6::zeros()) * j;
    // Reference frame for the angle, fixed at q.
    let r0 = t.p - c;
    let e1 = (r0 - a * a.dot(&r0)).normalize();
    let e2 = a.cross(&e1);
    let radius = (r0 - a * a.dot(&r0)).norm();
    let cyl = |q: &SVector<f64, 8>| {
        let r = kin.fk(q).p - c;
        let rho = r - a * a.dot(&r);
        Vector3::new(a.dot(&r), rho.dot(&e2).atan2(rho.dot(&e1)), rho.norm())
    };
    for i in 0..8 {
        let mut qp = q;
        let mut qm = q;
        qp[i] += H;
        qm[i] -= H;
        let d = (cyl(&qp) - cyl(&qm)) / (2.0 * H);
        let fd = [d[0], radius * d[1], d[2]];
        for r in 0..3 {
            assert!((pj[(r, i)] - fd[r]).abs() < 1e-7, "row {r}, joint {i}: {} vs {}", pj[(r, i)], fd[r]);
        }
        // Heading: the angular velocity about the surface normal.
        let (rp, rm) = (kin.fk(&qp).r, kin.fk(&qm).r);
        let w: Matrix3<f64> = (rp - rm) / (2.0 * H) * t.r.transpose();
        let omega = Vector3::new(w[(2, 1)] - w[(1, 2)], w[(0, 2)] - w[(2, 0)], w[(1, 0)] - w[(0, 1)]) * 0.5;
        assert!((pj[(3, i)] - e1.dot(&omega)).abs() < 1e-7);
    }
}

#[test]
fn robin1_jogs_the_spot_along_the_plane() {
    let robot = common::shipped("robin1");
    let q0 = SVector::<f64, 6>::from([0.1, -0.2, 0.15, 0.3, -0.1, 0.2]);
    let kin = Kin::<6>::new(&robot).unwrap();
    let (f, o, x, z) = plane_for(&kin, &q0);
    let y = z.cross(&x);
    let params = JogParams { ctrl_dofs: 2, mode: JogMode::User, user_frame: f, ..JogParams::default() };
    let mut jog = JogCore::<6>::new(&robot, params).unwrap();
    jog.set_q(&q0);
    let spot = |q: &SVector<f64, 6>| laser_spot(&kin.fk(q), &o, &z).unwrap().0;
    let s0 = spot(&q0);
    let dx = [0.02, 0.0, 0.0, 0.0, 0.0, 0.0];
    let ts = 0.001;
    for _ in 0..500 {
        jog.step(&common::input(&dx), ts);
    }
    let s1 = spot(jog.q());
    // 499 integrated samples at 2 cm/s along x_r; y_r unchanged (Euler: second order drift).
    let moved = s1 - s0;
    assert!((x.dot(&moved) - 0.02 * 0.499).abs() < 2e-4, "along x: {}", x.dot(&moved));
    assert!(y.dot(&moved).abs() < 2e-4, "along y: {}", y.dot(&moved));
}

/// Directions are directions whatever their scale: `1e300` (squared norm overflows) and
/// `1e-300` (below an absolute threshold) give the same frame as `1`; zero and non-finite
/// vectors are degenerate.
#[test]
fn frame_directions_of_any_finite_scale() {
    let unit = UserFrame::laser_plane([0.0; 3], [1.0, 1.0, 0.0], [0.0, 0.0, 1.0]).unwrap();
    for s in [1e300, 1e-300] {
        let f = UserFrame::laser_plane([0.0; 3], [s, s, 0.0], [0.0, 0.0, s]).unwrap();
        assert_eq!(f, unit, "scale {s}");
        assert_eq!(UserFrame::pipe([0.0; 3], [0.0, s, 0.0]), UserFrame::pipe([0.0; 3], [0.0, 1.0, 0.0]), "scale {s}");
    }
    assert!(UserFrame::pipe([0.0; 3], [0.0; 3]).is_none());
    assert!(UserFrame::pipe([0.0; 3], [f64::INFINITY, 0.0, 0.0]).is_none());
    assert!(UserFrame::laser_plane([0.0; 3], [0.0, 0.0, 1.0], [0.0, 0.0, 2.0]).is_none());
}
