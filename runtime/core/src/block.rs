//! The block API: what a block declares ([`BlockSpec`], [`PortSpec`]), how it is built
//! ([`Block::init`] with an [`InitCtx`]) and how it runs ([`Block::step`] with an [`Io`]).
//!
//! A minimal block is a static spec (its ports and parameters), an `init` and a `step`; every
//! other lifecycle method does nothing by default:
//!
//! ```
//! use rexy_runtime::{Block, BlockSpec, InitCtx, InitError, Io, PortSpec, StepCtx};
//!
//! /// y = 2 u
//! struct Double;
//!
//! static SPEC: BlockSpec = BlockSpec {
//!     name: "DOUBLE",
//!     summary: "Doubles its input.",
//!     doc: "y = 2 u",
//!     inputs: &[PortSpec::real("u", "input")],
//!     outputs: &[PortSpec::real("y", "twice the input")],
//!     params: &[],
//! };
//!
//! impl Block for Double {
//!     fn spec() -> &'static BlockSpec { &SPEC }
//!     fn init(_ctx: &mut InitCtx<'_>) -> Result<Self, InitError> { Ok(Double) }
//!     fn step(&mut self, _ctx: &StepCtx, io: &mut Io<'_>) {
//!         let u = io.real(0);
//!         io.set_real(0, 2.0 * u);
//!     }
//! }
//! ```
//!
//! ## Real-time rules
//! `step` and `update` run on the task's real-time thread: they must not allocate, lock, do
//! I/O or panic. Size scratch buffers in `init` and reuse them. Report bad inputs through an
//! output (REXYGEN's `iE` convention), not by panicking; the executive contains a panic (the
//! block is stopped and the fault reported), but a panic is a bug.

use crate::param::{ParamDefault, ParamSpec, ParamValue};
use crate::signal::{SignalType, Value};
use nalgebra::DMatrix;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The kind of a port; vector and matrix sizes are fixed by the block's `init`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Bool,
    Int,
    Real,
    Vector,
    Matrix,
}

impl Kind {
    pub fn of(t: SignalType) -> Kind {
        match t {
            SignalType::Bool => Kind::Bool,
            SignalType::Int => Kind::Int,
            SignalType::Real => Kind::Real,
            SignalType::Vector(_) => Kind::Vector,
            SignalType::Matrix(..) => Kind::Matrix,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Kind::Bool => "bool",
            Kind::Int => "int",
            Kind::Real => "real",
            Kind::Vector => "vector",
            Kind::Matrix => "matrix",
        }
    }
}

/// What an input port carries when nothing is connected to it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PortDefault {
    /// Leaving it open is an error.
    Required,
    /// Zero, false, or a zero vector/matrix.
    Zero,
    Bool(bool),
    Int(i64),
    Real(f64),
}

impl PortDefault {
    /// The value an unconnected input of type `ty` carries.
    pub fn value(self, ty: SignalType) -> Value {
        match (ty, self) {
            (SignalType::Bool, PortDefault::Bool(b)) => Value::Bool(b),
            (SignalType::Int, PortDefault::Int(i)) => Value::Int(i),
            (SignalType::Real, PortDefault::Real(x)) => Value::Real(x),
            (SignalType::Real, PortDefault::Int(i)) => Value::Real(i as f64),
            (SignalType::Vector(n), PortDefault::Real(x)) => Value::Vector(nalgebra::DVector::from_element(n, x)),
            _ => ty.zero(),
        }
    }
}

/// A port declaration.
#[derive(Debug, Clone, Copy)]
pub struct PortSpec {
    pub name: &'static str,
    pub kind: Kind,
    pub unit: &'static str,
    pub doc: &'static str,
    /// Inputs only: the value of an unconnected input.
    pub default: PortDefault,
    /// Inputs only: false when the block's outputs in a tick do not depend on this input's
    /// value in the same tick (a delay). Such inputs do not order the block after their source,
    /// which is how feedback loops are broken (`LPBRK`, `DEL`).
    pub feedthrough: bool,
    /// For vectors and matrices, how the size is chosen (documentation: `"numOfJoints"`).
    pub size: &'static str,
}

