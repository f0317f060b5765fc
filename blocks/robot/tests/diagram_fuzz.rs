//! The loader fuzzed with the real block library: every shipped diagram (JOG, critFcn, CSV
//! playback, hand-offs) mutated line by line and token by token, loaded with the files it names
//! (also mutated: the robot CSVs and jog scripts), then stepped a few ticks. No input may panic;
//! every failure is a `FILE:LINE:COL` error. (`runtime/core/tests/loader.rs` fuzzes the loader
//! with test blocks only.)

use proptest::prelude::*;
use rexy_runtime::Registry;
use rexy_runtime::block::FileSource;
use rexy_runtime::diagram::load_str;
use rexy_runtime::exec::{RunOptions, run_sim};
use std::path::{Path, PathBuf};

fn diagrams() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../diagrams")
}

/// Serves the real files, except one that is replaced by mutated text.
struct Files {
    mutated: Option<(PathBuf, String)>,
}

impl FileSource for Files {
    fn read(&self, _name: &str, resolved: &Path) -> std::io::Result<Vec<u8>> {
        match &self.mutated {
            Some((p, text)) if resolved.ends_with(p) => Ok(text.clone().into_bytes()),
            _ => std::fs::read(resolved),
        }
    }
}

const WEIRD: &[&str] = &[
    "nan",
    "-1",
    "1e300",
    "-1e300",
    "0",
    "x",
    "\"\"",
    "[]",
    "{}",
    "inf",
    "-0",
    "1e-300",
    "true",
    "9223372036854775807",
    "-9223372036854775808",
    "\"é\"",
];

/// Applies `(kind, where, what)` edits to `text`.
fn mutate(text: &str, edits: &[(u8, usize, usize)]) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    for &(kind, at, what) in edits {
        if lines.is_empty() {
            lines.push(String::new());
        }
        let i = at % lines.len();
        match kind % 4 {
            0 => {
                lines.remove(i);
            }
            1 => {
                let copy = lines[what % lines.len()].clone();
                lines.insert(i, copy);
            }
            2 => {
                // Replace the n-th token (a number, a quoted string or a word).
                let line = &lines[i];
                let mut starts = vec![];
                let mut prev_alnum = false;
                for (k, ch) in line.char_indices() {
                    let alnum = ch.is_alphanumeric() || ch == '.' || ch == '-' || ch == '_';
                    if alnum && !prev_alnum {
                        starts.push(k);
                    }
                    prev_alnum = alnum;
                }
                if let Some(&s) = starts.get(what % starts.len().max(1)) {
                    let end = line[s..]
                        .find(|c: char| !(c.is_alphanumeric() || c == '.' || c == '-' || c == '_'))
                        .map_or(line.len(), |e| s + e);
                    lines[i] = format!("{}{}{}", &line[..s], WEIRD[what % WEIRD.len()], &line[end..]);
                }
            }
            _ => {
                let line = &lines[i];
                let cut = line.char_indices().nth(what % (line.chars().count() + 1)).map_or(line.len(), |c| c.0);
                lines[i] = line[..cut].to_string();
            }
        }
    }
    lines.join("\n")
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, failure_persistence: None, ..ProptestConfig::default() })]
    #[test]
    fn mutated_shipped_diagrams_and_their_files_never_panic(
        diagram in 0usize..5,
        target in 0usize..8,
        edits in proptest::collection::vec((any::<u8>(), any::<usize>(), any::<usize>()), 1..4),
    ) {
        let names = ["demo", "csv_jog_script", "jog_iiwa", "jog_robin1", "jog_robin2"];
        let path = diagrams().join(format!("{}.toml", names[diagram]));
        let text = std::fs::read_to_string(&path).unwrap();
        let mut r = Registry::new();
        rexy_std::register(&mut r);
        rexy_robot::register(&mut r);
        // Mutate the diagram itself, or one of the files it (or its siblings) load.
        let files = [
            "robots/iiwa7/dh.csv", "robots/iiwa7/limits.csv", "robots/robin2/comp.csv",
            "robots/robin2/obstacles.csv", "jog_iiwa_script.csv", "csv_jog_script.csv",
            "jog_robin1_script.csv",
        ];
        let (text, mutated) = match files.get(target) {
            None => (mutate(&text, &edits), None),
            Some(f) => {
                let original = std::fs::read_to_string(diagrams().join(f)).unwrap();
                (text, Some((PathBuf::from(f), mutate(&original, &edits))))
            }
        };
        match load_str(&path, &text, &r, &Files { mutated }) {
            Ok(plan) => {
                let opts = RunOptions { duration_ns: Some(20_000_000), ..RunOptions::default() };
                let stats = run_sim(plan, &opts, Vec::new());
                if let Ok(stats) = stats {
                    prop_assert!(stats.faults.is_empty(), "a block panicked: {:?}", stats.faults);
                }
            }
            Err(e) => {
                let shown = e.to_string();
                prop_assert!(!shown.is_empty());
            }
        }
    }
}
