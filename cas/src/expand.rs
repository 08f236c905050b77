//! Algebraic expansion: distribution of products over sums, multinomial expansion of positive
//! integer powers of sums, and (optionally) product-to-sum reduction of `sin`/`cos` products.
//!
//! # Algorithm
//!
//! [`Context::expand_with`] walks the DAG once, bottom-up in ascending id (topological) order, and
//! memoizes the expanded form of every node, so shared sub-expressions are expanded once and no
//! step recurses on expression depth. The expanded form of a node is a canonical sum of *clean
//! terms*: products with no sum among their factors and no positive integer power of a sum.
//!
//! * `Add`: the canonical sum of the expanded children (flattening and collection are done by
//!   [`Context::add`]).
//! * `Mul`: the non-sum factors are multiplied into one term, then the term list is multiplied
//!   by each sum factor in turn (Cartesian product of term lists), collecting like terms after
//!   every step so that intermediate lists stay as small as the result allows.
//! * `Pow(sum, n)` with an exact integer `n ≥ 2`: repeated multiplication of the term list by
//!   the base's terms (the multinomial expansion, collected step by step).
//! * Everything else (functions, other powers, …) is rebuilt over the expanded children; in
//!   particular the arguments of `sin`/`cos` are distributed, so like arguments are recognized
//!   by id.
//!
//! With [`ExpandOptions::trig_products`], every term produced at a product or power is reduced by
//! the product-to-sum identities until it holds at most one `sin` or `cos` factor:
//! `sin A sin B = (cos(A−B) − cos(A+B))/2`, `cos A cos B = (cos(A−B) + cos(A+B))/2`,
//! `sin A cos B = (sin(A+B) + sin(A−B))/2`. The new arguments are built with [`Context::add`] /
//! [`Context::sub`], whose canonical form folds `sin 0 = 0`, `cos 0 = 1` and `sin(−u) = −sin u`,
//! so for example `sin² x + cos² x` expands to exactly `1`.
//!
//! # Budget
//!
//! Expansion can grow exponentially, so it runs under a budget in the style of egg's runner
//! limits: no sum, no raw (uncollected) product of two term lists, no trig reduction and no
//! exponent of an expanded power may exceed [`ExpandOptions::max_terms`] terms. When one would,
//! the pass stops at once and reports [`ExpandError::TooManyTerms`]; it never runs away.

use crate::expr::{Context, ExprId, Fn1, Node};
use crate::num::{Num, Rational};
use rustc_hash::FxHashMap;
use std::collections::BTreeMap;
use std::fmt;
use std::ops::{Add as _, Mul as _};

/// How deep a freshly built product that is not yet expanded (for example `√s · √s → s` for a
/// sum `s`) may be re-expanded before it is kept as it is.
const MAX_REEXPAND_DEPTH: u32 = 8;

/// Options for [`Context::expand_with`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ExpandOptions {
    /// Reduce products of `sin`/`cos` factors (including positive integer powers such as
    /// `sin(a)³`) by the product-to-sum identities until every term has at most one `sin` or `cos`
    /// factor.
    pub trig_products: bool,
    /// The largest number of terms any sum, any raw product of two term lists, or any trig
    /// reduction may have (and the largest exponent of a sum that is expanded).
    pub max_terms: usize,
}

impl Default for ExpandOptions {
    /// No trig reduction, a budget of 100 000 terms.
    fn default() -> ExpandOptions {
        ExpandOptions { trig_products: false, max_terms: 100_000 }
    }
}

/// Why [`Context::expand_with`] stopped.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ExpandError {
    /// A sum (or a product of sums, or a trig reduction) would exceed the term budget.
    TooManyTerms {
        /// The number of terms that was about to be produced (a lower bound for the result).
        terms: usize,
        /// The budget in force ([`ExpandOptions::max_terms`]).
        max_terms: usize,
    },
}

impl fmt::Display for ExpandError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ExpandError::TooManyTerms { terms, max_terms } => {
                write!(f, "expansion needs {terms} terms, more than the budget of {max_terms}")
            }
        }
    }
}

