//! What re-running a log needs from the logs themselves: parameter changes applied to the
//! diagram's TOML stored in a log (`--set`, through `toml_edit`, keeping everything else as
//! written), the nominal duration a log covers, and the comparison of two logs signal by
//! signal, bit for bit, reporting the first difference (topic, field, time). Every topic is
//! compared (block outputs, Foxglove scene messages, events) except the timing channels.
//! Running the diagram again is the command line's job (`rexy::session`): this crate reads and
//! writes logs, it does not run diagrams.
//!
//! Values are compared as they are logged: reals by their shortest round-trip decimal (so equal
//! text means equal bits); non-finite values are logged as `null` or left out, so NaN and
//! infinities are not told apart.

use crate::error::LogError;
use crate::reader::LogFile;
use serde_json::Value as J;
use std::collections::BTreeMap;
use std::hash::{DefaultHasher, Hash, Hasher};

/// Bad user input (a `--set` that names nothing, a diagram the log does not hold): exit code 2.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("{0}")]
    Invalid(String),
    #[error(transparent)]
    Log(#[from] LogError),
}

/// One `--set TASK.BLOCK.PARAM=VALUE`: `value` is TOML (`1.5`, `true`, `[1, 2]`, `"text"`);
/// anything that does not parse as TOML is taken as a string.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSet {
    pub task: String,
    pub block: String,
    pub param: String,
    pub value: String,
}

impl ParamSet {
    pub fn parse(s: &str) -> Result<ParamSet, ReplayError> {
        let bad = || {
            ReplayError::Invalid(format!(
                "--set `{s}`: expected TASK.BLOCK.PARAM=VALUE, for example `fast.JOG.dQmax=0.5`"
            ))
        };
        let (lhs, value) = s.split_once('=').ok_or_else(bad)?;
        let mut parts = lhs.trim().splitn(3, '.');
        let (Some(task), Some(block), Some(param)) = (parts.next(), parts.next(), parts.next()) else {
            return Err(bad());
        };
        if task.is_empty() || block.is_empty() || param.is_empty() {
            return Err(bad());
        }
        Ok(ParamSet { task: task.into(), block: block.into(), param: param.into(), value: value.trim().into() })
    }
}

/// Applies parameter changes to a diagram's TOML text, keeping everything else as written.
pub fn apply_sets(toml: &str, sets: &[ParamSet]) -> Result<String, ReplayError> {
    let mut doc: toml_edit::DocumentMut = toml
        .parse()
        .map_err(|e| ReplayError::Invalid(format!("the diagram stored in the log is not valid TOML: {e}")))?;
    for s in sets {
        let value: toml_edit::Value = s.value.parse().unwrap_or_else(|_| toml_edit::Value::from(s.value.as_str()));
        let tasks = doc
            .get_mut("task")
            .and_then(|t| t.as_array_of_tables_mut())
            .ok_or_else(|| ReplayError::Invalid("the diagram stored in the log has no [[task]]".into()))?;
        let names: Vec<String> =
            tasks.iter().filter_map(|t| t.get("name").and_then(|n| n.as_str()).map(String::from)).collect();
        let task =
            tasks.iter_mut().find(|t| t.get("name").and_then(|n| n.as_str()) == Some(s.task.as_str())).ok_or_else(
                || ReplayError::Invalid(format!("--set: no task `{}` (tasks: {})", s.task, names.join(", "))),
            )?;
        let blocks = task
            .get_mut("block")
            .and_then(|b| b.as_array_of_tables_mut())
            .ok_or_else(|| ReplayError::Invalid(format!("--set: task `{}` has no blocks", s.task)))?;
        let bnames: Vec<String> =
            blocks.iter().filter_map(|t| t.get("name").and_then(|n| n.as_str()).map(String::from)).collect();
        let block = blocks
            .iter_mut()
            .find(|b| b.get("name").and_then(|n| n.as_str()) == Some(s.block.as_str()))
            .ok_or_else(|| {
                ReplayError::Invalid(format!(
                    "--set: task `{}` has no block `{}` (blocks: {})",
                    s.task,
                    s.block,
                    bnames.join(", ")
                ))
            })?;
        if !block.contains_key("params") {
            block.insert("params", toml_edit::value(toml_edit::InlineTable::new()));
        }
        let params = block
            .get_mut("params")
            .and_then(|p| p.as_table_like_mut())
            .ok_or_else(|| ReplayError::Invalid(format!("--set: `params` of block `{}` is not a table", s.block)))?;
        params.insert(&s.param, toml_edit::Item::Value(value));
    }
    Ok(doc.to_string())
}

/// The first place where two logs differ.
#[derive(Debug, Clone, PartialEq)]
pub struct Difference {
    pub topic: String,
    /// The flattened field (`Q[2]`, `T_eb[0][3]`), or `(message)` when one log has no message
    /// there.
    pub field: String,
    /// Nominal time (ns from the start of the run).
    pub t_ns: u64,
    pub original: String,
    pub rerun: String,
}

