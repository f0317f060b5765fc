//! The shipped JOG diagrams, loaded with the real loader and run by the simulated executive
//! (JOG in a 1 kHz task, critFcn in a 50 Hz task over Outport/Inport): what their comments
//! promise, checked on the recorded outputs.

mod common;
use rexy_robot::userframe::laser_spot;
use rexy_runtime::diagram::load_file;
use rexy_runtime::exec::{RunOptions, run_sim};
use rexy_runtime::record::{RecordError, RunLayout, RunRecorder, TaskLayout, TaskRecorder, TickInfo};
use rexy_runtime::{Registry, Value};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// Every tick's outputs of one block: `(t_ns, outputs by name)`.
type Trace = Arc<Mutex<Vec<(u64, Vec<(&'static str, Value)>)>>>;

struct Probe {
    block: &'static str,
    trace: Trace,
}
struct ProbeTask {
    outputs: Vec<(&'static str, usize)>,
    trace: Trace,
}

impl RunRecorder for Probe {
    fn start(&mut self, run: &RunLayout) -> Result<Vec<Box<dyn TaskRecorder>>, RecordError> {
        let task_recorder = |layout: &TaskLayout| -> Box<dyn TaskRecorder> {
            let outputs = layout
                .blocks
                .iter()
                .find(|b| b.name == self.block)
                .map(|b| b.outputs.iter().enumerate().map(|(i, (n, _))| (*n, b.first_signal + i)).collect())
                .unwrap_or_default();
            Box::new(ProbeTask { outputs, trace: self.trace.clone() })
        };
        Ok(run.tasks.iter().map(task_recorder).collect())
    }
}

impl TaskRecorder for ProbeTask {
    fn record(&mut self, info: &TickInfo, signals: &[Value]) {
        if !self.outputs.is_empty() {
            let v = self.outputs.iter().map(|(n, s)| (*n, signals[*s].clone())).collect();
            self.trace.lock().unwrap().push((info.t_ns, v));
        }
    }
}

fn run(diagram: &str, block: &'static str, seconds: u64) -> Vec<(u64, Vec<(&'static str, Value)>)> {
    let mut r = Registry::new();
    rexy_std::register(&mut r);
    rexy_robot::register(&mut r);
    let path: PathBuf = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../diagrams").join(diagram);
    let plan = load_file(&path, &r).unwrap_or_else(|e| panic!("{e}"));
    let trace: Trace = Arc::default();
    let opts = RunOptions { duration_ns: Some(seconds * 1_000_000_000), ..RunOptions::default() };
    run_sim(plan, &opts, vec![Box::new(Probe { block, trace: trace.clone() })]).unwrap();
    Arc::try_unwrap(trace).unwrap().into_inner().unwrap()
}

fn get<'a>(outs: &'a [(&'static str, Value)], name: &str) -> &'a Value {
    &outs.iter().find(|(n, _)| *n == name).unwrap().1
}

fn check_safe(trace: &[(u64, Vec<(&'static str, Value)>)], robot: &str) {
    let r = common::shipped(robot);
    let lim = r.limits.unwrap();
    for (t, o) in trace {
        let q = get(o, "Q").as_slice();
        let dq = get(o, "dQ").as_slice();
        for (i, l) in lim.iter().enumerate() {
            assert!(q[i] >= l.qmin && q[i] <= l.qmax, "t = {t}: joint {i} outside its limits");
            assert!(dq[i].abs() <= l.dqmax.unwrap(), "t = {t}: joint {i} too fast");
        }
        assert!(o.iter().all(|(_, v)| v.is_finite()), "t = {t}: a non-finite output");
    }
}

#[test]
fn jog_iiwa_follows_the_script() {
    let trace = run("jog_iiwa.toml", "JOG_iiwa", 9);
    assert_eq!(trace.len(), 9000);
    check_safe(&trace, "iiwa7");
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
    // Released at the end: the arm stands still.
    assert_eq!(x_at(8500), x_at(8999));
}

#[test]
fn jog_robin1_draws_a_closed_square_with_the_laser() {
    let trace = run("jog_robin1.toml", "JOG_robin1", 13);
    check_safe(&trace, "robin1");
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
    check_safe(&jog, "robin2");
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
