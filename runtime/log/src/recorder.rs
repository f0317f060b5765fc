//! The MCAP recorder: [`McapRecorder`] implements the executive's [`RunRecorder`] hook.
//!
//! ## Threads and queues
//! Every task gets a pool of pre-allocated [`Sample`]s (about [`LogOptions::buffer_s`] seconds
//! of its ticks) in a lock-free `ArrayQueue`. After each tick the task's thread pops a free
//! sample, copies the tick's info and every output's bits into it, and pushes it onto one
//! shared lock-free queue: no allocation, no lock, no system call. A pool that is empty means
//! the logger is behind: in real time the tick is dropped and counted; in simulated time the
//! task waits (yielding) for a free sample, so a `--sim` log is complete and the logger, not the
//! tasks, sets the pace.
//!
//! One logger thread pops samples in the order they were pushed, encodes each block's outputs
//! as JSON into a reused buffer, writes zstd-compressed chunks (single-threaded compression),
//! returns the sample to its pool, and flushes about once a second (wall clock in real time,
//! nominal time in `--sim`, so sim logs stay byte-identical). It also calls the blocks'
//! [`SceneFn`]s (decimated to [`LogOptions::scene_period_ns`]) and writes their frames
//! (`foxglove.FrameTransform`, one channel per child frame: `/{task}/{block}/tf/{child}`) and
//! cylinders (`foxglove.SceneUpdate` on `/{task}/{block}/scene`).
//!
//! ## Determinism
//! A `--sim` log holds no wall-clock value: times start at 0, the run statistics are written
//! with `wall_ns = 0`, and flushes follow nominal time. The simulated executive calls
//! `record` from one thread in a fixed order, and the logger writes in that order.

use crate::error::LogError;
use crate::foxglove;
use crate::json::{self, PortSchema};
use crossbeam_queue::ArrayQueue;
use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, Compression, WriteOptions, Writer};
use rexy_runtime::diagram::Plan;
use rexy_runtime::record::{RunRecorder, TaskLayout, TaskRecorder, TickInfo};
use rexy_runtime::scene::{SceneFn, SceneItem};
use rexy_runtime::stats::RunStats;
use rexy_runtime::{BlockSpec, SignalType, Value};
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// Topic of the events channel (faults reported by tasks).
pub const EVENTS_TOPIC: &str = "/rexy/events";
/// Metadata record names.
pub const META_DIAGRAM: &str = "rexy.diagram";
pub const META_RUN: &str = "rexy.run";
pub const META_FILES: &str = "rexy.files";
pub const META_STATS: &str = "rexy.stats";

/// The timing channel of a task.
pub fn timing_topic(task: &str) -> String {
    format!("/rexy/{task}/timing")
}

/// How a log is recorded.
#[derive(Debug, Clone)]
pub struct LogOptions {
    /// Simulated time: log times from 0, no wall-clock value anywhere, lossless (tasks wait
    /// for the logger instead of dropping).
    pub sim: bool,
    /// Real time only: the wall-clock time (ns since the Unix epoch) of the run's nominal
    /// time 0. `None`: the time `create` was called.
    pub start_wall_ns: Option<u64>,
    /// Real time only: how many seconds of ticks each task's pool holds (at least 64 ticks).
    pub buffer_s: f64,
    /// Scene extensions are called at most once per this many nanoseconds of a task's time.
    pub scene_period_ns: u64,
    /// Flush (close the open chunk, write it out) about this often.
    pub flush_period_ns: u64,
}

impl LogOptions {
    pub fn realtime() -> Self {
        Self {
            sim: false,
            start_wall_ns: None,
            buffer_s: 1.0,
            scene_period_ns: 20_000_000,
            flush_period_ns: 1_000_000_000,
        }
    }
    pub fn sim() -> Self {
        Self { sim: true, ..Self::realtime() }
    }
}

/// One tick of one task, as copied on the task's thread: every output's scalars as raw bits
/// (reals as `f64::to_bits`, integers as two's complement, booleans 0/1), in layout order,
/// matrices column-major.
pub struct Sample {
    task: usize,
    info: TickInfo,
    dropped: u64,
    data: Vec<u64>,
}

/// Where one output's value is copied from (signal table) and to (sample data).
#[derive(Clone, Copy)]
struct Field {
    signal: usize,
    ty: SignalType,
    offset: usize,
}

