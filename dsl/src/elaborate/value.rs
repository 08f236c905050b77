//! Values of elaborated expressions: scalars, vectors and matrices of CAS expressions, with the
//! shape rules of the language.

use ocp_cas::{Context, ExprId};
use std::fmt;

/// The shape of a value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    /// A scalar.
    Scalar,
    /// A vector of length n.
    Vector(usize),
    /// A rows × cols matrix.
    Matrix(usize, usize),
}

impl fmt::Display for Shape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Shape::Scalar => write!(f, "a scalar"),
            Shape::Vector(n) => write!(f, "a vector of length {n}"),
            Shape::Matrix(r, c) => write!(f, "a {r}×{c} matrix"),
        }
    }
}

/// A scalar, vector or matrix of expressions.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// One expression.
    Scalar(ExprId),
    /// Elements in order.
    Vector(Vec<ExprId>),
    /// Row-major elements.
    Matrix {
        /// Number of rows.
        rows: usize,
        /// Number of columns.
        cols: usize,
        /// `rows × cols` elements, row by row.
        data: Vec<ExprId>,
    },
}

impl Value {
    /// The shape.
    pub fn shape(&self) -> Shape {
        match self {
            Value::Scalar(_) => Shape::Scalar,
            Value::Vector(v) => Shape::Vector(v.len()),
            Value::Matrix { rows, cols, .. } => Shape::Matrix(*rows, *cols),
        }
    }

    /// All elements, row-major.
    pub fn elems(&self) -> &[ExprId] {
        match self {
            Value::Scalar(e) => std::slice::from_ref(e),
            Value::Vector(v) => v,
            Value::Matrix { data, .. } => data,
        }
    }

    /// The same shape with elements mapped.
    pub fn map(&self, mut f: impl FnMut(ExprId) -> ExprId) -> Value {
        match self {
            Value::Scalar(e) => Value::Scalar(f(*e)),
            Value::Vector(v) => Value::Vector(v.iter().map(|&e| f(e)).collect()),
            Value::Matrix { rows, cols, data } => {
                Value::Matrix { rows: *rows, cols: *cols, data: data.iter().map(|&e| f(e)).collect() }
            }
        }
    }

    /// A value of `shape` with the given elements (row-major).
    pub fn with_shape(shape: Shape, data: Vec<ExprId>) -> Value {
        match shape {
            Shape::Scalar => Value::Scalar(data[0]),
            Shape::Vector(_) => Value::Vector(data),
            Shape::Matrix(rows, cols) => Value::Matrix { rows, cols, data },
        }
    }

    /// The scalar, if this is one.
    pub fn scalar(&self) -> Option<ExprId> {
        match self {
            Value::Scalar(e) => Some(*e),
            _ => None,
        }
    }

    /// Numeric elements, when every element is a constant: a number, or an expression of no
    /// symbol (`exp(1)`, `pi/2`), evaluated. The values may be ±∞ or NaN (`exp(1000)`); callers
    /// that need numbers check.
    pub fn numbers(&self, ctx: &Context) -> Option<Vec<f64>> {
        self.elems().iter().map(|&e| constant_value(ctx, e)).collect()
    }
}

/// The value of `e` when it is a constant: a number, or an expression of no symbol, evaluated.
pub fn constant_value(ctx: &Context, e: ExprId) -> Option<f64> {
    if let Some(n) = ctx.as_num(e) {
        return Some(n.to_f64());
    }
    ctx.free_symbols(&[e]).is_empty().then(|| ctx.eval_with(&[e], |_| f64::NAN)[0])
}

/// Printable element names of a value named `name` of `shape`.
pub(crate) fn element_names(name: &str, shape: Shape) -> Vec<String> {
    match shape {
        Shape::Scalar => vec![name.to_string()],
        Shape::Vector(n) => (0..n).map(|i| format!("{name}[{i}]")).collect(),
        Shape::Matrix(r, c) => (0..r * c).map(|k| format!("{name}[{},{}]", k / c, k % c)).collect(),
    }
}
