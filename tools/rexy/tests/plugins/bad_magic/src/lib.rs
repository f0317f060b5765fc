//! A library whose `rexy_plugin_entry` returns something that is not a rexy descriptor.

static NOT_A_DESCRIPTOR: [u64; 2] = [0x1234_5678, 1];

#[unsafe(no_mangle)]
pub extern "C" fn rexy_plugin_entry() -> *const u64 {
    NOT_A_DESCRIPTOR.as_ptr()
}
