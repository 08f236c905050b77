//! Taylor series in one variable about 0, with symbolic coefficients.
//!
//! The expression is expanded node by node in truncated power-series arithmetic: sums and
//! products of series, division with cancellation of common leading powers (so removable
//! singularities such as `sin(x)/x` or `(x − sin x)/x³` expand correctly), and composition
//! `f(a₀ + T) = Σ f⁽ᵏ⁾(a₀) Tᵏ / k!` for every smooth function, with the derivatives taken
//! symbolically by [`Context::diff`]. Each intermediate series tracks how many of its leading
//! coefficients are known; the top-level routine raises the working order until the requested
//! order is reached.
//!
//! Coefficients are tested for zero after [`Context::expand`]; a coefficient that is zero only by
//! an identity `expand` does not know (e.g. `sin²a + cos²a − 1`) is treated as nonzero, which
//! can only make a division report [`SeriesError::Pole`], never give a wrong series.
//! Non-analytic nodes that depend on the variable (`abs`, `sign`, `min`, `max`, comparisons,
//! `select`, `atan2`, fractional powers of a series that vanishes at 0) are reported as errors.

use crate::expr::{Context, ExprId, Fn1, Node, SymId};
use std::fmt;

/// Why a series could not be computed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SeriesError {
    /// The expression has a pole (or a non-removable singularity) at 0.
    Pole,
    /// A node that is not analytic at 0 depends on the variable.
    NotAnalytic(&'static str),
    /// The working order needed exceeds the internal limit.
    OrderTooHigh(usize),
}

impl fmt::Display for SeriesError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SeriesError::Pole => write!(f, "the expression has a pole at the expansion point"),
            SeriesError::NotAnalytic(what) => {
                write!(f, "`{what}` of an expression of the series variable is not analytic there")
            }
            SeriesError::OrderTooHigh(n) => write!(f, "series would need working order {n}, above the limit"),
        }
    }
}

impl std::error::Error for SeriesError {}

/// Highest working order the series engine will use.
pub const MAX_WORKING_ORDER: usize = 256;

/// A truncated power series: `coeffs[k]` is the exact coefficient of `x^k` for `k < coeffs.len()`;
/// higher coefficients are unknown.
#[derive(Clone, Debug)]
struct Series {
    coeffs: Vec<ExprId>,
}

type Memo = rustc_hash::FxHashMap<ExprId, Result<Series, SeriesError>>;

impl Context {
    fn ser_zero_test(&mut self, c: ExprId) -> bool {
        if self.is_zero(c) {
            return true;
        }
        if self.as_num(c).is_some() {
            return false;
        }
        let e = self.ser_normalize(c);
        self.is_zero(e)
    }

    fn leading_zeros_cheap(&self, s: &Series) -> usize {
        s.coeffs.iter().take_while(|&&c| self.is_zero(c)).count()
    }

    fn ser_add(&mut self, a: &Series, b: &Series) -> Series {
        let n = a.coeffs.len().min(b.coeffs.len());
        Series { coeffs: (0..n).map(|k| self.add2(a.coeffs[k], b.coeffs[k])).collect() }
    }

    fn ser_mul(&mut self, a: &Series, b: &Series, cap: usize) -> Series {
        let (za, zb) = (self.leading_zeros_cheap(a), self.leading_zeros_cheap(b));
        let n = (a.coeffs.len() + zb).min(b.coeffs.len() + za).min(cap);
        let mut coeffs = Vec::with_capacity(n);
        for k in 0..n {
            let mut terms = Vec::new();
            for i in 0..=k {
                let j = k - i;
                if i >= a.coeffs.len() || j >= b.coeffs.len() {
                    continue;
                }
                let (x, y) = (a.coeffs[i], b.coeffs[j]);
                if self.is_zero(x) || self.is_zero(y) {
                    continue;
                }
                terms.push(self.mul2(x, y));
            }
            coeffs.push(self.add(&terms));
        }
        Series { coeffs }
    }

