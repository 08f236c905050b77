//! The built-in functions and constants, declared once: their names, how many arguments each
//! takes, and what it does (evaluated in `expr.rs`). Built-in names cannot be redefined,
//! and they are among the suggestions for a misspelt name.

use ocp_cas::{Context, ExprId};

/// What a built-in function does.
#[derive(Clone, Copy)]
pub(crate) enum Builtin {
    /// A scalar function applied to every element (`sin`, `sqrt`, …).
    Elementwise(fn(&mut Context, ExprId) -> ExprId),
    /// `atan2(y, x)` of two scalars.
    Atan2,
    /// The smallest of two or more scalars.
    Min,
    /// The largest of two or more scalars.
    Max,
    /// The sum of the elements.
    Sum,
    /// The dot product of two vectors.
    Dot,
    /// `quad(v, W)` = vᵀ W v.
    Quad,
    /// A diagonal matrix of a vector or of scalars.
    Diag,
    /// A vector of zeros of a constant length.
    Zeros,
    /// A vector of ones of a constant length.
    Ones,
    /// The identity matrix of a constant size.
    Eye,
    /// The transpose (a vector becomes a column).
    Transpose,
    /// `stumpff(n, x)`: the Stumpff function of constant order `n`.
    Stumpff,
    /// `prev(u)`: the previous step's input.
    Prev,
}

/// One built-in function.
#[derive(Clone, Copy)]
pub(crate) struct BuiltinFunction {
    /// Its name.
    pub(crate) name: &'static str,
    /// Fewest arguments.
    pub(crate) min_args: usize,
    /// Most arguments (`usize::MAX`: any number).
    pub(crate) max_args: usize,
    /// What it does.
    pub(crate) builtin: Builtin,
}

const fn f(name: &'static str, min_args: usize, max_args: usize, builtin: Builtin) -> BuiltinFunction {
    BuiltinFunction { name, min_args, max_args, builtin }
}

/// Every built-in function (the order is the order of suggestions among equals).
pub(crate) const BUILTIN_FUNCTIONS: &[BuiltinFunction] = &[
    f("sin", 1, 1, Builtin::Elementwise(Context::sin)),
    f("cos", 1, 1, Builtin::Elementwise(Context::cos)),
    f("tan", 1, 1, Builtin::Elementwise(Context::tan)),
    f("exp", 1, 1, Builtin::Elementwise(Context::exp)),
    f("log", 1, 1, Builtin::Elementwise(Context::log)),
    f("sqrt", 1, 1, Builtin::Elementwise(Context::sqrt)),
    f("abs", 1, 1, Builtin::Elementwise(Context::abs)),
    f("sign", 1, 1, Builtin::Elementwise(Context::sign)),
    f("atan2", 2, 2, Builtin::Atan2),
    f("min", 2, usize::MAX, Builtin::Min),
    f("max", 2, usize::MAX, Builtin::Max),
    f("sum", 1, 1, Builtin::Sum),
    f("dot", 2, 2, Builtin::Dot),
    f("quad", 2, 2, Builtin::Quad),
    f("diag", 1, usize::MAX, Builtin::Diag),
    f("zeros", 1, 1, Builtin::Zeros),
    f("ones", 1, 1, Builtin::Ones),
    f("eye", 1, 1, Builtin::Eye),
    f("transpose", 1, 1, Builtin::Transpose),
    f("stumpff", 2, 2, Builtin::Stumpff),
    f("prev", 1, 1, Builtin::Prev),
];

/// The built-in constants.
pub(crate) const BUILTIN_CONSTANTS: &[(&str, f64)] = &[("pi", std::f64::consts::PI)];

/// The built-in function `name`.
pub(crate) fn builtin_function(name: &str) -> Option<&'static BuiltinFunction> {
    BUILTIN_FUNCTIONS.iter().find(|b| b.name == name)
}

/// The value of the built-in constant `name`.
pub(crate) fn builtin_constant(name: &str) -> Option<f64> {
    BUILTIN_CONSTANTS.iter().find(|(n, _)| *n == name).map(|(_, x)| *x)
}

/// Whether `name` is a built-in function or constant (and so cannot be defined).
pub(crate) fn is_builtin_name(name: &str) -> bool {
    builtin_constant(name).is_some() || builtin_function(name).is_some()
}

/// Every built-in name, functions first.
pub(crate) fn builtin_names() -> impl Iterator<Item = &'static str> {
    BUILTIN_FUNCTIONS.iter().map(|b| b.name).chain(BUILTIN_CONSTANTS.iter().map(|(n, _)| *n))
}