struct Shared {
    full: ArrayQueue<Box<Sample>>,
    /// False once the logger thread has ended (a sim task then stops waiting).
    alive: AtomicBool,
}

struct TaskPool {
    free: Arc<ArrayQueue<Box<Sample>>>,
    dropped: Arc<AtomicU64>,
    fields: Vec<Field>,
    taken: bool,
}

enum Ctrl {
    Event { task: String, t_ns: u64, text: String },
    Finish(Option<RunStats>),
}

/// Records a run to an MCAP file. Create it before the run, hand it (boxed) to the executive.
pub struct McapRecorder {
    path: PathBuf,
    sim: bool,
    shared: Arc<Shared>,
    pools: BTreeMap<String, (usize, TaskPool)>,
    ctrl: mpsc::Sender<Ctrl>,
    thread: Option<JoinHandle<Result<(), String>>>,
}

/// The per-task end of the recorder, living on the task's thread.
pub struct McapTaskRecorder {
    task: usize,
    name: String,
    sim: bool,
    shared: Arc<Shared>,
    free: Arc<ArrayQueue<Box<Sample>>>,
    dropped: Arc<AtomicU64>,
    fields: Vec<Field>,
    ctrl: mpsc::Sender<Ctrl>,
}

fn wall_now_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0)
}

fn mcap_err(path: &Path) -> impl Fn(mcap::McapError) -> LogError + '_ {
    move |e| LogError::Mcap { path: path.to_path_buf(), msg: e.to_string() }
}

fn fields_of(layout: &TaskLayout) -> (Vec<Field>, usize) {
    let mut fields = Vec::new();
    let mut offset = 0;
    for b in &layout.blocks {
        for (i, (_, ty)) in b.outputs.iter().enumerate() {
            fields.push(Field { signal: b.first_signal + i, ty: *ty, offset });
            offset += ty.scalar_count();
        }
    }
    (fields, offset)
}

fn port_description(spec: Option<&BlockSpec>, port: &str) -> String {
    let Some(p) = spec.and_then(|s| s.outputs.iter().find(|p| p.name == port)) else { return String::new() };
    if p.unit.is_empty() { p.doc.to_string() } else { format!("{} [{}]", p.doc, p.unit) }
}

impl McapRecorder {
    /// A real-time recorder (wall-clock log times); see [`McapRecorder::create_with`].
    pub fn create(path: &Path, plan: &Plan) -> Result<McapRecorder, LogError> {
        Self::create_with(path, plan, &LogOptions::realtime())
    }

