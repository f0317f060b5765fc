#![allow(dead_code)]
//! An implementation of the robot geometry written for the tests, independently of the crate:
//! forward kinematics as products of 4x4 homogeneous matrices straight from the DH formula and
//! the ZYX compensation, the distance of a segment from a line as a quadratic in the segment
//! parameter built from cross products (the crate projects onto the plane normal to the line),
//! and the obstacle barrier of docs/critfcn.md written out from its formula.

use nalgebra::{Matrix4, Vector3};
use rexy_robot::model::{JointType, Robot};

#[derive(Debug, Clone)]
pub struct TestRobot {
    /// d, a, alpha, theta, prismatic
    pub dh: Vec<(f64, f64, f64, f64, bool)>,
    /// Base and end-effector compensation: x, y, z, gamma, beta, alpha.
    pub base: [f64; 6],
    pub tool: [f64; 6],
    /// qmin, qmax per joint.
    pub limits: Vec<(f64, f64)>,
}

pub fn rot_x(a: f64) -> Matrix4<f64> {
    let (s, c) = a.sin_cos();
    Matrix4::new(1.0, 0.0, 0.0, 0.0, 0.0, c, -s, 0.0, 0.0, s, c, 0.0, 0.0, 0.0, 0.0, 1.0)
}
pub fn rot_y(a: f64) -> Matrix4<f64> {
    let (s, c) = a.sin_cos();
    Matrix4::new(c, 0.0, s, 0.0, 0.0, 1.0, 0.0, 0.0, -s, 0.0, c, 0.0, 0.0, 0.0, 0.0, 1.0)
}
pub fn rot_z(a: f64) -> Matrix4<f64> {
    let (s, c) = a.sin_cos();
    Matrix4::new(c, -s, 0.0, 0.0, s, c, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0)
}
pub fn trans(x: f64, y: f64, z: f64) -> Matrix4<f64> {
    let mut m = Matrix4::identity();
    m[(0, 3)] = x;
    m[(1, 3)] = y;
    m[(2, 3)] = z;
    m
}
pub fn comp(p: &[f64; 6]) -> Matrix4<f64> {
    trans(p[0], p[1], p[2]) * rot_z(p[3]) * rot_y(p[4]) * rot_x(p[5])
}

impl TestRobot {
    pub fn n(&self) -> usize {
        self.dh.len()
    }
    /// Frames 0 (base), 1..n (DH) and the tool, as 4x4 matrices in the base frame.
    pub fn frames(&self, q: &[f64]) -> Vec<Matrix4<f64>> {
        let mut t = comp(&self.base);
        let mut out = vec![t];
        for (i, &(d, a, alpha, theta, prismatic)) in self.dh.iter().enumerate() {
            let (th, dd) = if prismatic { (theta, d + q[i]) } else { (theta + q[i], d) };
            t = t * rot_z(th) * trans(0.0, 0.0, dd) * trans(a, 0.0, 0.0) * rot_x(alpha);
            out.push(t);
        }
        out.push(t * comp(&self.tool));
        out
    }
    /// Origins of base frame 0, DH frames 1..n and the tool.
    pub fn points(&self, q: &[f64]) -> Vec<Vector3<f64>> {
        self.frames(q).iter().map(|t| t.fixed_view::<3, 1>(0, 3).into_owned()).collect()
    }
    /// `T_e^b`.
    pub fn tool_pose(&self, q: &[f64]) -> Matrix4<f64> {
        *self.frames(q).last().unwrap()
    }
    pub fn csv(&self) -> (String, String, String) {
        let mut dh = String::from("joint,d,a,alpha,theta,type\n");
        let mut lim = String::from("joint,qmin,qmax,dqmax\n");
        for (i, (d, a, al, th, p)) in self.dh.iter().enumerate() {
            dh += &format!("j{i},{d:e},{a:e},{al:e},{th:e},{}\n", if *p { "P" } else { "R" });
            lim += &format!("j{i},{:e},{:e},1.0\n", self.limits[i].0, self.limits[i].1);
        }
        let row = |name: &str, p: &[f64; 6]| {
            format!("{name},{:e},{:e},{:e},{:e},{:e},{:e}\n", p[0], p[1], p[2], p[3], p[4], p[5])
        };
        let comp = format!("frame,x,y,z,gamma,beta,alpha\n{}{}", row("base", &self.base), row("endEff", &self.tool));
        (dh, comp, lim)
    }
}

/// Distance from segment `a`-`b` to the line through `c` along `dir` (any length): the point
/// `a + t (b - a)` is at distance `|((a - c) + t (b - a)) x u|` from the line, a quadratic in `t`
/// minimised in closed form and clamped to the segment.
pub fn dist_segment_line(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>, dir: &Vector3<f64>) -> f64 {
    let u = dir / dir.norm();
    let p0 = (a - c).cross(&u);
    let s = (b - a).cross(&u);
    let ss = s.dot(&s);
    let t = if ss == 0.0 { 0.0 } else { (-p0.dot(&s) / ss).clamp(0.0, 1.0) };
    (p0 + s * t).norm()
}

/// The barrier of docs/critfcn.md, written out from the formula.
pub fn penalty(c: f64, d: f64) -> f64 {
    if c >= d {
        0.0
    } else if c <= 0.0 {
        d / 2.0 - c
    } else {
        let u = 1.0 - c / d;
        d * (u.powi(3) - u.powi(4) / 2.0)
    }
}

impl TestRobot {
    /// From a robot read by the crate's CSV reader (the numbers only; the geometry is this
    /// file's). Joints without limits get `(-inf, inf)`.
    pub fn from_robot(r: &Robot) -> TestRobot {
        let pose = |p: &rexy_robot::model::Pose| [p.xyz[0], p.xyz[1], p.xyz[2], p.zyx[0], p.zyx[1], p.zyx[2]];
        TestRobot {
            dh: r.dh.iter().map(|j| (j.d, j.a, j.alpha, j.theta, j.kind == JointType::Prismatic)).collect(),
            base: pose(&r.comp.base),
            tool: pose(&r.comp.end_eff),
            limits: (0..r.dh.len())
                .map(|i| r.limits.as_ref().map_or((f64::NEG_INFINITY, f64::INFINITY), |l| (l[i].qmin, l[i].qmax)))
                .collect(),
        }
    }
}

/// Where the tool's z axis meets the plane through `o` with normal `n`.
pub fn laser_spot(t: &Matrix4<f64>, o: &Vector3<f64>, n: &Vector3<f64>) -> Vector3<f64> {
    let origin = Vector3::new(t[(0, 3)], t[(1, 3)], t[(2, 3)]);
    let dir = Vector3::new(t[(0, 2)], t[(1, 2)], t[(2, 2)]);
    origin + dir * (n.dot(&(o - origin)) / n.dot(&dir))
}
