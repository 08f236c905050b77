//! Builder methods on [`Context`]: every expression is made here, and made canonical on the way in.
//!
//! Canonicalization is local and cheap (no search): flattening of nested sums and products,
//! numeric folding, like-term and like-power collection, a canonical order of operands, a few
//! identities that hold for all real inputs where both sides are defined (`sin(−x) = −sin x`,
//! `log(exp x) = x`, `(x^a)^n = x^(a n)` for integer `n`, …). See the crate docs for the list.

use crate::expr::{CmpOp, Context, ExprId, Fn1, Fn2, Node};
use crate::num::{Num, Rational};
use std::ops::{Add as _, Mul as _, Neg as _};

impl Context {
    /// A numeric constant.
    pub fn num(&mut self, n: Num) -> ExprId {
        let n = match n {
            Num::Float(x) => Num::float(x),
            r => r,
        };
        self.intern(Node::Num(n))
    }

    /// The exact integer `n`.
    pub fn int(&mut self, n: i64) -> ExprId {
        self.num(Num::Rat(Rational::int(n as i128)))
    }

    /// The exact rational `n/d`; `d = 0` gives the float `n/0.0` (±∞ or NaN).
    pub fn rational(&mut self, n: i64, d: i64) -> ExprId {
        match Rational::new(n as i128, d as i128) {
            Some(r) => self.num(Num::Rat(r)),
            None => self.float(n as f64 / d as f64),
        }
    }

    /// A float constant.
    pub fn float(&mut self, x: f64) -> ExprId {
        self.num(Num::float(x))
    }

    /// Exact zero.
    pub fn zero(&mut self) -> ExprId {
        self.num(Num::ZERO)
    }

    /// Exact one.
    pub fn one(&mut self) -> ExprId {
        self.num(Num::ONE)
    }

    /// Splits a term into numeric coefficient and the rest: `3·x·y → (3, x·y)`.
    pub(crate) fn split_coeff(&mut self, t: ExprId) -> (Num, ExprId) {
        match self.node(t) {
            Node::Num(n) => {
                let n = *n;
                (n, self.one())
            }
            Node::Mul(xs) => match self.node(xs[0]) {
                Node::Num(c) => {
                    let c = *c;
                    let rest: Vec<ExprId> = xs[1..].to_vec();
                    let rest = if rest.len() == 1 { rest[0] } else { self.intern(Node::Mul(rest.into())) };
                    (c, rest)
                }
                _ => (Num::ONE, t),
            },
            _ => (Num::ONE, t),
        }
    }

    /// `c · rest` for a canonical `rest` without a coefficient.
    fn scale(&mut self, c: Num, rest: ExprId) -> ExprId {
        if c.is_zero() {
            return self.zero();
        }
        if c.is_one() {
            return rest;
        }
        let cid = self.num(c);
        let mut xs = vec![cid];
        match self.node(rest) {
            Node::Mul(fs) => xs.extend_from_slice(fs),
            Node::Num(n) => {
                let n = *n;
                return self.num(c.mul(n));
            }
            _ => xs.push(rest),
        }
        self.intern(Node::Mul(xs.into()))
    }

    /// Sum of `terms`.
    pub fn add(&mut self, terms: &[ExprId]) -> ExprId {
        let mut constant = Num::ZERO;
        let mut parts: Vec<(ExprId, Num)> = Vec::with_capacity(terms.len());
        let mut stack: Vec<ExprId> = terms.iter().rev().copied().collect();
        while let Some(t) = stack.pop() {
            match self.node(t) {
                Node::Num(n) => constant = constant.add(*n),
                Node::Add(xs) => stack.extend(xs.iter().rev().copied()),
                _ => {
                    let (c, rest) = self.split_coeff(t);
                    parts.push((rest, c));
                }
            }
        }
        parts.sort_by_key(|p| p.0);
        let mut out: Vec<ExprId> = Vec::with_capacity(parts.len() + 1);
        let mut i = 0;
        while i < parts.len() {
            let rest = parts[i].0;
            let mut c = parts[i].1;
            let mut j = i + 1;
            while j < parts.len() && parts[j].0 == rest {
                c = c.add(parts[j].1);
                j += 1;
            }
            if !c.is_zero() {
                out.push(self.scale(c, rest));
            }
            i = j;
        }
        out.sort_unstable();
        if out.is_empty() {
            return self.num(constant);
        }
        if !constant.is_zero() {
            let cid = self.num(constant);
            out.insert(0, cid);
        }
        if out.len() == 1 {
            return out[0];
        }
        self.intern(Node::Add(out.into()))
    }

