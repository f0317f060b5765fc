//! The singularity guard, checked from outside (joint values, poses and an independent SVD of
//! the scaled controlled Jacobian):
//! - a 6-axis arm with a spherical wrist driven into its wrist singularity (q5 -> 0) at 2 %,
//!   20 % and 100 % speed stops at the same place, on `sigma_stop`, with bounded wrist travel;
//!   it stays there however the same command is held, released and pressed again, and the
//!   reverse command leaves;
//! - the hysteresis keeps a stop latched just above the threshold;
//! - the paper's guard (`k_s < factor_min`) is available and, unlike the default, depends on
//!   the speed;
//! - with a zero command, a null-space gradient that pushes into a singularity never takes the
//!   robot below `sigma_stop`.

mod common;
use common::{Limits, Watch, angle_deg, input, twist_fd};
use nalgebra::{DMatrix, SMatrix, SVector};
use rexy_robot::jog::{GuardKind, JogCore, JogInput, JogParams, Status};

const TS: f64 = 0.001;

/// `sigma_min` of the scaled Jacobian (linear rows / L) of a world-frame 6-DoF jog, by SVD.
fn sigma_svd<const N: usize>(jog: &JogCore<N>, q: &SVector<f64, N>) -> f64 {
    let mut j = SMatrix::<f64, 6, N>::zeros();
    jog.kin.fk_jac(q, &mut j);
    let l = jog.char_length;
    let m = DMatrix::from_fn(6, N, |r, c| j[(r, c)] / if r < 3 { l } else { 1.0 });
    m.singular_values().iter().copied().fold(f64::INFINITY, f64::min)
}

/// The 6-axis arm at a generic start with q5 = 0.4 and the world-frame twist that, at the
/// start, turns joint 5 towards 0 at `speed` rad/s (100 % = 1 rad/s, about 0.25 m/s at the
/// flange) mixed with the wrist's lost direction (joints 4 and 6 opposed), which near the
/// singularity needs ever faster joints 4 and 6.
fn wrist_start(params: JogParams, speed: f64) -> (JogCore<6>, Vec<f64>) {
    let robot = common::shipped("industrial6");
    let mut jog = JogCore::<6>::new(&robot, params).unwrap();
    let q0 = SVector::<f64, 6>::from([0.2, -0.4, 0.3, 0.4, 0.4, -0.2]);
    jog.set_q(&q0);
    let mut j = SMatrix::<f64, 6, 6>::zeros();
    jog.kin.fk_jac(&q0, &mut j);
    let twist = (j.column(4) + (j.column(3) - j.column(5)) * 0.3) * -speed;
    (jog, twist.iter().copied().collect())
}

/// Runs the approach until the robot rests in a singularity stop; returns (q5 at the stop,
/// travel of each wrist joint, seconds).
fn approach(jog: &mut JogCore<6>, twist: &[f64], watch: &mut Watch) -> (f64, [f64; 3], f64) {
    let mut travel = [0.0; 3];
    let mut prev = *jog.q();
    let mut prev_t = jog.kin.fk(&prev);
    let mut prev_factor = 0.0;
    for k in 0..200_000 {
        let o = *jog.step(&input(twist), TS);
        watch.sample(o.q.as_slice(), o.dq.as_slice()).unwrap_or_else(|e| panic!("sample {k}: {e}"));
        for w in 0..3 {
            travel[w] += (o.q[3 + w] - prev[3 + w]).abs();
        }
        // The pose change from k-1 to k is the motion of sample k-1.
        let x = twist_fd(&prev_t, &o.t_eb, TS);
        if prev_factor > 0.0 && x.norm() > 1e-9 {
            assert!(angle_deg(x.as_slice(), twist) < 1.0, "sample {k}: off the commanded twist");
        }
        assert_ne!(o.status, Status::Braking, "sample {k}");
        (prev, prev_t, prev_factor) = (o.q, o.t_eb, o.factor);
        if o.status == Status::SingularityStop && o.dq.norm() == 0.0 {
            return (o.q[4], travel, k as f64 * TS);
        }
    }
    panic!("no stop");
}

