//! Plugins: block types loaded at run time from libraries built against `rexy-api`, and
//! plugin block types compiled in.
//!
//! - [`load`]: the host side of the plugin ABI (`rexy_api::abi`): opens a library with
//!   `libloading`, checks that it is a rexy plugin of this host's ABI version, hashes it for
//!   the log, and turns each block type it describes into a registry entry
//!   ([`crate::Registry::load_plugin`] is how the rest of rexy calls it). A library is never
//!   unloaded: its code and descriptors live until the process exits.
//! - [`host`]: a loaded block as a [`crate::Block`]: the host's function tables over `Io` and
//!   `InitCtx`, and the containment of a plugin's panic (reported through
//!   [`crate::Io::report_fault`], never unwound).
//! - [`native`]: the same `PluginBlock` source compiled in ([`Compiled`]), calling the block
//!   directly with `Io` and `InitCtx` as its views.

pub mod host;
pub mod load;
pub mod native;

pub use load::{PluginError, PluginInfo};
pub use native::Compiled;
