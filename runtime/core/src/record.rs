//! The recording hook: how a logger receives every tick's signals.
//!
//! The executive knows nothing about file formats. Before a run it asks a [`RunRecorder`] for
//! one [`TaskRecorder`] per task, handing it the task's [`TaskLayout`]; after every tick the
//! task's thread calls [`TaskRecorder::record`] with the whole signal table. That call is on
//! the real-time path: an implementation copies the values into pre-allocated storage and
//! hands them to its own thread through a lock-free queue, never blocking.

use crate::signal::{SignalType, Value};
use crate::stats::RunStats;

/// One block's outputs within its task's signal table.
#[derive(Debug, Clone)]
pub struct BlockLayout {
    pub name: String,
    pub type_name: &'static str,
    /// Output ports in declaration order; their values are
    /// `signals[first_signal .. first_signal + outputs.len()]`.
    pub outputs: Vec<(&'static str, SignalType)>,
    pub first_signal: usize,
}

/// A task as a recorder sees it.
#[derive(Debug, Clone)]
pub struct TaskLayout {
    pub task: String,
    pub period_ns: u64,
    /// Blocks in execution order.
    pub blocks: Vec<BlockLayout>,
}

/// Timing of one executed tick.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TickInfo {
    pub tick: u64,
    /// Nominal release time since the start of the run.
    pub t_ns: u64,
    /// How long after its nominal release the tick started (0 in simulated time).
    pub lateness_ns: u64,
    /// How long the blocks' steps took (0 in simulated time).
    pub exec_ns: u64,
    /// Total grid points skipped so far because a tick ran late.
    pub overruns: u64,
}

/// Receives one task's ticks. Lives on the task's thread.
pub trait TaskRecorder: Send {
    /// After every tick. Real-time path: no allocation, no lock, no blocking I/O.
    fn record(&mut self, info: &TickInfo, signals: &[Value]);
    /// A fault on the task (a block panicked, ...). Rare; may allocate.
    fn event(&mut self, _t_ns: u64, _text: &str) {}
}

/// Receives a whole run.
pub trait RunRecorder: Send {
    fn task_recorder(&mut self, layout: &TaskLayout) -> Box<dyn TaskRecorder>;
    /// After every task has stopped; `stats` is the run's timing report.
    fn finish(&mut self, stats: &RunStats) -> Result<(), String>;
}
