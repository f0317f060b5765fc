//! [`PluginBlock`]: the block trait of plugins. A type that implements it is one block type
//! that runs both ways, from the same source:
//! - **loaded** from a plugin library (a `cdylib` that depends only on this crate and names its
//!   block types in [`export_plugin!`](crate::export_plugin)): `rexy run --plugin libfoo.so`,
//!   or `plugins = [...]` in the diagram's `[executive]`;
//! - **compiled in**, registered in a user's own `rexy` binary (`rexy::main_with`) with
//!   `Registry::add_compiled::<T>` (rexy-runtime), which calls it directly, without the ABI.
//!
//! Its relation to rexy-runtime's `Block` trait: the same lifecycle (`init`, `step`, `update`,
//! `reset`, `exit`, the last three doing nothing by default), the same spec declarations and
//! port handles, and the same `get` / `set` / `out_mut` vocabulary, but written against the
//! two views of [`crate::access`] instead of the runtime's concrete `Io` and `InitCtx`: no
//! `Value`, no nalgebra and no `Any` ports cross the plugin boundary. A `Block` can do a little
//! more (`Any` ports, scene extensions), and is compiled in only.
//!
//! ```
//! use rexy_api::{BlockSpec, InitAccess, InitError, PluginBlock, PortAccess, PortSpec, StepCtx, ports};
//!
//! /// y = 2 u
//! struct Double;
//!
//! ports! {
//!     inputs INPUTS { U: Real = PortSpec::real("u", "input") }
//!     outputs OUTPUTS { Y: Real = PortSpec::real("y", "twice the input") }
//! }
//!
//! static SPEC: BlockSpec =
//!     BlockSpec { name: "DOUBLE", summary: "y = 2 u", doc: "", inputs: INPUTS, outputs: OUTPUTS, params: &[] };
//!
//! impl PluginBlock for Double {
//!     fn spec() -> &'static BlockSpec {
//!         &SPEC
//!     }
//!     fn init(_ctx: &mut impl InitAccess) -> Result<Self, InitError> {
//!         Ok(Double)
//!     }
//!     fn step(&mut self, _ctx: &StepCtx, io: &mut impl PortAccess) {
//!         let u = io.get(U);
//!         io.set(Y, 2.0 * u);
//!     }
//! }
//!
//! let mut h = rexy_api::harness::Harness::<Double>::build(&[]).unwrap();
//! h.set_input(U, 1.5);
//! h.step().unwrap();
//! assert_eq!(h.output(Y), 3.0);
//! ```
//!
//! ## Real-time rules
//! `step` and `update` run on the task's real-time thread: no allocation, no lock, no I/O, no
//! panic. Size buffers in `init`. A panic is contained (the block is stopped, the fault is
//! reported and logged, the other blocks go on), but it is a bug.

use crate::access::{InitAccess, PortAccess};
use crate::context::{InitError, StepCtx};
use crate::spec::BlockSpec;

/// A block type that can be loaded from a plugin library or compiled in (see the module
/// documentation).
pub trait PluginBlock: Send + Sized + 'static {
    /// The block type's static description.
    fn spec() -> &'static BlockSpec;

    /// Builds the block from its validated parameters: read files, size vector and matrix
    /// ports, allocate every buffer `step` will need.
    fn init(ctx: &mut impl InitAccess) -> Result<Self, InitError>;

    /// Computes the outputs of this tick from the inputs and the block's state.
    fn step(&mut self, ctx: &StepCtx, io: &mut impl PortAccess);

    /// Called after every block of the task has stepped, with this tick's inputs (outputs
    /// cannot be written here): where delay blocks latch their input. Does nothing by default.
    fn update(&mut self, _ctx: &StepCtx, _io: &impl PortAccess) {}

    /// Returns to the state right after `init`. Called before the first tick of every run.
    fn reset(&mut self) {}

    /// Called once when the run ends, however it ends.
    fn exit(&mut self) {}
}
