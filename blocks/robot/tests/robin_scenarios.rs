//! The ROBIN scenarios of the paper, each run twice in simulated time, with the null-space
//! optimisation on (as shipped) and off (`jog.JOG_*.optimize=false`, as `rexy replay rerun
//! --set` would), and judged from outside: from the recorded joint positions `Q`, through this
//! test's own forward kinematics and distances (`common/indep.rs`), never from critFcn's or
//! JOG's own status outputs.
//!
//! - `jog_robin1.toml`: the laser spot draws a 0.32 m square on the wall. Without the
//!   joint-limit objective the elbow joint of the second module runs into its limit and the
//!   spot stalls (the square is not drawn); with it no joint comes within [`ROBIN1_MARGIN`] of
//!   a limit and the spot follows the command to 1 mm. Before the stall both runs draw the same
//!   spot with different joints: null-space motion.
//! - `jog_robin2.toml`: the probe scans on the pipe surface, across a girth weld and around
//!   it past two inlet pipes. Without the obstacle objective the arm's weighted links pass
//!   through the inlet pipes (minimum clearance below [`ROBIN2_CLEARANCE`], in fact negative);
//!   with it they stay more than [`ROBIN2_CLEARANCE`] away, while the probe follows the same
//!   path on the surface in both runs.

mod common;
#[path = "common/indep.rs"]
mod indep;
#[path = "common/sim.rs"]
mod sim;

use indep::{TestRobot, dist_segment_line, laser_spot};
use nalgebra::{Matrix4, Vector3};
use sim::Sample;

/// Closest approach to a joint limit that ROBIN 1 keeps with avoidance on (rad).
const ROBIN1_MARGIN: f64 = 0.05;
/// The clearance (m) the weighted links of ROBIN 2 keep from the inlet pipes with avoidance
/// on, and fall below with it off.
const ROBIN2_CLEARANCE: f64 = 0.02;

/// The jog script: rows of `t, v1, v2, ...` (the velocity columns, linear interpolation).
struct Script(Vec<(f64, Vec<f64>)>);

impl Script {
    fn read(name: &str, cols: usize) -> Script {
        let text = std::fs::read_to_string(sim::diagram_path(name)).unwrap();
        let rows = text
            .lines()
            .filter(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
            .skip(1)
            .map(|l| {
                let v: Vec<f64> = l.split(',').map(|x| x.trim().parse().unwrap()).collect();
                (v[0], v[1..=cols].to_vec())
            })
            .collect();
        Script(rows)
    }
    /// The velocity columns at `t`.
    fn rate(&self, t: f64) -> Vec<f64> {
        let i = self.0.iter().position(|(ti, _)| *ti > t).unwrap_or(self.0.len());
        if i == 0 || i == self.0.len() {
            return self.0[i.saturating_sub(1).min(self.0.len() - 1)].1.clone();
        }
        let ((t0, v0), (t1, v1)) = (&self.0[i - 1], &self.0[i]);
        let s = (t - t0) / (t1 - t0);
        v0.iter().zip(v1).map(|(a, b)| a + s * (b - a)).collect()
    }
    /// The integral of the velocity columns from 0 to `t` (exact for piecewise linear).
    fn displacement(&self, t: f64) -> Vec<f64> {
        let n = self.0[0].1.len();
        let mut d = vec![0.0; n];
        for w in self.0.windows(2) {
            let ((t0, v0), (t1, v1)) = (&w[0], &w[1]);
            if t <= *t0 {
                break;
            }
            let te = t.min(*t1);
            let s = (te - t0) / (t1 - t0);
            for k in 0..n {
                let ve = v0[k] + s * (v1[k] - v0[k]);
                d[k] += 0.5 * (v0[k] + ve) * (te - t0);
            }
        }
        d
    }
}

/// JOG's motion guarantees checked on a whole run from the recorded `Q` and `dQ` alone against
/// the robot's files (`common::Watch`: velocity, acceleration from consecutive `dQ`, position
/// limits, the integration, landing on a limit), with the block's defaults where the files
/// leave a column out.
fn check_motion(trace: &[Sample], robot: &str) -> common::Watch {
    let d = rexy_robot::jog::JogParams::default();
    let mut watch = common::Watch::new(common::Limits::of(&common::shipped(robot), d.dq_max, d.ddq_max), 0.001);
    for s in trace {
        watch.sample(s.vec("Q"), s.vec("dQ")).unwrap_or_else(|e| panic!("{robot}, t = {:.3} s: {e}", s.t()));
    }
    watch
}

/// critFcn's gradient reaches JOG over the hand-off, fresh (its age wired to `critFcn_age`):
/// after the first slow-task period JOG never reports it stale.
fn gradient_reached_jog(trace: &[Sample]) {
    let stale = trace.iter().filter(|s| s.t() > 0.02 && s.get("gradientStale").as_bool()).count();
    assert_eq!(stale, 0, "samples with a stale gradient after the first 20 ms");
}

fn max_joint_difference(a: &[Sample], b: &[Sample], until: usize) -> f64 {
    a.iter()
        .zip(b)
        .take(until)
        .flat_map(|(x, y)| x.vec("Q").iter().zip(y.vec("Q")).map(|(p, q)| (p - q).abs()).collect::<Vec<_>>())
        .fold(0.0, f64::max)
}

// ---------------------------------------------------------------------------------------------
// ROBIN 1

/// The wall of `jog_robin1.toml`: origin, normal, in-plane x (the plane's y is normal x x).
fn wall() -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    (Vector3::new(0.6, 0.0, 0.0), Vector3::new(-1.0, 0.0, 0.0), Vector3::new(0.0, -1.0, 0.0))
}