impl std::fmt::Display for Difference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "first difference at t = {:.6} s ({} ns): {} field {}: original {}, re-run {}",
            self.t_ns as f64 * 1e-9,
            self.t_ns,
            self.topic,
            self.field,
            self.original,
            self.rerun
        )
    }
}

/// Per topic: (nominal time, hash of the message bytes), in file order.
type Digest = BTreeMap<String, Vec<(u64, u64)>>;

fn digest(log: &LogFile, until_ns: u64) -> Result<(Digest, u64), LogError> {
    let start = log.run_mode().map(|(_, s)| s).unwrap_or(0);
    let mut d: Digest = BTreeMap::new();
    let mut n = 0;
    log.for_each_message(|m| {
        let t = m.log_time.saturating_sub(start);
        if t < until_ns && !is_timing(m.topic) {
            let mut h = DefaultHasher::new();
            match relative_stamps(m.topic, m.data, start) {
                Some(v) => v.to_string().hash(&mut h),
                None => m.data.hash(&mut h),
            }
            d.entry(m.topic.to_string()).or_default().push((t, h.finish()));
            n += 1;
        }
        Ok(())
    })?;
    Ok((d, n))
}

/// Scene messages (`/{task}/{block}/tf/...`, `/{task}/{block}/scene`) carry their log time
/// inside, as Foxglove `timestamp` objects: a real-time log's are wall-clock instants, a
/// re-run's start at 0. Such a message with its timestamps made relative to the log's start
/// (`None` for every other message, compared as it is).
fn relative_stamps(topic: &str, data: &[u8], start: u64) -> Option<J> {
    if topic.matches('/').count() < 3 || !data.windows(11).any(|w| w == b"\"timestamp\"") {
        return None;
    }
    fn walk(v: &mut J, start: u64) {
        match v {
            J::Object(m) => {
                for (k, x) in m.iter_mut() {
                    if k == "timestamp"
                        && let (Some(sec), Some(nsec)) =
                            (x.get("sec").and_then(J::as_u64), x.get("nsec").and_then(J::as_u64))
                    {
                        let t = (sec * 1_000_000_000 + nsec).saturating_sub(start);
                        *x = serde_json::json!({"sec": t / 1_000_000_000, "nsec": t % 1_000_000_000});
                    } else {
                        walk(x, start);
                    }
                }
            }
            J::Array(a) => a.iter_mut().for_each(|x| walk(x, start)),
            _ => {}
        }
    }
    let mut v: J = serde_json::from_slice(data).ok()?;
    walk(&mut v, start);
    Some(v)
}

/// Timing channels (`/rexy/{task}/timing`) hold measurements of the machine, not signals: a
/// real-time log's execution times never match a re-run, so they are not compared.
fn is_timing(topic: &str) -> bool {
    topic.starts_with("/rexy/") && topic.ends_with("/timing")
}

fn nth_message(log: &LogFile, topic: &str, index: usize) -> Result<Option<Vec<u8>>, LogError> {
    let mut seen = 0;
    let mut found = None;
    log.for_each_message(|m| {
        if found.is_none() && m.topic == topic {
            if seen == index {
                found = Some(m.data.to_vec());
            }
            seen += 1;
        }
        Ok(())
    })?;
    Ok(found)
}

/// Flattens a JSON value into `(path, leaf)` pairs: `a.b`, `Q[0]`, `T_eb[0][3]`.
pub fn flatten(prefix: &str, v: &J, out: &mut Vec<(String, J)>) {
    match v {
        J::Object(m) => {
            for (k, x) in m {
                let p = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                flatten(&p, x, out);
            }
        }
        J::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                flatten(&format!("{prefix}[{i}]"), x, out);
            }
        }
        leaf => out.push((prefix.to_string(), leaf.clone())),
    }
}

fn first_field_difference(a: &[u8], b: &[u8]) -> (String, String, String) {
    let pa: J = serde_json::from_slice(a).unwrap_or(J::Null);
    let pb: J = serde_json::from_slice(b).unwrap_or(J::Null);
    let (mut fa, mut fb) = (Vec::new(), Vec::new());
    flatten("", &pa, &mut fa);
    flatten("", &pb, &mut fb);
    for i in 0..fa.len().max(fb.len()) {
        let x = fa.get(i);
        let y = fb.get(i);
        if x != y {
            let name = x.or(y).map(|p| p.0.clone()).unwrap_or_default();
            let show = |p: Option<&(String, J)>| p.map(|p| p.1.to_string()).unwrap_or_else(|| "(absent)".into());
            return (name, show(x), show(y));
        }
    }
    ("(message)".into(), String::from_utf8_lossy(a).into_owned(), String::from_utf8_lossy(b).into_owned())
}

