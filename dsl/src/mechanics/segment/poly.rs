//! The exact integrands of a segment: [`Poly`], polynomials in `u, v, σ, h, r` times products
//! of Stumpff functions `c_n(σ² (u² + v²))`, with their derivatives in `u` and `v`; and their
//! reduction ([`reduce`]) to monomials in `(u, v)` times power series in `s` ([`UvSeries`]).

use super::series::{
    series_size, stumpff_product, truncate, SegmentSymbols, StumpffTable, UvSeries, MAX_ORDER, SERIES_PHI_MAX,
};
use ocp_cas::{Context, ExprId};
use std::collections::BTreeMap;

/// A coefficient (or a whole series) whose sum is this small relative to the sum of its terms'
/// magnitudes is a cancelled identity, and zero.
const CANCELLED: f64 = 1e-14;

/// One term's key: powers of u, v, σ, h, r and the Stumpff orders of its factors (sorted).
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
struct Key {
    u: u8,
    v: u8,
    sigma: u8,
    h: u8,
    r: u8,
    stumpff: Vec<u8>,
}

/// A polynomial in `u, v, σ, h, r` and the Stumpff functions `c_n(σ² (u² + v²))`, with f64
/// coefficients: the exact integrands of a segment's inertia before integration.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Poly(BTreeMap<Key, f64>);

impl Poly {
    fn term(c: f64, key: Key) -> Poly {
        let mut p = Poly::default();
        if c != 0.0 {
            p.0.insert(key, c);
        }
        p
    }
    fn unit() -> Key {
        Key { u: 0, v: 0, sigma: 0, h: 0, r: 0, stumpff: Vec::new() }
    }
    /// The constant `c`.
    pub fn constant(c: f64) -> Poly {
        Poly::term(c, Poly::unit())
    }
    /// `u`.
    pub fn u() -> Poly {
        Poly::term(1.0, Key { u: 1, ..Poly::unit() })
    }
    /// `v`.
    pub fn v() -> Poly {
        Poly::term(1.0, Key { v: 1, ..Poly::unit() })
    }
    /// `σ`.
    pub fn sigma() -> Poly {
        Poly::term(1.0, Key { sigma: 1, ..Poly::unit() })
    }
    /// `h`.
    pub fn h() -> Poly {
        Poly::term(1.0, Key { h: 1, ..Poly::unit() })
    }
    /// `r²/4` (the disc's inertia per unit mass about a diameter).
    pub fn rho() -> Poly {
        Poly::term(0.25, Key { r: 2, ..Poly::unit() })
    }
    /// `c_n(σ² s)`.
    pub fn c(n: u8) -> Poly {
        Poly::term(1.0, Key { stumpff: vec![n], ..Poly::unit() })
    }
    /// True when every coefficient is zero.
    pub fn is_zero(&self) -> bool {
        self.0.is_empty()
    }
    /// The value at `(u, v, σ)` with `h` and `r` given, the Stumpff functions by
    /// [`ocp_cas::arc::stumpff`] (for tests against quadrature).
    pub fn eval(&self, u: f64, v: f64, sigma: f64, h: f64, r: f64) -> f64 {
        let x = sigma * sigma * (u * u + v * v);
        self.0
            .iter()
            .map(|(k, &c)| {
                let st: f64 = k.stumpff.iter().map(|&n| ocp_cas::arc::stumpff(n.into(), x)).product();
                c * u.powi(k.u.into())
                    * v.powi(k.v.into())
                    * sigma.powi(k.sigma.into())
                    * h.powi(k.h.into())
                    * r.powi(k.r.into())
                    * st
            })
            .sum()
    }
    fn add_term(&mut self, key: Key, c: f64) {
        use std::collections::btree_map::Entry;
        match self.0.entry(key) {
            Entry::Vacant(e) => {
                if c != 0.0 {
                    e.insert(c);
                }
            }
            Entry::Occupied(mut e) => {
                *e.get_mut() += c;
                if *e.get() == 0.0 {
                    e.remove();
                }
            }
        }
    }
    /// `self + o`.
    pub fn add(&self, o: &Poly) -> Poly {
        let mut r = self.clone();
        for (k, &c) in &o.0 {
            r.add_term(k.clone(), c);
        }
        r
    }
    /// `self − o`.
    pub fn sub(&self, o: &Poly) -> Poly {
        self.add(&o.scale(-1.0))
    }
    /// `c · self`.
    pub fn scale(&self, c: f64) -> Poly {
        if c == 0.0 {
            return Poly::default();
        }
        Poly(self.0.iter().map(|(k, &x)| (k.clone(), c * x)).collect())
    }
    /// `self · o`.
    pub fn mul(&self, o: &Poly) -> Poly {
        let mut r = Poly::default();
        for (a, &x) in &self.0 {
            for (b, &y) in &o.0 {
                let mut stumpff: Vec<u8> = a.stumpff.iter().chain(&b.stumpff).copied().collect();
                stumpff.sort_unstable();
                let key =
                    Key { u: a.u + b.u, v: a.v + b.v, sigma: a.sigma + b.sigma, h: a.h + b.h, r: a.r + b.r, stumpff };
                r.add_term(key, x * y);
            }
        }
        r
    }
    /// `∂/∂u` (`which = 0`) or `∂/∂v` (`which = 1`), through `s = u² + v²` in the Stumpff
    /// arguments: `∂c_n(σ²s)/∂u = σ² u (n c_{n+2} − c_{n+1})`.
    pub fn diff(&self, which: usize) -> Poly {
        let mut r = Poly::default();
        for (k, &c) in &self.0 {
            let power = if which == 0 { k.u } else { k.v };
            if power > 0 {
                let mut key = k.clone();
                if which == 0 {
                    key.u -= 1;
                } else {
                    key.v -= 1;
                }
                r.add_term(key, c * f64::from(power));
            }
            for i in 0..k.stumpff.len() {
                let n = k.stumpff[i];
                let mut rest = k.stumpff.clone();
                rest.remove(i);
                let mut base = k.clone();
                base.sigma += 2;
                if which == 0 {
                    base.u += 1;
                } else {
                    base.v += 1;
                }
                for (order, coeff) in [(n + 2, f64::from(n)), (n + 1, -1.0)] {
                    if coeff == 0.0 {
                        continue;
                    }
                    let mut key = base.clone();
                    key.stumpff = rest.clone();
                    key.stumpff.push(order);
                    key.stumpff.sort_unstable();
                    r.add_term(key, c * coeff);
                }
            }
        }
        r
    }
}

