//! The coordinated-jogging algorithm, independent of the block API so it can be tested
//! directly: one [`JogCore::step`] per sample turns the operator's Cartesian command `dX` into
//! a joint velocity `dQ` and integrates `Q`.
//!
//! Per step (equations of the paper as `NOTES.md` restates them):
//! 1. `T_e^b`, `J_e^b` at `Q` (eqs. 1-3); the controlled Jacobian `J = P^-1 J_e^b` for the jog
//!    mode, first `numOfCtrDoFs = m` rows (eqs. 4-7).
//! 2. `dq_p = J+ dX`, `dq_n = (I - J+ J) dW/dQ` when `optimize` (eq. 8).
//! 3. Singularity factor `k_s = min(1, min_i dqmax_i / |dq_p,i|)` (eq. 11, per-joint limits).
//!    Below `factor_min` the motion stops (latched) unless the factor predicted one sample
//!    ahead along the command grows (the robot is leaving); the latch opens again when
//!    `k_s >= factor_min · (1 + factor_hysteresis)` for a non-zero command.
//! 4. Velocity factor `k_v = min(1, min_i dqmax_i / |dq_i|)` on `dq = dq_p + dq_n`:
//!    `dQ = k_v dq`, so the end-effector velocity is `k_v dX`, same direction.
//! 5. Joint limits: the largest `k_l <= 1` with `q_i + k_l dQ_i Ts` inside `[qmin_i, qmax_i]`
//!    for every joint; a joint at its limit and commanded outwards gives `k_l = 0` (stop, named
//!    in `jointsLimitStop`); a command that moves it back inside is free again.
//! 6. `Q += dQ · Ts` unless `intStop`.
//!
//! Nothing in a step allocates.

use crate::kin::{Frame, Kin};
use crate::model::{Robot, zyx_of};
use crate::solve::{self, Factor};
use crate::userframe::UserFrame;
use nalgebra::{Matrix3, Matrix6, SMatrix, SVector, Vector6};

/// The frame `dX` is given in (`JOGmode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JogMode {
    /// 0: base frame (`TR = RR = I`).
    World,
    /// 1: tool frame (`TR = RR = R_e^b`).
    Tool,
    /// 2: translation in the base frame, rotation in the tool frame (`TR = I`, `RR = R_e^b`).
    WorldTool,
    /// 3: user-defined: the `P` input maps the base twist to the controlled rates
    ///    (`J = P J_e^b`).
    User,
}

impl JogMode {
    pub fn from_index(i: i64) -> Option<JogMode> {
        Some(match i {
            0 => JogMode::World,
            1 => JogMode::Tool,
            2 => JogMode::WorldTool,
            3 => JogMode::User,
            _ => return None,
        })
    }
    pub fn from_name(s: &str) -> Option<JogMode> {
        Some(match s {
            "world" => JogMode::World,
            "tool" => JogMode::Tool,
            "world-tool" => JogMode::WorldTool,
            "user" => JogMode::User,
            _ => return None,
        })
    }
}

/// Configuration (the block's parameters).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JogParams {
    /// `numOfCtrDoFs`, 1..=6.
    pub ctrl_dofs: usize,
    pub mode: JogMode,
    /// `dQ_max`: joint velocity limit where the limits file gives no `dqmax` (rad/s or m/s).
    pub dq_max: f64,
    /// `factor_min` (`k_min`).
    pub factor_min: f64,
    pub check_joints_limit: bool,
    pub check_singularity: bool,
    pub optimize: bool,
    /// Relative width of the band above `factor_min` in which a latched stop stays latched.
    pub factor_hysteresis: f64,
    /// Damped least squares: maximal damping `lambda` (0 = off) ...
    pub dls_lambda: f64,
    /// ... ramped in as the smallest singular value falls below `dls_sigma`.
    pub dls_sigma: f64,
    /// JOGmode 3: where `P` comes from (the input, or a built-in frame computed from the pose).
    pub user_frame: UserFrame,
}

