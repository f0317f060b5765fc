//! Block parameters: how a block declares them ([`ParamSpec`]) and the validated values it
//! receives at init ([`ParamValue`]).
//!
//! The diagram loader (in `rexy-runtime`) checks every parameter against its spec (unknown
//! names, missing required ones, types, ranges) before a block's `init` runs, so `init` reads
//! values that are already known to be well-typed.

use std::fmt;

/// The type of a parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamKind {
    Bool,
    Int,
    Real,
    Str,
    /// A path to a file, relative to the diagram file. The block reads it with
    /// `InitCtx::read_file` (rexy-runtime), which records its contents for the log.
    File,
    /// A list of reals, `[1.0, 2.0]`.
    RealVec,
    /// A list of rows of reals, `[[1.0, 0.0], [0.0, 1.0]]`.
    RealMatrix,
    /// One of a fixed list of strings.
    Choice(&'static [&'static str]),
}

impl fmt::Display for ParamKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamKind::Bool => write!(f, "bool"),
            ParamKind::Int => write!(f, "int"),
            ParamKind::Real => write!(f, "real"),
            ParamKind::Str => write!(f, "string"),
            ParamKind::File => write!(f, "file"),
            ParamKind::RealVec => write!(f, "real list"),
            ParamKind::RealMatrix => write!(f, "real matrix"),
            ParamKind::Choice(c) => write!(f, "one of {}", c.join("|")),
        }
    }
}

/// A parameter's default, as a constant so that specs can be `const`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParamDefault {
    /// The parameter must be given in the diagram.
    Required,
    /// The parameter may be left out; the block then sees no value (`InitCtx::opt_*`).
    Optional,
    Bool(bool),
    Int(i64),
    Real(f64),
    Str(&'static str),
    RealVec(&'static [f64]),
}

/// A parameter declaration.
#[derive(Debug, Clone, Copy)]
pub struct ParamSpec {
    pub name: &'static str,
    pub kind: ParamKind,
    pub default: ParamDefault,
    /// Unit, for documentation (`"s"`, `"rad/s"`, `""`).
    pub unit: &'static str,
    /// Inclusive bounds for `Int` and `Real` parameters (and every element of a `RealVec`).
    pub min: Option<f64>,
    pub max: Option<f64>,
    pub doc: &'static str,
}

impl ParamSpec {
    /// A parameter with no bounds and no unit; refine with the `with_*` helpers.
    pub const fn new(name: &'static str, kind: ParamKind, default: ParamDefault, doc: &'static str) -> Self {
        Self { name, kind, default, unit: "", min: None, max: None, doc }
    }
    pub const fn unit(mut self, unit: &'static str) -> Self {
        self.unit = unit;
        self
    }
    pub const fn min(mut self, min: f64) -> Self {
        self.min = Some(min);
        self
    }
    pub const fn max(mut self, max: f64) -> Self {
        self.max = Some(max);
        self
    }
}

/// A validated parameter value.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    Bool(bool),
    Int(i64),
    Real(f64),
    Str(String),
    RealVec(Vec<f64>),
    RealMatrix(Vec<Vec<f64>>),
}

impl ParamValue {
    pub fn from_default(d: ParamDefault) -> Option<ParamValue> {
        Some(match d {
            ParamDefault::Required | ParamDefault::Optional => return None,
            ParamDefault::Bool(b) => ParamValue::Bool(b),
            ParamDefault::Int(i) => ParamValue::Int(i),
            ParamDefault::Real(x) => ParamValue::Real(x),
            ParamDefault::Str(s) => ParamValue::Str(s.to_string()),
            ParamDefault::RealVec(v) => ParamValue::RealVec(v.to_vec()),
        })
    }

    /// TOML-like text of the value, for `rexy blocks` and `rexy check`.
    pub fn to_toml_text(&self) -> String {
        match self {
            ParamValue::Bool(b) => b.to_string(),
            ParamValue::Int(i) => i.to_string(),
            ParamValue::Real(x) => format!("{x:?}"),
            ParamValue::Str(s) => format!("{s:?}"),
            ParamValue::RealVec(v) => format!("{v:?}"),
            ParamValue::RealMatrix(m) => format!("{m:?}"),
        }
    }
}

/// How `rexy blocks` and the block reference print a parameter's default.
pub fn default_text(d: ParamDefault) -> String {
    match d {
        ParamDefault::Required => "required".into(),
        ParamDefault::Optional => "optional".into(),
        d => ParamValue::from_default(d).map(|v| v.to_toml_text()).unwrap_or_default(),
    }
}

/// A real parameter's value (integers converted); NaN when absent or of another type. The
/// accessors below are what `InitCtx` (rexy-runtime) and [`InitAccess`](crate::InitAccess)
/// read parameters with.
pub fn real(v: Option<&ParamValue>) -> f64 {
    match v {
        Some(ParamValue::Real(x)) => *x,
        Some(ParamValue::Int(i)) => *i as f64,
        _ => f64::NAN,
    }
}
/// An integer parameter's value; 0 when absent.
pub fn int(v: Option<&ParamValue>) -> i64 {
    match v {
        Some(ParamValue::Int(i)) => *i,
        _ => 0,
    }
}
/// A Boolean parameter's value; false when absent.
pub fn boolean(v: Option<&ParamValue>) -> bool {
    matches!(v, Some(ParamValue::Bool(true)))
}
/// A string (choice, file) parameter's value; empty when absent.
pub fn string(v: Option<&ParamValue>) -> &str {
    match v {
        Some(ParamValue::Str(s)) => s,
        _ => "",
    }
}
/// A list parameter's values; empty when absent.
pub fn real_vec(v: Option<&ParamValue>) -> &[f64] {
    match v {
        Some(ParamValue::RealVec(v)) => v,
        _ => &[],
    }
}
/// A matrix parameter's rows; empty when absent.
pub fn real_matrix(v: Option<&ParamValue>) -> &[Vec<f64>] {
    match v {
        Some(ParamValue::RealMatrix(m)) => m,
        _ => &[],
    }
}

macro_rules! from_value {
    ($($t:ty => $v:ident $(($conv:expr))?;)*) => {$(
        impl From<$t> for ParamValue {
            fn from(x: $t) -> Self {
                ParamValue::$v($($conv)?(x))
            }
        }
    )*};
}
from_value! {
    bool => Bool;
    i64 => Int;
    f64 => Real;
    String => Str;
    &str => Str(str::to_string);
    Vec<f64> => RealVec;
    &[f64] => RealVec(<[f64]>::to_vec);
    Vec<Vec<f64>> => RealMatrix;
}