    /// `a + b`.
    pub fn add2(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.add(&[a, b])
    }

    /// `a − b`.
    pub fn sub(&mut self, a: ExprId, b: ExprId) -> ExprId {
        let nb = self.neg(b);
        self.add(&[a, nb])
    }

    /// `−a`.
    pub fn neg(&mut self, a: ExprId) -> ExprId {
        let m = self.num(Num::MINUS_ONE);
        self.mul(&[m, a])
    }

    /// Product of `factors`.
    pub fn mul(&mut self, factors: &[ExprId]) -> ExprId {
        let mut coeff = Num::ONE;
        let mut powers: Vec<(ExprId, ExprId)> = Vec::with_capacity(factors.len());
        let mut stack: Vec<ExprId> = factors.iter().rev().copied().collect();
        while let Some(f) = stack.pop() {
            match self.node(f) {
                Node::Num(n) => coeff = coeff.mul(*n),
                Node::Mul(xs) => stack.extend(xs.iter().rev().copied()),
                Node::Pow(b, e) => powers.push((*b, *e)),
                _ => {
                    let one = self.one();
                    powers.push((f, one))
                }
            }
        }
        if coeff.is_zero() && !coeff.to_f64().is_nan() {
            return self.zero();
        }
        powers.sort_by_key(|p| p.0);
        let mut out: Vec<ExprId> = Vec::with_capacity(powers.len() + 1);
        let mut again = false;
        let mut i = 0;
        while i < powers.len() {
            let base = powers[i].0;
            let mut exps = vec![powers[i].1];
            let mut j = i + 1;
            while j < powers.len() && powers[j].0 == base {
                exps.push(powers[j].1);
                j += 1;
            }
            i = j;
            let e = if exps.len() == 1 { exps[0] } else { self.add(&exps) };
            let p = self.pow(base, e);
            match self.node(p) {
                Node::Num(n) => coeff = coeff.mul(*n),
                Node::Mul(_) => {
                    again = true;
                    out.push(p)
                }
                Node::Pow(b, _) if *b != base => {
                    again = true;
                    out.push(p)
                }
                _ => out.push(p),
            }
        }
        if again {
            let c = self.num(coeff);
            out.push(c);
            return self.mul(&out);
        }
        if coeff.is_zero() && !coeff.to_f64().is_nan() {
            return self.zero();
        }
        out.sort_unstable();
        if out.is_empty() {
            return self.num(coeff);
        }
        if out.len() == 1 && !coeff.is_one() {
            // A number times a sum distributes (as in SymPy), so that `a − (b + c)` collects.
            if let Node::Add(ts) = self.node(out[0]).clone() {
                let c = self.num(coeff);
                let scaled: Vec<ExprId> = ts.iter().map(|&t| self.mul2(c, t)).collect();
                return self.add(&scaled);
            }
        }
        if !coeff.is_one() {
            let c = self.num(coeff);
            out.insert(0, c);
        }
        if out.len() == 1 {
            return out[0];
        }
        self.intern(Node::Mul(out.into()))
    }

    /// `a · b`.
    pub fn mul2(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.mul(&[a, b])
    }

    /// `a / b`.
    pub fn div(&mut self, a: ExprId, b: ExprId) -> ExprId {
        let r = self.recip(b);
        self.mul(&[a, r])
    }

    /// `1 / a`.
    pub fn recip(&mut self, a: ExprId) -> ExprId {
        let m = self.num(Num::MINUS_ONE);
        self.pow(a, m)
    }

    /// `b ^ n` for an integer `n`.
    pub fn powi(&mut self, b: ExprId, n: i64) -> ExprId {
        let e = self.int(n);
        self.pow(b, e)
    }

    /// `√a` (a power with exponent 1/2).
    pub fn sqrt(&mut self, a: ExprId) -> ExprId {
        let h = self.rational(1, 2);
        self.pow(a, h)
    }

