//! The bit-for-bit comparison of two logs (a log and its re-run), topic by topic, reporting the
//! first difference (topic, field, time). Every topic is compared (block outputs, constant
//! outputs, Foxglove scene messages, events) except the timing channels, which measure the
//! machine.
//!
//! **Streaming.** Neither log is held in memory. One pass over each log keeps, per topic, a
//! running hash chained over every message (its nominal time and bytes), with a checkpoint of
//! the hash every [`CHECKPOINT`] messages: equal final hashes mean equal topics. Where they
//! differ, the first unequal checkpoint bounds the first different message to one window of
//! [`CHECKPOINT`] messages; a second pass hashes the messages of those windows one by one and
//! finds it, and a last pass reads the two messages to name the field. Memory grows with the
//! number of topics and a few bytes per [`CHECKPOINT`] messages, never with the messages.
//!
//! **Complete ticks.** A task's tick is written as its blocks' messages, then its timing
//! message; a message counts once its tick's timing message has been read. A log cut short (the
//! process was killed, the file truncated) may end inside a tick: that partial tick is left
//! out, and the re-run is compared only up to each task's last complete tick, which the
//! [`Comparison`] reports. The events of an unfinished log are not compared (a `--sim` log
//! writes its events when it is finished).
//!
//! Values are compared as they are logged: reals by their shortest round-trip decimal (so equal
//! text means equal bits); non-finite values are logged as `null` or left out, so NaN and
//! infinities are not told apart.

use crate::error::LogError;
use crate::reader::LogFile;
use crate::recorder::EVENTS_TOPIC;
use crate::replay::flatten;
use serde_json::Value as J;
use std::collections::{BTreeMap, BTreeSet};
use std::hash::{DefaultHasher, Hasher};

/// Messages of a topic between two checkpoints of its running hash.
pub const CHECKPOINT: u64 = 1024;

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

/// Where an unfinished original log ends.
#[derive(Debug, Clone, PartialEq)]
pub struct Unfinished {
    /// Why reading stopped (`the file ends in the middle of a record`), or that the file has no
    /// summary.
    pub why: String,
    /// Per task: the nominal time of its last complete tick (tasks without one are absent).
    pub ends: Vec<(String, u64)>,
}

impl std::fmt::Display for Unfinished {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let ends: Vec<String> =
            self.ends.iter().map(|(task, t)| format!("{task} at t = {:.6} s", *t as f64 * 1e-9)).collect();
        write!(
            f,
            "the log is unfinished ({}); compared up to its last complete tick of each task: {}",
            self.why,
            if ends.is_empty() { "none".to_string() } else { ends.join(", ") }
        )
    }
}

/// What comparing two logs found.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    pub difference: Option<Difference>,
    /// Messages compared (of the original log).
    pub messages: u64,
    /// Topics compared.
    pub topics: usize,
    /// The original log is unfinished: compared up to where it ends.
    pub unfinished: Option<Unfinished>,
}

/// How a topic takes part in the comparison.
enum Role<'a> {
    /// A task's timing channel: not compared; it completes the task's tick.
    Timing(&'a str),
    /// The events channel (`/rexy/events`).
    Events,
    /// A block's, constant or scene topic of a task.
    Task(&'a str),
}

fn role(topic: &str) -> Role<'_> {
    if topic == EVENTS_TOPIC {
        return Role::Events;
    }
    if let Some(task) = topic.strip_prefix("/rexy/").and_then(|t| t.strip_suffix("/timing")) {
        return Role::Timing(task);
    }
    Role::Task(topic.trim_start_matches('/').split('/').next().unwrap_or(""))
}

/// Which messages count.
#[derive(Debug, Clone)]
enum Cut {
    /// Nominal times below this, events included.
    Until(u64),
    /// Per task, nominal times up to its last complete tick; no events.
    Ends(BTreeMap<String, u64>),
}

impl Cut {
    fn keeps(&self, role: &Role<'_>, t: u64) -> bool {
        match (self, role) {
            (Cut::Until(u), _) => t < *u,
            (Cut::Ends(_), Role::Events) => false,
            (Cut::Ends(e), Role::Task(task) | Role::Timing(task)) => e.get(*task).is_some_and(|end| t <= *end),
        }
    }
}