impl Default for JogParams {
    fn default() -> Self {
        JogParams {
            ctrl_dofs: 6,
            mode: JogMode::World,
            dq_max: 1.0,
            factor_min: 0.1,
            check_joints_limit: true,
            check_singularity: true,
            optimize: false,
            factor_hysteresis: 0.2,
            dls_lambda: 0.0,
            dls_sigma: 0.05,
            user_frame: UserFrame::Input,
        }
    }
}

/// Why the motion is what it is this sample (`iStatus`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(i64)]
pub enum Status {
    /// Moving at the commanded speed (or idle with a zero command).
    Ok = 0,
    /// Slowed (`k_v < 1`) by joint `iJoint`'s velocity limit, far from a singularity.
    VelocityLimited = 1,
    /// Slowed, singularity approached: `k_s` below `factor_min · (1 + factor_hysteresis)`.
    SingularityApproach = 2,
    /// Stopped: going on would go deeper into a singularity.
    SingularityStop = 3,
    /// Moving slowly out of a singularity (latched, predicted factor growing).
    SingularityLeaving = 4,
    /// Stopped: joint `iJoint` is at its limit and the command pushes it outwards.
    JointLimitStop = 5,
    /// Slowed so that joint `iJoint` lands exactly on its limit this sample.
    JointLimitReached = 6,
    /// `ENABLE` is false (or `RESET` is true): no motion.
    Disabled = 7,
    /// A non-finite input: stopped, see `iE`.
    InputFault = 8,
}

/// `iE` error codes.
pub mod err {
    pub const NONE: i64 = 0;
    pub const DX_NOT_FINITE: i64 = 1;
    pub const Q_INIT_NOT_FINITE: i64 = 2;
    pub const P_NOT_FINITE: i64 = 3;
    pub const GRADIENT_NOT_FINITE: i64 = 4;
    pub const NUMERICAL: i64 = 5;
}

/// One sample's inputs, as slices (the block passes its ports straight through).
#[derive(Debug, Clone, Copy)]
pub struct JogInput<'a> {
    pub q_init: &'a [f64],
    /// 6 entries (the first `m` are used; fewer means zeros).
    pub dx: &'a [f64],
    pub enable: bool,
    pub reset: bool,
    pub critfcn_w: f64,
    pub dw_dq: &'a [f64],
    pub int_stop: bool,
    /// 6x6 column-major (`JOGmode` 3 only).
    pub p: &'a [f64],
}

/// Everything a step produces besides the state.
#[derive(Debug, Clone, Copy)]
pub struct JogOutput<const N: usize> {
    pub q: SVector<f64, N>,
    pub dq: SVector<f64, N>,
    pub t_eb: Frame,
    /// `[x, y, z, gamma, beta, alpha]`.
    pub x: [f64; 6],
    pub singularity_stop: bool,
    /// +1 joint blocked at `qmax`, -1 at `qmin`, 0 free.
    pub joints_limit_stop: [f64; N],
    /// `k_s` (eq. 11 on the commanded part).
    pub factor_singularity: f64,
    /// The overall factor applied to `dX` this sample (`k_v · k_l`, 0 when stopped).
    pub factor: f64,
    pub status: Status,
    /// 1-based joint that limits the motion (0 none).
    pub joint: usize,
    pub ie: i64,
    /// `sqrt(det(J J^T))` of the controlled Jacobian.
    pub manipulability: f64,
}

/// The algorithm's state and configuration for an `N`-joint robot.
#[derive(Debug, Clone)]
pub struct JogCore<const N: usize> {
    pub kin: Kin<N>,
    pub params: JogParams,
    pub qmin: SVector<f64, N>,
    pub qmax: SVector<f64, N>,
    /// Per-joint velocity limit (`dqmax` from the limits file, else `dQ_max`).
    pub dqmax: SVector<f64, N>,
    q: SVector<f64, N>,
    initialized: bool,
    latched: bool,
    pub out: JogOutput<N>,
}

