//! Property tests of the JOG core over random robots (3 to 9 joints, revolute and prismatic,
//! random compensation and limits), all jog modes, 1..6 controlled DoFs, random and changing
//! commands, with and without the null-space optimisation. Every step is checked:
//! `|dQ_i| <= dqmax_i`, `q` inside `[qmin, qmax]`, no NaN, the controlled end-effector velocity
//! equal to `factor · dX` (parallel, scaled) while moving, and the null-space term moving no
//! controlled DoF (checked against an independent SVD pseudo-inverse too), `Q + dQ Ts` inside
//! the limits without the integrator's clamp having to act (no joint passes its limit within a
//! tick), and never deeper into a singularity (see [`run`] for the formulation).
//! 512 cases x 200 steps = 102,400 steps.

use nalgebra::{DMatrix, Matrix3, Matrix6, SMatrix, SVector, Vector6};
use proptest::prelude::*;
use rexy_robot::jog::{JogCore, JogInput, JogMode, JogParams, Status};
use rexy_robot::model::{Compensation, DhRow, JointType, Limit, Pose, Robot};
use rexy_robot::solve::{self, Factor};

const STEPS: usize = 200;
const TS: f64 = 0.01;

#[derive(Debug, Clone)]
struct Case {
    robot: Robot,
    q0: Vec<f64>,
    m: usize,
    mode: JogMode,
    p: [f64; 36],
    optimize: bool,
    /// Damped least squares on (then the direction check is skipped: DLS trades it away).
    dls: bool,
    gain: f64,
    commands: Vec<[f64; 6]>,
    /// `factor_min`: drawn over a wide range so the stop region is visited often.
    factor_min: f64,
}

fn joint() -> impl Strategy<Value = (DhRow, Limit, f64)> {
    let alpha =
        prop_oneof![Just(std::f64::consts::FRAC_PI_2), Just(-std::f64::consts::FRAC_PI_2), Just(0.0), -3.0..3.0f64];
    (
        -0.3..0.3f64,
        0.0..0.4f64,
        alpha,
        -3.0..3.0f64,
        prop::bool::weighted(0.2),
        0.1..1.0f64,
        0.1..1.0f64,
        prop::option::of(0.2..2.0f64),
        // Where q0 starts in [qmin, qmax]: often right next to a limit, so that stops at a
        // limit and at a singularity meet.
        prop_oneof![3 => 0.0..1.0f64, 1 => 0.0..0.005f64, 1 => 0.995..1.0f64],
    )
        .prop_map(|(d, a, alpha, theta, prismatic, lo, hi, dqmax, t)| {
            let kind = if prismatic { JointType::Prismatic } else { JointType::Revolute };
            let scale = if prismatic { 0.5 } else { 2.5 };
            let (qmin, qmax) = (-lo * scale, hi * scale);
            let q0 = qmin + t * (qmax - qmin);
            (
                DhRow { d, a, alpha, theta, kind, label: String::new() },
                Limit { label: String::new(), qmin, qmax, dqmax },
                q0,
            )
        })
}

fn pose() -> impl Strategy<Value = Pose> {
    (prop::array::uniform3(-0.5..0.5f64), prop::array::uniform3(-3.0..3.0f64)).prop_map(|(xyz, zyx)| Pose { xyz, zyx })
}

fn case() -> impl Strategy<Value = Case> {
    (3usize..=9)
        .prop_flat_map(|n| {
            (
                prop::collection::vec(joint(), n),
                pose(),
                pose(),
                1usize..=n.min(6),
                0i64..4,
                prop::array::uniform32(-0.3..0.3f64),
                prop::array::uniform4(-0.3..0.3f64),
                any::<bool>(),
                0.0..2.0f64,
                prop::collection::vec(prop::array::uniform6(-1.0..1.0f64), 4),
                prop::array::uniform4(0.01..2.0f64),
                (prop::bool::weighted(0.2), 0.02..0.6f64),
            )
        })
        .prop_map(|(joints, base, end_eff, m, mode, p32, p4, optimize, gain, mut commands, mags, (dls, factor_min))| {
            let mut p = [0.0; 36];
            for (k, v) in p32.iter().chain(p4.iter()).enumerate() {
                p[k] = *v;
            }
            for i in 0..6 {
                p[i * 6 + i] += 1.0;
            }
            for (c, mag) in commands.iter_mut().zip(mags) {
                c.iter_mut().for_each(|v| *v *= mag);
            }
            let q0 = joints.iter().map(|j| j.2).collect();
            let robot = Robot {
                dh: joints.iter().map(|j| j.0.clone()).collect(),
                comp: Compensation { base, end_eff },
                limits: Some(joints.iter().map(|j| j.1.clone()).collect()),
            };
            Case {
                robot,
                q0,
                m,
                mode: JogMode::from_index(mode).unwrap(),
                p,
                optimize,
                dls,
                gain,
                commands,
                factor_min,
            }
        })
}