impl std::error::Error for ExpandError {}

fn too_many(terms: usize, opts: &ExpandOptions) -> ExpandError {
    ExpandError::TooManyTerms { terms, max_terms: opts.max_terms }
}

impl Context {
    /// Expands `e` with the default [`ExpandOptions`] (distribution and powers of sums, no trig
    /// reduction, a budget of 100 000 terms). When the budget would be exceeded, `e` is returned
    /// unchanged; use [`Context::expand_with`] to see the error.
    pub fn expand(&mut self, e: ExprId) -> ExprId {
        self.expand_with(e, &ExpandOptions::default()).unwrap_or(e)
    }

    /// Expands `e`: distributes products over sums, expands positive integer powers of sums and,
    /// with [`ExpandOptions::trig_products`], reduces products of `sin`/`cos` to sums. See the
    /// [module documentation](crate::expand) for the algorithm and the budget.
    pub fn expand_with(&mut self, e: ExprId, opts: &ExpandOptions) -> Result<ExprId, ExpandError> {
        self.expand_at_depth(e, opts, 0)
    }

    fn expand_at_depth(&mut self, e: ExprId, opts: &ExpandOptions, depth: u32) -> Result<ExprId, ExpandError> {
        let order = self.reachable(&[e]);
        // A map rather than a vector indexed by id: `e` may be small in a large arena.
        let mut memo: FxHashMap<ExprId, ExprId> = FxHashMap::default();
        let mut kids: Vec<ExprId> = Vec::new();
        for id in order {
            let node = self.node(id).clone();
            kids.clear();
            node.for_each_child(|c| kids.push(memo[&c]));
            let out = match node {
                Node::Num(_) | Node::Sym(_) => id,
                Node::Add(_) => {
                    let s = self.add(&kids);
                    self.check_len(s, opts)?;
                    s
                }
                Node::Mul(_) => self.expand_product(&kids, opts, depth)?,
                Node::Pow(..) => {
                    let (b, ex) = (kids[0], kids[1]);
                    let n = self.as_num(ex).and_then(|n| n.as_i64());
                    match (self.node(b), n) {
                        (Node::Add(_), Some(n)) if n >= 2 => self.expand_power(b, n, opts, depth)?,
                        _ => {
                            let p = self.pow(b, ex);
                            let mut out = Vec::new();
                            self.finish_term(p, opts, depth, &mut out)?;
                            self.add_checked(&out, opts)?
                        }
                    }
                }
                _ => self.rebuild(id, &kids),
            };
            memo.insert(id, out);
        }
        Ok(memo[&e])
    }

    /// Terms of a sum, or the expression itself.
    fn expand_terms(&self, e: ExprId) -> Vec<ExprId> {
        match self.node(e) {
            Node::Add(ts) => ts.to_vec(),
            _ => vec![e],
        }
    }

    fn check_len(&self, s: ExprId, opts: &ExpandOptions) -> Result<(), ExpandError> {
        let n = match self.node(s) {
            Node::Add(ts) => ts.len(),
            _ => 1,
        };
        if n > opts.max_terms {
            return Err(too_many(n, opts));
        }
        Ok(())
    }

    fn add_checked(&mut self, terms: &[ExprId], opts: &ExpandOptions) -> Result<ExprId, ExpandError> {
        let s = self.add(terms);
        self.check_len(s, opts)?;
        Ok(s)
    }

    /// Expanded product of already expanded factors.
    fn expand_product(&mut self, factors: &[ExprId], opts: &ExpandOptions, depth: u32) -> Result<ExprId, ExpandError> {
        let mut singles = Vec::with_capacity(factors.len());
        let mut sums = Vec::new();
        for &f in factors {
            if matches!(self.node(f), Node::Add(_)) {
                sums.push(f);
            } else {
                singles.push(f);
            }
        }
        let base = self.mul(&singles);
        let mut acc = Vec::new();
        self.finish_term(base, opts, depth, &mut acc)?;
        for s in sums {
            let ts = self.expand_terms(s);
            acc = self.multiply_terms(&acc, &ts, opts, depth)?;
        }
        self.add_checked(&acc, opts)
    }