#[test]
fn the_wrist_stops_at_the_same_place_at_2_20_and_100_percent() {
    let params = JogParams::default();
    let mut stops = Vec::new();
    for speed in [0.02, 0.2, 1.0] {
        let (mut jog, twist) = wrist_start(params, speed);
        let robot = common::shipped("industrial6");
        let mut watch = Watch::new(Limits::of(&robot, 1.0, 10.0), TS);
        let (q5, travel, secs) = approach(&mut jog, &twist, &mut watch);
        let sigma = sigma_svd(&jog, jog.q());
        eprintln!(
            "speed {speed}: stopped at q5 = {q5:.4} rad after {secs:.3} s, wrist travel {travel:.3?} rad, sigma {sigma:.5}"
        );
        assert!(travel.iter().all(|t| *t <= 0.35), "wrist travel {travel:?} rad at {speed}");
        assert!(
            sigma >= params.sigma_stop * (1.0 - 1e-3) && sigma <= params.sigma_stop * 1.05,
            "stops on sigma_stop: {sigma}"
        );
        stops.push(q5);

        // Held, released, pressed again: not a hair deeper.
        let q_stop = *jog.q();
        for _ in 0..500 {
            let o = jog.step(&input(&twist), TS);
            assert!(o.singularity_stop && o.dq.norm() == 0.0);
        }
        for _ in 0..5 {
            jog.step(&input(&[0.0; 6]), TS);
            assert!(jog.step(&input(&twist), TS).singularity_stop);
        }
        assert_eq!(*jog.q(), q_stop);

        // The reverse command leaves: first as leaving, then free, sigma growing.
        let back: Vec<f64> = twist.iter().map(|v| -v).collect();
        let mut statuses = Vec::new();
        for _ in 0..(0.2 / speed / TS) as usize {
            let o = *jog.step(&input(&back), TS);
            watch.sample(o.q.as_slice(), o.dq.as_slice()).unwrap();
            statuses.push(o.status);
        }
        assert!(statuses.contains(&Status::SingularityLeaving), "{:?}", &statuses[..10]);
        assert!(!statuses.contains(&Status::SingularityStop));
        assert!(sigma_svd(&jog, jog.q()) > 1.5 * sigma, "it left the singularity");
    }
    let spread =
        stops.iter().fold(f64::NEG_INFINITY, |a, b| a.max(*b)) - stops.iter().fold(f64::INFINITY, |a, b| a.min(*b));
    assert!(spread <= 0.05, "stop places q5 = {stops:?}");
}

#[test]
fn hysteresis_keeps_the_stop_latched_just_above_the_threshold() {
    let params = JogParams { factor_hysteresis: 0.5, ..JogParams::default() };
    let (mut jog, twist) = wrist_start(params, 0.2);
    let robot = common::shipped("industrial6");
    let mut watch = Watch::new(Limits::of(&robot, 1.0, 10.0), TS);
    approach(&mut jog, &twist, &mut watch);
    let back: Vec<f64> = twist.iter().map(|v| -v).collect();
    // Back out until sigma is inside the hysteresis band, then stop by releasing.
    let stop = params.sigma_stop;
    while sigma_svd(&jog, jog.q()) < 1.25 * stop {
        let o = *jog.step(&input(&back), TS);
        assert!(matches!(o.status, Status::SingularityLeaving | Status::AccelerationLimited), "{:?}", o.status);
    }
    while jog.step(&input(&[0.0; 6]), TS).dq.norm() > 0.0 {}
    let sigma_band = sigma_svd(&jog, jog.q());
    assert!(sigma_band < 1.5 * stop, "{sigma_band}");
    // Pushing in again: still latched, so it does not move at all.
    let q_band = *jog.q();
    for _ in 0..100 {
        let o = *jog.step(&input(&twist), TS);
        assert!(o.singularity_stop, "{:?} at sigma {}", o.status, o.sigma_min);
    }
    assert_eq!(*jog.q(), q_band);
    // Without hysteresis the same push moves on down to sigma_stop.
    let mut free = JogCore::<6>::new(&robot, JogParams { factor_hysteresis: 0.0, ..params }).unwrap();
    free.set_q(&q_band);
    for _ in 0..10 {
        free.step(&input(&twist), TS);
    }
    assert!(free.out.dq.norm() > 0.0 && !free.out.singularity_stop);
}

