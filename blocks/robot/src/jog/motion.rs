//! Joint-space feasibility of one sample's joint velocity `dQ_k`, and the scalar problems JOG
//! solves on it.
//!
//! Per joint `i` the admissible `dQ_k,i` is an interval ([`JointBox`]), the intersection of
//! - the velocity limit `|dQ_i| <= dqmax_i`;
//! - the acceleration limit `|dQ_k,i - dQ_k-1,i| <= ddqmax_i Ts` (the *accel band*);
//! - the joint-limit braking bound: from `q_i`, moving at `dQ_i` for one sample and then
//!   braking at `ddqmax_i` must stop at or before the limit ([`braking_speed`], exact in
//!   discrete time).
//!
//! The accel band has priority: when rounding (or a `Q_init` outside the limits) leaves no
//! overlap, the box is the point of the band nearest to the rest, so no sample ever violates
//! the acceleration limit. With the invariant that the previous sample was inside its own box,
//! the box is never empty: the braking plan of the previous sample is still feasible.
//!
//! JOG's velocity is `dQ = base + x · dir` with one unknown scalar `x` at a time (the factor
//! on the command, the null-space blend, the braking factor): [`interval`] gives the feasible
//! `x` and which joint and which limit bound it.

use nalgebra::SVector;

/// Which limit sets one edge of a joint's box.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Bound {
    Velocity,
    Accel,
    Limit,
}

/// Largest speed `v >= 0` from which a joint can stop within `room` when its speed may fall by
/// at most `dv` per sample of `ts`: the speeds `v, v - dv, v - 2 dv, ...` (each held one sample,
/// the last positive one below `dv`) travel at most `room`. `room <= 0` gives 0. Exact: with
/// `x = room / (dv ts)` and `K` the largest integer with `K (K + 1) / 2 <= x`,
/// `v = dv (x / (K + 1) + K / 2)`; for `room <= dv ts` it is `room / ts` (the joint lands on
/// the limit this sample).
#[inline]
pub fn braking_speed(room: f64, dv: f64, ts: f64) -> f64 {
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // NaN room: no room
    if !(room > 0.0) {
        return 0.0;
    }
    let x = room / (dv * ts);
    if x <= 1.0 {
        return room / ts;
    }
    let mut k = (((8.0 * x + 1.0).sqrt() - 1.0) * 0.5).floor();
    if k * (k + 1.0) * 0.5 > x {
        k -= 1.0;
    }
    dv * (x / (k + 1.0) + 0.5 * k)
}

/// An upper bound on the distance a joint travels while braking from `v` at `dv` per sample
/// (cheap, no square root): beyond it [`braking_speed`] cannot bind below `v`.
#[inline]
pub fn braking_reach(v: f64, dv: f64, ts: f64) -> f64 {
    v * ts * (v / (2.0 * dv) + 1.0)
}

/// The admissible interval of every joint's velocity this sample.
#[derive(Debug, Clone, Copy)]
pub struct JointBox<const N: usize> {
    pub lo: [f64; N],
    pub hi: [f64; N],
    pub lo_why: [Bound; N],
    pub hi_why: [Bound; N],
}

/// What [`JointBox::new`] needs about the robot and this sample.
pub struct Limits<'a, const N: usize> {
    pub q: &'a SVector<f64, N>,
    pub qmin: &'a SVector<f64, N>,
    pub qmax: &'a SVector<f64, N>,
    pub dqmax: &'a SVector<f64, N>,
    /// `ddqmax_i Ts`.
    pub dv: &'a SVector<f64, N>,
    /// [`braking_reach`] from `dqmax_i`: farther from a limit, its braking bound cannot act.
    pub reach: &'a SVector<f64, N>,
    pub ts: f64,
    pub check_limits: bool,
}

