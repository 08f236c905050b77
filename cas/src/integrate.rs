//! Exact integration of polynomial × trig sums, and symbolic Gauss–Legendre quadrature.
//!
//! # Supported integrands
//!
//! [`Context::antiderivative`] and [`Context::integrate_definite`] first expand the integrand
//! with [`ExpandOptions::trig_products`] (so products and powers of `sin`/`cos` become sums of
//! single `sin`/`cos` terms and `(x + c)²` factors are distributed). Every term of the expanded
//! sum must then read
//!
//! ```text
//! c · x^k · T(a·x + b)
//! ```
//!
//! with `c`, `a`, `b` free of `x` (any symbolic expressions), `k ≥ 0` an exact integer, and `T`
//! one of `sin`, `cos` or absent. A term's factors are sorted into the three parts: factors free
//! of `x` go to `c`, `x` and `x^n` add to `k`, and at most one `sin`/`cos` factor whose argument
//! depends on `x` is `T`. Linearity of the argument `θ` is detected by differentiation
//! (`a = ∂θ/∂x` must be free of `x`, `b = θ|_{x=0}`) and then confirmed by checking that
//! `θ − (a·x + b)` expands to exactly zero (this rejects arguments such as `sign(x)`, whose
//! derivative is zero without being constant). When `a` is literally the number 0, `T(b)` is a
//! constant factor. Anything else is reported as [`IntegrateError::Unsupported`], never a panic.
//!
//! # Closed form
//!
//! Repeated integration by parts gives, with `θ = a x + b` and `T_m(θ) = T(θ − mπ/2)` the `m`-th
//! antiderivative of `T` in `θ` (`sin → −cos → −sin → cos`, `cos → sin → −cos → −sin`),
//!
//! ```text
//! ∫ x^k T(θ) dx = Σ_{j=0..k} (−1)^j · k!/(k−j)! · x^{k−j} · a^{−(j+1)} · T_{j+1}(θ)
//! ```
//!
//! and `∫ x^k dx = x^{k+1}/(k+1)`. The coefficients `k!/(k−j)!` are exact, so rational inputs
//! give exact results (`∫_0^1 x³ dx = 1/4`).
//!
//! **Removable singularity at `a = 0`.** The closed form carries `a^{−(j+1)}`; when `a` is a
//! symbolic expression that *evaluates* to zero (or nearly so), the terms cancel to the correct
//! finite limit only in exact arithmetic. In floating point the cancellation loses about
//! `k!/|a|^{k+1}` relative to the scale of the integral, so evaluate such results only for `a`
//! bounded away from 0, or wrap them in a guarded form (a `select` on `|a|`, or the Stumpff arc
//! primitives) before code generation.

use crate::expand::{ExpandError, ExpandOptions};
use crate::expr::{Context, ExprId, Fn1, Node, SymId};
use crate::num::{Num, Rational};
use std::fmt;
use std::ops::Mul as _;

/// Why [`Context::integrate_definite`] or [`Context::antiderivative`] failed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum IntegrateError {
    /// A term of the expanded integrand is not of the form `c · x^k · T(a·x + b)`.
    Unsupported {
        /// The offending term, printed in a simple infix syntax (truncated when long).
        term: String,
    },
    /// Expanding the integrand (or the closed form's polynomial degree) exceeded the budget.
    Expand(ExpandError),
}

impl fmt::Display for IntegrateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IntegrateError::Unsupported { term } => {
                write!(f, "cannot integrate the term {term} in closed form (not c·x^k·sin/cos(a·x + b))")
            }
            IntegrateError::Expand(e) => write!(f, "integrand expansion failed: {e}"),
        }
    }
}

impl std::error::Error for IntegrateError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            IntegrateError::Expand(e) => Some(e),
            IntegrateError::Unsupported { .. } => None,
        }
    }
}

impl From<ExpandError> for IntegrateError {
    fn from(e: ExpandError) -> IntegrateError {
        IntegrateError::Expand(e)
    }
}

/// `T(θ − mπ/2)` as `(sign, function)` with `T(θ − mπ/2) = sign · function(θ)`.
fn rotate(t: Fn1, m: usize) -> (i64, Fn1) {
    match (t, m % 4) {
        (Fn1::Sin, 0) => (1, Fn1::Sin),
        (Fn1::Sin, 1) => (-1, Fn1::Cos),
        (Fn1::Sin, 2) => (-1, Fn1::Sin),
        (Fn1::Sin, _) => (1, Fn1::Cos),
        (_, 0) => (1, Fn1::Cos),
        (_, 1) => (1, Fn1::Sin),
        (_, 2) => (-1, Fn1::Cos),
        _ => (-1, Fn1::Sin),
    }
}