impl PortSpec {
    pub const fn new(name: &'static str, kind: Kind, doc: &'static str) -> Self {
        Self { name, kind, unit: "", doc, default: PortDefault::Zero, feedthrough: true, size: "" }
    }
    pub const fn real(name: &'static str, doc: &'static str) -> Self {
        Self::new(name, Kind::Real, doc)
    }
    pub const fn boolean(name: &'static str, doc: &'static str) -> Self {
        Self::new(name, Kind::Bool, doc)
    }
    pub const fn int(name: &'static str, doc: &'static str) -> Self {
        Self::new(name, Kind::Int, doc)
    }
    pub const fn vector(name: &'static str, size: &'static str, doc: &'static str) -> Self {
        let mut s = Self::new(name, Kind::Vector, doc);
        s.size = size;
        s
    }
    pub const fn matrix(name: &'static str, size: &'static str, doc: &'static str) -> Self {
        let mut s = Self::new(name, Kind::Matrix, doc);
        s.size = size;
        s
    }
    pub const fn unit(mut self, unit: &'static str) -> Self {
        self.unit = unit;
        self
    }
    pub const fn required(mut self) -> Self {
        self.default = PortDefault::Required;
        self
    }
    pub const fn default(mut self, d: PortDefault) -> Self {
        self.default = d;
        self
    }
    pub const fn no_feedthrough(mut self) -> Self {
        self.feedthrough = false;
        self
    }
}

/// The static description of a block type: what `rexy blocks` prints and what the loader
/// validates a diagram against.
#[derive(Debug)]
pub struct BlockSpec {
    /// The type name used in diagrams (`INTEG`, `JOG`).
    pub name: &'static str,
    /// One line.
    pub summary: &'static str,
    /// Behaviour, equations, edge cases (Markdown).
    pub doc: &'static str,
    pub inputs: &'static [PortSpec],
    pub outputs: &'static [PortSpec],
    pub params: &'static [ParamSpec],
}

impl BlockSpec {
    pub fn input_index(&self, name: &str) -> Option<usize> {
        self.inputs.iter().position(|p| p.name == name)
    }
    pub fn output_index(&self, name: &str) -> Option<usize> {
        self.outputs.iter().position(|p| p.name == name)
    }
    pub fn param(&self, name: &str) -> Option<&ParamSpec> {
        self.params.iter().find(|p| p.name == name)
    }
}

/// Timing of the current tick, passed to every `step`.
#[derive(Debug, Clone, Copy)]
pub struct StepCtx {
    /// Index of the tick on the task's grid (0 for the first release).
    pub tick: u64,
    /// Nominal time of the tick in nanoseconds since the start of the run.
    pub t_ns: u64,
    /// The task's period in seconds (the block's sampling period `Ts`).
    pub period_s: f64,
}

/// A block type's construction failed.
#[derive(Debug, Clone, thiserror::Error)]
pub enum InitError {
    /// A parameter's value is unacceptable (the loader points at it in the diagram).
    #[error("parameter `{name}`: {msg}")]
    Param { name: String, msg: String },
    /// A file the block loads is missing or malformed. `line` 0 means the whole file.
    #[error("{}", fmt_file_error(path, *line, *col, msg))]
    File { path: PathBuf, line: usize, col: usize, msg: String },
    /// Anything else (the loader points at the block).
    #[error("{0}")]
    Other(String),
}

fn fmt_file_error(path: &Path, line: usize, col: usize, msg: &str) -> String {
    match (line, col) {
        (0, _) => format!("{}: {msg}", path.display()),
        (l, 0) => format!("{}:{l}: {msg}", path.display()),
        (l, c) => format!("{}:{l}:{c}: {msg}", path.display()),
    }
}

impl InitError {
    pub fn param(name: &str, msg: impl Into<String>) -> Self {
        InitError::Param { name: name.to_string(), msg: msg.into() }
    }
}

/// A file read by a block at init. Its contents go into the log so a run can be replayed
/// without the original files.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedFile {
    /// The path as written in the diagram (relative to the diagram's folder).
    pub name: String,
    /// The resolved path.
    pub path: PathBuf,
    pub contents: Vec<u8>,
}

/// Where block files come from: the file system, or the attachments of a log being replayed.
pub trait FileSource {
    fn read(&self, name: &str, resolved: &Path) -> std::io::Result<Vec<u8>>;
}