/// What one evaluation of the task solution gives.
struct Task<const N: usize> {
    jc: SMatrix<f64, 6, N>,
    factor: Factor,
    dq_p: SVector<f64, N>,
    /// `J+ dX` before the feasibility check (truncated pseudo-inverse near singularities).
    raw: SVector<f64, N>,
    k_s: f64,
    joint: usize,
}

impl<const N: usize> JogCore<N> {
    /// Builds from a robot with `N` joints (`None` otherwise). Joints without limits in the
    /// robot get `[-inf, inf]`.
    pub fn new(robot: &Robot, params: JogParams) -> Option<Self> {
        let kin = Kin::<N>::new(robot)?;
        let mut qmin = SVector::<f64, N>::repeat(f64::NEG_INFINITY);
        let mut qmax = SVector::<f64, N>::repeat(f64::INFINITY);
        let mut dqmax = SVector::<f64, N>::repeat(params.dq_max);
        if let Some(lim) = &robot.limits {
            for (i, l) in lim.iter().take(N).enumerate() {
                qmin[i] = l.qmin;
                qmax[i] = l.qmax;
                if let Some(v) = l.dqmax {
                    dqmax[i] = v;
                }
            }
        }
        let t0 = kin.fk(&SVector::zeros());
        Some(JogCore {
            kin,
            params,
            qmin,
            qmax,
            dqmax,
            q: SVector::zeros(),
            initialized: false,
            latched: false,
            out: JogOutput {
                q: SVector::zeros(),
                dq: SVector::zeros(),
                t_eb: t0,
                x: pose_of(&t0),
                singularity_stop: false,
                joints_limit_stop: [0.0; N],
                factor_singularity: 1.0,
                factor: 0.0,
                status: Status::Disabled,
                joint: 0,
                ie: 0,
                manipulability: 0.0,
            },
        })
    }

    /// Back to the state right after construction (`Q` is taken from `Q_init` next step).
    pub fn reset(&mut self) {
        self.initialized = false;
        self.latched = false;
        self.q = SVector::zeros();
        self.out.dq = SVector::zeros();
    }

    pub fn q(&self) -> &SVector<f64, N> {
        &self.q
    }

    /// Sets the joint state directly (tests and benchmarks).
    pub fn set_q(&mut self, q: &SVector<f64, N>) {
        self.q = *q;
        self.initialized = true;
        self.out.dq = SVector::zeros();
    }

    /// The controlled Jacobian (6 x N, rows `m..6` zero).
    fn controlled(&self, j: &SMatrix<f64, 6, N>, r: &Matrix3<f64>, p: &Matrix6<f64>) -> SMatrix<f64, 6, N> {
        let m = self.params.ctrl_dofs.min(6);
        let mut jc = match self.params.mode {
            JogMode::World => *j,
            JogMode::Tool | JogMode::WorldTool => {
                let mut out = *j;
                let rt = r.transpose();
                if self.params.mode == JogMode::Tool {
                    out.fixed_rows_mut::<3>(0).copy_from(&(rt * j.fixed_rows::<3>(0)));
                }
                out.fixed_rows_mut::<3>(3).copy_from(&(rt * j.fixed_rows::<3>(3)));
                out
            }
            JogMode::User => p * j,
        };
        for i in m..6 {
            jc.row_mut(i).fill(0.0);
        }
        jc
    }

    /// Damping `lambda^2` for the controlled Jacobian (0 unless DLS is on and near a
    /// singularity): `lambda_max^2 (1 - (sigma_min / eps)^2)` below `eps`.
    fn damping2(&self, jc: &SMatrix<f64, 6, N>) -> f64 {
        let (lam, eps) = (self.params.dls_lambda, self.params.dls_sigma);
        if lam <= 0.0 || eps <= 0.0 {
            return 0.0;
        }
        let s = solve::sigma_min(jc, self.params.ctrl_dofs.min(6));
        if s >= eps { 0.0 } else { lam * lam * (1.0 - (s / eps) * (s / eps)) }
    }

