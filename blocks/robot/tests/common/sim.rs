#![allow(dead_code)]
//! Running a shipped diagram in simulated time, with parameters changed as `rexy replay rerun
//! --set TASK.BLOCK.PARAM=VALUE` changes them, and recording every tick's outputs of chosen
//! blocks through the executive's recorder interface (the one the MCAP logger implements), one
//! `common::Probe` per block.

use crate::common::{Probe, Trace};
use rexy_runtime::block::DiskFiles;
use rexy_runtime::diagram::load_str;
use rexy_runtime::exec::{RunOptions, run_sim};
use rexy_runtime::record::RunRecorder;
use rexy_runtime::{Registry, Value};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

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

pub fn diagram_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../diagrams").join(name)
}

/// Runs `diagram` (a file under `diagrams/`) for `seconds` of simulated time with `sets`
/// (`TASK.BLOCK.PARAM=VALUE`, VALUE in TOML) applied; returns every tick's outputs of `blocks`.
pub fn run(diagram: &str, sets: &[&str], blocks: &[&'static str], seconds: f64) -> HashMap<String, Vec<Sample>> {
    let mut r = Registry::new();
    rexy_std::register(&mut r);
    rexy_robot::register(&mut r);
    let path = diagram_path(diagram);
    let text = std::fs::read_to_string(&path).unwrap();
    let sets: Vec<_> = sets.iter().map(|s| rexy_log::replay::ParamSet::parse(s).unwrap()).collect();
    let text = rexy_log::replay::apply_sets(&text, &sets).unwrap();
    let plan = load_str(&path, &text, &r, &DiskFiles).unwrap_or_else(|e| panic!("{e}"));
    let probes: Vec<(&'static str, Trace)> = blocks.iter().map(|b| (*b, Trace::default())).collect();
    let recorders: Vec<Box<dyn RunRecorder>> = probes
        .iter()
        .map(|(block, trace)| Box::new(Probe { block, trace: trace.clone() }) as Box<dyn RunRecorder>)
        .collect();
    let opts = RunOptions { duration_ns: Some((seconds * 1e9).round() as u64), ..RunOptions::default() };
    run_sim(plan, &opts, recorders).unwrap();
    probes
        .into_iter()
        .map(|(block, trace)| {
            let ticks = std::mem::take(&mut *trace.lock().unwrap());
            assert!(!ticks.is_empty(), "{diagram}: no block `{block}`");
            let samples = ticks
                .into_iter()
                .map(|(t_ns, o)| Sample { t_ns, outputs: o.into_iter().map(|(n, v)| (n.to_string(), v)).collect() })
                .collect();
            (block.to_string(), samples)
        })
        .collect()
}
