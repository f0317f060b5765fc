//! Port handles: a block names each of its ports once, and reads and writes it through a typed
//! handle whose index cannot drift from the spec.
//!
//! A handle is an [`In<T>`] (an input) or an [`Out<T>`] (an output): the port's position in the
//! block's port list plus a zero-sized marker type `T` that says what the port carries —
//! [`Real`], [`Bool`], [`Int`], [`Vector`], [`Matrix`], or [`Any`] (a port whose type the
//! loader chooses, like the hand-off blocks'). The runtime's `Io` maps the marker to the Rust
//! type a block reads (`io.get(U)` is an `f64` for `In<Real>`, a `&[f64]` for `In<Vector>`) and
//! writes (`io.set(Y, 0.5)`).
//!
//! Handles are made by [`ports!`](crate::ports), which declares a port list ONCE and produces
//! both the `&'static [PortSpec]` for the block's [`BlockSpec`](crate::BlockSpec) and one named
//! handle constant per port: the index is the entry's position, and a compile-time check
//! ([`In::new`]) refuses a marker that does not match the entry's [`Kind`].
//!
//! ```
//! use rexy_api::{BlockSpec, PortDefault, PortSpec, ports};
//!
//! ports! {
//!     /// JOG-like inputs.
//!     pub inputs INPUTS {
//!         /// Initial joint positions.
//!         Q_INIT: Vector = PortSpec::vector("Q_init", "numOfJoints", "initial joint positions").unit("rad"),
//!         ENABLE: Bool = PortSpec::boolean("ENABLE", "enable the motion").default(PortDefault::Bool(true)),
//!     }
//!     pub outputs OUTPUTS {
//!         FACTOR: Real = PortSpec::real("factor", "overall factor"),
//!         // Numbered ports: an array entry gives an array of handles.
//!         Y: [Real; 2] = [PortSpec::real("y1", "first"), PortSpec::real("y2", "second")],
//!         IE: Int = PortSpec::int("iE", "error code"),
//!     }
//! }
//!
//! static SPEC: BlockSpec =
//!     BlockSpec { name: "DEMO", summary: "", doc: "", inputs: INPUTS, outputs: OUTPUTS, params: &[] };
//!
//! assert_eq!(SPEC.inputs[ENABLE.index()].name, "ENABLE");
//! assert_eq!((FACTOR.index(), Y[1].index(), IE.index()), (0, 2, 3));
//! assert_eq!(SPEC.outputs.len(), 4);
//! ```
//!
//! A marker that does not match the port's kind does not compile:
//!
//! ```compile_fail
//! use rexy_api::{PortSpec, ports};
//! ports! { pub inputs INPUTS { U: Bool = PortSpec::real("u", "a real, not a Boolean") } }
//! const _: usize = U.index();
//! ```
//!
//! `ports!` also works inside an `impl` block, where the list and the handles become associated
//! constants (`Self::U`): that is how several blocks share one module without their port names
//! clashing. (Associated constants are evaluated where they are used, so there each handle is
//! checked where the block uses it; at module level every handle is checked.)

use crate::spec::{Kind, PortSpec};
use std::fmt;
use std::marker::PhantomData;

/// What a port carries, as a handle's marker type. Implemented by the markers of this module
/// only.
pub trait PortType: sealed::Sealed + 'static {
    /// The [`Kind`] a port of this marker must be declared with; `None` accepts any (`Any`).
    const KIND: Option<Kind>;
}

mod sealed {
    pub trait Sealed {}
}