/// Compares two logs over nominal times below `until_ns`: every topic, every message, in order.
pub fn compare(
    original: &LogFile,
    rerun: &LogFile,
    until_ns: u64,
) -> Result<(Option<Difference>, u64, usize), LogError> {
    let (da, n) = digest(original, until_ns)?;
    let (db, _) = digest(rerun, until_ns)?;
    let empty = Vec::new();
    let mut first: Option<(u64, String, usize)> = None;
    let topics: std::collections::BTreeSet<&String> = da.keys().chain(db.keys()).collect();
    for topic in &topics {
        let a = da.get(*topic).unwrap_or(&empty);
        let b = db.get(*topic).unwrap_or(&empty);
        for i in 0..a.len().max(b.len()) {
            let (x, y) = (a.get(i), b.get(i));
            if x != y {
                let t = match (x, y) {
                    (Some(x), Some(y)) => x.0.min(y.0),
                    (Some(x), None) | (None, Some(x)) => x.0,
                    (None, None) => 0,
                };
                if first.as_ref().is_none_or(|f| t < f.0) {
                    first = Some((t, (*topic).clone(), i));
                }
                break;
            }
        }
    }
    let Some((t, topic, i)) = first else { return Ok((None, n, topics.len())) };
    let ma = nth_message(original, &topic, i)?;
    let mb = nth_message(rerun, &topic, i)?;
    let (field, o, r) = match (&ma, &mb) {
        (Some(a), Some(b)) => {
            // Same bytes but different time: the message moved.
            if a == b { ("(log time)".into(), "-".into(), "-".into()) } else { first_field_difference(a, b) }
        }
        (Some(a), None) => ("(message)".into(), String::from_utf8_lossy(a).into_owned(), "(none)".into()),
        (None, Some(b)) => ("(message)".into(), "(none)".into(), String::from_utf8_lossy(b).into_owned()),
        (None, None) => ("(message)".into(), "(none)".into(), "(none)".into()),
    };
    Ok((Some(Difference { topic, field, t_ns: t, original: o, rerun: r }), n, topics.len()))
}

/// The nominal duration a log covers: from its statistics, or (unfinished log) just past its
/// last message.
pub fn log_duration(log: &LogFile) -> Result<u64, LogError> {
    if let Some(n) = log.stats().and_then(|s| s.get("nominal_ns").and_then(|v| v.as_u64())) {
        return Ok(n);
    }
    let start = log.run_mode().map(|(_, s)| s).unwrap_or(0);
    let mut last = None;
    log.for_each_message(|m| {
        let t = m.log_time.saturating_sub(start);
        last = Some(last.map_or(t, |l: u64| l.max(t)));
        Ok(())
    })?;
    Ok(last.map_or(0, |l| l + 1))
}

#[cfg(test)]
mod tests {
    use super::*;

    const TOML: &str = "[executive]\ntick = 0.001\n\n[[task]]\nname = \"fast\"\n\n  [[task.block]]\n  name = \"g\"\n  type = \"GAIN\"\n  params = { k = 2.0 } # gain\n\n  [[task.block]]\n  name = \"c\"\n  type = \"CNR\"\n";

    #[test]
    fn set_edits_only_the_named_parameter() {
        let out =
            apply_sets(TOML, &[ParamSet::parse("fast.g.k=3.5").unwrap(), ParamSet::parse("fast.c.ycn = 1").unwrap()])
                .unwrap();
        assert!(out.contains("params = { k = 3.5 }"), "{out}");
        assert!(out.contains("# gain"));
        let doc: toml::Value = toml::from_str(&out).unwrap();
        assert_eq!(doc["task"][0]["block"][1]["params"]["ycn"].as_integer(), Some(1));
    }

    #[test]
    fn set_errors_name_what_exists() {
        let e = apply_sets(TOML, &[ParamSet::parse("slow.g.k=1").unwrap()]).unwrap_err().to_string();
        assert!(e.contains("no task `slow`") && e.contains("fast"), "{e}");
        let e = apply_sets(TOML, &[ParamSet::parse("fast.h.k=1").unwrap()]).unwrap_err().to_string();
        assert!(e.contains("no block `h`") && e.contains("g, c"), "{e}");
        assert!(ParamSet::parse("fast.g").is_err());
        assert!(ParamSet::parse("fast.g=1").is_err());
    }

    #[test]
    fn flatten_names_fields() {
        let v: J = serde_json::from_str(r#"{"Q":[1,2],"T":[[1,2],[3,4]],"a":{"x":true}}"#).unwrap();
        let mut out = Vec::new();
        flatten("", &v, &mut out);
        let names: Vec<&str> = out.iter().map(|p| p.0.as_str()).collect();
        assert_eq!(names, ["Q[0]", "Q[1]", "T[0][0]", "T[0][1]", "T[1][0]", "T[1][1]", "a.x"]);
    }
}