    /// `dq_p` and its factor `k_s` for command `dx` at `q`.
    fn task(&self, q: &SVector<f64, N>, dx: &Vector6<f64>, p: &Matrix6<f64>, t_out: &mut Frame) -> Task<N> {
        let mut j = SMatrix::<f64, 6, N>::zeros();
        *t_out = self.kin.fk_jac(q, &mut j);
        let pm = if self.params.mode == JogMode::User { self.params.user_frame.p(t_out, p) } else { *p };
        let jc = self.controlled(&j, &t_out.r, &pm);
        let factor = Factor::new(&jc, self.params.ctrl_dofs.min(6), self.damping2(&jc));
        let raw = solve::particular(&jc, &factor, dx);
        let mut dq_p = raw;
        let mut feasible = true;
        if !factor.chol && self.params.dls_lambda <= 0.0 {
            // Truncated pseudo-inverse: the command must lie in the range of J, else the
            // end-effector would not move along dX.
            let res = (jc * dq_p - dx).norm();
            feasible = res <= 1e-6 * dx.norm().max(1e-300);
        }
        let (mut k_s, mut joint) = factor_of(&dq_p, &self.dqmax);
        if !feasible || !dq_p.iter().all(|v| v.is_finite()) {
            k_s = 0.0;
            joint = 0;
            dq_p = SVector::zeros();
        }
        Task { jc, factor, dq_p, raw, k_s, joint }
    }

    /// The minimum-norm joint velocity `J+ dX` at `q` for the configured mode and
    /// `numOfCtrDoFs` (no optimisation, no scaling, no limits), with `T_e^b`. `p` is the 6x6
    /// `P` (column-major) for the user mode.
    pub fn min_norm(&self, q: &SVector<f64, N>, dx: &[f64], p: &[f64]) -> (SVector<f64, N>, Frame) {
        let mut d = Vector6::zeros();
        for i in 0..self.params.ctrl_dofs.min(6) {
            d[i] = dx.get(i).copied().unwrap_or(0.0);
        }
        let pm = if p.len() == 36 { Matrix6::from_column_slice(p) } else { Matrix6::identity() };
        let mut t = Frame::identity();
        let task = self.task(q, &d, &pm, &mut t);
        (task.raw, t)
    }