/// The paper's guard (stop when `k_s = min(1, dqmax / |J+ dX|) < factor_min`) is kept by
/// parameter. It depends on the command's speed, which is why it is not the default: at 100 %
/// the wrist passes the singularity with joints 4 and 6 turning more than 2 rad (the finding
/// that started this), and it only stops at ten times that speed.
#[test]
fn the_papers_factor_guard_is_available_and_depends_on_speed() {
    let params = JogParams { guard: GuardKind::Factor, ..JogParams::default() };
    let (mut jog, twist) = wrist_start(params, 1.0);
    let start = *jog.q();
    let (mut min_q5, mut max_travel) = (f64::INFINITY, 0.0f64);
    for _ in 0..3000 {
        let o = *jog.step(&input(&twist), TS);
        assert_ne!(o.status, Status::SingularityStop);
        min_q5 = min_q5.min(o.q[4]);
        max_travel = max_travel.max((o.q[3] - start[3]).abs()).max((o.q[5] - start[5]).abs());
    }
    assert!(min_q5 < 0.06 && max_travel > 2.0, "q5 down to {min_q5}, wrist travel {max_travel} rad");
    let (mut jog, twist) = wrist_start(params, 10.0);
    let mut stopped = false;
    for _ in 0..3000 {
        let o = *jog.step(&input(&twist), TS);
        if o.status == Status::SingularityStop && o.dq.norm() == 0.0 {
            assert!(o.factor_singularity < params.factor_min * (1.0 + 1e-3));
            stopped = true;
            break;
        }
    }
    assert!(stopped, "at 10x the speed the paper's guard stops");
}

/// With a zero command, a null-space gradient that pushes towards a singularity (minus the
/// gradient of the independent measure itself, by central differences) moves the redundant
/// iiwa (5 controlled rows, `wz` free). Unguarded it takes the measure down to about 0.056;
/// with the guard's band set above that (`sigma_stop` 0.07) the null-space motion slows down in
/// the band and never takes the robot below `sigma_stop`.
#[test]
fn zero_command_null_space_motion_never_drifts_into_a_singularity() {
    let robot = common::shipped("iiwa7");
    let rows = [0usize, 1, 2, 3, 4];
    let sigma5 = |jog: &JogCore<7>, q: &SVector<f64, 7>| {
        let mut j = SMatrix::<f64, 6, 7>::zeros();
        jog.kin.fk_jac(q, &mut j);
        let l = jog.char_length;
        DMatrix::from_fn(5, 7, |r, c| j[(rows[r], c)] / if rows[r] < 3 { l } else { 1.0 })
            .singular_values()
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
    };
    let run = |guard: bool| {
        let params = JogParams {
            optimize: true,
            check_singularity: guard,
            sigma_slow: 0.09,
            sigma_stop: 0.07,
            ..JogParams::default()
        }
        .with_rows(0b011111);
        let mut jog = JogCore::<7>::new(&robot, params).unwrap();
        jog.set_q(&SVector::from([0.1, 0.6, 0.2, -0.5, 0.3, 0.4, 0.0]));
        let mut watch = Watch::new(Limits::of(&robot, 1.0, 10.0), TS);
        let (mut lowest, q_start) = (f64::INFINITY, *jog.q());
        for _ in 0..3000 {
            let q = *jog.q();
            let grad = SVector::<f64, 7>::from_fn(|i, _| {
                let h = 1e-6;
                let (mut a, mut b) = (q, q);
                a[i] += h;
                b[i] -= h;
                -(sigma5(&jog, &a) - sigma5(&jog, &b)) / (2.0 * h) * 500.0
            });
            let o = *jog.step(&JogInput { dw_dq: grad.as_slice(), ..input(&[0.0; 6]) }, TS);
            watch.sample(o.q.as_slice(), o.dq.as_slice()).unwrap();
            lowest = lowest.min(sigma5(&jog, &o.q));
        }
        (lowest, (jog.q() - q_start).norm())
    };
    let (free, moved_free) = run(false);
    let (guarded, moved) = run(true);
    assert!(free < 0.065 && moved_free > 0.1, "unguarded the null-space motion goes down to {free}");
    assert!(moved > 0.05, "guarded it moves too ({moved} rad)");
    assert!(guarded >= 0.07 * (1.0 - 1e-3), "but never below sigma_stop: {guarded}");
}
