//! The registry of every block type this binary knows: the built-in crates, then plugins.

use rexy_runtime::Registry;

/// All block types: `rexy-std`, then `rexy-robot`.
pub fn all() -> Registry {
    let mut r = Registry::new();
    rexy_std::register(&mut r);
    rexy_robot::register(&mut r);
    r
}
