//! The tracking step (the common factor on the command, the null-space term, the status),
//! braking a previous velocity to rest, and the joint-limit planning they share.

use super::guard::{self, GuardKind, Verdict};
use super::motion::{self, Bound, JointBox, Limits, interval};
use super::{Eval, JL_PLAN, JogCore, PATH_ACCEL, PROBE_STEP, Status};
use crate::solve;
use nalgebra::{Matrix6, SVector, Vector6};

/// The estimate `sigma` (of the Jacobian extrapolated to the middle of the sample) below which
/// the exact measure at `Q` is taken to check that a sample does not go deeper below the stop.
const NEAR_STOP: f64 = 1.05;

/// Everything the tracking step decided besides `dQ`.
pub(super) struct Decided {
    pub c: f64,
    pub status: Status,
    pub joint: usize,
    pub verdict: Verdict,
}

impl<const N: usize> JogCore<N> {
    pub(super) fn limits<'a>(&'a self, q: &'a SVector<f64, N>) -> Limits<'a, N> {
        Limits {
            q,
            qmin: &self.qmin,
            qmax: &self.qmax,
            dqmax: &self.dqmax,
            dv: &self.dv,
            reach: &self.reach,
            ts: self.cached_ts,
            check_limits: self.params.check_joints_limit,
        }
    }

    /// Brakes the previous velocity to rest, as fast as the acceleration limits allow, keeping
    /// the tool on its path: the task part `p_T = J+ J prev` is scaled down along itself
    /// (`J dQ` stays parallel to `J prev`), the null-space part `p_N = (I - J+ J) prev` (for a
    /// redundant robot) decays on its own; joint by joint only where a joint limit leaves no
    /// other choice. Where keeping `p_N` would hold the task part back (a joint at its velocity
    /// limit that `p_N` alone would push past it), the whole velocity is scaled down instead
    /// by the common factor `beta = max_i (1 - ddqmax_i Ts / |prev_i|)`: the tool never slows
    /// less than that.
    pub(super) fn brake(&self, q: &SVector<f64, N>, prev: &SVector<f64, N>, e: &Eval<N>) -> SVector<f64, N> {
        let full = JointBox::new(&self.limits(q), prev, None);
        let mut common = 0.0f64;
        for i in 0..N {
            if prev[i] != 0.0 {
                common = common.max(1.0 - self.dv[i] / prev[i].abs());
            }
        }
        let p_n = if self.m() < N && e.f.chol { solve::null_space(&e.jc, &e.f, prev) } else { SVector::zeros() };
        let p_t = prev - p_n;
        if let Some((s, iv)) = motion::largest_scale(&full, &p_n, &p_t) {
            let beta = iv.lo.min(1.0);
            if beta <= common {
                let mut dq = p_t * beta + p_n * s;
                if s > 0.0 {
                    let dir = -p_n * s;
                    let t = interval(&full, &dq, &dir, 0.0, 1.0).map_or(0.0, |iv| iv.hi);
                    dq += dir * t;
                }
                return SVector::from_fn(|i, _| full.clamp(i, dq[i]));
            }
        }
        SVector::from_fn(|i, _| full.clamp(i, common * prev[i]))
    }