impl Poly {
    /// `∂^{order[0]}_u ∂^{order[1]}_v` by [`Poly::diff`].
    pub fn derivative(&self, order: [u8; 2]) -> Poly {
        let mut p = self.clone();
        for (which, &times) in order.iter().enumerate() {
            for _ in 0..times {
                p = p.diff(which);
            }
        }
        p
    }

    /// `∫₀¹ … dσ` of a polynomial whose terms are linear in the Stumpff functions, each factor
    /// `c_n` carrying exactly `σⁿ` (`∫₀¹ σⁿ c_n(σ² s) dσ = c_{n+1}(s)`) or none (`∫₀¹ σ^a dσ =
    /// 1/(a+1)`). The result is written with σ = 1, its Stumpff arguments `s`; `None` when a
    /// term has another form (products of Stumpff functions need [`reduce`]).
    pub fn integrate_sigma(&self) -> Option<Poly> {
        let mut out = Poly::default();
        for (k, &c) in &self.0 {
            let mut key = k.clone();
            key.sigma = 0;
            match k.stumpff.as_slice() {
                [] => out.add_term(key, c / (f64::from(k.sigma) + 1.0)),
                [n] if *n == k.sigma => {
                    key.stumpff = vec![n + 1];
                    out.add_term(key, c);
                }
                _ => return None,
            }
        }
        Some(out)
    }

    /// Highest Stumpff order of any factor.
    pub fn max_order(&self) -> u8 {
        self.0.keys().flat_map(|k| k.stumpff.iter().copied()).max().unwrap_or(0)
    }

