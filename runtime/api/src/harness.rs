//! The plugin test harness: builds one [`PluginBlock`] from parameters, sets its inputs, steps
//! it and reads its outputs, calling it **through the plugin ABI** exactly as rexy does
//! (the same descriptors, the same `extern "C"` functions, panics contained the same way), so
//! that a plugin crate's unit tests need nothing but this crate.
//!
//! ```
//! # use rexy_api::{BlockSpec, InitAccess, InitError, ParamDefault, ParamKind, ParamSpec, PluginBlock, PortAccess, PortSpec, StepCtx, ports};
//! # struct Gain(f64);
//! # ports! {
//! #     inputs INPUTS { U: Real = PortSpec::real("u", "") }
//! #     outputs OUTPUTS { Y: Real = PortSpec::real("y", "") }
//! # }
//! # static SPEC: BlockSpec = BlockSpec { name: "G", summary: "", doc: "", inputs: INPUTS, outputs: OUTPUTS,
//! #     params: &[ParamSpec::new("gain", ParamKind::Real, ParamDefault::Real(1.0), "")] };
//! # impl PluginBlock for Gain {
//! #     fn spec() -> &'static BlockSpec { &SPEC }
//! #     fn init(ctx: &mut impl InitAccess) -> Result<Self, InitError> { Ok(Gain(ctx.real("gain"))) }
//! #     fn step(&mut self, _: &StepCtx, io: &mut impl PortAccess) { let u = io.get(U); io.set(Y, self.0 * u) }
//! # }
//! use rexy_api::harness::Harness;
//!
//! let mut h = Harness::<Gain>::builder().param("gain", 2.5).build().unwrap();
//! h.set_input(U, 2.0);
//! h.step().unwrap(); // Err(message) if the block panicked
//! assert_eq!(h.output(Y), 5.0);
//! // Parameters are validated as the diagram loader does.
//! assert!(Harness::<Gain>::builder().param("gian", 2.5).build().is_err());
//! ```

use crate::abi::guest::block_type;
use crate::abi::*;
use crate::access::PortAccess;
use crate::access::{Readable, Writable};
use crate::context::{InitError, LoadedFile, StepCtx};
use crate::param::{ParamDefault, ParamKind, ParamSpec, ParamValue};
use crate::plugin::PluginBlock;
use crate::port::{In, Out};
use crate::signal::SignalType;
use crate::spec::{BlockSpec, Kind, PortDefault, PortSpec};
use std::collections::BTreeMap;
use std::ffi::c_void;
use std::marker::PhantomData;
use std::path::PathBuf;

/// One port's value in the harness.
#[derive(Debug, Clone, PartialEq)]
enum Slot {
    Bool(bool),
    Int(i64),
    Real(f64),
    /// A vector's or a matrix's elements (column-major).
    Elems(Vec<f64>),
}

impl Slot {
    fn zero(t: SignalType) -> Slot {
        match t {
            SignalType::Bool => Slot::Bool(false),
            SignalType::Int => Slot::Int(0),
            SignalType::Real => Slot::Real(0.0),
            t => Slot::Elems(vec![0.0; t.scalar_count()]),
        }
    }
    fn unconnected(p: &PortSpec, t: SignalType) -> Slot {
        match (Slot::zero(t), p.default) {
            (Slot::Bool(_), PortDefault::Bool(b)) => Slot::Bool(b),
            (Slot::Int(_), PortDefault::Int(i)) => Slot::Int(i),
            (Slot::Real(_), PortDefault::Real(x)) => Slot::Real(x),
            (Slot::Real(_), PortDefault::Int(i)) => Slot::Real(i as f64),
            (Slot::Elems(v), PortDefault::Real(x)) => Slot::Elems(vec![x; v.len()]),
            (s, _) => s,
        }
    }
}