macro_rules! markers {
    ($($(#[$doc:meta])* $name:ident => $kind:expr;)*) => {$(
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub struct $name;
        impl sealed::Sealed for $name {}
        impl PortType for $name {
            const KIND: Option<Kind> = $kind;
        }
    )*};
}

markers! {
    /// A real port (`f64`).
    Real => Some(Kind::Real);
    /// A Boolean port.
    Bool => Some(Kind::Bool);
    /// An integer port (`i64`).
    Int => Some(Kind::Int);
    /// A vector port, read and written as a slice of its elements. A vector port that the
    /// block sizes as a real (LPBRK with `n = 0`) reads and writes as one element.
    Vector => Some(Kind::Vector);
    /// A matrix port, read and written as a slice of its elements in column-major order.
    Matrix => Some(Kind::Matrix);
    /// A port whose type the loader chooses (the hand-off blocks'): read and written as a
    /// whole value. Accepts a port of any declared kind.
    Any => None;
}

/// True when a port declared as `kind` may be handled with marker `T`.
pub const fn accepts<T: PortType>(kind: Kind) -> bool {
    match T::KIND {
        Some(k) => k as u8 == kind as u8,
        None => true,
    }
}

macro_rules! handle {
    ($(#[$doc:meta])* $name:ident, $what:literal) => {
        $(#[$doc])*
        pub struct $name<T> {
            index: usize,
            marker: PhantomData<fn() -> T>,
        }

        impl<T: PortType> $name<T> {
            /// The handle of the port at `index` declared by `spec`.
            ///
            /// # Panics
            /// When `spec`'s kind does not match the marker `T`. Handles are constants, so this
            /// is a compile-time error, not a run-time panic.
            pub const fn new(index: usize, spec: &PortSpec) -> Self {
                if !accepts::<T>(spec.kind) {
                    panic!(concat!("the marker type of ", $what, " handle does not match the Kind of its PortSpec"));
                }
                Self { index, marker: PhantomData }
            }

            /// The handles of `N` consecutive ports from `first`, declared by `specs`.
            ///
            /// # Panics
            /// As [`Self::new`], at compile time.
            pub const fn array<const N: usize>(first: usize, specs: &[PortSpec; N]) -> [Self; N] {
                let mut out = [Self { index: first, marker: PhantomData }; N];
                let mut i = 0;
                while i < N {
                    out[i] = Self::new(first + i, &specs[i]);
                    i += 1;
                }
                out
            }
        }

        impl<T> $name<T> {
            /// The port's position in the block's port list.
            pub const fn index(self) -> usize {
                self.index
            }
        }

        impl<T> Clone for $name<T> {
            fn clone(&self) -> Self {
                *self
            }
        }
        impl<T> Copy for $name<T> {}
        impl<T> PartialEq for $name<T> {
            fn eq(&self, other: &Self) -> bool {
                self.index == other.index
            }
        }
        impl<T> Eq for $name<T> {}
        impl<T> fmt::Debug for $name<T> {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "{}<{}>({})", stringify!($name), std::any::type_name::<T>().rsplit("::").next().unwrap_or(""), self.index)
            }
        }
    };
}

handle!(
    /// The handle of an input port carrying a `T` (a marker of this module).
    In,
    "an input"
);
handle!(
    /// The handle of an output port carrying a `T` (a marker of this module).
    Out,
    "an output"
);

/// True when `a` and `b` name the same ports in the same order (their kinds may differ): for
/// a block type that reads its ports through another's handles (INTEG through INTEGV's), as a
/// const assertion, `const _: () = assert!(same_names(A, B));`.
pub const fn same_names(a: &[PortSpec], b: &[PortSpec]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        let (x, y) = (a[i].name.as_bytes(), b[i].name.as_bytes());
        if x.len() != y.len() {
            return false;
        }
        let mut k = 0;
        while k < x.len() {
            if x[k] != y[k] {
                return false;
            }
            k += 1;
        }
        i += 1;
    }
    true
}

/// The port lists of `ports!` entries laid end to end (used by [`ports!`](crate::ports)).
///
/// # Panics
/// When the parts do not hold exactly `N` ports: at compile time, since lists are constants.
pub const fn concat<const N: usize>(parts: &[&[PortSpec]]) -> [PortSpec; N] {
    let mut out = [PortSpec::new("", Kind::Real, ""); N];
    let (mut k, mut p) = (0, 0);
    while p < parts.len() {
        let mut i = 0;
        while i < parts[p].len() {
            out[k] = parts[p][i];
            k += 1;
            i += 1;
        }
        p += 1;
    }
    assert!(k == N, "port list length does not match its entries");
    out
}