    /// Creates the file, writes the header, the schemas and channels of every block of `plan`,
    /// the diagram's TOML, the run's mode, and every loaded file (as attachments), then starts
    /// the logger thread.
    pub fn create_with(path: &Path, plan: &Plan, opts: &LogOptions) -> Result<McapRecorder, LogError> {
        let io = |e| LogError::Io { path: path.to_path_buf(), source: e };
        let file = File::create(path).map_err(io)?;
        let mut w = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .compression_threads(0)
            .compression_level(1)
            .chunk_size(Some(1024 * 1024))
            .library(concat!("rexy-log ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::with_capacity(1 << 16, file))
            .map_err(mcap_err(path))?;
        let start_ns = if opts.sim { 0 } else { opts.start_wall_ns.unwrap_or_else(wall_now_ns) };

        let mut run = BTreeMap::new();
        run.insert("mode".to_string(), if opts.sim { "sim" } else { "realtime" }.to_string());
        run.insert("start_ns".to_string(), start_ns.to_string());
        run.insert("tick_ns".to_string(), plan.tick_ns.to_string());
        run.insert("rexy_log_version".to_string(), env!("CARGO_PKG_VERSION").to_string());
        w.write_metadata(&Metadata { name: META_RUN.into(), metadata: run }).map_err(mcap_err(path))?;
        let mut diagram = BTreeMap::new();
        diagram.insert("path".to_string(), plan.path.display().to_string());
        diagram.insert("toml".to_string(), plan.text.clone());
        w.write_metadata(&Metadata { name: META_DIAGRAM.into(), metadata: diagram }).map_err(mcap_err(path))?;
        let mut files = BTreeMap::new();
        for f in &plan.files {
            files.insert(f.name.clone(), f.path.display().to_string());
            let media =
                if f.name.to_ascii_lowercase().ends_with(".csv") { "text/csv" } else { "application/octet-stream" };
            w.attach(&Attachment {
                log_time: start_ns,
                create_time: start_ns,
                name: f.name.clone(),
                media_type: media.into(),
                data: Cow::Borrowed(&f.contents),
            })
            .map_err(mcap_err(path))?;
        }
        w.write_metadata(&Metadata { name: META_FILES.into(), metadata: files }).map_err(mcap_err(path))?;

        // Channels, pools and encoders, task by task.
        let mut pools = BTreeMap::new();
        let mut encoders = Vec::new();
        let mut total_slots = 0usize;
        for (ti, task) in plan.tasks.iter().enumerate() {
            let layout = task.layout();
            let (fields, scalars) = fields_of(&layout);
            let slots = if opts.sim {
                1024
            } else {
                let per_s = 1e9 / task.period_ns.max(1) as f64;
                ((per_s * opts.buffer_s).ceil() as usize).clamp(64, 1 << 16)
            };
            total_slots += slots;
            let free = Arc::new(ArrayQueue::new(slots));
            for _ in 0..slots {
                let _ = free.push(Box::new(Sample {
                    task: ti,
                    info: TickInfo::default(),
                    dropped: 0,
                    data: vec![0; scalars],
                }));
            }
            let dropped = Arc::new(AtomicU64::new(0));
            let mut blocks = Vec::new();
            for (bi, b) in layout.blocks.iter().enumerate() {
                let inst = task.blocks.get(bi);
                let spec = inst.map(|i| i.spec);
                let ports: Vec<PortSchema<'_>> = b
                    .outputs
                    .iter()
                    .map(|(n, ty)| PortSchema { name: n, ty: *ty, description: port_description(spec, n) })
                    .collect();
                let schema_name = format!("rexy.{}", b.type_name);
                let schema = json::block_schema(&schema_name, spec.map(|s| s.summary).unwrap_or(""), &ports);
                let sid = w.add_schema(&schema_name, "jsonschema", &schema).map_err(mcap_err(path))?;
                let topic = format!("/{}/{}", layout.task, b.name);
                let cid = w.add_channel(sid, &topic, "json", &BTreeMap::new()).map_err(mcap_err(path))?;
                let mut ports_enc = Vec::new();
                let mut offset = fields.iter().find(|f| f.signal == b.first_signal).map(|f| f.offset).unwrap_or(0);
                for (n, ty) in &b.outputs {
                    let mut key = Vec::new();
                    json::push_key(&mut key, n);
                    ports_enc.push((key, *ty, offset));
                    offset += ty.scalar_count();
                }
                let scene = inst.and_then(|i| i.scene).map(|f| SceneEnc {
                    f,
                    every: opts.scene_period_ns.div_ceil(task.period_ns.max(1)).max(1),
                    counter: 0,
                    values: b.outputs.iter().map(|(_, ty)| Value::zero(*ty)).collect(),
                    items: Vec::new(),
                    frames_channels: BTreeMap::new(),
                    scene_channel: None,
                    last_cylinders: Vec::new(),
                    last_scene_t: None,
                });
                blocks.push(BlockEnc { name: b.name.clone(), channel: cid, seq: 0, ports: ports_enc, scene });
            }
            let timing_schema =
                w.add_schema("rexy.TaskTiming", "jsonschema", TIMING_SCHEMA.as_bytes()).map_err(mcap_err(path))?;
            let timing_channel = w
                .add_channel(timing_schema, &timing_topic(&layout.task), "json", &BTreeMap::new())
                .map_err(mcap_err(path))?;
            encoders.push(TaskEnc {
                name: layout.task.clone(),
                blocks,
                timing_channel,
                timing_seq: 0,
                free: free.clone(),
                dropped: dropped.clone(),
            });
            pools.insert(layout.task.clone(), (ti, TaskPool { free, dropped, fields, taken: false }));
        }
        let ev_schema = w.add_schema("rexy.Event", "jsonschema", EVENT_SCHEMA.as_bytes()).map_err(mcap_err(path))?;
        let events_channel =
            w.add_channel(ev_schema, EVENTS_TOPIC, "json", &BTreeMap::new()).map_err(mcap_err(path))?;

        let shared = Arc::new(Shared { full: ArrayQueue::new(total_slots.max(1)), alive: AtomicBool::new(true) });
        let (tx, rx) = mpsc::channel();
        let logger = Logger {
            w: Some(w),
            error: None,
            sim: opts.sim,
            start_ns,
            tasks: encoders,
            events_channel,
            events_seq: 0,
            pending_events: Vec::new(),
            buf: Vec::with_capacity(4096),
            flush_period_ns: opts.flush_period_ns.max(1),
            next_flush_t: opts.flush_period_ns.max(1),
            last_flush: Instant::now(),
            shared: shared.clone(),
            rx,
        };
        let thread = std::thread::Builder::new().name("rexy-logger".into()).spawn(move || logger.run()).map_err(io)?;
        Ok(McapRecorder { path: path.to_path_buf(), sim: opts.sim, shared, pools, ctrl: tx, thread: Some(thread) })
    }

    /// Samples waiting for the logger thread.
    pub fn pending(&self) -> usize {
        self.shared.full.len()
    }

    /// Ticks dropped so far, per task.
    pub fn dropped(&self) -> BTreeMap<String, u64> {
        self.pools.iter().map(|(k, (_, p))| (k.clone(), p.dropped.load(Ordering::Relaxed))).collect()
    }

    fn stop(&mut self, stats: Option<RunStats>) -> Result<(), String> {
        let Some(t) = self.thread.take() else { return Ok(()) };
        let _ = self.ctrl.send(Ctrl::Finish(stats));
        match t.join() {
            Ok(r) => r.map_err(|e| format!("{}: {e}", self.path.display())),
            Err(_) => Err(format!("{}: the logger thread panicked", self.path.display())),
        }
    }
}

impl RunRecorder for McapRecorder {
    fn task_recorder(&mut self, layout: &TaskLayout) -> Box<dyn TaskRecorder> {
        let (fields, _) = fields_of(layout);
        let entry = self.pools.get_mut(&layout.task).filter(|(_, p)| !p.taken && same_fields(&p.fields, &fields));
        match entry {
            Some((ti, pool)) => {
                pool.taken = true;
                Box::new(McapTaskRecorder {
                    task: *ti,
                    name: layout.task.clone(),
                    sim: self.sim,
                    shared: self.shared.clone(),
                    free: pool.free.clone(),
                    dropped: pool.dropped.clone(),
                    fields: pool.fields.clone(),
                    ctrl: self.ctrl.clone(),
                })
            }
            None => {
                // Not a task of the plan given to `create`: nothing can be recorded for it.
                let _ = self.ctrl.send(Ctrl::Event {
                    task: layout.task.clone(),
                    t_ns: 0,
                    text: format!("task `{}` is not in the recorded plan: its signals are not logged", layout.task),
                });
                Box::new(NullTaskRecorder)
            }
        }
    }

    fn finish(&mut self, stats: &RunStats) -> Result<(), String> {
        self.stop(Some(stats.clone()))
    }
}

impl Drop for McapRecorder {
    /// A recorder dropped without `finish` still leaves a finished, indexed file.
    fn drop(&mut self) {
        let _ = self.stop(None);
    }
}

fn same_fields(a: &[Field], b: &[Field]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.signal == y.signal && x.ty == y.ty && x.offset == y.offset)
}

struct NullTaskRecorder;
impl TaskRecorder for NullTaskRecorder {
    fn record(&mut self, _info: &TickInfo, _signals: &[Value]) {}
}

impl McapTaskRecorder {
    #[inline]
    fn acquire(&self) -> Option<Box<Sample>> {
        if let Some(s) = self.free.pop() {
            return Some(s);
        }
        if !self.sim {
            return None;
        }
        // Simulated time: wait for the logger (never drop), unless it has gone. Yield a few
        // times, then sleep, so the waiting task leaves the CPU to the logger.
        let mut spins = 0u32;
        loop {
            if let Some(s) = self.free.pop() {
                return Some(s);
            }
            if !self.shared.alive.load(Ordering::Acquire) {
                return None;
            }
            if spins < 8 {
                spins += 1;
                std::thread::yield_now();
            } else {
                std::thread::sleep(Duration::from_micros(100));
            }
        }
    }
}

#[inline]
fn copy_value(dst: &mut [u64], v: Option<&Value>, ty: SignalType) {
    match (v, ty) {
        (Some(Value::Bool(b)), SignalType::Bool) => fill(dst, u64::from(*b)),
        (Some(Value::Int(i)), SignalType::Int) => fill(dst, *i as u64),
        (Some(Value::Real(x)), SignalType::Real) => fill(dst, x.to_bits()),
        (Some(v @ (Value::Vector(_) | Value::Matrix(..))), _) if v.as_slice().len() == dst.len() => {
            for (d, x) in dst.iter_mut().zip(v.as_slice()) {
                *d = x.to_bits();
            }
        }
        _ => fill(dst, f64::NAN.to_bits()),
    }
}

#[inline]
fn fill(dst: &mut [u64], x: u64) {
    for d in dst {
        *d = x;
    }
}

impl TaskRecorder for McapTaskRecorder {
    /// Real-time path: pops a pre-allocated sample, copies, pushes. Allocation- and lock-free.
    fn record(&mut self, info: &TickInfo, signals: &[Value]) {
        let Some(mut s) = self.acquire() else {
            self.dropped.fetch_add(1, Ordering::Relaxed);
            return;
        };
        s.task = self.task;
        s.info = *info;
        s.dropped = self.dropped.load(Ordering::Relaxed);
        for f in &self.fields {
            let n = f.ty.scalar_count();
            if let Some(dst) = s.data.get_mut(f.offset..f.offset + n) {
                copy_value(dst, signals.get(f.signal), f.ty);
            }
        }
        if let Err(s) = self.shared.full.push(s) {
            // Cannot happen (the shared queue holds every slot); return the slot, count a drop.
            let _ = self.free.push(s);
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    fn event(&mut self, t_ns: u64, text: &str) {
        let _ = self.ctrl.send(Ctrl::Event { task: self.name.clone(), t_ns, text: text.to_string() });
    }
}

const TIMING_SCHEMA: &str = r#"{"title":"rexy.TaskTiming","description":"Timing of one tick of a task","type":"object","properties":{"tick":{"type":"integer","description":"tick index on the task's grid"},"t_ns":{"type":"integer","description":"nominal time since the start [ns]"},"lateness_ns":{"type":"integer","description":"start of the tick after its nominal release [ns]"},"exec_ns":{"type":"integer","description":"time the blocks' steps took [ns]"},"overruns":{"type":"integer","description":"grid points skipped so far"},"dropped":{"type":"integer","description":"ticks the logger dropped so far"}},"required":["tick","t_ns","lateness_ns","exec_ns","overruns","dropped"],"additionalProperties":false}"#;

const EVENT_SCHEMA: &str = r#"{"title":"rexy.Event","description":"A fault or notice reported by a task","type":"object","properties":{"task":{"type":"string"},"text":{"type":"string"}},"required":["task","text"],"additionalProperties":false}"#;

struct SceneEnc {
    f: SceneFn,
    every: u64,
    counter: u64,
    values: Vec<Value>,
    items: Vec<SceneItem>,
    /// One channel per child frame (`/{task}/{block}/tf/{child}`), so log time increases on each.
    frames_channels: BTreeMap<String, u16>,
    scene_channel: Option<u16>,
    last_cylinders: Vec<SceneItem>,
    last_scene_t: Option<u64>,
}

struct BlockEnc {
    name: String,
    channel: u16,
    seq: u32,
    /// `"name":` bytes, type, offset into the sample data.
    ports: Vec<(Vec<u8>, SignalType, usize)>,
    scene: Option<SceneEnc>,
}

struct TaskEnc {
    name: String,
    blocks: Vec<BlockEnc>,
    timing_channel: u16,
    timing_seq: u32,
    free: Arc<ArrayQueue<Box<Sample>>>,
    dropped: Arc<AtomicU64>,
}

struct Logger {
    w: Option<Writer<BufWriter<File>>>,
    /// The first write error; afterwards samples are only returned to their pools.
    error: Option<String>,
    sim: bool,
    start_ns: u64,
    tasks: Vec<TaskEnc>,
    events_channel: u16,
    events_seq: u32,
    pending_events: Vec<(u64, String, String)>,
    buf: Vec<u8>,
    flush_period_ns: u64,
    next_flush_t: u64,
    last_flush: Instant,
    shared: Arc<Shared>,
    rx: mpsc::Receiver<Ctrl>,
}

/// Writes `value` (from raw bits) as JSON.
fn push_value(buf: &mut Vec<u8>, ty: SignalType, data: &[u64]) {
    let real = |i: usize| data.get(i).map(|b| f64::from_bits(*b)).unwrap_or(f64::NAN);
    match ty {
        SignalType::Bool => {
            buf.extend_from_slice(if data.first().copied().unwrap_or(0) != 0 { b"true" } else { b"false" })
        }
        SignalType::Int => json::push_i64(buf, data.first().copied().unwrap_or(0) as i64),
        SignalType::Real => json::push_f64(buf, real(0)),
        SignalType::Vector(n) => {
            buf.push(b'[');
            for i in 0..n {
                if i > 0 {
                    buf.push(b',');
                }
                json::push_f64(buf, real(i));
            }
            buf.push(b']');
        }
        SignalType::Matrix(r, c) => {
            buf.push(b'[');
            for i in 0..r {
                if i > 0 {
                    buf.push(b',');
                }
                buf.push(b'[');
                for j in 0..c {
                    if j > 0 {
                        buf.push(b',');
                    }
                    json::push_f64(buf, real(j * r + i));
                }
                buf.push(b']');
            }
            buf.push(b']');
        }
    }
}

/// Restores a `Value` in place from raw bits (same type and size).
fn restore_value(v: &mut Value, data: &[u64]) {
    match v {
        Value::Bool(b) => *b = data.first().copied().unwrap_or(0) != 0,
        Value::Int(i) => *i = data.first().copied().unwrap_or(0) as i64,
        Value::Real(x) => *x = data.first().map(|b| f64::from_bits(*b)).unwrap_or(f64::NAN),
        Value::Vector(vec) => {
            for (d, b) in vec.as_mut_slice().iter_mut().zip(data) {
                *d = f64::from_bits(*b);
            }
        }
        Value::Matrix(m) => {
            for (d, b) in m.as_mut_slice().iter_mut().zip(data) {
                *d = f64::from_bits(*b);
            }
        }
    }
}

impl Logger {
    fn run(mut self) -> Result<(), String> {
        let mut finish: Option<Option<RunStats>> = None;
        loop {
            while let Ok(c) = self.rx.try_recv() {
                match c {
                    Ctrl::Event { task, t_ns, text } => self.event(task, t_ns, text),
                    Ctrl::Finish(stats) => finish = Some(stats),
                }
            }
            let mut n = 0;
            while let Some(s) = self.shared.full.pop() {
                self.sample(&s);
                if let Some(t) = self.tasks.get(s.task) {
                    let _ = t.free.push(s);
                }
                n += 1;
                if n >= 1024 && finish.is_none() {
                    break;
                }
            }
            if let Some(stats) = finish.take() {
                if self.shared.full.is_empty() {
                    // Late events sent before `finish` are already in `rx`.
                    while let Ok(Ctrl::Event { task, t_ns, text }) = self.rx.try_recv() {
                        self.event(task, t_ns, text);
                    }
                    let r = self.close(stats);
                    self.shared.alive.store(false, Ordering::Release);
                    return r;
                }
                finish = Some(stats);
                continue;
            }
            if !self.sim && self.last_flush.elapsed() >= Duration::from_nanos(self.flush_period_ns) {
                self.flush();
            }
            if n == 0 {
                std::thread::sleep(Duration::from_micros(if self.sim { 50 } else { 500 }));
            }
        }
    }

    fn fail(&mut self, e: impl std::fmt::Display) {
        if self.error.is_none() {
            self.error = Some(e.to_string());
        }
        self.w = None;
    }

    fn flush(&mut self) {
        self.last_flush = Instant::now();
        if let Some(w) = self.w.as_mut()
            && let Err(e) = w.flush()
        {
            self.fail(e);
        }
    }

    fn write(&mut self, channel: u16, seq: u32, t: u64, data_from_buf: bool, data: &[u8]) {
        let Some(w) = self.w.as_mut() else { return };
        let header = MessageHeader { channel_id: channel, sequence: seq, log_time: t, publish_time: t };
        let r = if data_from_buf {
            w.write_to_known_channel(&header, &self.buf)
        } else {
            w.write_to_known_channel(&header, data)
        };
        if let Err(e) = r {
            self.fail(e);
        }
    }

    fn event(&mut self, task: String, t_ns: u64, text: String) {
        if self.sim {
            // Written at the end, in time order, so a sim log stays byte-identical.
            self.pending_events.push((t_ns, task, text));
        } else {
            self.write_event(t_ns, &task, &text);
        }
    }

    fn write_event(&mut self, t_ns: u64, task: &str, text: &str) {
        self.buf.clear();
        self.buf.extend_from_slice(b"{\"task\":");
        json::push_str(&mut self.buf, task);
        self.buf.extend_from_slice(b",\"text\":");
        json::push_str(&mut self.buf, text);
        self.buf.push(b'}');
        let seq = self.events_seq;
        self.events_seq = seq.wrapping_add(1);
        self.write(self.events_channel, seq, self.start_ns + t_ns, true, &[]);
    }

    fn sample(&mut self, s: &Sample) {
        if self.w.is_none() {
            return;
        }
        let t = self.start_ns + s.info.t_ns;
        if s.task >= self.tasks.len() {
            return;
        }
        let mut tasks = std::mem::take(&mut self.tasks);
        let task_ref = &mut tasks[s.task];
        for bi in 0..task_ref.blocks.len() {
            let b = &mut task_ref.blocks[bi];
            self.buf.clear();
            self.buf.push(b'{');
            let mut first = true;
            for (key, ty, off) in &b.ports {
                let end = (off + ty.scalar_count()).min(s.data.len());
                let data = s.data.get(*off..end).unwrap_or(&[]);
                // A scalar real that is not finite is left out (JSON has no NaN; json.rs).
                if *ty == SignalType::Real && !data.first().is_some_and(|b| f64::from_bits(*b).is_finite()) {
                    continue;
                }
                if !first {
                    self.buf.push(b',');
                }
                first = false;
                self.buf.extend_from_slice(key);
                push_value(&mut self.buf, *ty, data);
            }
            self.buf.push(b'}');
            let (cid, seq) = (b.channel, b.seq);
            b.seq = seq.wrapping_add(1);
            self.write(cid, seq, t, true, &[]);
            if b.scene.is_some() {
                let name = &task_ref.name;
                self.scene(name, task_ref.blocks.get_mut(bi), s, t);
            }
        }
        // Timing.
        self.buf.clear();
        self.buf.extend_from_slice(b"{\"tick\":");
        json::push_u64(&mut self.buf, s.info.tick);
        self.buf.extend_from_slice(b",\"t_ns\":");
        json::push_u64(&mut self.buf, s.info.t_ns);
        self.buf.extend_from_slice(b",\"lateness_ns\":");
        json::push_u64(&mut self.buf, s.info.lateness_ns);
        self.buf.extend_from_slice(b",\"exec_ns\":");
        json::push_u64(&mut self.buf, s.info.exec_ns);
        self.buf.extend_from_slice(b",\"overruns\":");
        json::push_u64(&mut self.buf, s.info.overruns);
        self.buf.extend_from_slice(b",\"dropped\":");
        json::push_u64(&mut self.buf, s.dropped);
        self.buf.push(b'}');
        let (cid, seq) = (task_ref.timing_channel, task_ref.timing_seq);
        task_ref.timing_seq = seq.wrapping_add(1);
        self.tasks = tasks;
        self.write(cid, seq, t, true, &[]);
        if self.sim && s.info.t_ns >= self.next_flush_t {
            while self.next_flush_t <= s.info.t_ns {
                self.next_flush_t += self.flush_period_ns;
            }
            self.flush();
        }
    }

    fn scene(&mut self, task: &str, block: Option<&mut BlockEnc>, s: &Sample, t: u64) {
        let Some(b) = block else { return };
        let Some(sc) = b.scene.as_mut() else { return };
        let due = sc.counter % sc.every == 0;
        sc.counter += 1;
        if !due {
            return;
        }
        for ((_, ty, off), v) in b.ports.iter().zip(sc.values.iter_mut()) {
            let end = (off + ty.scalar_count()).min(s.data.len());
            restore_value(v, s.data.get(*off..end).unwrap_or(&[]));
        }
        sc.items.clear();
        (sc.f)(&b.name, &sc.values, &mut sc.items);
        let Some(w) = self.w.as_mut() else { return };
        let mut err = None;
        // Frames: one FrameTransform message per frame.
        let mut msg = Vec::new();
        for item in &sc.items {
            if !foxglove::frame_transform(&mut msg, t, item) {
                continue;
            }
            let SceneItem::Frame { child, .. } = item else { continue };
            let cid = match sc.frames_channels.get(child) {
                Some(c) => *c,
                None => match w
                    .add_schema(
                        foxglove::FRAME_TRANSFORM_NAME,
                        "jsonschema",
                        foxglove::FRAME_TRANSFORM_SCHEMA.as_bytes(),
                    )
                    .and_then(|sid| {
                        w.add_channel(sid, &format!("/{task}/{}/tf/{child}", b.name), "json", &BTreeMap::new())
                    }) {
                    Ok(c) => *sc.frames_channels.entry(child.clone()).or_insert(c),
                    Err(e) => {
                        err = Some(e);
                        break;
                    }
                },
            };
            let h = MessageHeader { channel_id: cid, sequence: b.seq, log_time: t, publish_time: t };
            if let Err(e) = w.write_to_known_channel(&h, &msg) {
                err = Some(e);
                break;
            }
        }
        // Cylinders: when they change, and once a second of nominal time.
        let cylinders: Vec<SceneItem> =
            sc.items.iter().filter(|i| matches!(i, SceneItem::Cylinder { .. })).cloned().collect();
        let stale = sc.last_scene_t.is_none_or(|t0| t >= t0 + 1_000_000_000);
        if err.is_none() && !cylinders.is_empty() && (stale || cylinders != sc.last_cylinders) {
            if foxglove::scene_update(&mut msg, t, &cylinders) > 0 {
                let cid = match sc.scene_channel {
                    Some(c) => Ok(c),
                    None => w
                        .add_schema(foxglove::SCENE_UPDATE_NAME, "jsonschema", foxglove::SCENE_UPDATE_SCHEMA.as_bytes())
                        .and_then(|sid| {
                            w.add_channel(sid, &format!("/{task}/{}/scene", b.name), "json", &BTreeMap::new())
                        })
                        .inspect(|c| sc.scene_channel = Some(*c)),
                };
                match cid {
                    Ok(cid) => {
                        let h = MessageHeader { channel_id: cid, sequence: b.seq, log_time: t, publish_time: t };
                        if let Err(e) = w.write_to_known_channel(&h, &msg) {
                            err = Some(e);
                        }
                    }
                    Err(e) => err = Some(e),
                }
            }
            sc.last_scene_t = Some(t);
            sc.last_cylinders = cylinders;
        }
        if let Some(e) = err {
            self.fail(e);
        }
    }

    fn close(&mut self, stats: Option<RunStats>) -> Result<(), String> {
        let mut events = std::mem::take(&mut self.pending_events);
        events.sort();
        for (t, task, text) in events {
            self.write_event(t, &task, &text);
        }
        let dropped: BTreeMap<String, u64> =
            self.tasks.iter().map(|t| (t.name.clone(), t.dropped.load(Ordering::Relaxed))).collect();
        let mut meta = BTreeMap::new();
        let mut stats_v = match &stats {
            Some(s) => serde_json::to_value(s).unwrap_or(serde_json::Value::Null),
            None => serde_json::Value::Null,
        };
        if let Some(obj) = stats_v.as_object_mut() {
            if self.sim {
                obj.insert("wall_ns".into(), 0.into());
            }
            obj.insert("dropped".into(), serde_json::to_value(&dropped).unwrap_or_default());
        }
        meta.insert("complete".to_string(), stats.is_some().to_string());
        meta.insert("json".to_string(), stats_v.to_string());
        for (task, n) in &dropped {
            meta.insert(format!("dropped.{task}"), n.to_string());
        }
        if let Some(w) = self.w.as_mut() {
            let r = w
                .write_metadata(&Metadata { name: META_STATS.into(), metadata: meta })
                .and_then(|_| w.finish().map(|_| ()));
            if let Err(e) = r {
                self.fail(e);
            }
            if let Some(w) = self.w.take() {
                let mut inner = w.into_inner();
                if let Err(e) = std::io::Write::flush(&mut inner) {
                    self.fail(e);
                }
            }
        }
        let total: u64 = dropped.values().sum();
        match self.error.take() {
            Some(e) => Err(format!("writing the log failed: {e}")),
            None if total > 0 => Err(format!(
                "the logger fell behind and dropped {total} tick(s) ({}); the log is finished and records the drops",
                dropped
                    .iter()
                    .filter(|(_, n)| **n > 0)
                    .map(|(t, n)| format!("{t}: {n}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )),
            None => Ok(()),
        }
    }
}