/// A slice of slots read and written as ports: the harness setting inputs and reading outputs
/// through the block's own handles.
impl PortAccess for [Slot] {
    fn input_real(&self, index: usize) -> f64 {
        match self.get(index) {
            Some(Slot::Real(x)) => *x,
            Some(Slot::Int(i)) => *i as f64,
            Some(Slot::Bool(b)) => f64::from(u8::from(*b)),
            _ => f64::NAN,
        }
    }
    fn input_bool(&self, index: usize) -> bool {
        match self.get(index) {
            Some(Slot::Bool(b)) => *b,
            Some(Slot::Int(i)) => *i != 0,
            Some(Slot::Real(x)) => *x != 0.0,
            _ => false,
        }
    }
    fn input_int(&self, index: usize) -> i64 {
        match self.get(index) {
            Some(Slot::Int(i)) => *i,
            Some(Slot::Real(x)) => *x as i64,
            Some(Slot::Bool(b)) => i64::from(*b),
            _ => 0,
        }
    }
    fn input_slice(&self, index: usize) -> &[f64] {
        match self.get(index) {
            Some(Slot::Elems(v)) => v,
            Some(Slot::Real(x)) => std::slice::from_ref(x),
            _ => &[],
        }
    }
    fn set_real(&mut self, index: usize, x: f64) {
        if let Some(Slot::Real(y)) = self.get_mut(index) {
            *y = x;
        }
    }
    fn set_bool(&mut self, index: usize, b: bool) {
        if let Some(Slot::Bool(y)) = self.get_mut(index) {
            *y = b;
        }
    }
    fn set_int(&mut self, index: usize, i: i64) {
        if let Some(Slot::Int(y)) = self.get_mut(index) {
            *y = i;
        }
    }
    fn output_slice(&mut self, index: usize) -> &mut [f64] {
        match self.get_mut(index) {
            Some(Slot::Elems(v)) => v,
            Some(Slot::Real(x)) => std::slice::from_mut(x),
            _ => &mut [],
        }
    }
}

/// The block's ports during a call: reads `read` (its inputs), writes `write` (its outputs).
struct SlotView<'a> {
    read: &'a [Slot],
    write: &'a mut [Slot],
}

impl PortAccess for SlotView<'_> {
    fn input_real(&self, index: usize) -> f64 {
        self.read.input_real(index)
    }
    fn input_bool(&self, index: usize) -> bool {
        self.read.input_bool(index)
    }
    fn input_int(&self, index: usize) -> i64 {
        self.read.input_int(index)
    }
    fn input_slice(&self, index: usize) -> &[f64] {
        self.read.input_slice(index)
    }
    fn set_real(&mut self, index: usize, x: f64) {
        self.write.set_real(index, x)
    }
    fn set_bool(&mut self, index: usize, b: bool) {
        self.write.set_bool(index, b)
    }
    fn set_int(&mut self, index: usize, i: i64) {
        self.write.set_int(index, i)
    }
    fn output_slice(&mut self, index: usize) -> &mut [f64] {
        self.write.output_slice(index)
    }
}

