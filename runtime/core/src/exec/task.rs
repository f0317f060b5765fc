//! One task's tick: step every block in execution order over the task's signal table, then
//! run every block's `update`, then hand the signals to each recorder in turn. This is the real-time
//! path: it allocates nothing and takes no lock. A panicking block is contained: it is stopped
//! (its outputs keep their last values), the fault is counted and reported. A block loaded from a
//! plugin contains its own panic and reports it through `Io::report_fault`, which the task treats
//! the same way.

use crate::block::{Io, StepCtx};
use crate::diagram::TaskPlan;
use crate::record::{TaskRecorder, TickInfo};
use crate::stats::TaskStats;
use std::panic::{AssertUnwindSafe, catch_unwind};

/// A task ready to tick: its plan, its statistics, its recorders (one per recorder of the run).
pub struct TaskRunner {
    pub plan: TaskPlan,
    pub stats: TaskStats,
    pub recorders: Vec<Box<dyn TaskRecorder>>,
    /// Per block: stopped after a panic.
    faulted: Vec<bool>,
    /// Faults contained so far (messages built off the fast path, only when one happens).
    pub faults: Vec<String>,
    period_s: f64,
}

impl TaskRunner {
    pub fn new(plan: TaskPlan, recorders: Vec<Box<dyn TaskRecorder>>) -> Self {
        let n = plan.blocks.len();
        let period_s = plan.period_ns as f64 * 1e-9;
        Self { plan, stats: TaskStats::new(), recorders, faulted: vec![false; n], faults: Vec::new(), period_s }
    }

    /// Resets every block (before the first tick of a run).
    pub fn reset(&mut self) {
        for b in &mut self.plan.blocks {
            b.block.reset();
        }
    }

    /// Runs the blocks of one tick. Returns the number of blocks that faulted in this tick.
    pub fn step_blocks(&mut self, tick: u64, t_ns: u64) -> usize {
        let ctx = StepCtx { tick, t_ns, period_s: self.period_s };
        let mut new_faults = 0;
        let TaskPlan { blocks, signals, .. } = &mut self.plan;
        for (i, b) in blocks.iter_mut().enumerate() {
            if self.faulted[i] {
                continue;
            }
            let mut io = Io::new(signals, b.outputs.start, b.outputs.end, &b.inputs);
            let block = &mut b.block;
            if catch_unwind(AssertUnwindSafe(|| block.step(&ctx, &mut io))).is_err() || io.fault_reported() {
                self.faulted[i] = true;
                new_faults += 1;
            }
        }
        for (i, b) in blocks.iter_mut().enumerate() {
            if self.faulted[i] {
                continue;
            }
            let io = Io::new(signals, b.outputs.start, b.outputs.end, &b.inputs);
            let block = &mut b.block;
            if catch_unwind(AssertUnwindSafe(|| block.update(&ctx, &io))).is_err() || io.fault_reported() {
                self.faulted[i] = true;
                new_faults += 1;
            }
        }
        if new_faults > 0 {
            self.report_faults(t_ns);
        }
        new_faults
    }

    #[cold]
    fn report_faults(&mut self, t_ns: u64) {
        for (i, b) in self.plan.blocks.iter().enumerate() {
            if self.faulted[i] && !self.faults.iter().any(|f| f.contains(&format!("`{}.{}`", self.plan.name, b.name))) {
                let why = b.block.fault().map(|m| format!(": {m}")).unwrap_or_default();
                let msg = format!(
                    "block `{}.{}` ({}) panicked at t = {:.6} s and was stopped; its outputs hold their last values{why}",
                    self.plan.name,
                    b.name,
                    b.spec.name,
                    t_ns as f64 * 1e-9
                );
                for r in &mut self.recorders {
                    r.event(t_ns, &msg);
                }
                self.faults.push(msg);
            }
        }
    }

    /// Records a finished tick in the statistics and in every recorder, one after the other.
    pub fn finish_tick(&mut self, tick: u64, t_ns: u64, lateness_ns: u64, exec_ns: u64) {
        self.stats.record(t_ns, lateness_ns, exec_ns);
        let info = TickInfo { tick, t_ns, lateness_ns, exec_ns, overruns: self.stats.overruns };
        for r in &mut self.recorders {
            r.record(&info, &self.plan.signals);
        }
    }

    /// Runs every block's `exit`, contained like `step`.
    pub fn exit(&mut self) {
        for b in &mut self.plan.blocks {
            let block = &mut b.block;
            let _ = catch_unwind(AssertUnwindSafe(|| block.exit()));
        }
    }
}