impl Context {
    /// An antiderivative of `f` with respect to `x` (without constant), for integrands that
    /// expand to sums of `c · x^k · T(a·x + b)`; see the [module documentation](crate::integrate).
    /// The result carries `a^{−(j+1)}` factors (a removable singularity at `a = 0`).
    pub fn antiderivative(&mut self, f: ExprId, x: SymId) -> Result<ExprId, IntegrateError> {
        let opts = ExpandOptions { trig_products: true, ..ExpandOptions::default() };
        let g = self.expand_with(f, &opts)?;
        let dep = self.dependency_mask(&[g], x);
        let terms: Vec<ExprId> = match self.node(g) {
            Node::Add(ts) => ts.to_vec(),
            _ => vec![g],
        };
        let mut out = Vec::with_capacity(terms.len());
        for t in terms {
            out.push(self.integrate_term(t, x, &dep, &opts)?);
        }
        Ok(self.add(&out))
    }

    /// `∫_lo^hi f dx` in closed form, as `F(hi) − F(lo)` for the [`Context::antiderivative`] `F`.
    /// Exact for exact inputs; symbolic coefficients, frequencies, phases and limits are allowed.
    /// The result has a removable singularity where a trig argument's slope `a` vanishes (see the
    /// [module documentation](crate::integrate)). Errors when a term is not supported; use
    /// [`Context::integrate_gauss_legendre`] for such integrands.
    pub fn integrate_definite(
        &mut self,
        f: ExprId,
        x: SymId,
        lo: ExprId,
        hi: ExprId,
    ) -> Result<ExprId, IntegrateError> {
        let big_f = self.antiderivative(f, x)?;
        let at_hi = self.substitute(big_f, x, hi);
        let at_lo = self.substitute(big_f, x, lo);
        Ok(self.sub(at_hi, at_lo))
    }

    /// The `n`-point Gauss–Legendre approximation of `∫_lo^hi f dx` as an expression:
    /// `(hi−lo)/2 · Σ_i w_i f((lo+hi)/2 + (hi−lo)/2 · t_i)` with the nodes `t_i` and weights `w_i`
    /// of [`crate::quadrature::gauss_legendre`] as float constants. Works for any integrand (the
    /// result has `n` copies of `f`); exact for polynomials of degree up to `2n − 1`. `n = 0`
    /// gives 0.
    pub fn integrate_gauss_legendre(&mut self, f: ExprId, x: SymId, lo: ExprId, hi: ExprId, n: usize) -> ExprId {
        let (nodes, weights) = crate::quadrature::gauss_legendre(n);
        let half = self.rational(1, 2);
        let sum = self.add2(lo, hi);
        let mid = self.mul2(half, sum);
        let width = self.sub(hi, lo);
        let half_width = self.mul2(half, width);
        let mut terms = Vec::with_capacity(n);
        for (&t, &w) in nodes.iter().zip(&weights) {
            let tt = self.float(t);
            let off = self.mul2(tt, half_width);
            let point = self.add2(mid, off);
            let fx = self.substitute(f, x, point);
            let ww = self.float(w);
            terms.push(self.mul2(ww, fx));
        }
        let s = self.add(&terms);
        self.mul2(half_width, s)
    }

    fn unsupported(&self, t: ExprId) -> IntegrateError {
        const CAP: usize = 200;
        let text = crate::print::sympy(self, t);
        let term =
            if text.chars().count() > CAP { text.chars().take(CAP).chain("…".chars()).collect() } else { text };
        IntegrateError::Unsupported { term }
    }