unsafe fn view<'a>(ctx: *mut c_void) -> &'a mut SlotView<'a> {
    unsafe { &mut *(ctx as *mut SlotView<'a>) }
}
unsafe extern "C" fn h_input_real(ctx: *mut c_void, i: usize) -> f64 {
    unsafe { view(ctx) }.input_real(i)
}
unsafe extern "C" fn h_input_bool(ctx: *mut c_void, i: usize) -> bool {
    unsafe { view(ctx) }.input_bool(i)
}
unsafe extern "C" fn h_input_int(ctx: *mut c_void, i: usize) -> i64 {
    unsafe { view(ctx) }.input_int(i)
}
unsafe extern "C" fn h_input_slice(ctx: *mut c_void, i: usize, len: *mut usize) -> *const f64 {
    let s = unsafe { view(ctx) }.input_slice(i);
    unsafe { *len = s.len() };
    s.as_ptr()
}
unsafe extern "C" fn h_set_real(ctx: *mut c_void, i: usize, x: f64) {
    unsafe { view(ctx) }.set_real(i, x)
}
unsafe extern "C" fn h_set_bool(ctx: *mut c_void, i: usize, b: bool) {
    unsafe { view(ctx) }.set_bool(i, b)
}
unsafe extern "C" fn h_set_int(ctx: *mut c_void, i: usize, v: i64) {
    unsafe { view(ctx) }.set_int(i, v)
}
unsafe extern "C" fn h_output_slice(ctx: *mut c_void, i: usize, len: *mut usize) -> *mut f64 {
    let s = unsafe { view(ctx) }.output_slice(i);
    unsafe { *len = s.len() };
    s.as_mut_ptr()
}

static PORTS_VT: PortsVTable = PortsVTable {
    input_real: h_input_real,
    input_bool: h_input_bool,
    input_int: h_input_int,
    input_slice: h_input_slice,
    set_real: h_set_real,
    set_bool: h_set_bool,
    set_int: h_set_int,
    output_slice: h_output_slice,
};

/// Checks a parameter value against its spec as the diagram loader does (kind, bounds).
fn check_param(ps: &ParamSpec, v: ParamValue) -> Result<ParamValue, String> {
    let bounds = |x: f64| -> Result<(), String> {
        if !x.is_finite() {
            return Err("must be a finite number".into());
        }
        if ps.min.is_some_and(|lo| x < lo) || ps.max.is_some_and(|hi| x > hi) {
            return Err(format!("{x} is outside [{:?}, {:?}]", ps.min, ps.max));
        }
        Ok(())
    };
    let wrong = |v: &ParamValue| Err(format!("expected {}, found {}", ps.kind, v.to_toml_text()));
    Ok(match (ps.kind, v) {
        (ParamKind::Bool, v @ ParamValue::Bool(_)) => v,
        (ParamKind::Int, ParamValue::Int(i)) => {
            bounds(i as f64)?;
            ParamValue::Int(i)
        }
        (ParamKind::Real, ParamValue::Real(x)) => {
            bounds(x)?;
            ParamValue::Real(x)
        }
        (ParamKind::Real, ParamValue::Int(i)) => {
            bounds(i as f64)?;
            ParamValue::Real(i as f64)
        }
        (ParamKind::Str | ParamKind::File, v @ ParamValue::Str(_)) => v,
        (ParamKind::Choice(c), ParamValue::Str(s)) if c.contains(&s.as_str()) => ParamValue::Str(s),
        (ParamKind::RealVec, ParamValue::RealVec(v)) => {
            v.iter().try_for_each(|x| bounds(*x))?;
            ParamValue::RealVec(v)
        }
        (ParamKind::RealMatrix, ParamValue::RealMatrix(m)) => {
            if m.iter().any(|r| r.len() != m[0].len()) {
                return Err("rows of different lengths".into());
            }
            m.iter().flatten().try_for_each(|x| bounds(*x))?;
            ParamValue::RealMatrix(m)
        }
        (_, v) => return wrong(&v),
    })
}

/// How a [`Harness`] is built: parameters, period, where files come from.
pub struct Builder<B> {
    params: Vec<(String, ParamValue)>,
    period_s: f64,
    name: String,
    dir: PathBuf,
    files: BTreeMap<String, Vec<u8>>,
    block: PhantomData<fn() -> B>,
}

/// What the harness's host keeps during `init`.
struct InitState {
    spec: &'static BlockSpec,
    dir: PathBuf,
    files: BTreeMap<String, Vec<u8>>,
    params: BTreeMap<String, ParamValue>,
    loaded: Vec<LoadedFile>,
    last_path: String,
    last_error: Option<(InitError, String)>,
    input_types: Vec<Option<SignalType>>,
    output_types: Vec<Option<SignalType>>,
    failure: Option<InitError>,
}

unsafe extern "C" fn h_read_file(ctx: *mut c_void, param: Str, out: *mut FileResult) {
    let st = unsafe { &mut *(ctx as *mut InitState) };
    let out = unsafe { &mut *out };
    let param = unsafe { param.as_str() }.unwrap_or("");
    let name = match st.params.get(param) {
        Some(ParamValue::Str(s)) if !s.is_empty() => s.clone(),
        _ => {
            out.status = 1;
            return;
        }
    };
    let path = st.dir.join(&name);
    let contents = match st.files.get(&name) {
        Some(c) => Ok(c.clone()),
        None => std::fs::read(&path),
    };
    match contents {
        Ok(contents) => {
            st.loaded.push(LoadedFile { name, path: path.clone(), contents });
            st.last_path = path.display().to_string();
            let f = st.loaded.last().expect("just pushed");
            out.status = 0;
            out.name = Str::of(&f.name);
            out.path = Str::of(&st.last_path);
            out.data = Str::bytes(&f.contents);
        }
        Err(e) => {
            let e = InitError::File {
                path,
                line: 0,
                col: 0,
                msg: format!("cannot read the file named by parameter `{param}`: {e}"),
            };
            let path = error_path(&e);
            let (e, path) = st.last_error.insert((e, path));
            out.status = 2;
            out.error = error_desc(e, path);
        }
    }
}

unsafe extern "C" fn h_set_type(ctx: *mut c_void, output: bool, index: usize, ty: TypeDesc) -> bool {
    let st = unsafe { &mut *(ctx as *mut InitState) };
    let (types, specs) =
        if output { (&mut st.output_types, st.spec.outputs) } else { (&mut st.input_types, st.spec.inputs) };
    match (type_of(ty), types.get_mut(index), specs.get(index)) {
        (Some(t), Some(slot), Some(p)) if t.fits(p.kind) => {
            *slot = Some(t);
            true
        }
        _ => false,
    }
}

unsafe extern "C" fn h_fail(ctx: *mut c_void, e: *const ErrorDesc) {
    let st = unsafe { &mut *(ctx as *mut InitState) };
    st.failure = Some(unsafe { error_of(&*e) });
}

impl<B: PluginBlock> Builder<B> {
    /// Sets a parameter (`2.0`, `3_i64`, `true`, `"text"`, `vec![1.0, 2.0]`, ...).
    pub fn param(mut self, name: &str, value: impl Into<ParamValue>) -> Self {
        self.params.push((name.to_string(), value.into()));
        self
    }
    /// The task's period (default 1 ms).
    pub fn period(mut self, period_s: f64) -> Self {
        self.period_s = period_s;
        self
    }
    /// The block's name (default `block`).
    pub fn name(mut self, name: &str) -> Self {
        self.name = name.to_string();
        self
    }
    /// The folder `File` parameters are relative to (default: the current directory, the crate's
    /// root under `cargo test`).
    pub fn dir(mut self, dir: impl Into<PathBuf>) -> Self {
        self.dir = dir.into();
        self
    }
    /// Serves `contents` as the file named `name` (as a `File` parameter gives it), instead of
    /// reading it from disk.
    pub fn file(mut self, name: &str, contents: impl Into<Vec<u8>>) -> Self {
        self.files.insert(name.to_string(), contents.into());
        self
    }

    /// Validates the parameters, runs `init` through the ABI, sizes the ports, and `reset`s.
    pub fn build(self) -> Result<Harness<B>, InitError> {
        let spec = B::spec();
        let mut params = BTreeMap::new();
        for (name, v) in self.params {
            let Some(ps) = spec.param(&name) else {
                return Err(InitError::param(&name, format!("block type `{}` has no such parameter", spec.name)));
            };
            params.insert(name.clone(), check_param(ps, v).map_err(|m| InitError::param(&name, m))?);
        }
        for ps in spec.params {
            if !params.contains_key(ps.name) {
                match ParamValue::from_default(ps.default) {
                    Some(v) => {
                        params.insert(ps.name.to_string(), v);
                    }
                    None if ps.default == ParamDefault::Required => {
                        return Err(InitError::param(ps.name, "required, not given"));
                    }
                    None => {}
                }
            }
        }
        let scalar = |p: &PortSpec| match p.kind {
            Kind::Bool => Some(SignalType::Bool),
            Kind::Int => Some(SignalType::Int),
            Kind::Real => Some(SignalType::Real),
            Kind::Vector | Kind::Matrix => None,
        };
        let mut st = InitState {
            spec,
            dir: self.dir,
            files: self.files,
            params,
            loaded: Vec::new(),
            last_path: String::new(),
            last_error: None,
            input_types: spec.inputs.iter().map(scalar).collect(),
            output_types: spec.outputs.iter().map(scalar).collect(),
            failure: None,
        };
        let params = st.params.clone();
        let (_flat, entries) = param_entries(&params);
        let ty = block_type::<B>();
        let host = InitHost {
            ctx: &mut st as *mut InitState as *mut c_void,
            block_name: Str::of(&self.name),
            period_s: self.period_s,
            params: entries.as_ptr(),
            n_params: entries.len(),
            read_file: h_read_file,
            set_type: h_set_type,
            fail: h_fail,
        };
        let inst = unsafe { (ty.init)(&host) };
        drop(entries);
        if inst.is_null() {
            return Err(st.failure.take().unwrap_or_else(|| InitError::Other("init failed without a reason".into())));
        }
        let mut h = Harness {
            ty,
            inst,
            inputs: Vec::new(),
            outputs: Vec::new(),
            input_types: Vec::new(),
            output_types: Vec::new(),
            ctx: StepCtx { tick: 0, t_ns: 0, period_s: self.period_s },
            files: std::mem::take(&mut st.loaded),
            block: PhantomData,
        };
        let sized = |types: &[Option<SignalType>], specs: &[PortSpec]| {
            types.iter().zip(specs).map(|(t, p)| t.ok_or(p.name)).collect::<Result<Vec<_>, _>>()
        };
        let unsized_port = |p| InitError::Other(format!("init did not size port `{p}`"));
        h.input_types = sized(&st.input_types, spec.inputs).map_err(unsized_port)?;
        h.output_types = sized(&st.output_types, spec.outputs).map_err(unsized_port)?;
        h.inputs = h.input_types.iter().zip(spec.inputs).map(|(t, p)| Slot::unconnected(p, *t)).collect();
        h.outputs = h.output_types.iter().map(|t| Slot::zero(*t)).collect();
        h.reset().map_err(InitError::Other)?;
        Ok(h)
    }
}

/// One plugin block, built through the ABI, with its own inputs and outputs.
pub struct Harness<B> {
    ty: BlockType,
    inst: *mut c_void,
    inputs: Vec<Slot>,
    outputs: Vec<Slot>,
    /// The port types after `init`.
    pub input_types: Vec<SignalType>,
    pub output_types: Vec<SignalType>,
    /// The next step's timing: `step` advances it by one period.
    pub ctx: StepCtx,
    /// The files the block read at init.
    pub files: Vec<LoadedFile>,
    block: PhantomData<fn() -> B>,
}

impl<B: PluginBlock> Harness<B> {
    /// A builder: parameters default to the spec's defaults, period 1 ms.
    pub fn builder() -> Builder<B> {
        Builder {
            params: Vec::new(),
            period_s: 0.001,
            name: "block".into(),
            dir: PathBuf::from("."),
            files: BTreeMap::new(),
            block: PhantomData,
        }
    }

    /// Builds with `params`, period 1 ms.
    pub fn build(params: &[(&str, ParamValue)]) -> Result<Self, InitError> {
        params.iter().fold(Self::builder(), |b, (k, v)| b.param(k, v.clone())).build()
    }

    fn call(&mut self, f: impl FnOnce(&BlockType, *mut c_void, &StepCtx, &PortsHost) -> Status) -> Result<(), String> {
        let mut view = SlotView { read: &self.inputs, write: &mut self.outputs };
        let host = PortsHost { ctx: &mut view as *mut SlotView as *mut c_void, vt: &PORTS_VT };
        let status = f(&self.ty, self.inst, &self.ctx, &host);
        self.status(status)
    }

    fn status(&self, status: Status) -> Result<(), String> {
        if status == STATUS_OK {
            return Ok(());
        }
        let msg = unsafe { (self.ty.fault_message)(self.inst).as_str() }.unwrap_or("").to_string();
        Err(msg)
    }

    /// One tick: `step`, then `update`, then the timing advances. `Err(message)` if the block
    /// panicked (now or before: a faulted block stays stopped).
    pub fn step(&mut self) -> Result<(), String> {
        self.call(|ty, inst, ctx, host| unsafe { (ty.step)(inst, ctx, host) })?;
        let mut view = SlotView { read: &self.inputs, write: &mut [] };
        let host = PortsHost { ctx: &mut view as *mut SlotView as *mut c_void, vt: &PORTS_VT };
        let status = unsafe { (self.ty.update)(self.inst, &self.ctx, &host) };
        self.status(status)?;
        self.ctx.tick += 1;
        self.ctx.t_ns += (self.ctx.period_s * 1e9).round() as u64;
        Ok(())
    }

    /// `reset` (the timing goes back to tick 0).
    pub fn reset(&mut self) -> Result<(), String> {
        self.ctx.tick = 0;
        self.ctx.t_ns = 0;
        let status = unsafe { (self.ty.reset)(self.inst) };
        self.status(status)
    }

    /// `exit`.
    pub fn exit(&mut self) -> Result<(), String> {
        let status = unsafe { (self.ty.exit)(self.inst) };
        self.status(status)
    }

    /// Sets an input through the block's handle (the value stays until set again).
    pub fn set_input<T: Writable>(&mut self, port: In<T>, v: T::Src<'_>) {
        T::write(&mut self.inputs[..], port.index(), v);
    }

    /// Reads an output through the block's handle.
    pub fn output<T: Readable>(&self, port: Out<T>) -> T::Value<'_> {
        T::read(&self.outputs[..], port.index())
    }
}

impl<B> Drop for Harness<B> {
    fn drop(&mut self) {
        unsafe { (self.ty.drop)(self.inst) };
    }
}
