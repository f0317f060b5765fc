//! Small helpers shared by the block modules: time conversion and the numbered port lists
//! (`u1..u16`, `y1..y16`) that several blocks declare.

use rexy_runtime::{PortSpec, StepCtx};

/// The tick's nominal time in seconds (exact for whole-millisecond grids: the division by 1e9
/// is correctly rounded, unlike a multiplication by 1e-9).
pub fn t_s(ctx: &StepCtx) -> f64 {
    ctx.t_ns as f64 / 1e9
}

/// The largest vector a block of this crate builds from a size parameter (`n`): a bound that
/// keeps a typo from allocating gigabytes at load.
pub const MAX_VECTOR: usize = 100_000;

/// The largest `nmax` of DEL (samples kept).
pub const MAX_DELAY: usize = 10_000_000;

/// Seconds to whole nanoseconds (rounded; negative or NaN becomes 0, huge values saturate).
pub fn s_to_ns(s: f64) -> u64 {
    let ns = (s * 1e9).round();
    if ns.is_nan() || ns <= 0.0 { 0 } else { ns as u64 }
}

/// Declares `[PortSpec; N]` of real ports named `prefix1..prefixN`.
/// The doc of port `i` is `concat!(pre, i, post)`.
macro_rules! numbered_real_ports {
    ($prefix:literal, $pre:literal, $post:literal, $($i:literal)+) => {
        [$($crate::util::real_port(concat!($prefix, stringify!($i)), concat!($pre, stringify!($i), $post))),+]
    };
}
pub(crate) use numbered_real_ports;

pub const fn real_port(name: &'static str, doc: &'static str) -> PortSpec {
    PortSpec::real(name, doc)
}

pub const fn bool_port(name: &'static str, doc: &'static str) -> PortSpec {
    PortSpec::boolean(name, doc)
}

/// Declares `[PortSpec; N]` of Boolean ports named `prefix1..prefixN`.
/// The doc of port `i` is `concat!(pre, i, post)`.
macro_rules! numbered_bool_ports {
    ($prefix:literal, $pre:literal, $post:literal, $($i:literal)+) => {
        [$($crate::util::bool_port(concat!($prefix, stringify!($i)), concat!($pre, stringify!($i), $post))),+]
    };
}
pub(crate) use numbered_bool_ports;

/// Tests: gives a harness's inputs the values the loader gives unconnected inputs
/// (`PortDefault`), since `Harness` starts every input at zero.
#[cfg(test)]
pub fn with_port_defaults(mut h: rexy_runtime::testing::Harness) -> rexy_runtime::testing::Harness {
    use rexy_runtime::{PortDefault, Value};
    for (i, p) in h.spec.inputs.iter().enumerate() {
        let v = match p.default {
            PortDefault::Bool(b) => Value::Bool(b),
            PortDefault::Int(n) => Value::Int(n),
            PortDefault::Real(x) => Value::Real(x),
            PortDefault::Required | PortDefault::Zero => continue,
        };
        if v.signal_type() == h.input_types[i] {
            h.set(p.name, v);
        }
    }
    h
}