/// Reads files from disk.
pub struct DiskFiles;

impl FileSource for DiskFiles {
    fn read(&self, _name: &str, resolved: &Path) -> std::io::Result<Vec<u8>> {
        std::fs::read(resolved)
    }
}

/// What a block's `init` sees: its validated parameters, its task's period, file access, and
/// the sizes it must give its vector and matrix ports.
pub struct InitCtx<'a> {
    pub block_name: &'a str,
    pub spec: &'static BlockSpec,
    /// The task's period in seconds.
    pub period_s: f64,
    params: &'a BTreeMap<String, ParamValue>,
    base_dir: &'a Path,
    files: &'a dyn FileSource,
    loaded: Vec<LoadedFile>,
    pub(crate) input_types: Vec<Option<SignalType>>,
    pub(crate) output_types: Vec<Option<SignalType>>,
    /// Per input: is a link connected to it? `None` when unknown (a block built by hand, where
    /// every input can be set).
    connected: Option<Vec<bool>>,
}

impl<'a> InitCtx<'a> {
    /// Builds a context; the loader does this, and so can tests of a single block.
    pub fn new(
        block_name: &'a str,
        spec: &'static BlockSpec,
        period_s: f64,
        params: &'a BTreeMap<String, ParamValue>,
        base_dir: &'a Path,
        files: &'a dyn FileSource,
    ) -> Self {
        let scalar = |p: &PortSpec| match p.kind {
            Kind::Bool => Some(SignalType::Bool),
            Kind::Int => Some(SignalType::Int),
            Kind::Real => Some(SignalType::Real),
            Kind::Vector | Kind::Matrix => None,
        };
        Self {
            block_name,
            spec,
            period_s,
            params,
            base_dir,
            files,
            loaded: Vec::new(),
            input_types: spec.inputs.iter().map(scalar).collect(),
            output_types: spec.outputs.iter().map(scalar).collect(),
            connected: None,
        }
    }

    /// Tells `init` which inputs the diagram connects (the loader calls this).
    pub fn with_connected(mut self, connected: Vec<bool>) -> Self {
        self.connected = Some(connected);
        self
    }

    /// Is input `port` connected by a link? True where the loader did not say (a block built
    /// by hand, as in tests, can have every input set), and for an unknown port name.
    pub fn is_connected(&self, port: &str) -> bool {
        match (&self.connected, self.spec.input_index(port)) {
            (Some(c), Some(i)) => c.get(i).copied().unwrap_or(true),
            _ => true,
        }
    }

    /// The validated value of a parameter (its default filled in), if it has one.
    pub fn param(&self, name: &str) -> Option<&ParamValue> {
        self.params.get(name)
    }
    /// A real parameter (integers are accepted and converted); NaN if absent.
    pub fn real(&self, name: &str) -> f64 {
        match self.params.get(name) {
            Some(ParamValue::Real(x)) => *x,
            Some(ParamValue::Int(i)) => *i as f64,
            _ => f64::NAN,
        }
    }
    pub fn int(&self, name: &str) -> i64 {
        match self.params.get(name) {
            Some(ParamValue::Int(i)) => *i,
            _ => 0,
        }
    }
    pub fn boolean(&self, name: &str) -> bool {
        matches!(self.params.get(name), Some(ParamValue::Bool(true)))
    }
    pub fn string(&self, name: &str) -> &str {
        match self.params.get(name) {
            Some(ParamValue::Str(s)) => s,
            _ => "",
        }
    }
    pub fn real_vec(&self, name: &str) -> &[f64] {
        match self.params.get(name) {
            Some(ParamValue::RealVec(v)) => v,
            _ => &[],
        }
    }
    pub fn real_matrix(&self, name: &str) -> &[Vec<f64>] {
        match self.params.get(name) {
            Some(ParamValue::RealMatrix(m)) => m,
            _ => &[],
        }
    }

