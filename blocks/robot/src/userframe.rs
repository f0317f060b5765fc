//! Built-in user-defined jog frames (JOGmode 3): the matrix `P_user` that maps the base-frame
//! twist `[dO_e; w]` of the end effector to the controlled rates, computed from the current
//! pose `T_e^b` every sample (so it never lags the configuration).
//!
//! - **Laser spot on a plane** (ROBIN 1, `NOTES.md`): the spot `p = O_e + K z_e` where the tool
//!   z axis meets the plane (origin `O_r`, normal `z_r`, in-plane `x_r`),
//!   `K = z_r^T (O_r - O_e) / (z_r^T z_e)`; `dp/dt = N [dO_e; w]` with
//!   `N = z_e M + [I | -K S(z_e)]`,
//!   `M = 1/(z_r^T z_e)^2 [ -(z_r^T z_e) z_r^T | z_r^T (O_r - O_e) z_r^T S(z_e) ]`;
//!   `P_user = [ (R_r^b)^T N ; 0 ]`: rows 1-2 are the spot's velocity along the plane's x and y
//!   (use `numOfCtrDoFs = 2`), row 3 its (zero) normal velocity.
//! - **Pipe (cylindrical) coordinates** (ROBIN 2, our derivation): pipe axis through `c` along
//!   unit `a`; with `r = O_e - c`, the radial unit `e_r = (r - (a.r) a) / |r - (a.r) a|` and the
//!   circumferential unit `e_t = a x e_r`, the rows are
//!   `[a^T 0]` (along the pipe), `[e_t^T 0]` (around it, m/s of arc at the probe's radius),
//!   `[e_r^T 0]` (away from the surface), `[0 e_r^T]` (heading: rotation about the surface
//!   normal): use `numOfCtrDoFs = 4`.
//!
//! Both are verified against finite differences in `tests/userframe.rs`.

use crate::kin::Frame;
use nalgebra::{Matrix3, Matrix6, RowVector3, Vector3};

/// Where `P` comes from in JOGmode 3.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UserFrame {
    /// The `P` input.
    Input,
    /// ROBIN 1: laser spot on the plane with origin `o`, unit normal `z` and unit in-plane `x`.
    LaserPlane { o: Vector3<f64>, x: Vector3<f64>, z: Vector3<f64> },
    /// ROBIN 2: cylindrical coordinates about the axis through `c` along unit `a`.
    Pipe { c: Vector3<f64>, a: Vector3<f64> },
}

impl UserFrame {
    /// A plane from its origin, normal and in-plane x direction (normalised; x made
    /// orthogonal to the normal). `None` if degenerate.
    pub fn laser_plane(o: [f64; 3], normal: [f64; 3], x: [f64; 3]) -> Option<UserFrame> {
        let z = direction(normal)?;
        let x = direction(x)?;
        let x = (x - z * z.dot(&x)).try_normalize(1e-12)?;
        Some(UserFrame::LaserPlane { o: Vector3::from(o), x, z })
    }
    /// A pipe from a point on its axis and the axis direction. `None` if degenerate.
    pub fn pipe(c: [f64; 3], a: [f64; 3]) -> Option<UserFrame> {
        Some(UserFrame::Pipe { c: Vector3::from(c), a: direction(a)? })
    }

    /// `P_user` at pose `t_eb`; `input` for [`UserFrame::Input`]. Degenerate poses (tool
    /// parallel to the plane, probe on the pipe axis) give a zero `P`: no controlled motion.
    pub fn p(&self, t_eb: &Frame, input: &Matrix6<f64>) -> Matrix6<f64> {
        match *self {
            UserFrame::Input => *input,
            UserFrame::LaserPlane { o, x, z } => laser_plane_p(t_eb, &o, &x, &z),
            UserFrame::Pipe { c, a } => pipe_p(t_eb, &c, &a),
        }
    }
}

/// The unit vector along `v`, `None` for zero or non-finite `v`. Scaled by its largest
/// element first, so that neither `1e300` (whose squared norm overflows to a zero unit vector)
/// nor `1e-300` (below any absolute threshold) is mistaken for degenerate.
fn direction(v: [f64; 3]) -> Option<Vector3<f64>> {
    let v = Vector3::from(v);
    let scale = v.amax();
    if !(scale.is_finite() && scale > 0.0) {
        return None;
    }
    (v / scale).try_normalize(1e-12)
}

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v[2], v[1], v[2], 0.0, -v[0], -v[1], v[0], 0.0)
}

/// The laser spot `p` on the plane and `K` (tools and tests).
pub fn laser_spot(t_eb: &Frame, o: &Vector3<f64>, z: &Vector3<f64>) -> Option<(Vector3<f64>, f64)> {
    let ze = t_eb.r.column(2).into_owned();
    let den = z.dot(&ze);
    if den.abs() < 1e-9 {
        return None;
    }
    let k = z.dot(&(o - t_eb.p)) / den;
    Some((t_eb.p + ze * k, k))
}

fn laser_plane_p(t_eb: &Frame, o: &Vector3<f64>, x: &Vector3<f64>, z: &Vector3<f64>) -> Matrix6<f64> {
    let mut p = Matrix6::zeros();
    let ze = t_eb.r.column(2).into_owned();
    let den = z.dot(&ze);
    let Some((_, k)) = laser_spot(t_eb, o, z) else {
        return p;
    };
    let s = skew(&ze);
    let zr_t: RowVector3<f64> = z.transpose();
    let m_lin = zr_t * (-den / (den * den));
    let m_rot = zr_t * s * (z.dot(&(o - t_eb.p)) / (den * den));
    // N = z_e M + [I | -K S(z_e)]  (3 x 6)
    let mut n = nalgebra::SMatrix::<f64, 3, 6>::zeros();
    n.fixed_view_mut::<3, 3>(0, 0).copy_from(&(ze * m_lin + Matrix3::identity()));
    n.fixed_view_mut::<3, 3>(0, 3).copy_from(&(ze * m_rot - s * k));
    let y = z.cross(x);
    let rt = Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]);
    p.fixed_view_mut::<3, 6>(0, 0).copy_from(&(rt * n));
    p
}

fn pipe_p(t_eb: &Frame, c: &Vector3<f64>, a: &Vector3<f64>) -> Matrix6<f64> {
    let mut p = Matrix6::zeros();
    let r = t_eb.p - c;
    let rho = r - a * a.dot(&r);
    let Some(er) = rho.try_normalize(1e-12) else {
        return p;
    };
    let et = a.cross(&er);
    for k in 0..3 {
        p[(0, k)] = a[k];
        p[(1, k)] = et[k];
        p[(2, k)] = er[k];
        p[(3, 3 + k)] = er[k];
    }
    p
}