    /// The expression of a polynomial whose terms carry at most one Stumpff factor, at σ = 1
    /// (so `c_n = c_n(s)`, taken from `table`): `Σ_n c_n Σ c h^a r^b u^i v^j`, one sum of
    /// monomials per Stumpff factor. `None` when a term has a product of Stumpff functions.
    pub fn emit_linear(&self, ctx: &mut Context, sym: &SegmentSymbols, table: &StumpffTable) -> Option<ExprId> {
        let mut groups: BTreeMap<Option<u8>, Vec<ExprId>> = BTreeMap::new();
        for (k, &c) in &self.0 {
            let order = match k.stumpff.as_slice() {
                [] => None,
                [n] => Some(*n),
                _ => return None,
            };
            let coeff = ctx.float(c);
            let factors = [
                coeff,
                ctx.powi(sym.h, k.h.into()),
                ctx.powi(sym.r, k.r.into()),
                ctx.powi(sym.u, k.u.into()),
                ctx.powi(sym.v, k.v.into()),
            ];
            let t = ctx.mul(&factors);
            groups.entry(order).or_default().push(t);
        }
        let mut terms = Vec::with_capacity(groups.len());
        for (order, monomials) in groups {
            let sum = ctx.add(&monomials);
            terms.push(match order {
                None => sum,
                Some(n) => ctx.mul2(table.get(n), sum),
            });
        }
        Some(ctx.add(&terms))
    }
}

/// How a [`Poly`] is reduced to a [`UvSeries`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reduce {
    /// `∫₀¹ … dσ`.
    Integral,
    /// The value at `σ = 1` (the tip).
    Tip,
}

/// Adds `sign · s^shift · series` at monomial `key`, with `v²` rewritten as `s − u²` until `v`
/// appears at most once: `{u^i, u^i v}` is a basis of the polynomials in `(u, v)` over those in
/// `s`, so the result is canonical, and the higher powers that rotational symmetry rules out
/// cancel (to rounding, then to zero: see [`CANCELLED`]).
fn push_reduced(
    parts: &mut BTreeMap<(u8, u8, u8, u8), Vec<Vec<f64>>>,
    key: (u8, u8, u8, u8),
    series: &[f64],
    sign: f64,
    shift: usize,
) {
    let (h, r, i, j) = key;
    if j >= 2 {
        push_reduced(parts, (h, r, i, j - 2), series, sign, shift + 1);
        push_reduced(parts, (h, r, i + 2, j - 2), series, -sign, shift);
        return;
    }
    let slot = parts.entry(key).or_insert_with(|| vec![Vec::new(); MAX_ORDER + 1]);
    for (k, &x) in series.iter().enumerate().take(MAX_ORDER + 1 - shift) {
        if x != 0.0 {
            slot[k + shift].push(sign * x);
        }
    }
}

/// Reduces a polynomial to monomials in `(u, v)` times power series in `s`.
pub fn reduce(p: &Poly, how: Reduce) -> UvSeries {
    let mut cache = BTreeMap::new();
    let mut parts: BTreeMap<(u8, u8, u8, u8), Vec<Vec<f64>>> = BTreeMap::new();
    for (k, &c) in &p.0 {
        let prod = stumpff_product(&k.stumpff, &mut cache);
        let series: Vec<f64> = prod
            .iter()
            .enumerate()
            .map(|(j, &a)| match how {
                Reduce::Integral => c * a / (f64::from(k.sigma) + 2.0 * j as f64 + 1.0),
                Reduce::Tip => c * a,
            })
            .collect();
        push_reduced(&mut parts, (k.h, k.r, k.u, k.v), &series, 1.0, 0);
    }
    let s_max = SERIES_PHI_MAX * SERIES_PHI_MAX;
    let mut out = BTreeMap::new();
    for (key, cols) in parts {
        // Each coefficient is a sum of terms; what is left of a sum that cancels to rounding
        // (an identity such as 1 − x c₃(x) = c₁(x) spread over several terms) is zero.
        let mut coeffs: Vec<f64> = Vec::with_capacity(cols.len());
        let mut gross_size = 0.0;
        for (j, mut xs) in cols.into_iter().enumerate() {
            xs.sort_by(f64::total_cmp);
            let net: f64 = xs.iter().sum();
            let gross: f64 = xs.iter().map(|x| x.abs()).sum();
            gross_size += gross * s_max.powi(j as i32);
            coeffs.push(if net.abs() <= CANCELLED * gross { 0.0 } else { net });
        }
        if series_size(&coeffs) <= CANCELLED * gross_size {
            continue;
        }
        truncate(&mut coeffs);
        out.insert(key, coeffs);
    }
    UvSeries(out)
}