    /// Reads the file named by a `File` parameter (relative to the diagram's folder) and
    /// records it for the log. `Ok(None)` when the parameter is optional and not given.
    pub fn read_file(&mut self, param: &str) -> Result<Option<LoadedFile>, InitError> {
        let name = match self.params.get(param) {
            Some(ParamValue::Str(s)) if !s.is_empty() => s.clone(),
            _ => return Ok(None),
        };
        let resolved = self.base_dir.join(&name);
        let contents = self.files.read(&name, &resolved).map_err(|e| InitError::File {
            path: resolved.clone(),
            line: 0,
            col: 0,
            msg: format!("cannot read the file named by parameter `{param}`: {e}"),
        })?;
        let file = LoadedFile { name, path: resolved, contents };
        self.loaded.push(file.clone());
        Ok(Some(file))
    }

    /// Sets the type (with its size) of a vector or matrix input.
    pub fn set_input_type(&mut self, port: &str, ty: SignalType) {
        if let Some(i) = self.spec.input_index(port) {
            self.input_types[i] = Some(ty);
        }
    }
    /// Sets the type (with its size) of a vector or matrix output.
    pub fn set_output_type(&mut self, port: &str, ty: SignalType) {
        if let Some(i) = self.spec.output_index(port) {
            self.output_types[i] = Some(ty);
        }
    }

    /// The files read so far.
    pub fn loaded_files(&self) -> &[LoadedFile] {
        &self.loaded
    }
    pub(crate) fn take_loaded(&mut self) -> Vec<LoadedFile> {
        std::mem::take(&mut self.loaded)
    }
    /// The concrete port types, once `init` has run: `Err(port)` names a vector or matrix port
    /// the block left unsized.
    pub fn port_types(&self) -> Result<(Vec<SignalType>, Vec<SignalType>), &'static str> {
        let collect = |types: &[Option<SignalType>], specs: &'static [PortSpec]| {
            types.iter().zip(specs).map(|(t, s)| t.ok_or(s.name)).collect::<Result<Vec<_>, _>>()
        };
        Ok((collect(&self.input_types, self.spec.inputs)?, collect(&self.output_types, self.spec.outputs)?))
    }
}

/// Fills in parameter defaults from a spec; used by tests that build a block by hand.
pub fn params_with_defaults(spec: &BlockSpec, given: &[(&str, ParamValue)]) -> BTreeMap<String, ParamValue> {
    let mut out: BTreeMap<String, ParamValue> = spec
        .params
        .iter()
        .filter_map(|p| ParamValue::from_default(p.default).map(|v| (p.name.to_string(), v)))
        .collect();
    for (k, v) in given {
        out.insert((*k).to_string(), v.clone());
    }
    out
}

/// A block's view of the signals during a tick: its inputs (read-only, wherever they come
/// from) and its own outputs (read-write). Port indices follow the order of the spec.
///
/// Accessors never panic: a wrong index or kind reads NaN / false / 0 / empty and writes
/// nothing. The loader guarantees kinds and sizes match the spec.
pub struct Io<'a> {
    before: &'a [Value],
    outputs: &'a mut [Value],
    after: &'a [Value],
    inputs: &'a [usize],
}

static MISSING: Value = Value::Real(f64::NAN);

impl<'a> Io<'a> {
    /// `signals` split around the block's outputs `[start, end)`; `inputs` are indices into
    /// the whole signal table (never inside `[start, end)`).
    pub fn new(signals: &'a mut [Value], start: usize, end: usize, inputs: &'a [usize]) -> Self {
        let (before, rest) = signals.split_at_mut(start);
        let (outputs, after) = rest.split_at_mut(end - start);
        Io { before, outputs, after, inputs }
    }

    /// Input `port`'s value.
    pub fn input(&self, port: usize) -> &Value {
        let Some(&g) = self.inputs.get(port) else { return &MISSING };
        let start = self.before.len();
        let end = start + self.outputs.len();
        if g < start {
            &self.before[g]
        } else if g >= end {
            self.after.get(g - end).unwrap_or(&MISSING)
        } else {
            &MISSING
        }
    }
    pub fn real(&self, port: usize) -> f64 {
        self.input(port).as_real()
    }
    pub fn boolean(&self, port: usize) -> bool {
        self.input(port).as_bool()
    }
    pub fn int(&self, port: usize) -> i64 {
        self.input(port).as_int()
    }
    /// A vector (or matrix, column-major) input's elements.
    pub fn vector(&self, port: usize) -> &[f64] {
        self.input(port).as_slice()
    }
    pub fn matrix(&self, port: usize) -> Option<&DMatrix<f64>> {
        match self.input(port) {
            Value::Matrix(m) => Some(m),
            _ => None,
        }
    }