/// The spot in the wall's coordinates.
fn spot(robot: &TestRobot, q: &[f64]) -> [f64; 2] {
    let (o, n, x) = wall();
    let p = laser_spot(&robot.tool_pose(q), &o, &n) - o;
    [p.dot(&x), p.dot(&n.cross(&x))]
}

/// The smallest distance of any joint from either of its limits over a run (rad).
fn closest_to_a_limit(robot: &TestRobot, trace: &[Sample]) -> (f64, usize, f64) {
    let mut best = (f64::INFINITY, 0, 0.0);
    for s in trace {
        for (i, (q, (lo, hi))) in s.vec("Q").iter().zip(&robot.limits).enumerate() {
            let room = (q - lo).min(hi - q);
            if room < best.0 {
                best = (room, i + 1, s.t());
            }
        }
    }
    best
}

#[test]
fn robin1_joint_limit_avoidance_lets_the_laser_draw_the_square() {
    const SECONDS: f64 = 33.0;
    let robot = TestRobot::from_robot(&common::shipped("robin1"));
    let script = Script::read("jog_robin1_script.csv", 2);
    let on = &sim::run("jog_robin1.toml", &[], &["JOG_robin1"], SECONDS)["JOG_robin1"];
    let off = &sim::run("jog_robin1.toml", &["jog.JOG_robin1.optimize=false"], &["JOG_robin1"], SECONDS)["JOG_robin1"];
    assert_eq!(on.len(), off.len());
    let (watch_on, watch_off) = (check_motion(on, "robin1"), check_motion(off, "robin1"));
    // Without avoidance a joint lands on its limit (braked: at most ddqmax Ts, checked by the
    // watch), with it none does.
    assert!(
        watch_off.landings > 0 && watch_on.landings == 0,
        "landings: off {}, on {}",
        watch_off.landings,
        watch_on.landings
    );
    gradient_reached_jog(on);
    let s0 = spot(&robot, on[0].vec("Q"));
    // How far the spot is from where the script has taken it, at each sample.
    let deviation = |trace: &[Sample]| {
        trace
            .iter()
            .map(|s| {
                let (p, d) = (spot(&robot, s.vec("Q")), script.displacement(s.t()));
                (p[0] - s0[0] - d[0]).hypot(p[1] - s0[1] - d[1])
            })
            .fold(0.0, f64::max)
    };

    let (room_off, joint_off, t_off) = closest_to_a_limit(&robot, off);
    let (room_on, joint_on, t_on) = closest_to_a_limit(&robot, on);
    let (dev_off, dev_on) = (deviation(off), deviation(on));
    eprintln!(
        "robin1: closest approach to a joint limit: optimize off {room_off:.2e} rad (joint {joint_off}, \
         t = {t_off:.2} s), on {room_on:.4} rad (joint {joint_on}, t = {t_on:.2} s); the spot's largest \
         deviation from the commanded path: off {dev_off:.4} m, on {dev_on:.5} m"
    );
    // Off: a joint reaches its limit and the spot stalls there: the square is not drawn.
    assert!(room_off < 1e-3, "without avoidance a joint reaches its limit: {room_off}");
    assert!(dev_off > 0.05, "and the spot no longer follows the command: {dev_off}");
    // On: no joint comes near a limit (none comes closer than at the start, where the second
    // module is bent up) and the spot draws the square.
    assert!(room_on > ROBIN1_MARGIN, "with avoidance every joint keeps {ROBIN1_MARGIN} rad: {room_on}");
    let room_start = closest_to_a_limit(&robot, &on[..1]).0;
    assert!(room_on >= room_start - 1e-9, "no joint closer to a limit than at the start: {room_on} < {room_start}");
    let (room_later, _, _) = closest_to_a_limit(&robot, &on[1000..]);
    eprintln!("robin1: with avoidance, after the first second: {room_later:.4} rad from a limit");
    assert!(dev_on < 1e-3, "with avoidance the spot follows the command: {dev_on}");
    let end = spot(&robot, on.last().unwrap().vec("Q"));
    assert!((end[0] - s0[0]).hypot(end[1] - s0[1]) < 1e-3, "the square closes: {s0:?} -> {end:?}");
    // Null-space motion: until the run without avoidance reaches the limit, both draw the same
    // spot (to 0.5 mm) with joints that differ.
    let before = off.iter().position(|s| closest_to_a_limit(&robot, std::slice::from_ref(s)).0 < 0.01).unwrap();
    let same_spot = on
        .iter()
        .zip(off)
        .take(before)
        .map(|(a, b)| {
            let (p, q) = (spot(&robot, a.vec("Q")), spot(&robot, b.vec("Q")));
            (p[0] - q[0]).hypot(p[1] - q[1])
        })
        .fold(0.0, f64::max);
    let joints_apart = max_joint_difference(on, off, before);
    eprintln!(
        "robin1: before the limit ({:.2} s) spots within {same_spot:.2e} m, joints {joints_apart:.3} rad apart",
        off[before].t()
    );
    assert!(same_spot < 5e-4 && joints_apart > 0.1, "null-space motion: {same_spot} m, {joints_apart} rad");
}