fn skew_free_rotation(mode: JogMode, r: &Matrix3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
    match mode {
        JogMode::World | JogMode::User => (Matrix3::identity(), Matrix3::identity()),
        JogMode::Tool => (r.transpose(), r.transpose()),
        JogMode::WorldTool => (Matrix3::identity(), r.transpose()),
    }
}

/// Runs a case for `N` joints; returns the number of steps that moved and the number of
/// steps that moved inside the singularity-stop region.
///
/// "Never deeper into a singularity" is checked on the quantity the stop is defined on: the
/// factor `k_s = min(1, min_i dqmax_i / |(J+ dX)_i|)` for the command being executed. A step
/// whose `k_s` is below `factor_min` (or that is latched, status `SingularityStop` /
/// `SingularityLeaving`) either does not move the robot at all, or moves it to a
/// configuration where `k_s` for the same command is not smaller (it is leaving). Pure
/// manipulability or the smallest singular value would be the wrong measure: a command can
/// legitimately leave a singularity (its `k_s` grows) along a path where `sigma_min` of the
/// full controlled Jacobian shrinks in an unrelated direction, and what the operator must
/// never get is an ever larger joint velocity for the command they keep giving. Steps where
/// the command changes are not compared (the factor is then that of another command).
fn run<const N: usize>(c: &Case) -> Result<(usize, usize), TestCaseError> {
    let params = JogParams {
        ctrl_dofs: c.m,
        mode: c.mode,
        optimize: c.optimize,
        dq_max: 1.0,
        dls_lambda: if c.dls { 0.05 } else { 0.0 },
        factor_min: c.factor_min,
        ..JogParams::default()
    };
    let mut jog = JogCore::<N>::new(&c.robot, params).unwrap();
    let (qmin, qmax, dqmax) = (jog.qmin, jog.qmax, jog.dqmax);
    jog.set_q(&SVector::from_column_slice(&c.q0));
    let pm = Matrix6::from_column_slice(&c.p);
    let mut moved = 0;
    let mut moved_in_stop_region = 0;
    // The previous step's command, factor and whether it moved inside the stop region.
    let mut prev: Option<([f64; 6], f64, bool)> = None;
    for step in 0..STEPS {
        let q = *jog.q();
        // Eq. (10) gradient, as critFcn computes it, times a gain.
        let g = SVector::<f64, N>::from_fn(|i, _| {
            -c.gain * (q[i] - 0.5 * (qmin[i] + qmax[i])) / (N as f64 * (qmax[i] - qmin[i]).powi(2)) * 50.0
        });
        let cmd = c.commands[(step / 50) % c.commands.len()];
        let inp = JogInput {
            q_init: &[],
            dx: &cmd,
            enable: true,
            reset: false,
            critfcn_w: 0.0,
            dw_dq: g.as_slice(),
            int_stop: false,
            p: &c.p,
        };
        let o = *jog.step(&inp, TS);
        prop_assert!(o.q.iter().chain(o.dq.iter()).chain(o.x.iter()).all(|v| v.is_finite()), "NaN at step {step}");
        prop_assert!(o.factor.is_finite() && o.factor_singularity.is_finite() && o.manipulability.is_finite());
        for i in 0..N {
            prop_assert!(o.dq[i].abs() <= dqmax[i], "joint {i}: |dq| = {} > {}", o.dq[i].abs(), dqmax[i]);
            prop_assert!(
                o.q[i] >= qmin[i] && o.q[i] <= qmax[i],
                "joint {i}: q = {} outside [{}, {}]",
                o.q[i],
                qmin[i],
                qmax[i]
            );
            // The integrator clamps Q into the limits, so the check above alone would pass
            // even if dQ overshot them; the next Q must be inside without that clamp.
            let next = o.q[i] + o.dq[i] * TS;
            let tol = 1e-12 * o.q[i].abs().max(1.0);
            prop_assert!(
                next >= qmin[i] - tol && next <= qmax[i] + tol,
                "joint {i}: q + dq Ts = {next} would pass [{}, {}] within the tick",
                qmin[i],
                qmax[i]
            );
        }
        // Never deeper into a singularity.
        if let Some((_, prev_k, true)) = prev.filter(|p| p.0 == cmd) {
            prop_assert!(
                o.factor_singularity >= prev_k,
                "step {step}: moved inside the stop region (k_s = {prev_k} < factor_min \
                 {} or latched) and k_s fell to {}",
                c.factor_min,
                o.factor_singularity
            );
        }
        let in_region = o.factor_singularity < c.factor_min
            || matches!(o.status, Status::SingularityStop | Status::SingularityLeaving);
        let moves = o.dq.iter().any(|v| *v != 0.0);
        if in_region && moves {
            moved_in_stop_region += 1;
            // Only a predicted exit moves it (the joint-limit status takes precedence when a
            // joint lands on its limit on the way out).
            prop_assert!(
                matches!(o.status, Status::SingularityLeaving | Status::JointLimitReached),
                "moves in the stop region with status {:?}",
                o.status
            );
        }
        prev = Some((cmd, o.factor_singularity, in_region && moves));
        // The controlled Jacobian at the output Q (where dQ was computed), built independently
        // of the core.
        let mut j = SMatrix::<f64, 6, N>::zeros();
        let t = jog.kin.fk_jac(&o.q, &mut j);
        let (tr, rr) = skew_free_rotation(c.mode, &t.r);
        let mut jc = SMatrix::<f64, 6, N>::zeros();
        jc.fixed_rows_mut::<3>(0).copy_from(&(tr * j.fixed_rows::<3>(0)));
        jc.fixed_rows_mut::<3>(3).copy_from(&(rr * j.fixed_rows::<3>(3)));
        if c.mode == JogMode::User {
            jc = pm * j;
        }
        for r in c.m..6 {
            jc.row_mut(r).fill(0.0);
        }
        let mut dx = Vector6::zeros();
        for r in 0..c.m {
            dx[r] = cmd[r];
        }
        // Condition number of the controlled rows over the singular values the core keeps
        // (it truncates below 1e-5 of the largest, as KDL does).
        let sv = DMatrix::from_fn(c.m, N, |r, k| jc[(r, k)]).singular_values();
        let smax = sv.max();
        let kept = sv.iter().copied().filter(|s| *s > 1e-5 * smax.max(1.0)).fold(f64::INFINITY, f64::min);
        let kappa = if kept.is_finite() { smax / kept } else { 1.0 };
        if o.dq.norm() > 0.0 {
            moved += 1;
            // End-effector velocity = factor · dX (same direction), in the controlled rows
            // (exact only without damping). Rounding: the core solves the normal equations
            // J J^T, so the residual grows with kappa^2; the last term is rounding in J dQ.
            let v = jc * o.dq;
            let err = (v - dx * o.factor).norm();
            prop_assert!(
                c.dls
                    || err
                        <= (1e-6 + 1e-15 * kappa * kappa) * (o.factor * dx.norm()).max(1e-9)
                            + 1e-12 * jc.norm() * o.dq.norm(),
                "step {step}: |J dQ - k dX| = {err}, k = {}, kappa {kappa}, status {:?}",
                o.factor,
                o.status
            );
        } else {
            prop_assert!(
                matches!(o.status, Status::Ok | Status::SingularityStop | Status::JointLimitStop),
                "{:?}",
                o.status
            );
        }
        // The null-space term moves no controlled DoF.
        let f = Factor::new(&jc, c.m, 0.0);
        if f.chol && o.factor_singularity >= 0.1 {
            let dn = solve::null_space(&jc, &f, &g);
            let e = (jc * dn).norm();
            prop_assert!(e <= 1e-9 * g.norm().max(1.0), "null-space term moves the task by {e}");
            // The same projection from an independent SVD pseudo-inverse of the m x N rows.
            let jd = DMatrix::from_fn(c.m, N, |r, k| jc[(r, k)]);
            let svd = jd.clone().svd(true, true);
            let smin = svd.singular_values.min();
            let kappa = svd.singular_values.max() / smin;
            if kappa < 100.0 {
                let pinv = svd.pseudo_inverse(1e-12).map_err(TestCaseError::fail)?;
                let gd = DMatrix::from_column_slice(N, 1, g.as_slice());
                let dn_ref = &gd - &pinv * (&jd * &gd);
                let diff = (0..N).map(|k| (dn[k] - dn_ref[k]).powi(2)).sum::<f64>().sqrt();
                // A check against gross errors (a wrong projection is off by O(|g|)); the
                // 1e-9 criterion is the one above. The core solves the normal equations
                // (error ~ kappa^2), and nalgebra's SVD itself is only good to ~1e-9 here.
                prop_assert!(
                    diff <= 1e-8 * kappa * kappa * g.norm().max(1.0),
                    "null-space term differs from the SVD reference by {diff}"
                );
            }
        }
    }
    Ok((moved, moved_in_stop_region))
}