/// Declares a block's port lists once: each `inputs` or `outputs` list gives a
/// `&'static [PortSpec]` constant for the block's `BlockSpec` and one handle constant per
/// entry ([`In`] or [`Out`] of the entry's marker type), whose index is the entry's position.
///
/// ```text
/// ports! {
///     [attributes] [visibility] inputs LIST_NAME {
///         [attributes] HANDLE: Marker = port_spec_expression,
///         [attributes] HANDLES: [Marker; N] = array_of_N_port_specs,
///         ...
///     }
///     [attributes] [visibility] outputs LIST_NAME { ... }
/// }
/// ```
///
/// `Marker` is one of this module's markers (`Real`, `Bool`, `Int`, `Vector`, `Matrix`,
/// `Any`), written bare. The handles take the list's visibility. A marker that does not match
/// its entry's `Kind` fails to compile. See the [module documentation](crate::port) for an
/// example.
#[macro_export]
macro_rules! ports {
    // A list: the PortSpec constant, then the handles.
    (@list $h:ident, [$($meta:tt)*] $vis:vis $list:ident {
        $( $(#[$a:meta])* $name:ident : $ty:tt = $spec:expr ),* $(,)?
    }) => {
        $($meta)*
        $vis const $list: &'static [$crate::spec::PortSpec] =
            &$crate::port::concat::<{ 0 $(+ $crate::ports!(@count $ty))* }>(&[$($crate::ports!(@slice $ty, $spec)),*]);
        $crate::ports!(@handles $h, $vis, (0), $( [$(#[$a])*] $name : $ty = $spec ; )*);
    };
    (@count [$m:ident; $n:expr]) => { $n };
    (@count $m:ident) => { 1 };
    (@slice [$m:ident; $n:expr], $spec:expr) => { &$spec };
    (@slice $m:ident, $spec:expr) => { &[$spec] };
    (@handles $h:ident, $vis:vis, ($idx:expr), ) => {};
    (@handles $h:ident, $vis:vis, ($idx:expr), [$($a:tt)*] $name:ident : [$m:ident; $n:expr] = $spec:expr ; $($rest:tt)*) => {
        $($a)*
        $vis const $name: [$crate::port::$h<$crate::port::$m>; $n] = $crate::port::$h::array($idx, &$spec);
        $crate::ports!(@handles $h, $vis, ($idx + $n), $($rest)*);
    };
    (@handles $h:ident, $vis:vis, ($idx:expr), [$($a:tt)*] $name:ident : $m:ident = $spec:expr ; $($rest:tt)*) => {
        $($a)*
        $vis const $name: $crate::port::$h<$crate::port::$m> = $crate::port::$h::new($idx, &$spec);
        $crate::ports!(@handles $h, $vis, ($idx + 1), $($rest)*);
    };
    // The lists, one after another.
    () => {};
    ($(#[$meta:meta])* $vis:vis inputs $list:ident { $($body:tt)* } $($rest:tt)*) => {
        $crate::ports!(@list In, [$(#[$meta])*] $vis $list { $($body)* });
        $crate::ports!($($rest)*);
    };
    ($(#[$meta:meta])* $vis:vis outputs $list:ident { $($body:tt)* } $($rest:tt)*) => {
        $crate::ports!(@list Out, [$(#[$meta])*] $vis $list { $($body)* });
        $crate::ports!($($rest)*);
    };
}

#[cfg(test)]
mod tests {
    use crate::{PortDefault, PortSpec};

    crate::ports! {
        inputs INPUTS {
            A: Real = PortSpec::real("a", ""),
            B: [Bool; 3] = [PortSpec::boolean("B1", ""), PortSpec::boolean("B2", ""), PortSpec::boolean("B3", "")],
            C: Vector = PortSpec::vector("c", "n", "").default(PortDefault::Zero),
            D: Any = PortSpec::matrix("d", "n x n", ""),
        }
        outputs OUTPUTS {}
    }

    struct Block;
    impl Block {
        crate::ports! {
            pub(crate) outputs OUT { Y: Matrix = PortSpec::matrix("y", "2x2", "") }
        }
    }

    #[test]
    fn indices_follow_positions_and_lists_hold_every_entry() {
        assert_eq!(INPUTS.iter().map(|p| p.name).collect::<Vec<_>>(), ["a", "B1", "B2", "B3", "c", "d"]);
        assert_eq!([A.index(), B[0].index(), B[2].index(), C.index(), D.index()], [0, 1, 3, 4, 5]);
        assert!(OUTPUTS.is_empty());
        assert_eq!((Block::OUT.len(), Block::Y.index()), (1, 0));
        assert_eq!(format!("{:?}", B[1]), "In<Bool>(2)");
    }

    #[test]
    fn markers_accept_their_kind_only() {
        use super::*;
        assert!(accepts::<Real>(Kind::Real) && !accepts::<Real>(Kind::Vector));
        assert!(accepts::<Matrix>(Kind::Matrix) && !accepts::<Vector>(Kind::Matrix));
        assert!([Kind::Bool, Kind::Int, Kind::Real, Kind::Vector, Kind::Matrix].into_iter().all(accepts::<Any>));
    }

    #[test]
    fn same_names_compares_names_in_order() {
        let (a, b) = (
            [PortSpec::real("u", ""), PortSpec::boolean("R", "")],
            [PortSpec::vector("u", "n", "doc"), PortSpec::boolean("R", "")],
        );
        assert!(super::same_names(&a, &b));
        assert!(!super::same_names(&a, &b[..1]));
        assert!(!super::same_names(&a, &[PortSpec::real("u", ""), PortSpec::boolean("S", "")]));
        assert!(!super::same_names(&a, &[PortSpec::real("uu", ""), PortSpec::boolean("R", "")]));
    }
}