    /// The tracking step: the factor on the command, the null-space motion, the status.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn track(
        &mut self,
        q: &SVector<f64, N>,
        p: &Matrix6<f64>,
        e: &Eval<N>,
        dxc: &Vector6<f64>,
        d: &SVector<f64, N>,
        g: &SVector<f64, N>,
        fresh: bool,
        sigma: f64,
        prev: &SVector<f64, N>,
        ts: f64,
    ) -> (SVector<f64, N>, Decided) {
        let command = dxc.iter().any(|v| *v != 0.0);
        // Eq. (11)'s velocity factor (the step's output) and the fastest rate the common factor
        // can fall.
        let c_v = self.out.factor_singularity;
        let (gamma, dmax) = rate_of(d, &self.ddqmax);

        // The singularity guard.
        let mut c_target = 1.0;
        let mut verdict = Verdict::Clear;
        // When the command was probed: the exact measure here, and whether the robot is at or
        // below the stop (or latched); the dQ finally sent is checked against it.
        let mut probed: Option<(f64, bool)> = None;
        // How much the measure fell since the previous sample (0 from rest).
        let fall = if prev.iter().any(|v| *v != 0.0) { (self.mu_prev - sigma).max(0.0) } else { 0.0 };
        self.mu_prev = sigma;
        if self.params.check_singularity && command {
            let mu = match self.cfg.kind {
                GuardKind::Sigma => sigma,
                GuardKind::Factor => self.k_s(e, dxc),
            };
            let mut latch = self.latch;
            if guard::in_band(&self.cfg, &mut latch, mu, fall, self.c_prev, gamma, ts) {
                let tau = (c_v * ts).max(PROBE_STEP / dmax);
                let probe = self.probe(q, p, dxc, d, tau, c_v * ts);
                probed = Some((probe.at, latch.latched || probe.at <= self.cfg.stop));
                let (k, v) = guard::decide(&self.cfg, &mut latch, probe, gamma, ts);
                c_target = k;
                verdict = v;
            }
            self.latch = latch;
        }

        // Joint limits, for the common factor on `d`.
        // The path acceleration `D`: how `d` changed per second at factor 1 over the last
        // sample, while the command stayed the same (else unknown: 0).
        let same = command && self.d_prev_valid && self.c_prev > 1e-3 && *dxc == self.dxc_prev;
        let dd = if same { Some((d - self.d_prev) * (1.0 / (self.c_prev * ts))) } else { None };
        let jl_target = if command { self.limit_braking(q, d, gamma, dd.as_ref(), ts) } else { (1.0, 0) };

        let redundant = self.params.optimize && self.m() < N;
        let mut margin =
            JointBox { lo: [0.0; N], hi: [0.0; N], lo_why: [Bound::Velocity; N], hi_why: [Bound::Velocity; N] };
        let full = JointBox::new(&self.limits(q), prev, if redundant { Some((&mut margin, JL_PLAN)) } else { None });
        // The previous null-space velocity, re-projected on the present null space, is carried
        // over (the acceleration limits forbid dropping it); where it no longer fits beside the
        // command, as much of it as fits.
        let mut z_carry = if redundant { solve::null_space(&e.jc, &e.f, prev) } else { SVector::zeros() };
        if redundant {
            // Lock the joints whose joint-limit bound no longer admits the carried velocity.
            self.lock_at_limits(e, &mut z_carry, |i, z| {
                (z > full.hi[i] && full.hi_why[i] == Bound::Limit) || (z < full.lo[i] && full.lo_why[i] == Bound::Limit)
            });
        }
        let feasible = if redundant {
            motion::largest_scale(&full, &z_carry, d).map(|(s, iv)| {
                z_carry *= s;
                iv
            })
        } else {
            interval(&full, &z_carry, d, 0.0, f64::INFINITY)
        };
        let Some(iv) = feasible else {
            let dq = self.brake(q, prev, e);
            return (dq, Decided { c: 0.0, status: Status::Braking, joint: 0, verdict: Verdict::Clear });
        };
        // Along the path: at a constant command the joint velocities `c d` change at
        // `c^2 D` (`D` = change of `d` per second at factor 1, measured over the last sample),
        // so the factor is kept below `sqrt(PATH_ACCEL ddqmax_i / |D_i|)`: the joints can
        // follow the path and still change its speed.
        // And where `|d_i|` grows, joint i's velocity bound on the factor, `dqmax_i / |d_i|`,
        // falls at `c dqmax_i |D_i| / d_i^2`; it must not fall faster than half the rate
        // `gamma` at which the factor can: `c <= gamma d_i^2 / (2 dqmax_i |D_i|)`.
        let mut path_target = (1.0f64, 0usize);
        if let Some(dd) = &dd {
            for i in 0..N {
                let a = dd[i].abs();
                if a * path_target.0 * path_target.0 > PATH_ACCEL * self.ddqmax[i] {
                    path_target = ((PATH_ACCEL * self.ddqmax[i] / a).sqrt(), i + 1);
                }
                // Only where that bound is within reach (twice the present factor).
                if d[i] * dd[i] > 0.0 && gamma.is_finite() && self.dqmax[i] < 2.0 * self.c_prev * d[i].abs() {
                    let k = PATH_ACCEL * gamma * d[i] * d[i] / (self.dqmax[i] * a);
                    if k < path_target.0 {
                        path_target = (k, i + 1);
                    }
                }
            }
        }
        self.d_prev = *d;
        self.dxc_prev = *dxc;
        self.d_prev_valid = true;
        let target = c_target.min(jl_target.0).min(path_target.0);
        if command && target <= 0.0 && iv.lo > 0.0 {
            // A stop is demanded and the joints cannot stop along `d` at once: brake the
            // previous velocity along itself (what tracking does when the robot already follows
            // this command), never speeding a joint up towards the stop.
            let dq = self.brake(q, prev, e);
            let (status, joint) = if verdict == Verdict::Stop {
                (Status::SingularityStop, 0)
            } else {
                (Status::JointLimitStop, jl_target.1)
            };
            return (dq, Decided { c: 0.0, status, joint, verdict });
        }
        let c = if command { target.max(iv.lo).min(iv.hi) } else { 0.0 };
        let cd = d * c;

        // The null-space term: the margin left by the command, guarded, blended in: from the
        // carried velocity towards `z_des` as far as the joints' boxes allow.
        let blend = |z_des: &SVector<f64, N>| {
            let mut dq = cd + z_carry;
            if redundant {
                let dir = z_des - z_carry;
                let t = interval(&full, &dq, &dir, 0.0, 1.0).map_or(0.0, |iv| iv.hi);
                dq += dir * t;
            }
            SVector::<f64, N>::from_fn(|i, _| full.clamp(i, dq[i]))
        };
        let mut z_des = SVector::<f64, N>::zeros();
        if redundant && fresh && g.iter().any(|v| *v != 0.0) {
            let mut n = solve::null_space(&e.jc, &e.f, g);
            // Lock the joints whose (half-deceleration) joint-limit room is nearly gone.
            let lim = 0.01 * self.dv.amax();
            self.lock_at_limits(e, &mut n, |i, z| {
                (z > 0.0 && margin.hi[i] < lim && self.qmax[i] - q[i] < self.reach[i])
                    || (z < 0.0 && margin.lo[i] > -lim && q[i] - self.qmin[i] < self.reach[i])
            });
            let mut s = interval(&margin, &cd, &n, 0.0, 1.0).map_or(0.0, |iv| iv.hi);
            let nmax = n.amax();
            if s > 0.0
                && nmax > 0.0
                && self.params.check_singularity
                && self.cfg.kind == GuardKind::Sigma
                && sigma < self.cfg.slow
            {
                let tau = (s * ts).max(PROBE_STEP / nmax);
                let probe = self.probe(q, p, dxc, &n, tau, s * ts);
                s *= guard::null_scale(&self.cfg, sigma, probe);
            }
            z_des = n * s;
        }
        let mut dq = blend(&z_des);
        // "Leaving" was judged along the command's direction `d` over a probe step, and the
        // null-space term along its own direction; the dQ sent differs (a small common factor
        // while the joints accelerate from rest, the previous velocity that the acceleration
        // limits carry on, the blend of the two, the joints' boxes), and the measure need not
        // grow over a shorter or different step. At or below the stop (or latched) no sample
        // may go deeper: the configuration `dQ` leads to is measured exactly; if it is deeper,
        // the same sample without the gradient's term (what a zero gradient gives) is tried,
        // and if that is deeper too the previous motion brakes along itself.
        // (The paper's guard, whose measure needs a command, only where it judged leaving.)
        let guarded = self.params.check_singularity && self.cfg.kind == GuardKind::Sigma;
        let from = match probed {
            _ if dq.iter().all(|v| *v == 0.0) => None,
            Some((at, below)) => (below && (guarded || verdict == Verdict::Leaving)).then_some(at),
            None => {
                let near = self.latch.latched || sigma <= self.cfg.stop * NEAR_STOP;
                if guarded && near {
                    let at = self.measure(q, p, dxc);
                    (self.latch.latched || at <= self.cfg.stop).then_some(at)
                } else {
                    None
                }
            }
        };
        if let Some(at) = from {
            let deeper = |v: &SVector<f64, N>| self.measure(&self.integrate(q, v, ts), p, dxc) < at;
            if deeper(&dq) {
                let alone =
                    if z_des.iter().all(|v| *v == 0.0) { None } else { Some(blend(&SVector::<f64, N>::zeros())) };
                match alone {
                    Some(a) if !deeper(&a) => dq = a,
                    _ => {
                        self.latch.latched = true;
                        let dq = self.brake(q, prev, e);
                        let verdict = Verdict::Stop;
                        return (dq, Decided { c: 0.0, status: Status::SingularityStop, joint: 0, verdict });
                    }
                }
            }
        }

        // Status.
        let mut joint = 0;
        let mut status = Status::Ok;
        let near_limit = c == 0.0 || jl_target.1 != 0 || matches!(iv.hi_by, Some((_, Bound::Limit)));
        for i in 0..N {
            let at_limit = self.params.check_joints_limit && command && near_limit;
            let blocked_up = at_limit && d[i] > 0.0 && q[i] >= self.qmax[i];
            let blocked_down = at_limit && d[i] < 0.0 && q[i] <= self.qmin[i];
            if blocked_up || blocked_down {
                self.out.joints_limit_stop[i] = if blocked_up { 1.0 } else { -1.0 };
                if joint == 0 {
                    joint = i + 1;
                }
            }
        }
        if !command {
            joint = 0;
        } else if c == 0.0 && joint != 0 {
            status = Status::JointLimitStop;
        } else if c < target * (1.0 - 1e-12) {
            // Held below the target by a joint's bound.
            if let Some((i, why)) = iv.hi_by {
                joint = i + 1;
                status = match why {
                    Bound::Velocity => Status::VelocityLimited,
                    Bound::Accel => Status::AccelerationLimited,
                    Bound::Limit => Status::JointLimitBraking,
                };
            }
        } else if target < 1.0 {
            // At (or decelerating towards) the guard's or a joint limit's target.
            joint = 0;
            status = match verdict {
                Verdict::Stop => Status::SingularityStop,
                Verdict::Slowdown if c_target <= jl_target.0 && c_target <= path_target.0 => {
                    Status::SingularitySlowdown
                }
                _ if jl_target.0 <= path_target.0 => {
                    joint = jl_target.1;
                    Status::JointLimitBraking
                }
                _ => {
                    joint = path_target.1;
                    Status::AccelerationLimited
                }
            };
        } else if c > 1.0 {
            status = Status::AccelerationLimited;
            joint = 0;
        } else {
            joint = 0;
        }
        if status == Status::Ok && verdict == Verdict::Leaving {
            status = Status::SingularityLeaving;
        }
        if status == Status::Ok && self.params.optimize && !fresh {
            status = Status::GradientStale;
        }
        (dq, Decided { c, status, joint, verdict })
    }

    /// The largest factor `k <= 1` on the command's joint direction `d` (a velocity at factor 1)
    /// that lets every joint brake to rest on its limit when the factor itself decelerates at
    /// half the rate the joints' acceleration limits allow (`gamma / 2`, `gamma = min_i
    /// ddqmax_i / |d_i|`; the other half absorbs `d` changing along the path, so the factor
    /// never has to fall faster than the joints can follow and the motion keeps its direction),
    /// with the 1-based joint that sets it (0 none).
    ///
    /// Along the path (`s` = seconds at factor 1) a joint moves as `q_i + d_i s + D_i s^2 / 2`
    /// (`D` = how `d` changes along the path, from the last sample, or 0): the braking room is
    /// the path length `s*` to the first limit it meets, so a joint that the path turns back
    /// towards a limit it is leaving is foreseen too. Joints that cannot meet a limit within
    /// the braking distance from factor 1 are skipped before any square root.
    pub(super) fn limit_braking(
        &self,
        q: &SVector<f64, N>,
        d: &SVector<f64, N>,
        gamma: f64,
        dd: Option<&SVector<f64, N>>,
        ts: f64,
    ) -> (f64, usize) {
        let mut out = (1.0, 0usize);
        if !self.params.check_joints_limit {
            return out;
        }
        if !gamma.is_finite() {
            return out;
        }
        let g_plan = JL_PLAN * gamma;
        let reach = 0.5 / g_plan + ts;
        for i in 0..N {
            let (a, b) = (d[i], 0.5 * dd.map_or(0.0, |x| x[i]));
            let (up, down) = (self.qmax[i] - q[i], q[i] - self.qmin[i]);
            let travel = a.abs() * reach + b.abs() * reach * reach;
            if travel <= up.min(down) {
                continue;
            }
            let hit = first_hit(up, a, b).into_iter().chain(first_hit(down, -a, -b)).fold(f64::INFINITY, f64::min);
            if hit < reach {
                let k = motion::braking_speed(hit, g_plan * ts, ts);
                if k < out.0 {
                    out = (k, i + 1);
                }
            }
        }
        out
    }

    /// Removes from the null-space velocity `z` what would push a joint against a limit it
    /// cannot move towards any more (`blocked(i, z_i)`): `z` becomes its orthogonal projection on `null(J) ∩ {z_i = 0, i locked}` (for
    /// `z` in `null(J)`, `z_i = (N e_i) . z`, so the components along the `N e_i` of the locked
    /// joints are removed, orthonormalised one after the other). The rest of the robot goes on
    /// moving in the null space around the locked joints (as KDL's locked joints, or SNS).
    pub(super) fn lock_at_limits(&self, e: &Eval<N>, z: &mut SVector<f64, N>, blocked: impl Fn(usize, f64) -> bool) {
        if !self.params.check_joints_limit || !e.f.chol {
            return;
        }
        let mut basis = [SVector::<f64, N>::zeros(); N];
        let mut k = 0;
        let mut locked = [false; N];
        // Removing one joint's push can make another push: at most N rounds.
        for _ in 0..N {
            let Some(i) = (0..N).find(|&i| !locked[i] && z[i] != 0.0 && blocked(i, z[i])) else {
                return;
            };
            locked[i] = true;
            let mut v = solve::null_space(&e.jc, &e.f, &SVector::from_fn(|r, _| if r == i { 1.0 } else { 0.0 }));
            for b in &basis[..k] {
                v -= b * b.dot(&v);
            }
            let norm = v.norm();
            if norm > 1e-12 {
                v /= norm;
                *z -= v * v.dot(z);
                basis[k] = v;
                k += 1;
            }
        }
    }
}