    /// `(Σ terms)^n` for an expanded sum `b`, by repeated multiplication.
    fn expand_power(&mut self, b: ExprId, n: i64, opts: &ExpandOptions, depth: u32) -> Result<ExprId, ExpandError> {
        let n_terms = usize::try_from(n).unwrap_or(usize::MAX);
        if n_terms > opts.max_terms {
            return Err(too_many(n_terms, opts));
        }
        let base = self.expand_terms(b);
        let mut acc = base.clone();
        for _ in 1..n {
            acc = self.multiply_terms(&acc, &base, opts, depth)?;
        }
        self.add_checked(&acc, opts)
    }

    /// The collected terms of `(Σ a)(Σ b)`.
    fn multiply_terms(
        &mut self,
        a: &[ExprId],
        b: &[ExprId],
        opts: &ExpandOptions,
        depth: u32,
    ) -> Result<Vec<ExprId>, ExpandError> {
        let raw = a.len().saturating_mul(b.len());
        if raw > opts.max_terms {
            return Err(too_many(raw, opts));
        }
        let mut out = Vec::with_capacity(raw);
        for &ta in a {
            for &tb in b {
                let p = self.mul2(ta, tb);
                self.finish_term(p, opts, depth, &mut out)?;
            }
        }
        let s = self.add_checked(&out, opts)?;
        Ok(self.expand_terms(s))
    }

    /// True for `Pow(sum, n)` with an exact integer `n ≥ 2`.
    fn is_power_of_sum(&self, e: ExprId) -> bool {
        match self.node(e) {
            Node::Pow(b, ex) => {
                matches!(self.node(*b), Node::Add(_))
                    && self.as_num(*ex).and_then(|n| n.as_i64()).is_some_and(|n| n >= 2)
            }
            _ => false,
        }
    }

    /// True when `t` is a product with no sum factor and no positive integer power of a sum.
    fn is_clean_term(&self, t: ExprId) -> bool {
        match self.node(t) {
            Node::Add(_) => false,
            Node::Mul(xs) => xs.iter().all(|&f| !matches!(self.node(f), Node::Add(_)) && !self.is_power_of_sum(f)),
            _ => !self.is_power_of_sum(t),
        }
    }

    /// Pushes the expanded terms of a freshly multiplied term `t` onto `out`: re-expands it when
    /// canonicalization turned it back into something with a sum inside, and applies the trig
    /// reduction when asked for.
    fn finish_term(
        &mut self,
        t: ExprId,
        opts: &ExpandOptions,
        depth: u32,
        out: &mut Vec<ExprId>,
    ) -> Result<(), ExpandError> {
        if !self.is_clean_term(t) {
            if depth >= MAX_REEXPAND_DEPTH {
                out.push(t);
                return Ok(());
            }
            let s = self.expand_at_depth(t, opts, depth + 1)?;
            out.extend(self.expand_terms(s));
            return Ok(());
        }
        if opts.trig_products {
            if let Some(ts) = self.trig_reduce(t, opts)? {
                out.extend(ts);
                return Ok(());
            }
        }
        out.push(t);
        Ok(())
    }