    /// One sample: `period_s` is the task period `Ts`.
    ///
    /// The integrator comes first: `Q_k = Q_{k-1} + dQ_{k-1} Ts` (unless `RESET`, `intStop`,
    /// `ENABLE` false or a fault), then `X`, `T_eb` and the new `dQ_k` are computed at `Q_k`,
    /// so every output of a sample belongs to the same configuration, and `dQ_k` was limited
    /// so that `Q_{k+1}` stays inside the joint limits.
    pub fn step(&mut self, inp: &JogInput<'_>, period_s: f64) -> &JogOutput<N> {
        let mut ie = err::NONE;
        // Inputs.
        let mut p = Matrix6::<f64>::identity();
        if self.params.mode == JogMode::User && self.params.user_frame == UserFrame::Input {
            if inp.p.len() == 36 && inp.p.iter().all(|v| v.is_finite()) {
                p = Matrix6::from_column_slice(inp.p);
            } else {
                ie = err::P_NOT_FINITE;
            }
        }
        let m = self.params.ctrl_dofs.min(6);
        let mut dx = Vector6::zeros();
        for i in 0..m {
            dx[i] = inp.dx.get(i).copied().unwrap_or(0.0);
        }
        if !dx.iter().all(|v| v.is_finite()) {
            ie = err::DX_NOT_FINITE;
        }
        let mut g = SVector::<f64, N>::zeros();
        if self.params.optimize {
            for i in 0..N {
                g[i] = inp.dw_dq.get(i).copied().unwrap_or(0.0);
            }
            if !g.iter().all(|v| v.is_finite()) || !inp.critfcn_w.is_finite() {
                ie = err::GRADIENT_NOT_FINITE;
            }
        }

        // The integrator.
        if inp.reset || !self.initialized {
            if inp.q_init.len() >= N && inp.q_init[..N].iter().all(|v| v.is_finite()) {
                self.q = SVector::from_column_slice(&inp.q_init[..N]);
            } else {
                ie = err::Q_INIT_NOT_FINITE;
                if !self.initialized {
                    // No good Q yet: the configuration closest to zero inside the limits.
                    self.q = SVector::<f64, N>::zeros().sup(&self.qmin).inf(&self.qmax);
                }
            }
            self.initialized = true;
            self.latched = false;
            self.out.dq = SVector::zeros();
        } else if inp.enable && !inp.int_stop && ie == err::NONE {
            let qn = self.integrate(&self.q, &self.out.dq, period_s);
            if qn.iter().all(|v| v.is_finite()) {
                self.q = qn;
            }
        }

        let o = &mut self.out;
        o.ie = ie;
        o.singularity_stop = false;
        o.joints_limit_stop = [0.0; N];
        o.joint = 0;
        o.factor = 0.0;
        o.dq = SVector::zeros();
        o.q = self.q;
        if ie != err::NONE || inp.reset || !inp.enable {
            o.status = if ie != err::NONE { Status::InputFault } else { Status::Disabled };
            o.t_eb = self.kin.fk(&self.q);
            o.x = pose_of(&o.t_eb);
            return &self.out;
        }

        let q = self.q;
        let mut t_eb = Frame::identity();
        let task = self.task(&q, &dx, &p, &mut t_eb);
        let o = &mut self.out;
        o.t_eb = t_eb;
        o.x = pose_of(&t_eb);
        o.manipulability = task.factor.manipulability;
        o.factor_singularity = task.k_s;
        let kmin = self.params.factor_min;
        let command = dx.iter().any(|v| *v != 0.0);

        // Singularity: latch below k_min, unlatch above the hysteresis band.
        let mut leaving = false;
        if self.params.check_singularity && command {
            if self.latched && task.k_s >= kmin * (1.0 + self.params.factor_hysteresis) {
                self.latched = false;
            }
            if !self.latched && task.k_s < kmin {
                self.latched = true;
            }
            if self.latched {
                let step = task.dq_p * task.k_s.min(1.0);
                leaving = task.k_s > 0.0 && self.predicts_leaving(&q, &dx, &p, &task, &step, period_s);
                if !leaving {
                    self.out.singularity_stop = true;
                    self.out.joint = task.joint;
                    self.out.status = Status::SingularityStop;
                    return &self.out;
                }
            }
        }

        // Redundancy resolution (eq. 8); the null-space term is left out while leaving a
        // singularity so that only the predicted motion happens.
        let mut dq = task.dq_p;
        if self.params.optimize && !leaving {
            dq += solve::null_space(&task.jc, &task.factor, &g);
        }
        // Velocity factor (eq. 11).
        let (k_v, jv) = factor_of(&dq, &self.dqmax);
        dq *= k_v;
        let mut status = if leaving {
            Status::SingularityLeaving
        } else if self.params.check_singularity && task.k_s < kmin * (1.0 + self.params.factor_hysteresis) {
            Status::SingularityApproach
        } else if k_v < 1.0 {
            Status::VelocityLimited
        } else {
            Status::Ok
        };
        let mut joint = if k_v < 1.0 { jv } else { 0 };

        // Joint position limits: land on the limit, never pass it.
        let mut k_l = 1.0;
        if self.params.check_joints_limit {
            let mut blocked = 0;
            for i in 0..N {
                let v = dq[i] * period_s;
                let room = if v > 0.0 {
                    self.qmax[i] - q[i]
                } else if v < 0.0 {
                    q[i] - self.qmin[i]
                } else {
                    continue;
                };
                let ki = if room <= 0.0 { 0.0 } else { (room / v.abs()).min(1.0) };
                if ki <= 0.0 {
                    self.out.joints_limit_stop[i] = v.signum();
                    if blocked == 0 {
                        blocked = i + 1;
                    }
                }
                if ki < k_l {
                    k_l = ki;
                    if ki > 0.0 && blocked == 0 {
                        joint = i + 1;
                        status = Status::JointLimitReached;
                    }
                }
            }
            if blocked != 0 {
                k_l = 0.0;
                joint = blocked;
                status = Status::JointLimitStop;
            }
        }
        dq *= k_l;
        for i in 0..N {
            dq[i] = dq[i].clamp(-self.dqmax[i], self.dqmax[i]);
        }
        // Leaving a singularity, slowed by a joint limit: the shorter step was not the one
        // predicted, and a shorter step along the same direction can go deeper (k_s is a
        // minimum over joints). Predict again with the step that will really be integrated.
        if leaving
            && k_l < 1.0
            && status != Status::JointLimitStop
            && !self.predicts_leaving(&q, &dx, &p, &task, &dq, period_s)
        {
            let o = &mut self.out;
            o.joints_limit_stop = [0.0; N];
            o.singularity_stop = true;
            o.joint = task.joint;
            o.status = Status::SingularityStop;
            return &self.out;
        }
        let o = &mut self.out;
        if !dq.iter().all(|v| v.is_finite()) {
            o.ie = err::NUMERICAL;
            o.status = Status::InputFault;
            return &self.out;
        }
        o.dq = if status == Status::JointLimitStop { SVector::zeros() } else { dq };
        o.factor = k_v * k_l;
        o.joint = joint;
        o.status = status;
        &self.out
    }

