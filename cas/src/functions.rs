//! The scalar functions and comparisons of the CAS ([`Fn1`], [`Fn2`], [`CmpOp`]): the operators
//! of [`crate::Node`] and of [`crate::Op`], shared by the expression DAG, the numerics and the
//! printers. (A module of its own, below all three, so that none of them imports another in a
//! circle.)

/// Unary functions.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub enum Fn1 {
    /// Sine.
    Sin,
    /// Cosine.
    Cos,
    /// Tangent.
    Tan,
    /// Natural exponential.
    Exp,
    /// Natural logarithm.
    Log,
    /// Absolute value.
    Abs,
    /// Sign: -1, 0 or 1 (the derivative of `abs`; its own derivative is zero).
    Sign,
}

impl Fn1 {
    /// Every unary function.
    pub const ALL: [Fn1; 7] = [Fn1::Sin, Fn1::Cos, Fn1::Tan, Fn1::Exp, Fn1::Log, Fn1::Abs, Fn1::Sign];

    /// Lower-case name as in most languages (`sin`, `cos`, …, `sign`).
    pub fn name(self) -> &'static str {
        match self {
            Fn1::Sin => "sin",
            Fn1::Cos => "cos",
            Fn1::Tan => "tan",
            Fn1::Exp => "exp",
            Fn1::Log => "log",
            Fn1::Abs => "abs",
            Fn1::Sign => "sign",
        }
    }
}

/// Binary functions.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub enum Fn2 {
    /// `atan2(y, x)`, the angle of the point (x, y).
    Atan2,
    /// Minimum.
    Min,
    /// Maximum.
    Max,
}

impl Fn2 {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Fn2::Atan2 => "atan2",
            Fn2::Min => "min",
            Fn2::Max => "max",
        }
    }
}

/// Comparison operators; a comparison evaluates to 1.0 (true) or 0.0 (false).
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub enum CmpOp {
    /// `<`
    Lt,
    /// `<=`
    Le,
    /// `>`
    Gt,
    /// `>=`
    Ge,
    /// `==`
    Eq,
    /// `!=`
    Ne,
}

impl CmpOp {
    /// The operator as written in C-like languages.
    pub fn symbol(self) -> &'static str {
        match self {
            CmpOp::Lt => "<",
            CmpOp::Le => "<=",
            CmpOp::Gt => ">",
            CmpOp::Ge => ">=",
            CmpOp::Eq => "==",
            CmpOp::Ne => "!=",
        }
    }

    /// Applies the comparison.
    pub fn apply(self, a: f64, b: f64) -> bool {
        match self {
            CmpOp::Lt => a < b,
            CmpOp::Le => a <= b,
            CmpOp::Gt => a > b,
            CmpOp::Ge => a >= b,
            CmpOp::Eq => a == b,
            CmpOp::Ne => a != b,
        }
    }
}
