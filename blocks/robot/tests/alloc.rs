//! The real-time path allocates nothing: a counting global allocator around many JOG steps
//! (every mode, optimisation, DLS, singularity stop and leave, joint-limit stop) and critFcn
//! steps with obstacles.

mod common;
use rexy_runtime::testing::Harness;
use rexy_runtime::{ParamValue, Value};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;
// Per thread: only the stepping thread's allocations count (the test harness's other threads
// may allocate at any time).
thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn note_alloc() {
    if COUNTING.with(Cell::get) {
        ALLOCS.with(|a| a.set(a.get() + 1));
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        note_alloc();
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        note_alloc();
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn params(robot: &str, extra: Vec<(&'static str, ParamValue)>) -> Vec<(&'static str, ParamValue)> {
    let dir = common::robot_dir(robot);
    let s = |f: &str| ParamValue::Str(dir.join(f).to_string_lossy().into_owned());
    let n = rexy_robot::model::load(&dir.join("dh.csv"), None, None).unwrap().joints() as i64;
    let mut v = vec![
        ("numOfJoints", ParamValue::Int(n)),
        ("DHpar_CSVfile", s("dh.csv")),
        ("baseEndEffComp_CSVfile", s("comp.csv")),
        ("jointsLimit", s("limits.csv")),
    ];
    v.extend(extra);
    v
}

/// Steps `h` `n` times with allocation counting on; returns the count.
fn count(h: &mut Harness, n: usize, mut between: impl FnMut(&mut Harness, usize)) -> usize {
    let mut total = 0;
    for i in 0..n {
        between(h, i); // setting inputs may allocate (it is the test's, not the block's)
        ALLOCS.with(|a| a.set(0));
        COUNTING.with(|c| c.set(true));
        h.step();
        COUNTING.with(|c| c.set(false));
        total += ALLOCS.with(Cell::get);
    }
    total
}

#[test]
fn jog_and_critfcn_steps_allocate_nothing() {
    for (robot, mode, m, optimize, dls) in [
        ("industrial6", 0, 6, false, 0.0),
        ("industrial6", 1, 6, false, 0.05),
        ("iiwa7", 2, 6, true, 0.0),
        ("robin2", 3, 4, true, 0.0),
        ("snake9", 0, 5, true, 0.1),
        ("gantry6p", 1, 3, false, 0.0),
    ] {
        let extra = vec![
            ("JOGmode", ParamValue::Int(mode)),
            ("numOfCtrDoFs", ParamValue::Int(m)),
            ("optimize", ParamValue::Bool(optimize)),
            ("dls_lambda", ParamValue::Real(dls)),
        ];
        let mut h = Harness::new::<rexy_robot::Jog>(&params(robot, extra), 0.002).unwrap();
        let n = h.vector("Q").len();
        h.set_bool("ENABLE", true);
        h.set_vector("Q_init", &vec![0.05; n]);
        let mut p = nalgebra::DMatrix::<f64>::identity(6, 6);
        p[(0, 1)] = 0.2;
        h.set("P", Value::Matrix(p));
        h.set_vector("critFcn_dW_dQ", &vec![0.01; n]);
        let allocs = count(&mut h, 3000, |h, i| {
            // Changing commands, a NaN now and then, reverse directions, large speeds.
            let s = if (i / 300) % 2 == 0 { 1.0 } else { -1.0 };
            let mut dx = [0.2 * s, -0.1, 0.15 * s, 0.4, -0.3 * s, 0.5];
            if i % 997 == 0 {
                dx[2] = f64::NAN;
            }
            if i % 1000 == 500 {
                h.set_bool("RESET", true);
            } else if i % 1000 == 501 {
                h.set_bool("RESET", false);
            }
            h.set_vector("dX", &dx);
        });
        assert_eq!(allocs, 0, "{robot}: JOG step allocated {allocs} times");
        assert!(h.vector("Q").iter().all(|v| v.is_finite()));
    }

    let extra = vec![("numOfObstacles", ParamValue::Int(2))];
    let mut h = Harness::new::<rexy_robot::CritFcn>(&params("robin2", extra), 0.02).unwrap();
    let mut def = nalgebra::DMatrix::<f64>::zeros(2, 7 + 9);
    for (r, row) in [[0.3, 0.2, 0.1, 1.0, 0.0, 0.0, 0.08], [0.0, -0.3, 0.2, 0.0, 0.3, 1.0, 0.05]].iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            def[(r, c)] = *v;
        }
        for k in 0..9 {
            def[(r, 7 + k)] = 0.1;
        }
    }
    h.set("obstacleDef", Value::Matrix(def));
    h.set_real("limitAvoidance_gain", 1.0);
    h.set_real("ObstacleAvoidance_gain", 1.0);
    let allocs = count(&mut h, 500, |h, i| {
        let q: Vec<f64> = (0..8).map(|k| 0.3 * ((i + k) as f64 * 0.01).sin()).collect();
        h.set_vector("Q", &q);
    });
    assert_eq!(allocs, 0, "critFcn step allocated {allocs} times");
    assert!(h.real("critFcn_W").is_finite() && h.real("critFcn_W") < 0.0);
}
