//! A library that is no rexy plugin: it exports a function, but not `rexy_plugin_entry`.

#[unsafe(no_mangle)]
pub extern "C" fn twice(x: f64) -> f64 {
    2.0 * x
}
