//! The two views a [`PluginBlock`](crate::PluginBlock) is written against, so that the same
//! block source runs compiled into rexy and loaded from a plugin library:
//! - [`PortAccess`]: its ports during a tick, read and written through the block's handles with
//!   the same `get` / `set` / `out_mut` vocabulary as a built-in block's `Io`;
//! - [`InitAccess`]: what `init` sees (validated parameters, files read through the host so
//!   they go into the log, the sizes of vector and matrix ports).
//!
//! Each view has a handful of required methods by port or parameter index (what a host
//! implements: rexy-runtime's `Io` and `InitCtx` directly, the plugin ABI through function
//! pointers) and provided methods by handle (what a block calls).

use crate::context::{InitError, LoadedFile};
use crate::param::{self, ParamValue};
use crate::port::{Bool, In, Int, Matrix, Out, PortType, Real, Vector};
use crate::signal::SignalType;

/// A block's ports during one tick. Never panics, never allocates: a handle that matches no
/// port, or a port of another type, reads NaN / false / 0 / an empty slice and writes nothing.
pub trait PortAccess {
    /// Input `index` as a real (integers converted, booleans 0 or 1, NaN for vectors).
    fn input_real(&self, index: usize) -> f64;
    /// Input `index` as a Boolean (numbers true when nonzero).
    fn input_bool(&self, index: usize) -> bool;
    /// Input `index` as an integer.
    fn input_int(&self, index: usize) -> i64;
    /// Input `index`'s elements: a vector's, a matrix's (column-major), one for a real.
    fn input_slice(&self, index: usize) -> &[f64];
    /// Writes real output `index`.
    fn set_real(&mut self, index: usize, x: f64);
    /// Writes Boolean output `index`.
    fn set_bool(&mut self, index: usize, b: bool);
    /// Writes integer output `index`.
    fn set_int(&mut self, index: usize, i: i64);
    /// Output `index`'s elements to write in place (column-major for a matrix).
    fn output_slice(&mut self, index: usize) -> &mut [f64];

    /// An input through its handle: `f64`, `bool`, `i64`, or `&[f64]` for vectors and
    /// matrices (column-major).
    fn get<T: Readable>(&self, port: In<T>) -> T::Value<'_> {
        T::read(self, port.index())
    }
    /// Writes an output through its handle: an `f64`, `bool` or `i64`; a `&[f64]` copied into a
    /// vector or matrix (as many elements as both have).
    fn set<T: Writable>(&mut self, port: Out<T>, v: T::Src<'_>) {
        T::write(self, port.index(), v)
    }
    /// A vector or matrix output's elements (column-major), to write in place. Holds what the
    /// block wrote last tick until it writes again.
    fn out_mut<T: Elements>(&mut self, port: Out<T>) -> &mut [f64] {
        self.output_slice(port.index())
    }
}

/// How an input of a marker type is read through a [`PortAccess`].
pub trait Readable: PortType {
    type Value<'a>;
    fn read<P: PortAccess + ?Sized>(p: &P, index: usize) -> Self::Value<'_>;
}

/// How an output of a marker type is written through a [`PortAccess`].
pub trait Writable: PortType {
    type Src<'a>;
    fn write<P: PortAccess + ?Sized>(p: &mut P, index: usize, v: Self::Src<'_>);
}

/// Markers whose ports are element arrays (vectors, matrices).
pub trait Elements: PortType {}
impl Elements for Vector {}
impl Elements for Matrix {}

macro_rules! scalar {
    ($marker:ty, $t:ty, $get:ident, $set:ident) => {
        impl Readable for $marker {
            type Value<'a> = $t;
            fn read<P: PortAccess + ?Sized>(p: &P, index: usize) -> $t {
                p.$get(index)
            }
        }
        impl Writable for $marker {
            type Src<'a> = $t;
            fn write<P: PortAccess + ?Sized>(p: &mut P, index: usize, v: $t) {
                p.$set(index, v)
            }
        }
    };
}
scalar!(Real, f64, input_real, set_real);
scalar!(Bool, bool, input_bool, set_bool);
scalar!(Int, i64, input_int, set_int);

macro_rules! elements {
    ($marker:ty) => {
        impl Readable for $marker {
            type Value<'a> = &'a [f64];
            fn read<P: PortAccess + ?Sized>(p: &P, index: usize) -> &[f64] {
                p.input_slice(index)
            }
        }
        impl Writable for $marker {
            type Src<'a> = &'a [f64];
            fn write<P: PortAccess + ?Sized>(p: &mut P, index: usize, src: &[f64]) {
                let dst = p.output_slice(index);
                let n = dst.len().min(src.len());
                dst[..n].copy_from_slice(&src[..n]);
            }
        }
    };
}
elements!(Vector);
elements!(Matrix);

/// What a block's `init` sees: its validated parameters (defaults filled in), its task's
/// period, file access through the host, and the sizes it must give its vector and matrix
/// ports. `init` may allocate; it runs before the first tick, never on the real-time path.
pub trait InitAccess {
    /// The block's name in the diagram.
    fn block_name(&self) -> &str;
    /// The task's period in seconds.
    fn period_s(&self) -> f64;
    /// The validated value of a parameter (its default filled in), if it has one.
    fn param(&self, name: &str) -> Option<&ParamValue>;
    /// Reads the file named by a `File` parameter (relative to the diagram's folder) through
    /// the host, which records it for the log. `Ok(None)` when the parameter is optional and
    /// not given.
    fn read_file(&mut self, param: &str) -> Result<Option<LoadedFile>, InitError>;
    /// Sets the type (with its size) of input `index`.
    fn set_input_type_at(&mut self, index: usize, ty: SignalType);
    /// Sets the type (with its size) of output `index`.
    fn set_output_type_at(&mut self, index: usize, ty: SignalType);

    /// Sets the type (with its size) of a vector or matrix input, through its handle.
    fn set_input_type<T: PortType>(&mut self, port: In<T>, ty: SignalType) {
        self.set_input_type_at(port.index(), ty)
    }
    /// Sets the type (with its size) of a vector or matrix output, through its handle.
    fn set_output_type<T: PortType>(&mut self, port: Out<T>, ty: SignalType) {
        self.set_output_type_at(port.index(), ty)
    }
    /// A real parameter (integers are accepted and converted); NaN if absent.
    fn real(&self, name: &str) -> f64 {
        param::real(self.param(name))
    }
    /// An integer parameter; 0 if absent.
    fn int(&self, name: &str) -> i64 {
        param::int(self.param(name))
    }
    /// A Boolean parameter; false if absent.
    fn boolean(&self, name: &str) -> bool {
        param::boolean(self.param(name))
    }
    /// A string, choice or file parameter; empty if absent.
    fn string(&self, name: &str) -> &str {
        param::string(self.param(name))
    }
    /// A list of reals; empty if absent.
    fn real_vec(&self, name: &str) -> &[f64] {
        param::real_vec(self.param(name))
    }
    /// A matrix of reals, as rows; empty if absent.
    fn real_matrix(&self, name: &str) -> &[Vec<f64>] {
        param::real_matrix(self.param(name))
    }
}