// ---------------------------------------------------------------------------------------------
// ROBIN 2

/// Main pipe of `jog_robin2.toml`: axis = base z, radius 0.20 m; the girth weld at z = 0.27 m.
const PIPE_RADIUS: f64 = 0.20;
const WELD_Z: f64 = 0.27;
/// The probe, on the main pipe's surface, passes closer than this to an inlet pipe (m).
const PROBE_NEAR_INLET: f64 = 0.10;

struct Inlet {
    c: Vector3<f64>,
    dir: Vector3<f64>,
    radius: f64,
    weights: Vec<f64>,
}

fn inlets() -> Vec<Inlet> {
    let text = std::fs::read_to_string(sim::diagram_path("robots/robin2/obstacles.csv")).unwrap();
    text.lines()
        .filter(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.trim().parse().unwrap()).collect();
            Inlet {
                c: Vector3::new(v[0], v[1], v[2]),
                dir: Vector3::new(v[3], v[4], v[5]),
                radius: v[6] / 2.0,
                weights: v[7..].to_vec(),
            }
        })
        .collect()
}

/// The smallest clearance of a weighted link from an inlet pipe over a run, with when.
fn min_clearance(robot: &TestRobot, inlets: &[Inlet], trace: &[Sample]) -> (f64, f64) {
    let mut best = (f64::INFINITY, 0.0);
    for s in trace {
        let p = robot.points(s.vec("Q"));
        for o in inlets {
            for (k, w) in o.weights.iter().enumerate() {
                if *w != 0.0 {
                    let c = dist_segment_line(&p[k], &p[k + 1], &o.c, &o.dir) - o.radius;
                    if c < best.0 {
                        best = (c, s.t());
                    }
                }
            }
        }
    }
    best
}

/// The probe's pipe coordinates: along (z), around (angle), radius.
fn probe(t: &Matrix4<f64>) -> (f64, f64, f64) {
    let (x, y, z) = (t[(0, 3)], t[(1, 3)], t[(2, 3)]);
    (z, y.atan2(x), x.hypot(y))
}

/// The probe's heading rate between two poses `dt` apart: the rotation `R_b R_a^T`'s angular
/// velocity about the surface normal (radial) at `a`.
fn heading_rate(a: &Matrix4<f64>, b: &Matrix4<f64>, dt: f64) -> f64 {
    let (ra, rb) = (a.fixed_view::<3, 3>(0, 0), b.fixed_view::<3, 3>(0, 0));
    let d = rb * ra.transpose();
    let w = Vector3::new(d[(2, 1)] - d[(1, 2)], d[(0, 2)] - d[(2, 0)], d[(1, 0)] - d[(0, 1)]) * (0.5 / dt);
    let e_r = Vector3::new(a[(0, 3)], a[(1, 3)], 0.0).normalize();
    w.dot(&e_r)
}

