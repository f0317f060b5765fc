//! # rexy-api
//!
//! What a block author writes against, for the blocks built into rexy and for plugins alike:
//! the **static declarations of a block type** ([`BlockSpec`], its ports [`PortSpec`] and its
//! parameters [`ParamSpec`]) and **typed port handles** ([`port::In`], [`port::Out`]) declared
//! once with [`ports!`], so that the index a block reads or writes can never drift from the
//! spec.
//!
//! Boundaries: this crate has no dependencies at all (std only), so that a plugin crate that
//! depends on it builds in seconds. It describes; it does not run. The values that flow along
//! wires (`Value`, with nalgebra vectors and matrices), the `Block` trait, `Io` (reading and
//! writing ports through handles), the loader and the executive live in `rexy-runtime`, which
//! re-exports everything here at the paths block crates use (`rexy_runtime::PortSpec`,
//! `rexy_runtime::ports!`, ...).
//!
//! **Versioning.** This crate is versioned on its own (not with the workspace): its semver is
//! the block-author API. A change that breaks a block written against it is a major version.
//!
//! Layout, one module per concern, with room for the plugin ABI (an `abi` module and an export
//! macro with their own ABI version number) to be added beside them:
//! - [`spec`]: [`BlockSpec`], [`PortSpec`], [`Kind`], [`PortDefault`];
//! - [`param`]: [`ParamSpec`], [`ParamKind`], [`ParamDefault`], [`ParamValue`];
//! - [`signal`]: [`SignalType`], a port's type with its size;
//! - [`port`]: the handles, their marker types and the [`ports!`] macro.

pub mod param;
pub mod port;
pub mod signal;
pub mod spec;

pub use param::{ParamDefault, ParamKind, ParamSpec, ParamValue, default_text};
pub use signal::SignalType;
pub use spec::{BlockSpec, Kind, PortDefault, PortSpec};