    /// `q + dq Ts`, kept inside the joint limits when they are checked: into the limits, or,
    /// for a joint that started outside them (`Q_init`), no further out (clamping it onto the
    /// limit would be a jump of any size).
    fn integrate(&self, q: &SVector<f64, N>, dq: &SVector<f64, N>, ts: f64) -> SVector<f64, N> {
        let qn = q + dq * ts;
        if self.params.check_joints_limit {
            let lo = self.qmin.inf(q);
            let hi = self.qmax.sup(q);
            qn.sup(&lo).inf(&hi)
        } else {
            qn
        }
    }

    /// Does one sample of joint velocity `dq` (integrated as the next step will) raise the
    /// factor of the same command?
    fn predicts_leaving(
        &self,
        q: &SVector<f64, N>,
        dx: &Vector6<f64>,
        p: &Matrix6<f64>,
        task: &Task<N>,
        dq: &SVector<f64, N>,
        ts: f64,
    ) -> bool {
        let q_next = self.integrate(q, dq, ts);
        let mut t = Frame::identity();
        let next = self.task(&q_next, dx, p, &mut t);
        next.k_s > task.k_s * (1.0 + 1e-9)
    }
}

/// `min(1, min_i dqmax_i / |dq_i|)` and the 1-based joint attaining it (0 if none limits).
fn factor_of<const N: usize>(dq: &SVector<f64, N>, dqmax: &SVector<f64, N>) -> (f64, usize) {
    let mut k = 1.0;
    let mut joint = 0;
    for i in 0..N {
        let a = dq[i].abs();
        if a * k > dqmax[i] {
            k = dqmax[i] / a;
            joint = i + 1;
        }
    }
    (k, joint)
}

/// `[x, y, z, gamma, beta, alpha]` of a frame.
pub fn pose_of(t: &Frame) -> [f64; 6] {
    let [g, b, a] = zyx_of(&t.r);
    [t.p[0], t.p[1], t.p[2], g, b, a]
}

/// [`JogCore`] for any supported joint count.
#[derive(Debug, Clone)]
pub enum AnyJog {
    J1(Box<JogCore<1>>),
    J2(Box<JogCore<2>>),
    J3(Box<JogCore<3>>),
    J4(Box<JogCore<4>>),
    J5(Box<JogCore<5>>),
    J6(Box<JogCore<6>>),
    J7(Box<JogCore<7>>),
    J8(Box<JogCore<8>>),
    J9(Box<JogCore<9>>),
}

