#![allow(dead_code)]
//! Running a shipped diagram in simulated time, with parameters changed as `rexy replay rerun
//! --set TASK.BLOCK.PARAM=VALUE` changes them, and recording every tick's outputs of chosen
//! blocks through the executive's recorder interface (the one the MCAP logger implements).

use rexy_runtime::block::DiskFiles;
use rexy_runtime::diagram::load_str;
use rexy_runtime::exec::{RunOptions, run_sim};
use rexy_runtime::record::{RecordError, RunLayout, RunRecorder, TaskLayout, TaskRecorder, TickInfo};
use rexy_runtime::{Registry, Value};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// One block's outputs at one tick.
#[derive(Debug, Clone)]
pub struct Sample {
    pub t_ns: u64,
    pub outputs: HashMap<String, Value>,
}

impl Sample {
    pub fn get(&self, port: &str) -> &Value {
        self.outputs.get(port).unwrap_or_else(|| panic!("no output `{port}`"))
    }
    pub fn vec(&self, port: &str) -> &[f64] {
        self.get(port).as_slice()
    }
    pub fn real(&self, port: &str) -> f64 {
        self.get(port).as_real()
    }
    pub fn int(&self, port: &str) -> i64 {
        self.get(port).as_int()
    }
    pub fn t(&self) -> f64 {
        self.t_ns as f64 * 1e-9
    }
}

type Traces = Arc<Mutex<HashMap<String, Vec<Sample>>>>;

struct Recorder {
    blocks: Vec<String>,
    traces: Traces,
}
struct TaskRec {
    /// (block, [(port, signal index)])
    blocks: Vec<(String, Vec<(String, usize)>)>,
    traces: Traces,
}

impl RunRecorder for Recorder {
    fn start(&mut self, run: &RunLayout) -> Result<Vec<Box<dyn TaskRecorder>>, RecordError> {
        let task_recorder = |layout: &TaskLayout| -> Box<dyn TaskRecorder> {
            let blocks = layout
                .blocks
                .iter()
                .filter(|b| self.blocks.contains(&b.name))
                .map(|b| {
                    let ports =
                        b.outputs.iter().enumerate().map(|(i, (n, _))| (n.to_string(), b.first_signal + i)).collect();
                    (b.name.to_string(), ports)
                })
                .collect();
            Box::new(TaskRec { blocks, traces: self.traces.clone() })
        };
        Ok(run.tasks.iter().map(task_recorder).collect())
    }
}

impl TaskRecorder for TaskRec {
    fn record(&mut self, info: &TickInfo, signals: &[Value]) {
        if self.blocks.is_empty() {
            return;
        }
        let mut t = self.traces.lock().unwrap();
        for (name, ports) in &self.blocks {
            let outputs = ports.iter().map(|(p, s)| (p.clone(), signals[*s].clone())).collect();
            t.entry(name.clone()).or_default().push(Sample { t_ns: info.t_ns, outputs });
        }
    }
}

pub fn diagram_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../diagrams").join(name)
}

/// Runs `diagram` (a file under `diagrams/`) for `seconds` of simulated time with `sets`
/// (`TASK.BLOCK.PARAM=VALUE`, VALUE in TOML) applied; returns every tick's outputs of `blocks`.
pub fn run(diagram: &str, sets: &[&str], blocks: &[&str], seconds: f64) -> HashMap<String, Vec<Sample>> {
    let mut r = Registry::new();
    rexy_std::register(&mut r);
    rexy_robot::register(&mut r);
    let path = diagram_path(diagram);
    let text = std::fs::read_to_string(&path).unwrap();
    let sets: Vec<_> = sets.iter().map(|s| rexy_log::replay::ParamSet::parse(s).unwrap()).collect();
    let text = rexy_log::replay::apply_sets(&text, &sets).unwrap();
    let plan = load_str(&path, &text, &r, &DiskFiles).unwrap_or_else(|e| panic!("{e}"));
    let traces: Traces = Arc::default();
    let opts = RunOptions { duration_ns: Some((seconds * 1e9).round() as u64), ..RunOptions::default() };
    let rec = Recorder { blocks: blocks.iter().map(|b| b.to_string()).collect(), traces: traces.clone() };
    run_sim(plan, &opts, vec![Box::new(rec)]).unwrap();
    let out = Arc::try_unwrap(traces).unwrap().into_inner().unwrap();
    for b in blocks {
        assert!(out.contains_key(*b), "{diagram}: no block `{b}`");
    }
    out
}