/// The hash of a message's bytes; a scene message's with its timestamps made relative to the
/// log's start ([`relative_stamps`]).
fn data_hash(topic: &str, data: &[u8], start: u64) -> u64 {
    let mut h = DefaultHasher::new();
    match relative_stamps(topic, data, start) {
        Some(v) => h.write(v.to_string().as_bytes()),
        None => h.write(data),
    }
    h.finish()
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

fn chain(prev: u64, t: u64, data: u64) -> u64 {
    let mut h = DefaultHasher::new();
    h.write_u64(prev);
    h.write_u64(t);
    h.write_u64(data);
    h.finish()
}

/// One topic's running hash.
#[derive(Debug, Default, Clone)]
struct TopicDigest {
    n: u64,
    hash: u64,
    /// The hash after `CHECKPOINT`, `2 CHECKPOINT`, ... messages.
    checkpoints: Vec<u64>,
}

/// The messages (index, time, hash) of one topic's window, for the second pass.
type Window = (u64, Vec<(u64, u64, u64)>);

/// One pass over a log: per topic digests, each task's last complete tick.
#[derive(Default)]
struct Digest {
    topics: BTreeMap<String, TopicDigest>,
    ends: BTreeMap<String, u64>,
    stop: Option<String>,
    messages: u64,
    /// Second pass only: per topic, the first message index of interest and what was seen.
    windows: BTreeMap<String, Window>,
}

impl Digest {
    fn commit(&mut self, topic: &str, t: u64, h: u64) {
        let d = self.topics.entry(topic.to_string()).or_default();
        if let Some((lo, seen)) = self.windows.get_mut(topic)
            && d.n >= *lo
            && d.n <= *lo + CHECKPOINT
        {
            seen.push((d.n, t, h));
        }
        d.hash = chain(d.hash, t, h);
        d.n += 1;
        if d.n.is_multiple_of(CHECKPOINT) {
            d.checkpoints.push(d.hash);
        }
        self.messages += 1;
    }
}

/// Reads `log` once. A task's messages wait for its tick's timing message (the tick is then
/// complete); a log whose task has no timing channel counts its messages as they come.
fn digest(log: &LogFile, cut: &Cut, windows: BTreeMap<String, Window>) -> Result<Digest, LogError> {
    let start = log.start_ns();
    let mut d = Digest { windows, ..Digest::default() };
    let (channels, _) = log.channels()?;
    let timed: BTreeSet<String> = channels
        .iter()
        .filter_map(|c| match role(&c.topic) {
            Role::Timing(task) => Some(task.to_string()),
            _ => None,
        })
        .collect();
    // Per task: the current tick's messages (topic, time, hash), waiting for its timing.
    let mut pending: BTreeMap<String, Vec<(String, u64, u64)>> = BTreeMap::new();
    d.stop = log.for_each_message(|m| {
        let t = m.log_time.saturating_sub(start);
        let r = role(m.topic);
        if !cut.keeps(&r, t) {
            return Ok(());
        }
        match r {
            Role::Timing(task) => {
                for (topic, t, h) in pending.remove(task).unwrap_or_default() {
                    d.commit(&topic, t, h);
                }
                d.ends.insert(task.to_string(), t);
            }
            Role::Task(task) if timed.contains(task) => {
                pending.entry(task.to_string()).or_default().push((
                    m.topic.to_string(),
                    t,
                    data_hash(m.topic, m.data, start),
                ));
            }
            Role::Task(_) | Role::Events => d.commit(m.topic, t, data_hash(m.topic, m.data, start)),
        }
        Ok(())
    })?;
    Ok(d)
}

/// The message index of `topic` where the first difference can be, from the checkpoints: the
/// start of the first window whose closing checkpoints differ.
fn window_start(a: &TopicDigest, b: &TopicDigest) -> u64 {
    let same = a.checkpoints.iter().zip(&b.checkpoints).take_while(|(x, y)| x == y).count() as u64;
    same * CHECKPOINT
}

fn nth_message(log: &LogFile, topic: &str, index: u64) -> Result<Option<Vec<u8>>, LogError> {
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

/// Compares two logs over nominal times below `until_ns` (of an unfinished `original`: up to
/// each task's last complete tick): every topic, every message, in order.
pub fn compare(original: &LogFile, rerun: &LogFile, until_ns: u64) -> Result<Comparison, LogError> {
    let first = digest(original, &Cut::Until(until_ns), BTreeMap::new())?;
    let unfinished = match (&first.stop, original.finished()) {
        (None, true) => None,
        (why, _) => Some(Unfinished {
            why: why.clone().unwrap_or_else(|| "it has no summary".into()),
            ends: first.ends.iter().map(|(k, v)| (k.clone(), *v)).collect(),
        }),
    };
    // An unfinished original: only its complete ticks, no events (in both logs).
    let (cut, a) = match &unfinished {
        None => (Cut::Until(until_ns), first),
        Some(_) => {
            let cut = Cut::Ends(first.ends.clone());
            (cut.clone(), digest(original, &cut, BTreeMap::new())?)
        }
    };
    let b = digest(rerun, &cut, BTreeMap::new())?;
    let empty = TopicDigest::default();
    let topics: BTreeSet<&String> = a.topics.keys().chain(b.topics.keys()).collect();
    let mut windows: BTreeMap<String, Window> = BTreeMap::new();
    for topic in &topics {
        let (x, y) = (a.topics.get(*topic).unwrap_or(&empty), b.topics.get(*topic).unwrap_or(&empty));
        if x.n != y.n || x.hash != y.hash {
            windows.insert((*topic).clone(), (window_start(x, y), Vec::new()));
        }
    }
    let report = |difference| Comparison {
        difference,
        messages: a.messages,
        topics: topics.len(),
        unfinished: unfinished.clone(),
    };
    if windows.is_empty() {
        return Ok(report(None));
    }
    // Second pass: the windows message by message; the earliest first difference.
    let wa = digest(original, &cut, windows.clone())?.windows;
    let wb = digest(rerun, &cut, windows)?.windows;
    let mut best: Option<(u64, String, u64)> = None;
    for (topic, (_, xs)) in &wa {
        let ys = wb.get(topic).map(|w| &w.1[..]).unwrap_or(&[]);
        for i in 0..xs.len().max(ys.len()) {
            let (x, y) = (xs.get(i), ys.get(i));
            if x.map(|x| (x.1, x.2)) != y.map(|y| (y.1, y.2)) {
                let (index, t) = match (x, y) {
                    (Some(x), Some(y)) => (x.0, x.1.min(y.1)),
                    (Some(x), None) | (None, Some(x)) => (x.0, x.1),
                    (None, None) => break,
                };
                if best.as_ref().is_none_or(|b| t < b.0) {
                    best = Some((t, topic.clone(), index));
                }
                break;
            }
        }
    }
    let Some((t, topic, i)) = best else {
        // Unequal hashes, equal windows: cannot happen; report the topic without a field.
        let topic = wa.keys().next().cloned().unwrap_or_default();
        let d = Difference { topic, field: "(message)".into(), t_ns: 0, original: "-".into(), rerun: "-".into() };
        return Ok(report(Some(d)));
    };
    // Scene messages' timestamps relative to each log's start, as they were hashed.
    let relative = |m: Option<Vec<u8>>, start: u64| {
        m.map(|m| relative_stamps(&topic, &m, start).map(|v| v.to_string().into_bytes()).unwrap_or(m))
    };
    let ma = relative(nth_message(original, &topic, i)?, original.start_ns());
    let mb = relative(nth_message(rerun, &topic, i)?, rerun.start_ns());
    let (field, o, r) = match (&ma, &mb) {
        (Some(a), Some(b)) => {
            // Same bytes but different time: the message moved.
            if a == b { ("(log time)".into(), "-".into(), "-".into()) } else { first_field_difference(a, b) }
        }
        (Some(a), None) => ("(message)".into(), String::from_utf8_lossy(a).into_owned(), "(none)".into()),
        (None, Some(b)) => ("(message)".into(), "(none)".into(), String::from_utf8_lossy(b).into_owned()),
        (None, None) => ("(message)".into(), "(none)".into(), "(none)".into()),
    };
    Ok(report(Some(Difference { topic, field, t_ns: t, original: o, rerun: r })))
}