impl<const N: usize> JointBox<N> {
    /// The box of every joint: velocity, joint-limit braking and, around `prev`, the accel
    /// band. With `margin`, also the room the null-space motion may fill: the velocity limit and
    /// joint-limit braking planned at `plan` (< 1) times the joint's deceleration, no accel
    /// band (the rest of the deceleration is kept for braking the null-space motion and the
    /// command together).
    pub fn new(l: &Limits<'_, N>, prev: &SVector<f64, N>, margin: Option<(&mut JointBox<N>, f64)>) -> JointBox<N> {
        let mut f = JointBox { lo: [0.0; N], hi: [0.0; N], lo_why: [Bound::Velocity; N], hi_why: [Bound::Velocity; N] };
        let mut vel_only = f;
        for i in 0..N {
            let v = l.dqmax[i];
            let (mut lo, mut hi) = (-v, v);
            if l.check_limits {
                let up = l.qmax[i] - l.q[i];
                if up < l.reach[i] {
                    let b = braking_speed(up, l.dv[i], l.ts);
                    if b < hi {
                        hi = b;
                        f.hi_why[i] = Bound::Limit;
                    }
                }
                let down = l.q[i] - l.qmin[i];
                if down < l.reach[i] {
                    let b = -braking_speed(down, l.dv[i], l.ts);
                    if b > lo {
                        lo = b;
                        f.lo_why[i] = Bound::Limit;
                    }
                }
            }
            vel_only.lo[i] = lo;
            vel_only.hi[i] = hi;
            let (a_lo, a_hi) = (prev[i] - l.dv[i], prev[i] + l.dv[i]);
            let range_hi = hi;
            if a_lo > lo {
                lo = a_lo;
                f.lo_why[i] = Bound::Accel;
            }
            if a_hi < hi {
                hi = a_hi;
                f.hi_why[i] = Bound::Accel;
            }
            if lo > hi {
                // No overlap: the acceleration limit wins, as close to the others as it gets.
                let x = if a_lo > range_hi { a_lo } else { a_hi };
                lo = x;
                hi = x;
                f.lo_why[i] = Bound::Accel;
                f.hi_why[i] = Bound::Accel;
            }
            f.lo[i] = lo;
            f.hi[i] = hi;
        }
        if let Some((m, plan)) = margin {
            for i in 0..N {
                let v = l.dqmax[i];
                let (mut lo, mut hi) = (-v, v);
                if l.check_limits {
                    let dv = plan * l.dv[i];
                    let reach = braking_reach(v, dv, l.ts);
                    let (up, down) = (l.qmax[i] - l.q[i], l.q[i] - l.qmin[i]);
                    if up < reach {
                        hi = hi.min(braking_speed(up, dv, l.ts));
                    }
                    if down < reach {
                        lo = lo.max(-braking_speed(down, dv, l.ts));
                    }
                }
                vel_only.lo[i] = lo;
                vel_only.hi[i] = hi;
            }
            vel_only.lo_why = f.lo_why;
            vel_only.hi_why = f.hi_why;
            *m = vel_only;
        }
        f
    }

    /// `x` clamped into joint `i`'s box.
    #[inline]
    pub fn clamp(&self, i: usize, x: f64) -> f64 {
        x.max(self.lo[i]).min(self.hi[i])
    }
}

/// The feasible interval of a scalar and what bounds it.
#[derive(Debug, Clone, Copy)]
pub struct Interval {
    pub lo: f64,
    pub hi: f64,
    /// 0-based joint and bound setting `hi` (`None`: the caller's `x_max`).
    pub hi_by: Option<(usize, Bound)>,
}

/// The `x` in `[x_min, x_max]` with `lo_i <= base_i + x dir_i <= hi_i` for every joint, or
/// `None` if there is none. Rounding slack of `1e-12` relative is tolerated on joints that
/// `x` does not move (`dir_i = 0`) and in the final comparison.
pub fn interval<const N: usize>(
    b: &JointBox<N>,
    base: &SVector<f64, N>,
    dir: &SVector<f64, N>,
    x_min: f64,
    x_max: f64,
) -> Option<Interval> {
    let (mut lo, mut hi) = (x_min, x_max);
    let mut hi_by = None;
    for i in 0..N {
        let (l, h) = (b.lo[i] - base[i], b.hi[i] - base[i]);
        let d = dir[i];
        let slack = 1e-12 * (b.hi[i].abs() + b.lo[i].abs() + base[i].abs()).max(1e-300);
        if d == 0.0 {
            if l > slack || h < -slack {
                return None;
            }
            continue;
        }
        let inv = 1.0 / d;
        let (a, z, why) = if d > 0.0 { (l * inv, h * inv, b.hi_why[i]) } else { (h * inv, l * inv, b.lo_why[i]) };
        if a > lo {
            lo = a;
        }
        if z < hi {
            hi = z;
            hi_by = Some((i, why));
        }
    }
    if lo > hi + 1e-12 * hi.abs().max(lo.abs()).max(1e-300) {
        return None;
    }
    Some(Interval { lo, hi: hi.max(lo), hi_by })
}

/// How much room `s base + x dir` leaves in the box for the best `x >= 0`: the width of the
/// feasible interval of `x` (negative: none). Concave in `s`.
fn slack<const N: usize>(b: &JointBox<N>, base: &SVector<f64, N>, dir: &SVector<f64, N>, s: f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, f64::INFINITY);
    for i in 0..N {
        let (l, h) = (b.lo[i] - s * base[i], b.hi[i] - s * base[i]);
        let d = dir[i];
        if d == 0.0 {
            hi = hi.min(h.min(-l) * 1e6);
            continue;
        }
        let (a, z) = if d > 0.0 { (l / d, h / d) } else { (h / d, l / d) };
        lo = lo.max(a);
        hi = hi.min(z);
    }
    hi - lo
}