    /// `b ^ e`.
    pub fn pow(&mut self, b: ExprId, e: ExprId) -> ExprId {
        let en = self.as_num(e);
        let bn = self.as_num(b);
        if let Some(en) = en {
            if en.is_zero() {
                return self.one();
            }
            if en.is_one() {
                return b;
            }
        }
        if bn.is_some_and(|n| n.is_one()) {
            return b;
        }
        if let (Some(bv), Some(ev)) = (bn, en) {
            if let Some(r) = bv.pow(ev) {
                return self.num(r);
            }
            return self.intern(Node::Pow(b, e));
        }
        if let Some(ev) = en {
            if bn.is_none() {
                if let Some(n) = ev.as_i64() {
                    match self.node(b).clone() {
                        Node::Pow(b2, e2) => {
                            let ne = self.int(n);
                            let e3 = self.mul2(e2, ne);
                            return self.pow(b2, e3);
                        }
                        Node::Mul(xs) => {
                            let parts: Vec<ExprId> = xs
                                .iter()
                                .map(|&x| {
                                    let ne = self.int(n);
                                    self.pow(x, ne)
                                })
                                .collect();
                            return self.mul(&parts);
                        }
                        _ => {}
                    }
                }
            }
        }
        if bn.is_some_and(|n| n.is_zero()) && en.is_some_and(|n| !n.is_negative()) {
            return self.zero();
        }
        self.intern(Node::Pow(b, e))
    }

    /// True when `a` reads as a negated expression, by a rule that is stable under negation
    /// (numbers by sign, products by their coefficient, sums by the coefficient of the term whose
    /// non-numeric part has the smallest id). Used for `sin(−x) = −sin x` and friends.
    pub(crate) fn is_negative_form(&mut self, a: ExprId) -> bool {
        match self.node(a).clone() {
            Node::Num(n) => n.is_negative(),
            Node::Mul(xs) => self.as_num(xs[0]).is_some_and(|c| c.is_negative()),
            Node::Add(xs) => {
                let mut best: Option<(ExprId, bool)> = None;
                for &t in xs.iter() {
                    if self.as_num(t).is_some() {
                        continue;
                    }
                    let (c, rest) = self.split_coeff(t);
                    if best.is_none_or(|(r, _)| rest < r) {
                        best = Some((rest, c.is_negative()));
                    }
                }
                best.is_some_and(|b| b.1)
            }
            _ => false,
        }
    }

    /// Applies a unary function.
    pub fn fn1(&mut self, f: Fn1, a: ExprId) -> ExprId {
        if let Some(n) = self.as_num(a) {
            match n {
                Num::Float(x) => return self.float(crate::numeric::fn1(f, x)),
                Num::Rat(r) => {
                    let zero = r == Rational::ZERO;
                    match f {
                        Fn1::Sin | Fn1::Tan if zero => return self.zero(),
                        Fn1::Cos | Fn1::Exp if zero => return self.one(),
                        Fn1::Log if r == Rational::ONE => return self.zero(),
                        Fn1::Abs => {
                            return if r.signum() < 0 { self.num(Num::Rat(r).neg()) } else { a };
                        }
                        Fn1::Sign => return self.int(r.signum() as i64),
                        _ => {}
                    }
                }
            }
        }
        if matches!(f, Fn1::Sin | Fn1::Cos | Fn1::Tan | Fn1::Abs | Fn1::Sign) && self.is_negative_form(a) {
            let m = self.neg(a);
            let inner = self.fn1(f, m);
            return match f {
                Fn1::Cos | Fn1::Abs => inner,
                _ => self.neg(inner),
            };
        }
        match (f, self.node(a)) {
            (Fn1::Log, Node::Fn1(Fn1::Exp, x)) => return *x,
            (Fn1::Abs, Node::Fn1(Fn1::Abs | Fn1::Exp, _)) => return a,
            (Fn1::Sign, Node::Fn1(Fn1::Sign, _)) => return a,
            _ => {}
        }
        self.intern(Node::Fn1(f, a))
    }

    /// `sin a`.
    pub fn sin(&mut self, a: ExprId) -> ExprId {
        self.fn1(Fn1::Sin, a)
    }
    /// `cos a`.
    pub fn cos(&mut self, a: ExprId) -> ExprId {
        self.fn1(Fn1::Cos, a)
    }
    /// `tan a`.
    pub fn tan(&mut self, a: ExprId) -> ExprId {
        self.fn1(Fn1::Tan, a)
    }
    /// `exp a`.
    pub fn exp(&mut self, a: ExprId) -> ExprId {
        self.fn1(Fn1::Exp, a)
    }
    /// Natural logarithm.
    pub fn log(&mut self, a: ExprId) -> ExprId {
        self.fn1(Fn1::Log, a)
    }
    /// `|a|`.
    pub fn abs(&mut self, a: ExprId) -> ExprId {
        self.fn1(Fn1::Abs, a)
    }
    /// `sign a`.
    pub fn sign(&mut self, a: ExprId) -> ExprId {
        self.fn1(Fn1::Sign, a)
    }

