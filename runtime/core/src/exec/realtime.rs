//! Real time: one thread per task, released on an absolute-deadline grid on CLOCK_MONOTONIC.
//!
//! - Each thread asks for SCHED_FIFO at its task's priority (thread-priority); the process asks
//!   for `mlockall`. Where the OS refuses, one clear warning says how to allow it and the run
//!   goes on at normal priority.
//! - Tick k of a task is released at `start + offset + k * period`. A tick that ends after the
//!   next release makes the task skip the grid points it missed (counted as overruns); it never
//!   runs missed ticks back to back and never shifts the grid.
//! - A stop request (SIGINT, SIGTERM, `RunOptions::stop`) is seen within 50 ms; every block's
//!   `exit` runs before the thread ends.

use super::clock::{now_ns, sleep_until_ns};
use super::task::TaskRunner;
use super::{ExecError, RunOptions};
use crate::diagram::Plan;
use crate::record::RunRecorder;
use crate::stats::RunStats;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use thread_priority::{
    RealtimeThreadSchedulePolicy, ThreadBuilder, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
};

/// Longest uninterrupted sleep, so that a stop request is seen quickly.
const STOP_POLL_NS: u64 = 50_000_000;

/// Runs `plan` in real time until `opts.duration_ns` of nominal time has passed (every tick with
/// nominal time below it) or a stop is requested.
pub fn run_realtime(plan: Plan, opts: &RunOptions, mut recorder: Option<Box<dyn RunRecorder>>) -> Result<RunStats, ExecError> {
    let warnings: Arc<Mutex<Vec<String>>> = Arc::new(Mutex::new(plan.warnings.clone()));
    if opts.realtime {
        lock_memory(&warnings);
    }
    let stop = opts.stop.clone().unwrap_or_else(|| Arc::new(AtomicBool::new(false)));
    let duration = opts.duration_ns.unwrap_or(u64::MAX);
    let runners: Vec<TaskRunner> = plan
        .tasks
        .into_iter()
        .map(|t| {
            let rec = recorder.as_mut().map(|r| r.task_recorder(&t.layout()));
            TaskRunner::new(t, rec)
        })
        .collect();
    // Everything is built: start all grids from one instant a little in the future.
    let start = now_ns() + 2_000_000;
    let warned = Arc::new(AtomicBool::new(false));
    let mut handles = Vec::new();
    for runner in runners {
        let stop = stop.clone();
        let warnings = warnings.clone();
        let warned = warned.clone();
        let name = runner.plan.name.clone();
        let prio = runner.plan.priority;
        let want_rt = opts.realtime;
        let body = move |runner: TaskRunner, rt: Result<(), String>| {
            if let Err(e) = rt {
                if !warned.swap(true, Ordering::Relaxed) {
                    if let Ok(mut w) = warnings.lock() {
                        w.push(format!(
                            "real-time priority refused ({e}); tasks run at normal priority. To allow SCHED_FIFO, \
                             run as root, or `sudo setcap cap_sys_nice,cap_ipc_lock+ep $(which rexy)`, or set \
                             `rtprio 99` and `memlock unlimited` in /etc/security/limits.conf"
                        ));
                    }
                }
            }
            task_loop(runner, start, duration, &stop)
        };
        let builder = ThreadBuilder::default().name(format!("rexy-{name}"));
        let handle = if want_rt {
            let value = ThreadPriorityValue::try_from(prio.clamp(1, 99)).map_err(|e| ExecError::Spawn(format!("{e:?}")))?;
            builder
                .priority(ThreadPriority::Crossplatform(value))
                .policy(ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo))
                .spawn(move |res| body(runner, res.map_err(|e| format!("{e:?}"))))
        } else {
            builder.spawn(move |_| body(runner, Ok(())))
        }
        .map_err(|e| ExecError::Spawn(e.to_string()))?;
        handles.push(handle);
    }
    let mut tasks = Vec::new();
    let mut faults = Vec::new();
    for h in handles {
        let runner = h.join().map_err(|_| ExecError::Spawn("a task thread panicked".into()))?;
        tasks.push(runner.stats.report(&runner.plan.name, runner.plan.period_ns));
        faults.extend(runner.faults.iter().cloned());
        drop(runner);
    }
    let end = now_ns();
    let warnings = warnings.lock().map(|w| w.clone()).unwrap_or_default();
    let nominal_ns = if duration == u64::MAX { end.saturating_sub(start) } else { duration };
    let stats = RunStats { tasks, mode: "realtime".into(), wall_ns: end.saturating_sub(start), nominal_ns, warnings, faults };
    if let Some(r) = recorder.as_mut() {
        r.finish(&stats).map_err(ExecError::Recorder)?;
    }
    Ok(stats)
}

/// The periodic loop of one task thread. Returns the runner (with its statistics).
fn task_loop(mut runner: TaskRunner, start: u64, duration: u64, stop: &AtomicBool) -> TaskRunner {
    let period = runner.plan.period_ns;
    let offset = runner.plan.offset_ns;
    runner.reset();
    // Number of grid points with nominal time below the duration.
    let grid_points = if duration == u64::MAX { u64::MAX } else { duration.saturating_sub(offset).div_ceil(period) };
    let mut k: u64 = 0;
    'ticks: loop {
        let t_nom = offset.saturating_add(k.saturating_mul(period));
        if t_nom >= duration {
            break;
        }
        let release = start + t_nom;
        // Sleep to the release in slices so that a stop request is seen.
        loop {
            if stop.load(Ordering::Relaxed) {
                break 'ticks;
            }
            let now = now_ns();
            if now >= release {
                break;
            }
            sleep_until_ns(release.min(now + STOP_POLL_NS));
        }
        let woke = now_ns();
        runner.step_blocks(k, t_nom);
        let done = now_ns();
        runner.finish_tick(k, t_nom, woke.saturating_sub(release), done.saturating_sub(woke));
        // Next grid point still ahead of us; skip (and count) the ones already passed.
        let elapsed = done.saturating_sub(start + offset);
        let next = k + 1;
        let first_future = elapsed / period + 1;
        if first_future > next {
            runner.stats.overruns += first_future.min(grid_points).saturating_sub(next);
            k = first_future;
        } else {
            k = next;
        }
    }
    runner.exit();
    runner
}

fn lock_memory(warnings: &Mutex<Vec<String>>) {
    // SAFETY: mlockall has no memory-safety preconditions.
    let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if rc != 0 {
        let e = std::io::Error::last_os_error();
        if let Ok(mut w) = warnings.lock() {
            w.push(format!(
                "mlockall refused ({e}); memory may be paged out. Allow it with `ulimit -l unlimited` or `memlock unlimited` in /etc/security/limits.conf"
            ));
        }
    }
}