    /// Closed-form antiderivative of one term of an expanded integrand; `dep` is the dependency
    /// mask on `x` of the whole integrand.
    fn integrate_term(
        &mut self,
        t: ExprId,
        x: SymId,
        dep: &[bool],
        opts: &ExpandOptions,
    ) -> Result<ExprId, IntegrateError> {
        let xe = self.sym(x);
        if !dep[t.index()] {
            return Ok(self.mul2(t, xe));
        }
        let factors: Vec<ExprId> = match self.node(t) {
            Node::Mul(xs) => xs.to_vec(),
            _ => vec![t],
        };
        let mut c: Vec<ExprId> = Vec::with_capacity(factors.len());
        let mut k: i64 = 0;
        let mut trig: Option<(Fn1, ExprId)> = None;
        for f in factors {
            if !dep[f.index()] {
                c.push(f);
                continue;
            }
            match self.node(f) {
                Node::Sym(s) if *s == x => k += 1,
                Node::Pow(b, e) if *b == xe => match self.as_num(*e).and_then(|n| n.as_i64()) {
                    Some(n) if n >= 0 => k += n,
                    _ => return Err(self.unsupported(t)),
                },
                Node::Fn1(g @ (Fn1::Sin | Fn1::Cos), arg) if trig.is_none() => trig = Some((*g, *arg)),
                _ => return Err(self.unsupported(t)),
            }
        }
        let n_terms = usize::try_from(k).unwrap_or(usize::MAX).saturating_add(1);
        if n_terms > opts.max_terms {
            return Err(ExpandError::TooManyTerms { terms: n_terms, max_terms: opts.max_terms }.into());
        }
        let mut trig_part = None;
        if let Some((g, arg)) = trig {
            let a = self.diff(arg, x);
            if self.depends_on(a, x) {
                return Err(self.unsupported(t));
            }
            let zero = self.zero();
            let b = self.substitute(arg, x, zero);
            let ax = self.mul2(a, xe);
            let lin = self.add2(ax, b);
            let rem = self.sub(arg, lin);
            let rem = self.expand_with(rem, &ExpandOptions { trig_products: false, ..opts.clone() })?;
            if !self.is_zero(rem) {
                return Err(self.unsupported(t));
            }
            if self.is_zero(a) {
                let tb = self.fn1(g, b);
                c.push(tb);
            } else {
                trig_part = Some((g, arg, a));
            }
        }
        let cpart = self.mul(&c);
        let Some((g, arg, a)) = trig_part else {
            // ∫ c x^k dx = c x^{k+1} / (k+1)
            let p = self.powi(xe, k + 1);
            let inv = Rational::new(1, i128::from(k) + 1).map_or(Num::float(1.0 / (k as f64 + 1.0)), Num::Rat);
            let inv = self.num(inv);
            return Ok(self.mul(&[cpart, inv, p]));
        };
        let mut out = Vec::with_capacity(n_terms);
        let mut falling = Num::ONE; // k!/(k−j)!
        for j in 0..=k {
            let (s, fun) = rotate(g, (j + 1) as usize);
            let sign = if j % 2 == 1 { -s } else { s };
            let coef = falling.mul(Num::Rat(Rational::int(i128::from(sign))));
            let coef = self.num(coef);
            let xp = self.powi(xe, k - j);
            let ap = self.powi(a, -(j + 1));
            let tf = self.fn1(fun, arg);
            out.push(self.mul(&[coef, cpart, xp, ap, tf]));
            falling = falling.mul(Num::Rat(Rational::int(i128::from(k - j))));
        }
        Ok(self.add(&out))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polynomials_are_exact() {
        let mut c = Context::new();
        let x = c.symbol("x");
        let xs = c.as_sym(x).unwrap();
        let x3 = c.powi(x, 3);
        let zero = c.zero();
        let one = c.one();
        let r = c.integrate_definite(x3, xs, zero, one).unwrap();
        assert_eq!(c.as_num(r), Some(Num::Rat(Rational::new(1, 4).unwrap())));
        // ∫_0^2 (x+1)² dx = 26/3
        let s = c.add2(x, one);
        let sq = c.powi(s, 2);
        let two = c.int(2);
        let r = c.integrate_definite(sq, xs, zero, two).unwrap();
        assert_eq!(c.as_num(r), Some(Num::Rat(Rational::new(26, 3).unwrap())));
    }

    #[test]
    fn trig_terms() {
        let mut c = Context::new();
        let x = c.symbol("x");
        let xs = c.as_sym(x).unwrap();
        // ∫ x sin x = sin x − x cos x
        let s = c.sin(x);
        let f = c.mul2(x, s);
        let big_f = c.antiderivative(f, xs).unwrap();
        let co = c.cos(x);
        let xc = c.mul2(x, co);
        let expect = c.sub(s, xc);
        assert_eq!(big_f, expect);
        // d/dx F = f after expansion, for a symbolic frequency and phase.
        let p = c.symbol("p");
        let q = c.symbol("q");
        let px = c.mul2(p, x);
        let arg = c.add2(px, q);
        let ca = c.cos(arg);
        let x4 = c.powi(x, 4);
        let g = c.mul(&[x4, ca, q]);
        let big_g = c.antiderivative(g, xs).unwrap();
        let dg = c.diff(big_g, xs);
        let back = c.sub(dg, g);
        let back = c.expand(back);
        assert!(c.is_zero(back), "{}", crate::print::sympy(&c, back));
    }

    #[test]
    fn unsupported_terms_are_errors() {
        let mut c = Context::new();
        let x = c.symbol("x");
        let xs = c.as_sym(x).unwrap();
        let zero = c.zero();
        let one = c.one();
        let x2 = c.powi(x, 2);
        let e = c.exp(x2);
        let err = c.integrate_definite(e, xs, zero, one).unwrap_err();
        assert_eq!(err, IntegrateError::Unsupported { term: "exp(x**2)".into() });
        let r = c.recip(x);
        assert!(matches!(c.antiderivative(r, xs), Err(IntegrateError::Unsupported { .. })));
        let sg = c.sign(x);
        let s = c.sin(sg);
        assert!(matches!(c.antiderivative(s, xs), Err(IntegrateError::Unsupported { .. })));
        let s = c.sin(x2);
        let err = c.antiderivative(s, xs).unwrap_err();
        assert!(err.to_string().contains("sin(x**2)"));
    }
}
