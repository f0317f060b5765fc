//! The shipped JOG diagrams, loaded with the real loader and run by the simulated executive
//! (JOG in a 1 kHz task, critFcn in a 50 Hz task over Outport/Inport): what their comments
//! promise, checked on the recorded outputs. Every JOG trace goes through [`check_motion`]:
//! velocity, acceleration (from consecutive `dQ`) and position limits, the integration, the
//! landing on a limit, all from the logged `Q` and `dQ` against the robot files.

mod common;
use common::{Probe, Trace};
use rexy_robot::userframe::laser_spot;
use rexy_runtime::block::FileSource;
use rexy_runtime::diagram::{load_file, load_str};
use rexy_runtime::exec::{RunOptions, run_sim};
use rexy_runtime::{Registry, Value};
use std::path::{Path, PathBuf};
use std::sync::Arc;

fn run(diagram: &str, block: &'static str, seconds: u64) -> Vec<(u64, Vec<(&'static str, Value)>)> {
    run_from(diagram, block, seconds, None)
}

/// Runs a shipped diagram; with `files`, its files come from there (a script scaled in memory).
fn run_from(
    diagram: &str,
    block: &'static str,
    seconds: u64,
    files: Option<&dyn FileSource>,
) -> Vec<(u64, Vec<(&'static str, Value)>)> {
    let mut r = Registry::new();
    rexy_std::register(&mut r);
    rexy_robot::register(&mut r);
    let path: PathBuf = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../diagrams").join(diagram);
    let plan = match files {
        Some(f) => load_str(&path, &std::fs::read_to_string(&path).unwrap(), &r, f),
        None => load_file(&path, &r),
    }
    .unwrap_or_else(|e| panic!("{e}"));
    let trace: Trace = Arc::default();
    let opts = RunOptions { duration_ns: Some(seconds * 1_000_000_000), ..RunOptions::default() };
    run_sim(plan, &opts, vec![Box::new(Probe { block, trace: trace.clone() })]).unwrap();
    Arc::try_unwrap(trace).unwrap().into_inner().unwrap()
}

use common::get;

/// JOG's guarantees checked from the logged `Q` and `dQ` alone against the robot's files (the
/// block's defaults, 1 rad/s and 10 rad/s^2, where a file leaves a column out): see
/// [`common::Watch`]. Also: no output is ever non-finite.
fn check_motion(trace: &[(u64, Vec<(&'static str, Value)>)], robot: &str) -> common::Watch {
    let mut watch = common::Watch::new(common::Limits::of(&common::shipped(robot), 1.0, 10.0), 0.001);
    for (t, o) in trace {
        watch.sample(get(o, "Q").as_slice(), get(o, "dQ").as_slice()).unwrap_or_else(|e| panic!("t = {t} ns: {e}"));
        assert!(o.iter().all(|(_, v)| v.is_finite()), "t = {t}: a non-finite output");
    }
    watch
}

/// `sigma_min` of the scaled world-frame Jacobian at `q`, by SVD (the guard's documented
/// measure for a 6-DoF world jog: linear rows divided by the characteristic length).
fn sigma_at<const N: usize>(robot: &str, q: &[f64]) -> f64 {
    let r = common::shipped(robot);
    let kin = rexy_robot::kin::Kin::<N>::new(&r).unwrap();
    let l = rexy_robot::jog::guard::char_length(&r);
    let mut j = nalgebra::SMatrix::<f64, 6, N>::zeros();
    kin.fk_jac(&nalgebra::SVector::from_column_slice(q), &mut j);
    let m = nalgebra::DMatrix::from_fn(6, N, |row, c| j[(row, c)] / if row < 3 { l } else { 1.0 });
    m.singular_values().iter().copied().fold(f64::INFINITY, f64::min)
}

#[test]
fn jog_iiwa_follows_the_script() {
    let trace = run("jog_iiwa.toml", "JOG_iiwa", 9);
    assert_eq!(trace.len(), 9000);
    check_motion(&trace, "iiwa7");
    let x_at = |ms: u64| get(&trace[ms as usize].1, "X").as_slice().to_vec();
    // Released for the first second: no motion.
    assert_eq!(x_at(0), x_at(999));
    // +z at 5 cm/s from 1 s (ramped in over 0.2 s): 9.5 cm by 3.0 s, x and y unchanged but for
    // the drift of the explicit Euler integration of Q (a few µm over 10 cm).
    let (a, b) = (x_at(1000), x_at(3000));
    assert!((b[2] - a[2] - 0.095).abs() < 1e-4, "dz = {}", b[2] - a[2]);
    assert!((b[0] - a[0]).abs() < 1e-5 && (b[1] - a[1]).abs() < 1e-5, "{a:?} -> {b:?}");
    // 3.0-3.2 s: vz ramps out (+5 mm) while vx ramps in (-5 mm).
    let c = x_at(3200);
    assert!((c[2] - b[2] - 0.005).abs() < 1e-4 && (c[0] - b[0] + 0.005).abs() < 1e-4, "{b:?} -> {c:?}");
    // 5-7 s, reaching out along +x: the guard slows the arm down (factor below 1, status 2
    // slow-down or 9 acceleration-limited while the factor falls), then stops it on sigma_stop
    // (status 3, dQ = 0, the measure recomputed by SVD from the logged Q).
    let at = |ms: usize| &trace[ms].1;
    let status = |ms: usize| get(at(ms), "iStatus").as_int();
    let factor = |ms: usize| get(at(ms), "factor").as_real();
    let slowing: Vec<usize> = (5600..6600).filter(|&ms| status(ms) == 2).collect();
    assert!(slowing.len() > 300, "{} samples of singularity slow-down in 5.6-6.6 s", slowing.len());
    assert!((5600..6600).all(|ms| matches!(status(ms), 0 | 2 | 9)));
    assert!(factor(6300) < 0.5 && factor(6500) < factor(6300), "slowing: {} then {}", factor(6300), factor(6500));
    let sigma_stop = rexy_robot::jog::JogParams::default().sigma_stop;
    for ms in 6700..7100 {
        assert_eq!(status(ms), 3, "t = {ms} ms");
        assert!(get(at(ms), "singularityStop").as_bool() && factor(ms) == 0.0);
        assert!(get(at(ms), "dQ").as_slice().iter().all(|v| *v == 0.0));
    }
    let sigma = sigma_at::<7>("iiwa7", get(at(6900), "Q").as_slice());
    assert!(sigma >= sigma_stop * (1.0 - 1e-3) && sigma < sigma_stop * 1.02, "stopped on sigma_stop: {sigma}");
    // 7-8 s, back along -x: it leaves (no more stop, sigma growing).
    assert!((7200..8000).all(|ms| status(ms) != 3));
    assert!(sigma_at::<7>("iiwa7", get(at(7600), "Q").as_slice()) > 2.0 * sigma_stop);
    // Released at the end: braked to rest (a category 1 stop), then the arm stands still.
    assert_eq!(x_at(8500), x_at(8999));
}

/// The script of `jog_wrist6.toml` scaled to a fraction of its speed, in memory.
struct Scaled(f64);

impl FileSource for Scaled {
    fn read(&self, name: &str, resolved: &Path) -> std::io::Result<Vec<u8>> {
        let text = std::fs::read_to_string(resolved)?;
        if name != "jog_wrist6_script.csv" {
            return Ok(text.into_bytes());
        }
        let scale = |line: &str| -> String {
            if line.starts_with('#') || line.starts_with('t') {
                return line.to_string();
            }
            let cells: Vec<&str> = line.split(',').collect();
            let mut out = vec![cells[0].to_string()];
            out.extend(cells[1..7].iter().map(|c| (c.parse::<f64>().unwrap() * self.0).to_string()));
            out.push(cells[7].to_string());
            out.join(",")
        };
        Ok(text.lines().map(scale).collect::<Vec<_>>().join("\n").into_bytes())
    }
}

/// The 6R wrist-singularity diagram at 100 %, 20 % and 2 % of its script's speed: every run
/// stops on sigma_stop at the same place (q5 within 0.05 rad), the wrist joints turn at most
/// 0.35 rad on the way, the stop holds while the command does, and the reversed command leaves.
#[test]
fn jog_wrist6_stops_at_the_same_place_at_any_speed() {
    let sigma_stop = rexy_robot::jog::JogParams::default().sigma_stop;
    let mut stops = Vec::new();
    for speed in [1.0, 0.2, 0.02] {
        let trace = run_from("jog_wrist6.toml", "JOG_wrist", 41, Some(&Scaled(speed)));
        check_motion(&trace, "industrial6");
        let q = |ms: usize| get(&trace[ms].1, "Q").as_slice().to_vec();
        let status = |ms: usize| get(&trace[ms].1, "iStatus").as_int();
        // The stop: the first sample at rest in a singularity stop, within the approach.
        let stop = (1000..30_000)
            .find(|&ms| status(ms) == 3 && get(&trace[ms].1, "dQ").as_slice().iter().all(|v| *v == 0.0))
            .unwrap_or_else(|| panic!("no stop at {speed}"));
        let mut travel = [0.0f64; 3];
        for ms in 1000..stop {
            let (a, b) = (q(ms), q(ms + 1));
            for w in 0..3 {
                travel[w] += (b[3 + w] - a[3 + w]).abs();
            }
        }
        let sigma = sigma_at::<6>("industrial6", &q(stop));
        eprintln!(
            "{:.0} %: stopped at t = {:.3} s, q5 = {:.4} rad, wrist travel {travel:.3?} rad, sigma {sigma:.5}",
            speed * 100.0,
            stop as f64 / 1000.0,
            q(stop)[4]
        );
        assert!(travel.iter().all(|t| *t <= 0.35), "wrist travel {travel:?} at {speed}");
        assert!(sigma >= sigma_stop * (1.0 - 1e-3) && sigma <= sigma_stop * 1.02, "{sigma}");
        // Held to 30 s: not a hair deeper.
        assert!((stop..30_000).all(|ms| status(ms) == 3 && q(ms) == q(stop)));
        // Reversed from 30 s: leaves.
        assert!((30_100..40_000).all(|ms| status(ms) != 3));
        assert!(sigma_at::<6>("industrial6", &q(39_999)) > 1.2 * sigma_stop);
        stops.push(q(stop)[4]);
    }
    let spread =
        stops.iter().fold(f64::NEG_INFINITY, |a, b| a.max(*b)) - stops.iter().fold(f64::INFINITY, |a, b| a.min(*b));
    assert!(spread <= 0.05, "stop places q5 = {stops:?}");
}

#[test]
fn jog_robin1_draws_a_closed_square_with_the_laser() {
    let trace = run("jog_robin1.toml", "JOG_robin1", 13);
    check_motion(&trace, "robin1");
    let robot = common::shipped("robin1");
    let kin = rexy_robot::kin::Kin::<6>::new(&robot).unwrap();
    let (o, z) = (nalgebra::Vector3::new(0.6, 0.0, 0.0), nalgebra::Vector3::new(-1.0, 0.0, 0.0));
    let spot = |k: usize| {
        let q = nalgebra::SVector::<f64, 6>::from_column_slice(get(&trace[k].1, "Q").as_slice());
        laser_spot(&kin.fk(&q), &o, &z).unwrap().0
    };
    let s0 = spot(0);
    let s1 = spot(3000); // 3 s into the first side: 2 mm of ramp + 2 cm/s x 2.8 s along -y world
    assert!((s1[1] - s0[1] + 0.058).abs() < 1e-3 && (s1[2] - s0[2]).abs() < 1e-3, "{s0} -> {s1}");
    let s_end = spot(12_999);
    assert!((s_end - s0).norm() < 1e-3, "the square closes: {s0} -> {s_end}");
    // The joints moved in the null space too (4 redundant DoFs, joint-limit objective).
    assert!(trace.iter().all(|(_, o)| get(o, "iE").as_int() == 0));
}

#[test]
fn jog_robin2_keeps_clear_of_the_inlet_pipes() {
    let jog = run("jog_robin2.toml", "JOG_robin2", 9);
    check_motion(&jog, "robin2");
    // In pipe coordinates (axis = base z): 8 cm along the pipe by 4.5 s, then 7.2 cm of arc
    // around it from 4.5 s to 8.2 s (the arc's ramp-in began at 4 s), the radius unchanged.
    let x = |ms: usize| get(&jog[ms].1, "X").as_slice().to_vec();
    let (a, b, c) = (x(0), x(4500), x(8200));
    let radius = |p: &[f64]| p[0].hypot(p[1]);
    assert!((b[2] - a[2] - 0.08).abs() < 5e-4, "along: {}", b[2] - a[2]);
    let arc = radius(&b) * (c[1].atan2(c[0]) - b[1].atan2(b[0]));
    assert!((arc.abs() - 0.072).abs() < 5e-4, "around: {arc}");
    assert!((radius(&c) - radius(&a)).abs() < 5e-4 && (c[2] - b[2]).abs() < 5e-4);
    let crit = run("jog_robin2.toml", "critFcn_robin2", 9);
    assert_eq!(crit.len(), 450);
    for (t, o) in &crit {
        assert!(get(o, "critFcn_W").as_real().is_finite());
        assert!(get(o, "minClearance").as_real() > 0.0, "t = {t}: a link touches an inlet pipe");
    }
    // critFcn's gradient reached JOG: the objective is not left where it started.
    let w0 = get(&crit[1].1, "critFcn_W").as_real();
    let w1 = get(&crit[crit.len() - 1].1, "critFcn_W").as_real();
    assert!(w1 != w0);
}
