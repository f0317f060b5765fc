//! A block of a loaded plugin as a [`Block`]: [`LoadedBlock`] holds the plugin's instance and
//! calls it through the ABI, with the host's function tables over the runtime's `Io` (during
//! `step` and `update`) and `InitCtx` (during `init`).
//!
//! A panic inside the plugin never reaches the host: the plugin catches it and answers
//! `STATUS_FAULT`; the block then reports the fault through [`Io::report_fault`] (the task
//! stops it and logs the fault with the plugin's panic message, [`Block::fault`]) and every
//! later call returns at once. Nothing here allocates during `step` and `update`.

use crate::block::{Block, BlockSpec, InitCtx, InitError, Io, LoadedFile, StepCtx};
use rexy_api::abi::{
    self, BlockType, ErrorDesc, FileResult, InitHost, PortsHost, PortsVTable, STATUS_OK, Str, TypeDesc,
};
use rexy_api::{InitAccess, PortAccess};
use std::ffi::c_void;

/// One instance of a plugin's block type.
pub struct LoadedBlock {
    ty: &'static BlockType,
    inst: *mut c_void,
    /// The instance reported a fault: it is never called again (but `drop`).
    stopped: bool,
}

// The instance is a `PluginBlock`, which is `Send`; the plugin's functions take no lock and
// keep no thread-local state of the host's.
unsafe impl Send for LoadedBlock {}

/// What [`Block::spec`] answers for the type (a loaded block's spec is its registry entry's).
static LOADED_SPEC: BlockSpec = BlockSpec {
    name: "(plugin)",
    summary: "A block type loaded from a plugin library: its registry entry holds its spec.",
    doc: "",
    inputs: &[],
    outputs: &[],
    params: &[],
};

