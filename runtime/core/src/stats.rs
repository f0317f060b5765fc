//! Per-task timing statistics: ticks, overruns, and lateness and execution time as
//! p50 / p99 / max, recorded into pre-allocated histograms so the real-time path never
//! allocates. Serializes to the `--stats-json` report fixed by interface.md.

use hdrhistogram::Histogram;
use serde::Serialize;

/// The largest value a histogram records exactly-bounded (10 s); larger values saturate.
const MAX_NS: u64 = 10_000_000_000;

/// Live statistics of one task, owned by its thread.
pub struct TaskStats {
    pub ticks: u64,
    pub overruns: u64,
    /// Nominal time of the last executed tick.
    pub last_t_ns: u64,
    /// When the last tick actually started, on the run's clock (nominal time + lateness).
    pub last_start_ns: u64,
    lateness: Histogram<u64>,
    exec: Histogram<u64>,
}

impl TaskStats {
    pub fn new() -> Self {
        let h = || Histogram::new_with_bounds(1, MAX_NS, 3).expect("static histogram bounds are valid");
        Self { ticks: 0, overruns: 0, last_t_ns: 0, last_start_ns: 0, lateness: h(), exec: h() }
    }

    /// Records one tick. Allocation-free: values are clamped into the histogram's range.
    pub fn record(&mut self, t_ns: u64, lateness_ns: u64, exec_ns: u64) {
        self.ticks += 1;
        self.last_t_ns = t_ns;
        self.last_start_ns = t_ns.saturating_add(lateness_ns);
        self.lateness.saturating_record(lateness_ns.min(MAX_NS));
        self.exec.saturating_record(exec_ns.min(MAX_NS));
    }

    pub fn report(&self, name: &str, period_ns: u64) -> TaskReport {
        let q = |h: &Histogram<u64>| {
            if h.is_empty() {
                Quantiles::default()
            } else {
                Quantiles { p50: h.value_at_quantile(0.5), p99: h.value_at_quantile(0.99), max: h.max() }
            }
        };
        TaskReport {
            name: name.to_string(),
            period_ns,
            ticks: self.ticks,
            overruns: self.overruns,
            lateness_ns: q(&self.lateness),
            exec_ns: q(&self.exec),
            last_tick_ns: self.last_t_ns,
            last_start_ns: self.last_start_ns,
        }
    }
}

impl Default for TaskStats {
    fn default() -> Self {
        Self::new()
    }
}

#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq)]
pub struct Quantiles {
    pub p50: u64,
    pub p99: u64,
    pub max: u64,
}

/// One task's entry in the `--stats-json` report.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TaskReport {
    pub name: String,
    pub period_ns: u64,
    pub ticks: u64,
    pub overruns: u64,
    pub lateness_ns: Quantiles,
    pub exec_ns: Quantiles,
    /// Nominal time of the last executed tick: its grid index × the period (extension).
    pub last_tick_ns: u64,
    /// When the last tick really started, measured from the run's start (extension): the grid
    /// did not drift when this minus `last_tick_ns` is no more than a tick's lateness.
    pub last_start_ns: u64,
}

/// The whole run's report.
#[derive(Debug, Clone, Serialize, PartialEq, Default)]
pub struct RunStats {
    pub tasks: Vec<TaskReport>,
    /// `"sim"` or `"realtime"` (extension).
    pub mode: String,
    /// Wall-clock duration of the run in nanoseconds (extension).
    pub wall_ns: u64,
    /// Nominal (virtual) duration covered (extension).
    pub nominal_ns: u64,
    /// Warnings issued during the run, such as a refused real-time priority (extension).
    pub warnings: Vec<String>,
    /// Faults contained during the run (extension).
    pub faults: Vec<String>,
    /// What the run's sinks beyond the log report, each as one more top-level key (extension):
    /// `live`, the live view's ticks sent and dropped and the client commands it routed.
    #[serde(flatten)]
    pub sinks: std::collections::BTreeMap<String, serde_json::Value>,
}

impl RunStats {
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|_| "{}".into())
    }
}