#[test]
fn robin2_obstacle_avoidance_keeps_the_arm_off_the_inlet_pipes() {
    const SECONDS: f64 = 23.0;
    let robot = TestRobot::from_robot(&common::shipped("robin2"));
    let script = Script::read("jog_robin2_script.csv", 4);
    let inlets = inlets();
    let on = &sim::run("jog_robin2.toml", &[], &["JOG_robin2"], SECONDS)["JOG_robin2"];
    let off = &sim::run("jog_robin2.toml", &["jog.JOG_robin2.optimize=false"], &["JOG_robin2"], SECONDS)["JOG_robin2"];
    assert_eq!(on.len(), off.len());
    for trace in [on, off] {
        check_motion(trace, "robin2");
    }
    gradient_reached_jog(on);

    // The probe scans on the surface, as commanded, in both runs.
    let p0 = probe(&robot.tool_pose(on[0].vec("Q")));
    let mut track = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for trace in [on, off] {
        let poses: Vec<Matrix4<f64>> = trace.iter().map(|s| robot.tool_pose(s.vec("Q"))).collect();
        for (k, s) in trace.iter().enumerate() {
            let (z, phi, r) = probe(&poses[k]);
            let d = script.displacement(s.t());
            let t = s.t();
            assert!((r - PIPE_RADIUS).abs() < 5e-4, "t = {t}: the probe is {r} m from the pipe axis");
            assert!((z - p0.0 - d[0]).abs() < 1e-3, "t = {t}: along the pipe {z} vs {}", p0.0 + d[0]);
            assert!((PIPE_RADIUS * (phi - p0.1) - d[1]).abs() < 1e-3, "t = {t}: around the pipe");
            if k > 0 {
                // Q_k = Q_{k-1} + dQ_{k-1} Ts: the rate over the sample is the one commanded at k-1.
                let rate = heading_rate(&poses[k - 1], &poses[k], s.t() - trace[k - 1].t());
                let cmd = script.rate(trace[k - 1].t())[3];
                assert!((rate - cmd).abs() < 2e-3, "t = {t}: heading rate {rate} vs {cmd}");
            }
            track = (track.0.min(z), track.1.max(z), track.2.min(phi), track.3.max(phi));
        }
    }
    // Near the inlets: the probe's closest approach to an inlet pipe's surface (its distance
    // from the inlet's axis minus the inlet's radius).
    let near = on
        .iter()
        .map(|s| {
            let p = robot.tool_pose(s.vec("Q")).fixed_view::<3, 1>(0, 3).into_owned();
            inlets
                .iter()
                .map(|o| {
                    let (u, r) = (o.dir.normalize(), p - o.c);
                    (r - u * u.dot(&r)).norm() - o.radius
                })
                .fold(f64::INFINITY, f64::min)
        })
        .fold(f64::INFINITY, f64::min);
    eprintln!("robin2: the probe passes {near:.4} m from an inlet pipe's surface");
    assert!(near > 0.0 && near < PROBE_NEAR_INLET, "the probe scans near an inlet: {near} m");
    // It crosses the weld and passes both inlets' angles.
    let inlet_phi: Vec<f64> = inlets.iter().map(|o| o.dir.y.atan2(o.dir.x)).collect();
    assert!(track.0 < WELD_Z && track.1 > WELD_Z, "across the weld: z {:.3}..{:.3}", track.0, track.1);
    assert!(inlet_phi.iter().all(|a| track.2 < *a && track.3 > *a), "past the inlets {inlet_phi:?}: {track:?}");

    let (c_off, t_off) = min_clearance(&robot, &inlets, off);
    let (c_on, t_on) = min_clearance(&robot, &inlets, on);
    let joints_apart = max_joint_difference(on, off, on.len());
    eprintln!(
        "robin2: weighted links' minimum clearance from the inlet pipes: optimize off {c_off:.4} m (t = \
         {t_off:.2} s), on {c_on:.4} m (t = {t_on:.2} s); joints up to {joints_apart:.3} rad apart"
    );
    assert!(c_off < ROBIN2_CLEARANCE, "without avoidance the arm comes within {ROBIN2_CLEARANCE} m: {c_off}");
    assert!(c_on > ROBIN2_CLEARANCE, "with avoidance it keeps {ROBIN2_CLEARANCE} m: {c_on}");
    assert!(c_on - c_off > 0.03, "and the difference is the avoidance's: {c_on} vs {c_off}");
    // The same probe path with other joints: the avoidance moved the arm in the null space.
    assert!(joints_apart > 0.1, "{joints_apart}");
}
