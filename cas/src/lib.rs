//! `ocp-cas`: the project's own computer algebra system.
//!
//! Owns: building, simplifying, differentiating, integrating, expanding and series-expanding
//! scalar expressions; flattening them to [`Tape`]s and interpreting those; printing single
//! expressions in Rust, C, WGSL, LaTeX and SymPy syntax (and reading SymPy syntax back).
//! Must not: know about robots, `.ocp` files, controllers or whole-program code generation
//! (those live in `ocp-dsl`, `ocp-backends` and `ocp-codegen`).
//!
//! # Model
//!
//! Expressions live in a [`Context`], an arena of hash-consed [`Node`]s addressed by [`ExprId`].
//! A node is created only through the builder methods on `Context` (`add`, `mul`, `pow`, `sin`,
//! `stumpff`, `select`, …), which put it into canonical form first and then intern it, so:
//!
//! * **Structural identity is id identity.** Two canonical expressions that are structurally
//!   equal have the same `ExprId` within a context. Equality of ids is therefore a sound (but not
//!   complete) test of mathematical equality.
//! * **Children precede parents.** A node's children have smaller ids; ascending id order is a
//!   topological order. Every pass is an iterative walk in that order (no recursion, no stack
//!   overflow on deep expressions) with per-node memoization, so passes are linear in DAG size.
//!
//! # What is canonical
//!
//! * Numbers: exact [`Rational`]s (i128 parts) and floats. Rational arithmetic is exact; on i128
//!   overflow it falls back to the nearest float. Any operation with a float yields a float.
//!   Numeric sub-expressions are folded (`2·3 → 6`, `(1/4)^(1/2) → 1/2`) unless the result is
//!   irrational for exact inputs (`2^(1/2)`, `sin(1)` stay symbolic).
//! * Sums are flat, hold at most one numeric term (first), and collect like terms:
//!   `x + 2x → 3x`, `x − x → 0`. Terms are ordered by id.
//! * Products are flat, hold at most one numeric coefficient (first, never 0 or 1), and collect
//!   powers of equal bases: `x·x → x²`, `x/x → 1`, `√x·√x → x`. Factors are ordered by id.
//! * Powers: `x^0 → 1`, `x^1 → x`, `1^x → 1`, `(x^a)^n → x^(a·n)` and `(x·y)^n → x^n y^n` for
//!   integer `n` only (so `(x²)^(1/2)` is *not* rewritten to `x`). `√x` is `x^(1/2)`.
//! * Functions: exact values at exact zero (`sin 0 = 0`, `cos 0 = 1`, `exp 0 = 1`, `log 1 = 0`,
//!   `c_n(0) = 1/n!`), symmetry (`sin(−a) = −sin a`, `cos(−a) = cos a`, `tan`, `abs`, `sign`
//!   likewise, with a sign rule stable under negation), `log(exp a) = a`, `|exp a| = exp a`,
//!   `min`/`max` with sorted arguments, comparisons and `select` folded on constant conditions,
//!   `select(c, a, a) = a`. Float arguments are evaluated.
//!
//! # What is *not* guaranteed
//!
//! * No expansion at construction: `(x + 1)² − x² − 2x − 1` is not zero until
//!   [`Context::expand`] distributes it. Canonical form is not a normal form.
//! * No trigonometric identities beyond symmetry (`sin² + cos²` stays) except through
//!   `expand` with product-to-sum.
//! * Cancellation `x/x → 1` and `x^a x^b → x^(a+b)` assume the expressions are defined (as every
//!   CAS does); `0/0`-type removable singularities are handled by writing them with the arc
//!   primitives ([`Context::stumpff`]) or guarded forms, not by simplification.
//! * Operand order follows ids, which depend on construction order; printed output is
//!   deterministic for a deterministic program but not independent of how it was built.
//! * Every pass has explicit budgets where it can grow ([`Context::expand`]), and
//!   reports an error instead of running away.
//!
//! # Numerics
//!
//! All evaluators ([`Context::eval`], [`Tape::eval`], constant folding) share [`numeric`], so they
//! round the same way. The arc primitives ([`arc`]) are evaluated to a few ulp for all `s ≥ 0`,
//! exactly at 0, by a Taylor series below a threshold and closed forms above it.

pub mod arc;
mod build;
mod diff;
mod eval;
pub mod expand;
pub mod expr;
mod functions;
pub mod integrate;
pub mod num;
pub mod numeric;
pub mod parse;
pub mod print;
pub mod quadrature;
pub mod series;
mod subs;
pub mod tape;
mod tape_eval;

pub use diff::KnownDerivatives;
pub use expr::{CmpOp, Context, ExprId, Fn1, Fn2, Node, NodeLimitExceeded, SymId};
pub use num::{Num, Rational};
pub use tape::{Op, Reg, Tape, TapeError, TapeStats};
pub use tape_eval::{Registers, TapeWorkspace};
