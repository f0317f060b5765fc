//! (to be written).

/// Registers this crate's block types.
pub fn register(_r: &mut rexy_runtime::Registry) {}
