//! Signals: the values that travel along the wires of a diagram, and their types.
//!
//! Every port has a [`SignalType`] fixed when the diagram loads; the executive pre-allocates one
//! [`Value`] per output port and blocks overwrite it in place every tick, so a tick never
//! allocates. Vectors and matrices are `nalgebra` dynamic types sized once at load.

use nalgebra::{DMatrix, DVector};
use rexy_api::spec::PortDefault;

pub use rexy_api::signal::SignalType;

/// A signal value. Its variant and size never change after load.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Bool(bool),
    Int(i64),
    Real(f64),
    Vector(DVector<f64>),
    Matrix(DMatrix<f64>),
}

impl Value {
    /// A zero value of type `ty` (false, 0, 0.0, zero vector or matrix).
    pub fn zero(ty: SignalType) -> Value {
        match ty {
            SignalType::Bool => Value::Bool(false),
            SignalType::Int => Value::Int(0),
            SignalType::Real => Value::Real(0.0),
            SignalType::Vector(n) => Value::Vector(DVector::zeros(n)),
            SignalType::Matrix(r, c) => Value::Matrix(DMatrix::zeros(r, c)),
        }
    }

    /// The value an unconnected input of type `ty` whose port declares `default` carries.
    pub fn unconnected(default: PortDefault, ty: SignalType) -> Value {
        match (ty, default) {
            (SignalType::Bool, PortDefault::Bool(b)) => Value::Bool(b),
            (SignalType::Int, PortDefault::Int(i)) => Value::Int(i),
            (SignalType::Real, PortDefault::Real(x)) => Value::Real(x),
            (SignalType::Real, PortDefault::Int(i)) => Value::Real(i as f64),
            (SignalType::Vector(n), PortDefault::Real(x)) => Value::Vector(DVector::from_element(n, x)),
            _ => Value::zero(ty),
        }
    }

    pub fn signal_type(&self) -> SignalType {
        match self {
            Value::Bool(_) => SignalType::Bool,
            Value::Int(_) => SignalType::Int,
            Value::Real(_) => SignalType::Real,
            Value::Vector(v) => SignalType::Vector(v.len()),
            Value::Matrix(m) => SignalType::Matrix(m.nrows(), m.ncols()),
        }
    }

    /// Copies `other` into `self` without allocating when both have the same type and size
    /// (always the case between connected ports). Returns false (and leaves `self`) otherwise.
    pub fn copy_from(&mut self, other: &Value) -> bool {
        match (self, other) {
            (Value::Bool(a), Value::Bool(b)) => *a = *b,
            (Value::Int(a), Value::Int(b)) => *a = *b,
            (Value::Real(a), Value::Real(b)) => *a = *b,
            (Value::Vector(a), Value::Vector(b)) if a.len() == b.len() => a.copy_from(b),
            (Value::Matrix(a), Value::Matrix(b)) if a.shape() == b.shape() => a.copy_from(b),
            _ => return false,
        }
        true
    }

    /// The value as a real number: reals as they are, integers converted, booleans as 0 or 1,
    /// NaN for vectors and matrices.
    pub fn as_real(&self) -> f64 {
        match self {
            Value::Real(x) => *x,
            Value::Int(i) => *i as f64,
            Value::Bool(b) => f64::from(u8::from(*b)),
            _ => f64::NAN,
        }
    }

    /// The value as a boolean: booleans as they are, numbers true when nonzero.
    pub fn as_bool(&self) -> bool {
        match self {
            Value::Bool(b) => *b,
            Value::Int(i) => *i != 0,
            Value::Real(x) => *x != 0.0,
            _ => false,
        }
    }

    /// The value as an integer (reals truncated toward zero, saturating).
    pub fn as_int(&self) -> i64 {
        match self {
            Value::Int(i) => *i,
            Value::Real(x) => *x as i64,
            Value::Bool(b) => i64::from(*b),
            _ => 0,
        }
    }

    /// The elements as a slice: one element for scalars that are reals, the column-major data
    /// for matrices, empty for booleans and integers.
    pub fn as_slice(&self) -> &[f64] {
        match self {
            Value::Real(x) => std::slice::from_ref(x),
            Value::Vector(v) => v.as_slice(),
            Value::Matrix(m) => m.as_slice(),
            _ => &[],
        }
    }

    /// Overwrites the value in place from raw bits, in the layout recorders copy: reals as
    /// `f64::to_bits`, integers as two's complement, booleans 0/1, vectors and matrices element
    /// by element (column-major). Missing bits read as 0 (NaN for a real).
    pub fn load_bits(&mut self, data: &[u64]) {
        match self {
            Value::Bool(b) => *b = data.first().copied().unwrap_or(0) != 0,
            Value::Int(i) => *i = data.first().copied().unwrap_or(0) as i64,
            Value::Real(x) => *x = data.first().map(|b| f64::from_bits(*b)).unwrap_or(f64::NAN),
            Value::Vector(v) => fill_from_bits(v.as_mut_slice(), data),
            Value::Matrix(m) => fill_from_bits(m.as_mut_slice(), data),
        }
    }

    /// True when every real element is finite (booleans and integers always are).
    pub fn is_finite(&self) -> bool {
        match self {
            Value::Bool(_) | Value::Int(_) => true,
            _ => self.as_slice().iter().all(|x| x.is_finite()),
        }
    }
}

fn fill_from_bits(dst: &mut [f64], data: &[u64]) {
    for (d, b) in dst.iter_mut().zip(data) {
        *d = f64::from_bits(*b);
    }
}
