//! The executive: runs a [`Plan`](crate::diagram::Plan) in real time ([`realtime`]: one thread
//! per task on an absolute-deadline grid) or in simulated time ([`sim`]: all tasks interleaved
//! in virtual time, deterministic). Both step tasks through [`task::TaskRunner`].

pub mod clock;
pub mod realtime;
pub mod sim;
pub mod task;

pub use realtime::run_realtime;
pub use sim::{run_sim, run_sim_observed};

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// How to run.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Nominal duration: every tick with nominal time below it runs. Required in simulated time;
    /// in real time `None` runs until stopped.
    pub duration_ns: Option<u64>,
    /// Set to true to stop the run (SIGINT/SIGTERM handlers set it).
    pub stop: Option<Arc<AtomicBool>>,
    /// Real time only: ask for SCHED_FIFO priorities and `mlockall`.
    pub realtime: bool,
    /// Real time only: the wall-clock instant (ns since the Unix epoch) of nominal time 0, so
    /// that a recorder can stamp ticks with it. In the past or `None`: start right away.
    pub start_wall_ns: Option<u64>,
}

#[derive(Debug, thiserror::Error)]
pub enum ExecError {
    #[error("a simulated run needs a duration (--duration SECONDS)")]
    NoDuration,
    #[error("cannot start a task thread: {0}")]
    Spawn(String),
    #[error("the recorder failed: {0}")]
    Recorder(String),
}