    /// Strips exactly-zero leading coefficients (after expansion); returns their count.
    fn ser_strip(&mut self, s: &Series) -> (usize, Series) {
        let mut z = 0;
        while z < s.coeffs.len() && self.ser_zero_test(s.coeffs[z]) {
            z += 1;
        }
        (z, Series { coeffs: s.coeffs[z..].to_vec() })
    }

    fn ser_div(&mut self, a: &Series, b: &Series) -> Result<Series, SeriesError> {
        let (zb, b1) = self.ser_strip(b);
        if b1.coeffs.is_empty() {
            return Err(SeriesError::Pole);
        }
        for k in 0..zb.min(a.coeffs.len()) {
            if !self.ser_zero_test(a.coeffs[k]) {
                return Err(SeriesError::Pole);
            }
        }
        let a1: Vec<ExprId> = a.coeffs.iter().skip(zb).copied().collect();
        let n = a1.len().min(b1.coeffs.len());
        let b0 = b1.coeffs[0];
        let inv_b0 = self.recip(b0);
        let mut q: Vec<ExprId> = Vec::with_capacity(n);
        for k in 0..n {
            let mut terms = vec![a1[k]];
            for j in 1..=k {
                if self.is_zero(b1.coeffs[j]) || self.is_zero(q[k - j]) {
                    continue;
                }
                let t = self.mul2(b1.coeffs[j], q[k - j]);
                terms.push(self.neg(t));
            }
            let s = self.add(&terms);
            q.push(self.mul2(s, inv_b0));
        }
        Ok(Series { coeffs: q })
    }

    /// `f(a)` for a smooth unary `f` given as an expression of the dummy symbol `y`.
    fn ser_compose(&mut self, f_of_y: ExprId, y: SymId, a: &Series) -> Series {
        let n = a.coeffs.len();
        if n == 0 {
            return Series { coeffs: Vec::new() };
        }
        let a0 = a.coeffs[0];
        let zero = self.zero();
        let mut t = a.clone();
        t.coeffs[0] = zero;
        // Σ_k f^(k)(a0)/k! T^k, T^k has k leading zeros so k < n suffices.
        let mut out = vec![zero; n];
        let mut deriv = f_of_y;
        let mut tk = Series { coeffs: (0..n).map(|k| if k == 0 { self.one() } else { zero }).collect() };
        let mut fact = 1i64;
        for k in 0..n {
            if k > 0 {
                deriv = self.diff(deriv, y);
                tk = self.ser_mul(&tk, &t, n);
                fact = fact.saturating_mul(k as i64);
            }
            let dk = self.substitute(deriv, y, a0);
            if self.is_zero(dk) {
                continue;
            }
            let fk = self.int(fact);
            let coef = self.div(dk, fk);
            for (j, &c) in tk.coeffs.iter().enumerate().take(n) {
                if self.is_zero(c) {
                    continue;
                }
                let term = self.mul2(coef, c);
                out[j] = self.add2(out[j], term);
            }
        }
        Series { coeffs: out }
    }

    fn ser_constant(&mut self, c: ExprId, n: usize) -> Series {
        let zero = self.zero();
        Series { coeffs: (0..n).map(|k| if k == 0 { c } else { zero }).collect() }
    }

    fn series_at_order(&mut self, e: ExprId, x: SymId, n: usize) -> Result<Series, SeriesError> {
        let order = self.reachable(&[e]);
        let dep = self.dependency_mask(&[e], x);
        let y = self.symbol_id("\u{1d466}__series_dummy");
        let ye = self.sym(y);
        let mut memo: Memo = rustc_hash::FxHashMap::default();
        for id in order {
            // Errors are stored, not raised: a node may fail on its own (x^-3) yet be fine
            // inside its parent (a quotient whose numerator vanishes to the same order).
            let s = self.ser_node(id, &dep, n, y, ye, &memo);
            memo.insert(id, s);
        }
        memo.remove(&e).expect("root is reachable")
    }