    /// Product-to-sum reduction of a clean term with two or more `sin`/`cos` factors; `None`
    /// when the term has at most one.
    fn trig_reduce(&mut self, t: ExprId, opts: &ExpandOptions) -> Result<Option<Vec<ExprId>>, ExpandError> {
        let factors: Vec<ExprId> = match self.node(t) {
            Node::Mul(xs) => xs.to_vec(),
            _ => vec![t],
        };
        let mut trig: Vec<(Fn1, ExprId, usize)> = Vec::new();
        let mut rest: Vec<ExprId> = Vec::new();
        let mut count = 0usize;
        for f in factors {
            match self.node(f) {
                Node::Fn1(g @ (Fn1::Sin | Fn1::Cos), a) => {
                    trig.push((*g, *a, 1));
                    count += 1;
                }
                Node::Pow(b, ex) => {
                    let n = self.as_num(*ex).and_then(|n| n.as_i64()).filter(|&n| n >= 1);
                    match (self.node(*b), n) {
                        (Node::Fn1(g @ (Fn1::Sin | Fn1::Cos), a), Some(n)) => {
                            let n = usize::try_from(n).unwrap_or(usize::MAX);
                            trig.push((*g, *a, n));
                            count = count.saturating_add(n);
                        }
                        _ => rest.push(f),
                    }
                }
                _ => rest.push(f),
            }
        }
        if count <= 1 {
            return Ok(None);
        }
        if count > opts.max_terms {
            return Err(too_many(count, opts));
        }
        let half = Num::Rat(Rational::new(1, 2).expect("1/2"));
        let one = self.one();
        // Trig part as Σ coefficient · core, core ∈ {1, sin(·), cos(·)}, keyed by the core's id.
        let mut acc: BTreeMap<ExprId, Num> = BTreeMap::new();
        acc.insert(one, Num::ONE);
        for (f, a, n) in trig {
            for _ in 0..n {
                let mut next: BTreeMap<ExprId, Num> = BTreeMap::new();
                for (&core, &c) in &acc {
                    match self.node(core).clone() {
                        Node::Fn1(g, b) => {
                            let sum = self.add2(a, b);
                            let diff = self.sub(a, b);
                            let (p, q, sign) = match (f, g) {
                                // sin A sin B = (cos(A−B) − cos(A+B))/2
                                (Fn1::Sin, Fn1::Sin) => (self.cos(diff), self.cos(sum), Num::MINUS_ONE),
                                // cos A cos B = (cos(A−B) + cos(A+B))/2
                                (Fn1::Cos, Fn1::Cos) => (self.cos(diff), self.cos(sum), Num::ONE),
                                // sin A cos B = (sin(A+B) + sin(A−B))/2
                                (Fn1::Sin, _) => (self.sin(sum), self.sin(diff), Num::ONE),
                                // cos A sin B = (sin(A+B) − sin(A−B))/2
                                _ => (self.sin(sum), self.sin(diff), Num::MINUS_ONE),
                            };
                            let ch = c.mul(half);
                            self.accumulate(&mut next, p, ch);
                            self.accumulate(&mut next, q, ch.mul(sign));
                        }
                        _ => {
                            let tf = self.fn1(f, a);
                            self.accumulate(&mut next, tf, c);
                        }
                    }
                }
                if next.len() > opts.max_terms {
                    return Err(too_many(next.len(), opts));
                }
                acc = next;
            }
        }
        let mut out = Vec::with_capacity(acc.len());
        for (core, c) in acc {
            let cid = self.num(c);
            let mut fs = rest.clone();
            fs.push(cid);
            fs.push(core);
            out.push(self.mul(&fs));
        }
        Ok(Some(out))
    }

    /// Adds `c · e` (with `e` a `sin`/`cos` value, possibly negated or folded to a number) to a
    /// map from cores to coefficients, dropping entries that cancel.
    fn accumulate(&mut self, acc: &mut BTreeMap<ExprId, Num>, e: ExprId, c: Num) {
        let (k, core) = self.split_coeff(e);
        let v = c.mul(k);
        if v.is_zero() {
            return;
        }
        let entry = acc.entry(core).or_insert(Num::ZERO);
        *entry = entry.add(v);
        if entry.is_zero() {
            acc.remove(&core);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trig_opts() -> ExpandOptions {
        ExpandOptions { trig_products: true, ..ExpandOptions::default() }
    }

    /// Tiny deterministic generator (xorshift) for random evaluation points.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 4.0 - 2.0
        }
    }

    fn agree(c: &Context, a: ExprId, b: ExprId, nsyms: usize) {
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        for _ in 0..50 {
            let vals: Vec<f64> = (0..nsyms).map(|_| rng.next()).collect();
            let (va, vb) = (c.eval(a, &vals), c.eval(b, &vals));
            assert!((va - vb).abs() <= 1e-11 * (1.0 + va.abs()), "{va} vs {vb}");
        }
    }

