//! A 6-axis arm with a spherical wrist jogged into its wrist singularity (q5 -> 0): it stops
//! with `singularityStop`; the reverse command leaves; the same command, deeper, does not move.

mod common;
use nalgebra::{SMatrix, SVector};
use rexy_robot::jog::{JogCore, JogParams, Status};

const TS: f64 = 0.002;

use common::input;

/// The 6-axis arm at a generic start `q0` and the world-frame twist that, at `q0`, turns joint
/// 5 towards zero (the wrist singularity), to be held constant.
fn wrist_start(params: JogParams) -> (JogCore<6>, SVector<f64, 6>, Vec<f64>) {
    let robot = common::shipped("industrial6");
    let mut jog = JogCore::<6>::new(&robot, params).unwrap();
    let q0 = SVector::<f64, 6>::from([0.2, -0.4, 0.3, 0.4, 0.6, -0.2]);
    jog.set_q(&q0);
    let mut j = SMatrix::<f64, 6, 6>::zeros();
    jog.kin.fk_jac(&q0, &mut j);
    let twist: Vec<f64> = (j.column(4) * -0.3).iter().copied().collect();
    (jog, q0, twist)
}

#[test]
fn wrist_singularity_stop_leave_and_never_deeper() {
    let params = JogParams { factor_min: 0.1, dq_max: 1.0, ..JogParams::default() };
    let (mut jog, q0, twist) = wrist_start(params);
    let mut stopped_at = None;
    let mut last_q5 = q0[4];
    let lim = jog.dqmax;
    for tick in 0..20_000 {
        let o = jog.step(&input(&twist), TS);
        assert!(o.dq.iter().zip(lim.iter()).all(|(v, l)| v.abs() <= *l));
        if o.singularity_stop {
            stopped_at = Some(tick);
            break;
        }
        assert!(o.q[4].abs() <= last_q5.abs() + 1e-12, "q5 moves towards 0");
        last_q5 = o.q[4];
    }
    let tick = stopped_at.expect("the arm stops near the wrist singularity");
    assert!(tick > 10, "it moved first ({tick} ticks)");
    let o = jog.out;
    assert_eq!(o.status, Status::SingularityStop);
    assert!(o.factor_singularity < 0.1);
    assert!(o.q[4].abs() < 0.2, "stopped near q5 = 0, at q5 = {}", o.q[4]);
    assert_eq!(o.dq.norm(), 0.0);

    // Deeper: the same command does not move it, however long it is held.
    let q_stop = *jog.q();
    for _ in 0..500 {
        let o = jog.step(&input(&twist), TS);
        assert!(o.singularity_stop);
        assert_eq!(o.dq.norm(), 0.0);
    }
    assert_eq!(*jog.q(), q_stop);
    // Releasing and pressing again does not creep deeper either.
    for _ in 0..5 {
        jog.step(&input(&[0.0; 6]), TS);
        let o = jog.step(&input(&twist), TS);
        assert!(o.singularity_stop);
    }
    assert_eq!(*jog.q(), q_stop);

    // Reverse: leaves, first slowly (leaving), then at full speed.
    let back: Vec<f64> = twist.iter().map(|v| -v).collect();
    let o = jog.step(&input(&back), TS);
    assert!(!o.singularity_stop);
    assert_eq!(o.status, Status::SingularityLeaving);
    assert!(o.dq.norm() > 0.0);
    let mut free = false;
    for _ in 0..5_000 {
        let o = jog.step(&input(&back), TS);
        assert!(!o.singularity_stop);
        if o.status == Status::Ok || o.status == Status::VelocityLimited {
            free = true;
            break;
        }
    }
    assert!(free, "the latch opens once the factor is back above the hysteresis band");
    assert!(jog.q()[4].abs() > q_stop[4].abs());
}

#[test]
fn hysteresis_keeps_the_stop_latched_just_above_the_threshold() {
    let robot = common::shipped("industrial6");
    let params = JogParams { factor_min: 0.1, factor_hysteresis: 0.5, ..JogParams::default() };
    let (mut jog, _, twist) = wrist_start(params);
    let back: Vec<f64> = twist.iter().map(|v| -v).collect();
    let mut stopped = false;
    for _ in 0..20_000 {
        if jog.step(&input(&twist), TS).singularity_stop {
            stopped = true;
            break;
        }
    }
    assert!(stopped);
    // Back out until the factor is just above factor_min, inside the hysteresis band.
    let mut in_band = false;
    for _ in 0..20_000 {
        let o = *jog.step(&input(&back), TS);
        assert_eq!(o.status, Status::SingularityLeaving);
        if o.factor_singularity >= 0.1 && o.factor_singularity < 0.12 {
            in_band = true;
            break;
        }
    }
    assert!(in_band);
    // Pushing in again: still latched, so it stops at once instead of creeping back to k_min.
    jog.step(&input(&twist), TS); // integrates the last leaving step
    let q_band = *jog.q();
    for _ in 0..100 {
        let o = *jog.step(&input(&twist), TS);
        assert!(o.singularity_stop, "{:?} at k_s = {}", o.status, o.factor_singularity);
    }
    assert_eq!(*jog.q(), q_band);
    // Without hysteresis the same manoeuvre moves again until k_s < factor_min.
    let mut jog0 = JogCore::<6>::new(&robot, JogParams { factor_hysteresis: 0.0, ..params }).unwrap();
    jog0.set_q(&q_band);
    let o = *jog0.step(&input(&twist), TS);
    assert!(!o.singularity_stop && o.dq.norm() > 0.0);
}