    /// Applies a binary function.
    pub fn fn2(&mut self, f: Fn2, a: ExprId, b: ExprId) -> ExprId {
        match (f, self.as_num(a), self.as_num(b)) {
            (Fn2::Min | Fn2::Max, Some(Num::Rat(x)), Some(Num::Rat(y))) => {
                let pick_a = if f == Fn2::Min { x <= y } else { x >= y };
                return if pick_a { a } else { b };
            }
            (_, Some(x), Some(y)) if matches!(x, Num::Float(_)) || matches!(y, Num::Float(_)) => {
                return self.float(crate::numeric::fn2(f, x.to_f64(), y.to_f64()));
            }
            (Fn2::Atan2, Some(Num::Rat(y)), Some(Num::Rat(x))) if y == Rational::ZERO && x.signum() > 0 => {
                return self.zero();
            }
            _ => {}
        }
        match f {
            Fn2::Min | Fn2::Max => {
                if a == b {
                    return a;
                }
                let (a, b) = if a <= b { (a, b) } else { (b, a) };
                self.intern(Node::Fn2(f, a, b))
            }
            Fn2::Atan2 => self.intern(Node::Fn2(f, a, b)),
        }
    }

    /// `atan2(y, x)`.
    pub fn atan2(&mut self, y: ExprId, x: ExprId) -> ExprId {
        self.fn2(Fn2::Atan2, y, x)
    }
    /// `min(a, b)`.
    pub fn min(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.fn2(Fn2::Min, a, b)
    }
    /// `max(a, b)`.
    pub fn max(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.fn2(Fn2::Max, a, b)
    }

    /// The Stumpff function `c_n(s)`; see [`crate::arc`]. `c_n(0) = 1/n!` exactly.
    pub fn stumpff(&mut self, n: u32, s: ExprId) -> ExprId {
        match self.as_num(s) {
            Some(Num::Rat(r)) if r == Rational::ZERO => {
                let mut f = Num::ONE;
                for k in 2..=n {
                    f = f.mul(Num::Rat(Rational::int(k as i128)));
                }
                match f {
                    Num::Rat(r) => match r.checked_recip() {
                        Some(inv) => self.num(Num::Rat(inv)),
                        None => self.float(1.0 / r.to_f64()),
                    },
                    Num::Float(x) => self.float(1.0 / x),
                }
            }
            Some(Num::Float(x)) => self.float(crate::arc::stumpff(n, x)),
            _ => self.intern(Node::Stumpff(n, s)),
        }
    }

    /// `sin √s / √s`, smooth at `s = 0` (Stumpff `c_1`).
    pub fn arc_sinc(&mut self, s: ExprId) -> ExprId {
        self.stumpff(1, s)
    }
    /// `(1 − cos √s) / s`, smooth at `s = 0` (Stumpff `c_2`).
    pub fn arc_versine(&mut self, s: ExprId) -> ExprId {
        self.stumpff(2, s)
    }
    /// `(√s − sin √s) / s^{3/2}`, smooth at `s = 0` (Stumpff `c_3`).
    pub fn arc_sine_remainder(&mut self, s: ExprId) -> ExprId {
        self.stumpff(3, s)
    }

    /// A comparison (1 when true, 0 when false).
    pub fn cmp(&mut self, op: CmpOp, a: ExprId, b: ExprId) -> ExprId {
        if let (Some(x), Some(y)) = (self.as_num(a), self.as_num(b)) {
            let truth = match (x, y) {
                (Num::Rat(p), Num::Rat(q)) => match op {
                    CmpOp::Lt => p < q,
                    CmpOp::Le => p <= q,
                    CmpOp::Gt => p > q,
                    CmpOp::Ge => p >= q,
                    CmpOp::Eq => p == q,
                    CmpOp::Ne => p != q,
                },
                _ => op.apply(x.to_f64(), y.to_f64()),
            };
            return self.int(truth as i64);
        }
        self.intern(Node::Cmp(op, a, b))
    }
    /// `a < b`.
    pub fn lt(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.cmp(CmpOp::Lt, a, b)
    }
    /// `a <= b`.
    pub fn le(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.cmp(CmpOp::Le, a, b)
    }
    /// `a > b`.
    pub fn gt(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.cmp(CmpOp::Gt, a, b)
    }
    /// `a >= b`.
    pub fn ge(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.cmp(CmpOp::Ge, a, b)
    }