    #[test]
    fn square_of_binomial_cancels() {
        let mut c = Context::new();
        let x = c.symbol("x");
        let one = c.one();
        let s = c.add2(x, one);
        let sq = c.powi(s, 2);
        let x2 = c.powi(x, 2);
        let two = c.int(2);
        let tx = c.mul2(two, x);
        let a = c.sub(sq, x2);
        let b = c.sub(a, tx);
        let e = c.sub(b, one);
        assert!(!c.is_zero(e));
        let r = c.expand(e);
        assert!(c.is_zero(r));
    }

    #[test]
    fn difference_of_squares() {
        let mut c = Context::new();
        let a = c.symbol("a");
        let b = c.symbol("b");
        let p = c.add2(a, b);
        let m = c.sub(a, b);
        let e = c.mul2(p, m);
        let r = c.expand(e);
        let a2 = c.powi(a, 2);
        let b2 = c.powi(b, 2);
        let expect = c.sub(a2, b2);
        assert_eq!(r, expect);
    }

    #[test]
    fn pythagoras_with_trig_products() {
        let mut c = Context::new();
        let x = c.symbol("x");
        let s = c.sin(x);
        let co = c.cos(x);
        let s2 = c.powi(s, 2);
        let c2 = c.powi(co, 2);
        let e = c.add2(s2, c2);
        // Without trig products nothing happens.
        assert_eq!(c.expand(e), e);
        let r = c.expand_with(e, &trig_opts()).unwrap();
        assert!(c.is_one(r));
        // Also with a compound argument that needs distributing: sin²(2(x+y)) + cos²(2x+2y).
        let y = c.symbol("y");
        let xy = c.add2(x, y);
        let p = c.mul2(x, y);
        let arg1 = c.mul2(p, xy); // xy(x+y), expanded to x²y + xy²
        let x2 = c.powi(x, 2);
        let y2 = c.powi(y, 2);
        let t1 = c.mul2(x2, y);
        let t2 = c.mul2(x, y2);
        let arg2 = c.add2(t1, t2);
        let s1 = c.sin(arg1);
        let c1 = c.cos(arg2);
        let s1q = c.powi(s1, 2);
        let c1q = c.powi(c1, 2);
        let e2 = c.add2(s1q, c1q);
        let r2 = c.expand_with(e2, &trig_opts()).unwrap();
        assert!(c.is_one(r2));
    }

    #[test]
    fn trig_product_identities() {
        let mut c = Context::new();
        let x = c.symbol("x");
        let y = c.symbol("y");
        // 2 sin x cos y − sin(x+y) − sin(x−y) = 0
        let sx = c.sin(x);
        let cy = c.cos(y);
        let two = c.int(2);
        let lhs = c.mul(&[two, sx, cy]);
        let xpy = c.add2(x, y);
        let xmy = c.sub(x, y);
        let s1 = c.sin(xpy);
        let s2 = c.sin(xmy);
        let d = c.sub(lhs, s1);
        let e = c.sub(d, s2);
        let r = c.expand_with(e, &trig_opts()).unwrap();
        assert!(c.is_zero(r));
        // sin³x = (3 sin x − sin 3x)/4
        let s3 = c.powi(sx, 3);
        let r = c.expand_with(s3, &trig_opts()).unwrap();
        let three = c.int(3);
        let x3 = c.mul2(three, x);
        let sin3x = c.sin(x3);
        let t = c.mul2(three, sx);
        let n = c.sub(t, sin3x);
        let q = c.rational(1, 4);
        let expect = c.mul2(q, n);
        assert_eq!(r, expect);
        // (sin x + cos x)² = 1 + sin 2x
        let cx = c.cos(x);
        let sc = c.add2(sx, cx);
        let sq = c.powi(sc, 2);
        let r = c.expand_with(sq, &trig_opts()).unwrap();
        let x2 = c.mul2(two, x);
        let s2x = c.sin(x2);
        let one = c.one();
        assert_eq!(r, c.add2(one, s2x));
    }