/// Runs `$body` with `$j` bound to the `JogCore<N>` inside an [`AnyJog`].
#[macro_export]
macro_rules! with_jog {
    ($any:expr, $j:ident => $body:expr) => {
        match $any {
            $crate::jog::AnyJog::J1($j) => $body,
            $crate::jog::AnyJog::J2($j) => $body,
            $crate::jog::AnyJog::J3($j) => $body,
            $crate::jog::AnyJog::J4($j) => $body,
            $crate::jog::AnyJog::J5($j) => $body,
            $crate::jog::AnyJog::J6($j) => $body,
            $crate::jog::AnyJog::J7($j) => $body,
            $crate::jog::AnyJog::J8($j) => $body,
            $crate::jog::AnyJog::J9($j) => $body,
        }
    };
}

/// A view of one step's outputs as slices, joint-count independent.
#[derive(Debug, Clone, Copy)]
pub struct OutView<'a> {
    pub q: &'a [f64],
    pub dq: &'a [f64],
    pub t_eb: &'a Frame,
    pub x: &'a [f64; 6],
    pub singularity_stop: bool,
    pub joints_limit_stop: &'a [f64],
    pub factor_singularity: f64,
    pub factor: f64,
    pub status: Status,
    pub joint: usize,
    pub ie: i64,
    pub manipulability: f64,
}

impl AnyJog {
    pub fn new(robot: &Robot, params: JogParams) -> Option<Self> {
        Some(match robot.dh.len() {
            1 => AnyJog::J1(Box::new(JogCore::new(robot, params)?)),
            2 => AnyJog::J2(Box::new(JogCore::new(robot, params)?)),
            3 => AnyJog::J3(Box::new(JogCore::new(robot, params)?)),
            4 => AnyJog::J4(Box::new(JogCore::new(robot, params)?)),
            5 => AnyJog::J5(Box::new(JogCore::new(robot, params)?)),
            6 => AnyJog::J6(Box::new(JogCore::new(robot, params)?)),
            7 => AnyJog::J7(Box::new(JogCore::new(robot, params)?)),
            8 => AnyJog::J8(Box::new(JogCore::new(robot, params)?)),
            9 => AnyJog::J9(Box::new(JogCore::new(robot, params)?)),
            _ => return None,
        })
    }
    pub fn step(&mut self, inp: &JogInput<'_>, period_s: f64) {
        with_jog!(self, j => { j.step(inp, period_s); })
    }
    pub fn reset(&mut self) {
        with_jog!(self, j => j.reset())
    }
    pub fn joints(&self) -> usize {
        with_jog!(self, j => j.q().len())
    }
    pub fn params(&self) -> &JogParams {
        with_jog!(self, j => &j.params)
    }
    pub fn set_q(&mut self, q: &[f64]) {
        with_jog!(self, j => {
            if q.len() == j.q().len() {
                j.set_q(&nalgebra::SVector::from_column_slice(q));
            }
        })
    }
    pub fn out(&self) -> OutView<'_> {
        with_jog!(self, j => {
            let o = &j.out;
            OutView {
                q: o.q.as_slice(),
                dq: o.dq.as_slice(),
                t_eb: &o.t_eb,
                x: &o.x,
                singularity_stop: o.singularity_stop,
                joints_limit_stop: &o.joints_limit_stop,
                factor_singularity: o.factor_singularity,
                factor: o.factor,
                status: o.status,
                joint: o.joint,
                ie: o.ie,
                manipulability: o.manipulability,
            }
        })
    }
}

impl AnyJog {
    /// [`JogCore::min_norm`] for any joint count (tools; allocates). `None` if `q` has the
    /// wrong length.
    pub fn min_norm(&self, q: &[f64], dx: &[f64], p: &[f64]) -> Option<(Vec<f64>, Frame)> {
        with_jog!(self, j => {
            if q.len() != j.q().len() {
                return None;
            }
            let (dq, t) = j.min_norm(&nalgebra::SVector::from_column_slice(q), dx, p);
            Some((dq.as_slice().to_vec(), t))
        })
    }
}