    /// `select(cond, a, b)`: `a` where `cond ≠ 0`, else `b`.
    pub fn select(&mut self, cond: ExprId, a: ExprId, b: ExprId) -> ExprId {
        if a == b {
            return a;
        }
        if let Some(c) = self.as_num(cond) {
            return if c.to_f64() != 0.0 { a } else { b };
        }
        match self.node(cond).clone() {
            // select(c ≠ 0, a, b) = select(c, a, b), NaN included (NaN ≠ 0 holds).
            Node::Cmp(CmpOp::Ne, c, z) if self.is_zero(z) => return self.select(c, a, b),
            // A comparison is already 1 or 0.
            Node::Cmp(..) if self.is_one(a) && self.is_zero(b) => return cond,
            _ => {}
        }
        self.intern(Node::Select(cond, a, b))
    }

    /// Rebuilds a node of the same kind as `id` over new children (in [`Node::for_each_child`]
    /// order) through the canonicalizing builders.
    pub fn rebuild(&mut self, id: ExprId, kids: &[ExprId]) -> ExprId {
        match self.node(id).clone() {
            Node::Num(_) | Node::Sym(_) => id,
            Node::Add(_) => self.add(kids),
            Node::Mul(_) => self.mul(kids),
            Node::Pow(..) => self.pow(kids[0], kids[1]),
            Node::Fn1(f, _) => self.fn1(f, kids[0]),
            Node::Fn2(f, ..) => self.fn2(f, kids[0], kids[1]),
            Node::Stumpff(n, _) => self.stumpff(n, kids[0]),
            Node::Cmp(op, ..) => self.cmp(op, kids[0], kids[1]),
            Node::Select(..) => self.select(kids[0], kids[1], kids[2]),
        }
    }

    /// Sum of the `i`-th terms of `a` and `b`, elementwise.
    pub fn add_vec(&mut self, a: &[ExprId], b: &[ExprId]) -> Vec<ExprId> {
        a.iter().zip(b).map(|(&x, &y)| self.add2(x, y)).collect()
    }

    /// Dot product `Σ a_i b_i`.
    pub fn dot(&mut self, a: &[ExprId], b: &[ExprId]) -> ExprId {
        let terms: Vec<ExprId> = a.iter().zip(b).map(|(&x, &y)| self.mul2(x, y)).collect();
        self.add(&terms)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn like_terms_collect_and_cancel() {
        let mut c = Context::new();
        let x = c.symbol("x");
        let y = c.symbol("y");
        let two = c.int(2);
        let tx = c.mul2(two, x);
        let s = c.add(&[x, y, tx]);
        let three = c.int(3);
        let t3 = c.mul2(three, x);
        let expect = c.add2(t3, y);
        assert_eq!(s, expect);
        let z = c.sub(s, expect);
        assert!(c.is_zero(z));
        // Order does not matter.
        assert_eq!(c.add2(x, y), c.add2(y, x));
        assert_eq!(c.mul2(x, y), c.mul2(y, x));
    }

    #[test]
    fn powers_collect() {
        let mut c = Context::new();
        let x = c.symbol("x");
        let x2 = c.mul2(x, x);
        assert_eq!(x2, c.powi(x, 2));
        let r = c.div(x2, x);
        assert_eq!(r, x);
        let h = c.sqrt(x);
        let hh = c.mul2(h, h);
        assert_eq!(hh, x);
        let two = c.int(2);
        let s2 = c.sqrt(two);
        let prod = c.mul2(s2, s2);
        assert_eq!(c.as_num(prod), Some(Num::Rat(Rational::int(2))));
    }

    #[test]
    fn odd_even_functions() {
        let mut c = Context::new();
        let x = c.symbol("x");
        let y = c.symbol("y");
        let nx = c.neg(x);
        let s = c.sin(nx);
        let sx = c.sin(x);
        assert_eq!(s, c.neg(sx));
        assert_eq!(c.cos(nx), c.cos(x));
        let d1 = c.sub(x, y);
        let d2 = c.sub(y, x);
        let a = c.sin(d1);
        let b = c.sin(d2);
        let sum = c.add2(a, b);
        assert!(c.is_zero(sum));
    }

    #[test]
    fn exact_constants_fold() {
        let mut c = Context::new();
        let z = c.zero();
        let cz = c.cos(z);
        assert!(c.is_one(cz));
        let s = c.stumpff(3, z);
        assert_eq!(c.as_num(s), Some(Num::Rat(Rational::new(1, 6).unwrap())));
        let third = c.rational(1, 3);
        let sum = c.add(&[third, third, third]);
        assert!(c.is_one(sum));
    }
}