    #[test]
    fn budget_overflow_is_reported() {
        let mut c = Context::new();
        let syms: Vec<ExprId> = ["a", "b", "c", "d", "e"].iter().map(|n| c.symbol(n)).collect();
        let s = c.add(&syms);
        let p = c.powi(s, 8); // C(12, 4) = 495 terms
        let opts = ExpandOptions { trig_products: false, max_terms: 100 };
        let err = c.expand_with(p, &opts).unwrap_err();
        assert!(matches!(err, ExpandError::TooManyTerms { max_terms: 100, terms } if terms > 100));
        assert!(err.to_string().contains("budget"));
        // `expand` falls back to the input.
        let big = c.powi(s, 1_000_000);
        assert_eq!(c.expand(big), big);
        // And the full expansion fits the default budget.
        let r = c.expand_with(p, &ExpandOptions::default()).unwrap();
        match c.node(r) {
            Node::Add(ts) => assert_eq!(ts.len(), 495),
            _ => panic!("not a sum"),
        }
        // Trig reductions are budgeted too: sin x sin 2x sin 4x … sin 2¹¹x has 2^11 terms.
        let x = syms[0];
        let fs: Vec<ExprId> = (0..12)
            .map(|k| {
                let kk = c.int(1 << k);
                let a = c.mul2(kk, x);
                c.sin(a)
            })
            .collect();
        let prod = c.mul(&fs);
        let opts = ExpandOptions { trig_products: true, max_terms: 1000 };
        assert!(c.expand_with(prod, &opts).is_err());
    }

    #[test]
    fn numeric_agreement() {
        let mut c = Context::new();
        let x = c.symbol("x");
        let y = c.symbol("y");
        let z = c.symbol("z");
        let one = c.one();
        let h = c.rational(1, 3);
        let s1 = c.add(&[x, y, one]);
        let s2 = c.sub(y, z);
        let p1 = c.powi(s1, 3);
        let sy = c.sin(s2);
        let cx = c.cos(s1);
        let cx2 = c.powi(cx, 2);
        let m = c.mul(&[p1, s2, sy, cx2, h]);
        let e1 = c.exp(s2);
        let inner = c.mul2(s1, s2);
        let ex = c.exp(inner);
        let q = c.add2(e1, ex);
        let r = c.recip(s1);
        let t = c.mul(&[q, s2, r]);
        let e = c.add2(m, t);
        let plain = c.expand(e);
        agree(&c, e, plain, 3);
        let tr = c.expand_with(e, &trig_opts()).unwrap();
        agree(&c, e, tr, 3);
        // Idempotent.
        assert_eq!(c.expand(plain), plain);
        assert_eq!(c.expand_with(tr, &trig_opts()).unwrap(), tr);
    }

    #[test]
    fn shared_subexpressions_and_deep_chains() {
        let mut c = Context::new();
        let x = c.symbol("x");
        let one = c.one();
        // A deep chain sin(sin(…sin(x+1)…)): no recursion on depth.
        let mut e = c.add2(x, one);
        for _ in 0..20_000 {
            e = c.sin(e);
        }
        let r = c.expand(e);
        assert_eq!(r, e);
        // (x+1)(x+2)(x+3)(x+4) = x⁴ + 10x³ + 35x² + 50x + 24
        let mut d = one;
        for k in 1..=4 {
            let kk = c.int(k);
            let f = c.add2(x, kk);
            d = c.mul2(d, f);
        }
        let r = c.expand(d);
        let coeffs = [24, 50, 35, 10, 1];
        let terms: Vec<ExprId> = coeffs
            .iter()
            .enumerate()
            .map(|(k, &a)| {
                let a = c.int(a);
                let p = c.powi(x, k as i64);
                c.mul2(a, p)
            })
            .collect();
        assert_eq!(r, c.add(&terms));
    }
}