/// `gamma = min_i ddqmax_i / |d_i|` (the fastest rate, 1/s, at which a common factor on `d` can
/// change) and `max_i |d_i|`.
fn rate_of<const N: usize>(d: &SVector<f64, N>, ddqmax: &SVector<f64, N>) -> (f64, f64) {
    let (mut gamma, mut dmax) = (f64::INFINITY, 0.0f64);
    for i in 0..N {
        let a = d[i].abs();
        dmax = dmax.max(a);
        if a * gamma > ddqmax[i] {
            gamma = ddqmax[i] / a;
        }
    }
    (gamma, dmax)
}

/// The smallest `s > 0` with `a s + b s^2 = room` (`room >= 0`: the path length to a limit
/// `room` away for a joint moving as `a s + b s^2`), `None` if it never gets there.
fn first_hit(room: f64, a: f64, b: f64) -> Option<f64> {
    if room <= 0.0 {
        return if a > 0.0 || (a == 0.0 && b > 0.0) { Some(0.0) } else { None };
    }
    if b == 0.0 {
        return if a > 0.0 { Some(room / a) } else { None };
    }
    let disc = a * a + 4.0 * b * room;
    if disc < 0.0 {
        return None;
    }
    // Stable roots of b s^2 + a s - room = 0 (their product is -room / b).
    let h = -0.5 * (a + a.signum() * disc.sqrt());
    let h = if h == 0.0 { -0.5 * disc.sqrt() } else { h };
    [h / b, -room / h].into_iter().filter(|s| *s > 0.0).reduce(f64::min)
}