/// The largest `s` in `[0, 1]` for which some `x >= 0` has `s base + x dir` inside the box,
/// with that interval of `x`, or `None` if no `s` works. The feasible `s` form an interval
/// (the constraints are linear in `(s, x)`), not necessarily containing 0 or 1: its best
/// point is found by a ternary search of the (concave) slack, its upper end by bisection.
pub fn largest_scale<const N: usize>(
    b: &JointBox<N>,
    base: &SVector<f64, N>,
    dir: &SVector<f64, N>,
) -> Option<(f64, Interval)> {
    if let Some(iv) = interval(b, base, dir, 0.0, f64::INFINITY) {
        return Some((1.0, iv));
    }
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..60 {
        let (m1, m2) = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0);
        if slack(b, base, dir, m1) < slack(b, base, dir, m2) {
            lo = m1;
        } else {
            hi = m2;
        }
    }
    let peak = 0.5 * (lo + hi);
    let mut best = (peak, interval(b, &(base * peak), dir, 0.0, f64::INFINITY)?);
    let (mut lo, mut hi) = (peak, 1.0);
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        match interval(b, &(base * mid), dir, 0.0, f64::INFINITY) {
            Some(iv) => {
                best = (mid, iv);
                lo = mid;
            }
            None => hi = mid,
        }
    }
    Some(best)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance travelled from speed `v` braking at `dv` per sample (the plan behind
    /// [`braking_speed`]), and the last positive speed.
    fn plan(v: f64, dv: f64, ts: f64) -> (f64, f64) {
        let (mut pos, mut speed, mut last) = (0.0, v, 0.0);
        while speed > 0.0 {
            pos += speed * ts;
            last = speed;
            speed -= dv;
        }
        (pos, last)
    }

    /// Receding horizon, as JOG runs it: every sample the largest speed within the joint's
    /// acceleration band and its braking speed. Returns where it stops, the largest speed
    /// change and the last positive speed.
    fn receding(room: f64, v: f64, dv: f64, ts: f64) -> (f64, f64, f64) {
        let (mut pos, mut speed, mut worst, mut last) = (0.0, v, 0.0f64, 0.0);
        for _ in 0..1_000_000 {
            pos += speed * ts;
            if speed > 0.0 {
                last = speed;
            }
            let next = braking_speed(room - pos, dv, ts).min(speed + dv).max(speed - dv).max(0.0);
            worst = worst.max((next - speed).abs());
            speed = next;
            if speed == 0.0 {
                break;
            }
        }
        (pos, worst, last)
    }

    #[test]
    fn braking_speed_stops_exactly_on_the_limit() {
        for &(room, dv, ts) in &[(1.0, 0.01, 0.001), (0.05, 0.002, 0.01), (3e-6, 0.01, 0.001), (0.37, 0.2, 0.002)] {
            let v = braking_speed(room, dv, ts);
            let (dist, last) = plan(v, dv, ts);
            assert!((dist - room).abs() < 1e-12 * room.max(1.0), "room {room}: the plan travels {dist}");
            assert!(last <= dv * (1.0 + 1e-9), "last step into the limit at {last} > {dv}");
            let (dist, _) = plan(v * (1.0 + 1e-6) + 1e-12, dv, ts);
            assert!(dist > room, "room {room}: a faster start stops in time ({dist})");
            let (pos, worst, last) = receding(room, v, dv, ts);
            assert!((pos - room).abs() < 1e-12 * room.max(1.0), "room {room}: receding stops at {pos}");
            assert!(worst <= dv * (1.0 + 1e-9) && last <= dv * (1.0 + 1e-9));
        }
        assert_eq!(braking_speed(-1.0, 0.1, 0.01), 0.0);
        assert_eq!(braking_speed(f64::NAN, 0.1, 0.01), 0.0);
        let reach = braking_reach(2.0, 0.01, 0.001);
        assert!(braking_speed(reach, 0.01, 0.001) >= 2.0);
    }

    #[test]
    fn interval_intersects_and_names_the_bound() {
        let b = JointBox::<2> {
            lo: [-1.0, -0.5],
            hi: [1.0, 0.2],
            lo_why: [Bound::Velocity, Bound::Accel],
            hi_why: [Bound::Velocity, Bound::Limit],
        };
        let v = |a: f64, b: f64| SVector::<f64, 2>::new(a, b);
        let r = interval(&b, &v(0.0, 0.0), &v(1.0, 1.0), 0.0, 10.0).unwrap();
        assert_eq!((r.lo, r.hi), (0.0, 0.2));
        assert_eq!(r.hi_by, Some((1, Bound::Limit)));
        let r = interval(&b, &v(0.0, 0.0), &v(1.0, -1.0), 0.0, 10.0).unwrap();
        assert_eq!(r.hi, 0.5);
        assert_eq!(r.hi_by, Some((1, Bound::Accel)));
        assert!(interval(&b, &v(0.0, 0.3), &v(1.0, 0.0), 0.0, 1.0).is_none());
        assert!(interval(&b, &v(0.0, -0.6), &v(0.0, 1.0), 0.0, 0.05).is_none());
    }
}