    fn ser_node(
        &mut self,
        id: ExprId,
        dep: &[bool],
        n: usize,
        y: SymId,
        ye: ExprId,
        memo: &Memo,
    ) -> Result<Series, SeriesError> {
        let get = |c: &ExprId| memo[c].clone();
        Ok(if !dep[id.index()] {
            self.ser_constant(id, n)
        } else {
            let node = self.node(id).clone();
            match node {
                Node::Sym(_) => {
                    let zero = self.zero();
                    let one = self.one();
                    Series { coeffs: (0..n).map(|k| if k == 1 { one } else { zero }).collect() }
                }
                Node::Num(_) => unreachable!("numbers do not depend on the variable"),
                Node::Add(xs) => {
                    let mut acc = get(&xs[0])?;
                    for c in &xs[1..] {
                        let s = get(c)?;
                        acc = self.ser_add(&acc, &s);
                    }
                    acc
                }
                Node::Mul(xs) => {
                    // Factors with negative integer powers form a denominator, so that
                    // leading powers cancel by division (Laurent parts never appear).
                    let one = self.one();
                    let mut num = self.ser_constant(one, n);
                    let mut den = num.clone();
                    for &f in xs.iter() {
                        let neg_power = match self.node(f) {
                            Node::Pow(b, p) => self
                                .as_num(*p)
                                .and_then(|q| q.as_i64())
                                .filter(|k| (-64..0).contains(k))
                                .map(|k| (*b, -k)),
                            _ => None,
                        };
                        match neg_power {
                            Some((b, k)) if dep[b.index()] => {
                                let sb = get(&b)?;
                                let pk = self.int(k);
                                let bk = self.ser_pow(&sb, pk, y, ye)?;
                                den = self.ser_mul(&den, &bk, usize::MAX);
                            }
                            _ => {
                                let s = get(&f)?;
                                num = self.ser_mul(&num, &s, usize::MAX);
                            }
                        }
                    }
                    self.ser_div(&num, &den)?
                }
                Node::Pow(b, p) => {
                    let sb = get(&b)?;
                    if dep[p.index()] {
                        // b^p = exp(p log b)
                        let lb = self.log(ye);
                        let ls = self.ser_compose(lb, y, &sb);
                        let sp = get(&p)?;
                        let prod = self.ser_mul(&sp, &ls, usize::MAX);
                        let ex = self.exp(ye);
                        self.ser_compose(ex, y, &prod)
                    } else {
                        self.ser_pow(&sb, p, y, ye)?
                    }
                }
                Node::Fn1(f, a) => {
                    if matches!(f, Fn1::Abs | Fn1::Sign) {
                        return Err(SeriesError::NotAnalytic(f.name()));
                    }
                    let sa = get(&a)?;
                    if f == Fn1::Log && self.ser_zero_test(sa.coeffs[0]) {
                        return Err(SeriesError::Pole);
                    }
                    if f == Fn1::Tan {
                        // tan = sin / cos keeps the derivatives small.
                        let s = self.sin(ye);
                        let c = self.cos(ye);
                        let ss = self.ser_compose(s, y, &sa);
                        let cs = self.ser_compose(c, y, &sa);
                        self.ser_div(&ss, &cs)?
                    } else {
                        let fy = self.fn1(f, ye);
                        self.ser_compose(fy, y, &sa)
                    }
                }
                Node::Stumpff(k, a) => {
                    let sa = get(&a)?;
                    let fy = self.stumpff(k, ye);
                    self.ser_compose(fy, y, &sa)
                }
                Node::Fn2(f, ..) => return Err(SeriesError::NotAnalytic(f.name())),
                Node::Cmp(..) => return Err(SeriesError::NotAnalytic("comparison")),
                Node::Select(..) => return Err(SeriesError::NotAnalytic("select")),
            }
        })
    }