static MOVED: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
static CASES: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
static IN_REGION: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, failure_persistence: None, ..ProptestConfig::default() })]
    #[test]
    fn jog_is_safe_on_random_robots(c in case()) {
        let (moved, in_region) = match c.robot.joints() {
            3 => run::<3>(&c)?,
            4 => run::<4>(&c)?,
            5 => run::<5>(&c)?,
            6 => run::<6>(&c)?,
            7 => run::<7>(&c)?,
            8 => run::<8>(&c)?,
            9 => run::<9>(&c)?,
            n => unreachable!("{n}"),
        };
        let total = MOVED.fetch_add(moved, std::sync::atomic::Ordering::Relaxed) + moved;
        let cases = CASES.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        let region = IN_REGION.fetch_add(in_region, std::sync::atomic::Ordering::Relaxed) + in_region;
        if std::env::var_os("JOG_PROP_STATS").is_some() {
            eprintln!("case {cases}: n={} m={} {:?} opt={} moved {moved}/{STEPS} ({in_region} leaving a stop); total moved {total}, leaving {region}", c.robot.joints(), c.m, c.mode, c.optimize);
        }
    }
}

/// A case the random search once found (before the fix): leaving a singularity next to a
/// joint limit, the limit shortened the predicted step and `k_s` fell tenfold (0.0034 to
/// 0.00034). Kept as a fixed regression test of the never-deeper property.
#[test]
fn leaving_a_singularity_next_to_a_joint_limit_never_goes_deeper() {
    let c = Case {
        robot: Robot {
            dh: vec![
                DhRow {
                    d: 0.0,
                    a: 0.1391486854563994,
                    alpha: -std::f64::consts::FRAC_PI_2,
                    theta: 0.0,
                    kind: JointType::Revolute,
                    label: String::new(),
                },
                DhRow {
                    d: 0.24563719500827524,
                    a: 0.2911084111005171,
                    alpha: 2.660710238942141,
                    theta: 2.429251707526631,
                    kind: JointType::Revolute,
                    label: String::new(),
                },
                DhRow {
                    d: 0.19728336812010788,
                    a: 0.24333378826915988,
                    alpha: 1.7493854794200567,
                    theta: -2.1283008731979436,
                    kind: JointType::Prismatic,
                    label: String::new(),
                },
            ],
            comp: Compensation {
                base: Pose { xyz: [0.0, 0.0, 0.0], zyx: [-0.8144938085116863, 0.0, 0.0] },
                end_eff: Pose {
                    xyz: [0.14977416732726795, -0.49379486513318094, 0.37579190200185203],
                    zyx: [0.0, 0.0, 0.0],
                },
            },
            limits: Some(vec![
                Limit { label: String::new(), qmin: -0.25, qmax: 2.4834813712467967, dqmax: None },
                Limit { label: String::new(), qmin: -1.8151511381834784, qmax: 0.4591823855530681, dqmax: None },
                Limit { label: String::new(), qmin: -0.3671089870732699, qmax: 0.05, dqmax: None },
            ]),
        },
        q0: vec![1.802657862718502, 0.34584667576662365, -0.36685219116757184],
        m: 3,
        mode: JogMode::World,
        p: [
            1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
            1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        ],
        optimize: false,
        dls: false,
        gain: 0.0,
        commands: vec![
            [1.7390932642034798, 0.0, 0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ],
        factor_min: 0.02,
    };
    // Every step's checks (the never-deeper one failed at step 1 before the fix).
    if let Err(e) = run::<3>(&c) {
        panic!("{e}");
    }
}