unsafe fn io<'a>(ctx: *mut c_void) -> &'a mut Io<'a> {
    unsafe { &mut *(ctx as *mut Io<'a>) }
}
unsafe extern "C" fn input_real(ctx: *mut c_void, i: usize) -> f64 {
    unsafe { io(ctx) }.input_real(i)
}
unsafe extern "C" fn input_bool(ctx: *mut c_void, i: usize) -> bool {
    unsafe { io(ctx) }.input_bool(i)
}
unsafe extern "C" fn input_int(ctx: *mut c_void, i: usize) -> i64 {
    unsafe { io(ctx) }.input_int(i)
}
unsafe extern "C" fn input_slice(ctx: *mut c_void, i: usize, len: *mut usize) -> *const f64 {
    let s = unsafe { io(ctx) }.input_slice(i);
    unsafe { *len = s.len() };
    s.as_ptr()
}
unsafe extern "C" fn set_real(ctx: *mut c_void, i: usize, x: f64) {
    unsafe { io(ctx) }.set_real(i, x)
}
unsafe extern "C" fn set_bool(ctx: *mut c_void, i: usize, b: bool) {
    unsafe { io(ctx) }.set_bool(i, b)
}
unsafe extern "C" fn set_int(ctx: *mut c_void, i: usize, v: i64) {
    unsafe { io(ctx) }.set_int(i, v)
}
unsafe extern "C" fn output_slice(ctx: *mut c_void, i: usize, len: *mut usize) -> *mut f64 {
    let s = unsafe { io(ctx) }.output_slice(i);
    unsafe { *len = s.len() };
    s.as_mut_ptr()
}
unsafe extern "C" fn no_set_real(_: *mut c_void, _: usize, _: f64) {}
unsafe extern "C" fn no_set_bool(_: *mut c_void, _: usize, _: bool) {}
unsafe extern "C" fn no_set_int(_: *mut c_void, _: usize, _: i64) {}
unsafe extern "C" fn no_output_slice(_: *mut c_void, _: usize, len: *mut usize) -> *mut f64 {
    unsafe { *len = 0 };
    std::ptr::null_mut()
}

/// During `step`: the block's inputs and outputs.
static STEP_VT: PortsVTable =
    PortsVTable { input_real, input_bool, input_int, input_slice, set_real, set_bool, set_int, output_slice };

/// During `update`: the inputs; outputs cannot be written.
static UPDATE_VT: PortsVTable = PortsVTable {
    input_real,
    input_bool,
    input_int,
    input_slice,
    set_real: no_set_real,
    set_bool: no_set_bool,
    set_int: no_set_int,
    output_slice: no_output_slice,
};

impl LoadedBlock {
    fn call(&mut self, status: impl FnOnce(&BlockType, *mut c_void) -> abi::Status) -> bool {
        if self.stopped {
            return false;
        }
        if status(self.ty, self.inst) != STATUS_OK {
            self.stopped = true;
        }
        !self.stopped
    }
}

impl Block for LoadedBlock {
    fn spec() -> &'static BlockSpec {
        &LOADED_SPEC
    }
    /// A loaded block is built by its registry entry ([`build`]), never by type.
    fn init(_ctx: &mut InitCtx<'_>) -> Result<Self, InitError> {
        Err(InitError::Other("a plugin's block is built by its registry entry".into()))
    }

    fn step(&mut self, ctx: &StepCtx, io: &mut Io<'_>) {
        let host = PortsHost { ctx: io as *mut Io<'_> as *mut c_void, vt: &STEP_VT };
        if !self.call(|ty, inst| unsafe { (ty.step)(inst, ctx, &host) }) {
            io.report_fault();
        }
    }

    fn update(&mut self, ctx: &StepCtx, io: &Io<'_>) {
        // The update table never writes through the context.
        let host = PortsHost { ctx: io as *const Io<'_> as *mut c_void, vt: &UPDATE_VT };
        if !self.call(|ty, inst| unsafe { (ty.update)(inst, ctx, &host) }) {
            io.report_fault();
        }
    }

    fn reset(&mut self) {
        // A fault here stops the block; its first step reports it.
        self.call(|ty, inst| unsafe { (ty.reset)(inst) });
    }

    fn exit(&mut self) {
        self.call(|ty, inst| unsafe { (ty.exit)(inst) });
    }

    fn fault(&self) -> Option<String> {
        let msg = unsafe { (self.ty.fault_message)(self.inst).as_bytes() };
        (!msg.is_empty()).then(|| String::from_utf8_lossy(msg).into_owned())
    }
}

impl Drop for LoadedBlock {
    fn drop(&mut self) {
        unsafe { (self.ty.drop)(self.inst) };
    }
}

/// What the host keeps during a plugin's `init`.
struct InitState<'c, 'a> {
    ctx: &'c mut InitCtx<'a>,
    /// The last file read and its resolved path's text (the plugin copies them at once).
    file: Option<(LoadedFile, String)>,
    /// The last file error, with the path text its description borrows.
    file_error: Option<(InitError, String)>,
    failure: Option<InitError>,
}

unsafe extern "C" fn host_read_file(ctx: *mut c_void, param: Str, out: *mut FileResult) {
    let st = unsafe { &mut *(ctx as *mut InitState<'_, '_>) };
    let out = unsafe { &mut *out };
    let param = unsafe { param.as_str() }.unwrap_or("");
    match st.ctx.read_file(param) {
        Ok(None) => out.status = 1,
        Ok(Some(f)) => {
            let path = f.path.display().to_string();
            let (f, path) = st.file.insert((f, path));
            out.status = 0;
            out.name = Str::of(&f.name);
            out.path = Str::of(path);
            out.data = Str::bytes(&f.contents);
        }
        Err(e) => {
            let path = abi::error_path(&e);
            let (e, path) = st.file_error.insert((e, path));
            out.status = 2;
            out.error = abi::error_desc(e, path);
        }
    }
}

unsafe extern "C" fn host_set_type(ctx: *mut c_void, output: bool, index: usize, ty: TypeDesc) -> bool {
    let st = unsafe { &mut *(ctx as *mut InitState<'_, '_>) };
    let specs = if output { st.ctx.spec.outputs } else { st.ctx.spec.inputs };
    match (abi::type_of(ty), specs.get(index)) {
        (Some(t), Some(p)) if t.fits(p.kind) => {
            if output {
                st.ctx.set_output_type_at(index, t)
            } else {
                st.ctx.set_input_type_at(index, t)
            };
            true
        }
        _ => false,
    }
}

unsafe extern "C" fn host_fail(ctx: *mut c_void, e: *const ErrorDesc) {
    let st = unsafe { &mut *(ctx as *mut InitState<'_, '_>) };
    st.failure = Some(unsafe { abi::error_of(&*e) });
}

/// Builds an instance of plugin block type `ty` from the loader's init context.
pub fn build(ty: &'static BlockType, ctx: &mut InitCtx<'_>) -> Result<Box<dyn Block>, InitError> {
    let params = ctx.params().clone();
    let (_flat, entries) = abi::param_entries(&params);
    let name = ctx.block_name.to_string();
    let period_s = ctx.period_s;
    let mut st = InitState { ctx, file: None, file_error: None, failure: None };
    let host = InitHost {
        ctx: &mut st as *mut InitState<'_, '_> as *mut c_void,
        block_name: Str::of(&name),
        period_s,
        params: entries.as_ptr(),
        n_params: entries.len(),
        read_file: host_read_file,
        set_type: host_set_type,
        fail: host_fail,
    };
    let inst = unsafe { (ty.init)(&host) };
    if inst.is_null() {
        return Err(st.failure.take().unwrap_or_else(|| InitError::Other("the plugin's init failed".into())));
    }
    Ok(Box::new(LoadedBlock { ty, inst, stopped: false }))
}