    fn ser_pow(&mut self, sb: &Series, p: ExprId, y: SymId, ye: ExprId) -> Result<Series, SeriesError> {
        let pn = self.as_num(p);
        // Nonnegative integer powers: repeated multiplication keeps the precision bookkeeping exact.
        if let Some(k) = pn.and_then(|n| n.as_i64()) {
            if (0..=64).contains(&k) {
                let n = sb.coeffs.len();
                let one = self.one();
                let mut acc = self.ser_constant(one, n);
                for _ in 0..k {
                    acc = self.ser_mul(&acc, sb, usize::MAX);
                }
                return Ok(acc);
            }
        }
        let (z, rest) = self.ser_strip(sb);
        if rest.coeffs.is_empty() {
            return Err(SeriesError::Pole);
        }
        let fy = self.pow(ye, p);
        let body = self.ser_compose(fy, y, &rest);
        if z == 0 {
            return Ok(body);
        }
        // b = x^z B with B(0) ≠ 0: b^p = x^(z p) B^p when z·p is a nonnegative integer and the
        // identity (x^z)^p = x^(zp) holds for all real x (p integer, or z·p even).
        let pr = pn.and_then(|n| n.as_rational()).ok_or(SeriesError::NotAnalytic("power"))?;
        let zp = pr.checked_mul(crate::num::Rational::int(z as i128)).ok_or(SeriesError::Pole)?;
        let Some(shift) = zp.as_i64() else { return Err(SeriesError::NotAnalytic("power")) };
        if shift < 0 {
            return Err(SeriesError::Pole);
        }
        if !(pr.is_integer() || shift % 2 == 0) {
            return Err(SeriesError::NotAnalytic("power"));
        }
        let zero = self.zero();
        let mut coeffs = vec![zero; shift as usize];
        coeffs.extend(body.coeffs);
        Ok(Series { coeffs })
    }

    fn ser_normalize(&mut self, c: ExprId) -> ExprId {
        self.expand(c)
    }

    /// The Taylor coefficients `c_0 … c_order` of `e` in `x` about 0, each expanded.
    pub fn taylor_coeffs(&mut self, e: ExprId, x: SymId, order: usize) -> Result<Vec<ExprId>, SeriesError> {
        let want = order + 1;
        let mut work = want;
        loop {
            if work > MAX_WORKING_ORDER {
                return Err(SeriesError::OrderTooHigh(work));
            }
            let s = self.series_at_order(e, x, work)?;
            if s.coeffs.len() >= want {
                return Ok(s.coeffs[..want].iter().map(|&c| self.ser_normalize(c)).collect());
            }
            work += want - s.coeffs.len();
        }
    }

    /// The Taylor polynomial `Σ_{k ≤ order} c_k x^k` of `e` about `x = 0`.
    pub fn taylor(&mut self, e: ExprId, x: SymId, order: usize) -> Result<ExprId, SeriesError> {
        let cs = self.taylor_coeffs(e, x, order)?;
        let xe = self.sym(x);
        let terms: Vec<ExprId> = cs
            .into_iter()
            .enumerate()
            .map(|(k, c)| {
                let p = self.powi(xe, k as i64);
                self.mul2(c, p)
            })
            .collect();
        Ok(self.add(&terms))
    }
}

#[cfg(test)]
mod tests {
    use crate::{Context, Num, Rational};

    fn rat(c: &Context, e: crate::ExprId) -> Option<Rational> {
        c.as_num(e).and_then(|n: Num| n.as_rational())
    }

    #[test]
    fn removable_singularities_expand() {
        let mut c = Context::new();
        let x = c.symbol("x");
        let xs = c.as_sym(x).unwrap();
        // (x − sin x)/x³ = 1/6 − x²/120 + x⁴/5040 − …
        let s = c.sin(x);
        let num = c.sub(x, s);
        let x3 = c.powi(x, 3);
        let e = c.div(num, x3);
        let cs = c.taylor_coeffs(e, xs, 4).unwrap();
        assert_eq!(rat(&c, cs[0]), Rational::new(1, 6));
        assert_eq!(rat(&c, cs[1]), Some(Rational::ZERO));
        assert_eq!(rat(&c, cs[2]), Rational::new(-1, 120));
        assert_eq!(rat(&c, cs[4]), Rational::new(1, 5040));
    }

    #[test]
    fn poles_are_reported() {
        let mut c = Context::new();
        let x = c.symbol("x");
        let xs = c.as_sym(x).unwrap();
        let s = c.cos(x);
        let e = c.div(s, x);
        assert!(c.taylor(e, xs, 3).is_err());
    }
}