    /// Output `port`'s current value (what the block wrote last tick, until it writes again).
    pub fn output(&self, port: usize) -> &Value {
        self.outputs.get(port).unwrap_or(&MISSING)
    }
    pub fn output_mut(&mut self, port: usize) -> Option<&mut Value> {
        self.outputs.get_mut(port)
    }
    pub fn set_real(&mut self, port: usize, x: f64) {
        if let Some(Value::Real(y)) = self.outputs.get_mut(port) {
            *y = x;
        }
    }
    pub fn set_bool(&mut self, port: usize, b: bool) {
        if let Some(Value::Bool(y)) = self.outputs.get_mut(port) {
            *y = b;
        }
    }
    pub fn set_int(&mut self, port: usize, i: i64) {
        if let Some(Value::Int(y)) = self.outputs.get_mut(port) {
            *y = i;
        }
    }
    /// A vector (or matrix, column-major) output's elements, to write in place.
    pub fn vector_mut(&mut self, port: usize) -> &mut [f64] {
        match self.outputs.get_mut(port) {
            Some(Value::Vector(v)) => v.as_mut_slice(),
            Some(Value::Matrix(m)) => m.as_mut_slice(),
            Some(Value::Real(x)) => std::slice::from_mut(x),
            _ => &mut [],
        }
    }
    /// Copies `src` into a vector output (as many elements as both have).
    pub fn set_vector(&mut self, port: usize, src: &[f64]) {
        let dst = self.vector_mut(port);
        let n = dst.len().min(src.len());
        dst[..n].copy_from_slice(&src[..n]);
    }
    pub fn matrix_mut(&mut self, port: usize) -> Option<&mut DMatrix<f64>> {
        match self.outputs.get_mut(port) {
            Some(Value::Matrix(m)) => Some(m),
            _ => None,
        }
    }
}

/// A block: built once at load by [`Block::init`], then stepped every tick of its task.
pub trait Block: Send + 'static {
    /// The block type's static description.
    fn spec() -> &'static BlockSpec
    where
        Self: Sized;

    /// Builds the block from its validated parameters: read files, size vector and matrix
    /// ports ([`InitCtx::set_input_type`]), allocate every buffer `step` will need.
    fn init(ctx: &mut InitCtx<'_>) -> Result<Self, InitError>
    where
        Self: Sized;

    /// Computes the outputs of this tick from the inputs and the block's state.
    fn step(&mut self, ctx: &StepCtx, io: &mut Io<'_>);

    /// Called after every block of the task has stepped, with this tick's inputs: where delay
    /// blocks latch the input their next `step` will output. Does nothing by default.
    fn update(&mut self, _ctx: &StepCtx, _io: &Io<'_>) {}

    /// Returns to the state right after `init`. Called before the first tick of every run.
    fn reset(&mut self) {}

    /// Called once when the run ends, however it ends (duration reached, SIGINT, fault).
    fn exit(&mut self) {}
}

/// Default parameter checks shared by spec users (`rexy blocks`, docs).
pub fn default_text(d: ParamDefault) -> String {
    match d {
        ParamDefault::Required => "required".into(),
        ParamDefault::Optional => "optional".into(),
        d => ParamValue::from_default(d).map(|v| v.to_toml_text()).unwrap_or_default(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    static SPEC: BlockSpec = BlockSpec {
        name: "T",
        summary: "",
        doc: "",
        inputs: &[PortSpec::real("a", ""), PortSpec::real("b", "")],
        outputs: &[],
        params: &[],
    };

    #[test]
    fn is_connected_says_what_the_loader_said_and_true_when_unknown() {
        let params = BTreeMap::new();
        let ctx = InitCtx::new("t", &SPEC, 0.001, &params, Path::new("."), &DiskFiles);
        assert!(ctx.is_connected("a") && ctx.is_connected("b"), "unknown: every input may be set");
        let ctx = ctx.with_connected(vec![true, false]);
        assert!(ctx.is_connected("a") && !ctx.is_connected("b"));
        assert!(ctx.is_connected("nope"));
    }
}
