//! One constant-curvature continuum segment as a body of a chain: its inertia over the base
//! twist and its own bending rates, and the pose and motion subspace of its tip, in closed form.
//!
//! Coordinates `(u, v)`, `s = φ² = u² + v²`, spine length `h`, disc radius `r`, mass `m`; the
//! disc at `σ = l/h ∈ [0, 1]` (conventions of [`super::continuum`]) has, in the segment's base
//! frame, position `p = h [σ² v c₂, −σ² u c₂, σ c₁]`, normal `z = R e_z = [σ v c₁, −σ u c₁, c₀]`
//! and angular velocity `ω_B + J_ω q̇` with `J_ω = σ J_l(σ w)` (the left Jacobian of SO(3)),
//! where `c_n = c_n(σ² s)` are the Stumpff functions. With the base twist `V = (v_B, ω_B)` in
//! base coordinates and `ξ = [V; u̇; v̇]`, the segment's kinetic energy is `½ ξᵀ 𝕄 ξ`:
//!
//! ```text
//! 𝕄 = m ∫₀¹ [ I          −p̂            J_p                             ]
//!           [ p̂          −p̂²+ρ(I+zzᵀ)  p̂ J_p + ρ(J_ω + z zᵀJ_ω)         ] dσ,   ρ = r²/4
//!           [ J_pᵀ       ( sym )       J_pᵀJ_p + ρ(J_ωᵀJ_ω + J_ωᵀz zᵀJ_ω) ]
//! ```
//!
//! Its top-left 6×6 block is a rigid-body inertia about the base (mass, first moment, rotational
//! inertia); the 2×2 block is the single joint's M of chapter 3 (eqs. 3.10–3.12).
//!
//! **How the integrals are evaluated.** Every entry is a polynomial in `(u, v, σ)` times
//! products of Stumpff functions of `σ² s`, kept exactly in a small term algebra ([`Poly`]):
//! derivatives in `u` and `v` use `∂c_n(σ²s)/∂u = σ² u (n c_{n+2} − c_{n+1})`. Integrating in σ
//! (or setting σ = 1 for the tip) turns each term into a monomial `u^i v^j` times a power series
//! in `s` whose coefficients are sums of positive rationals (no cancellation), computed in f64;
//! the terms of one monomial are merged into one series, so each entry is
//! `Σ h^a r^b u^i v^j P_{ij}(s)` with each `P` emitted in Horner form. The series is an entire
//! function's Taylor series: exact at `φ = 0` (no removable singularity, no division, no guard),
//! and truncated where its terms fall below 1e-17 of its size at `φ = ` [`SERIES_PHI_MAX`], so
//! it is exact to rounding for `φ ≤ π`. Beyond, it stays finite and smooth but its error grows
//! like `(2φ)^(2K+2)/(2K+2)!` (about 1e-12 at φ = 4, 1e-6 at φ = 2π).
//!
//! The coefficient sums are sorted before they are added, so mirror-image entries (`u ↔ v`) get
//! bit-identical series and the CAS's hash-consing shares them.
//!
//! **What is linear in the Stumpff functions** skips the series: the tip pose, `J_p`, the angular
//! rows of `S` (the right Jacobian `J_r = I − c₂ Ŵ + c₃ Ŵ²`) and the rows of 𝕄 over the base's
//! linear velocity (mass, first moment `h [v c₃, −u c₃, c₂]` by `∫₀¹ σⁿ c_n(σ² s) dσ =
//! c_{n+1}(s)`, and its derivatives) are written from one [`StumpffTable`] per segment, two
//! Horner series and a two-operation recurrence for every lower order ([`LinearForms`]). That
//! halved the orange arm's gravity kernel (1,549 → 836 instructions).

#![allow(clippy::needless_range_loop)] // index notation follows the matrices of the docs

use super::spatial::{Mat3, Vec3};
use ocp_cas::{Context, ExprId};
use std::collections::BTreeMap;

/// Largest bending angle (rad) at which the series are exact to rounding.
pub const SERIES_PHI_MAX: f64 = std::f64::consts::PI;

/// Highest power of `s` computed before truncation.
const MAX_ORDER: usize = 48;

/// Relative size below which trailing series terms (at `φ = SERIES_PHI_MAX`) are dropped.
const TRUNCATION: f64 = 1e-17;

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

/// The Stumpff functions `c_0(s) … c_N(s)` of one segment as expressions: `c_N` and `c_{N−1}`
/// by their Taylor series in Horner form (truncated like every series here: exact to rounding
/// for `φ ≤` [`SERIES_PHI_MAX`]), the lower orders by `c_k = 1/k! − s c_{k+2}`, two operations
/// each. Exact at `φ = 0` and free of division; the recurrence loses at most a digit to
/// cancellation at `φ ≤ π` (the terms of `cos φ`'s Taylor sum stay below 5 there).
///
/// Their derivatives in `(u, v)` come with them: `∂c_k/∂u = u (k c_{k+2} − c_{k+1})` below the
/// top two, the derivative series of those.
#[derive(Clone, Debug)]
pub struct StumpffTable {
    c: Vec<ExprId>,
    /// `(c_k, [∂c_k/∂u, ∂c_k/∂v])`, see [`Segment::derivatives`].
    pub derivatives: Vec<(ExprId, [ExprId; 2])>,
}

impl StumpffTable {
    /// `c_0(s) … c_{max_order}(s)` (at least up to order 1).
    pub fn new(ctx: &mut Context, sym: &SegmentSymbols, max_order: u8) -> StumpffTable {
        let top = usize::from(max_order.max(1));
        let mut c = vec![ctx.zero(); top + 1];
        let mut derivatives = Vec::new();
        for n in [top - 1, top] {
            let coeffs = stumpff_series(n as u8);
            c[n] = series_chain(ctx, &coeffs, sym, &mut derivatives);
        }
        for k in (0..top - 1).rev() {
            let inv_fact = (1..=k).fold(1.0f64, |a, i| a / i as f64);
            let f = ctx.float(inv_fact);
            let t = ctx.mul2(sym.s, c[k + 2]);
            c[k] = ctx.sub(f, t);
            let kk = ctx.int(k as i64);
            let kc = ctx.mul2(kk, c[k + 2]);
            let ds = ctx.sub(kc, c[k + 1]);
            let du = ctx.mul2(sym.u, ds);
            let dv = ctx.mul2(sym.v, ds);
            derivatives.push((c[k], [du, dv]));
        }
        StumpffTable { c, derivatives }
    }

    /// `c_n(s)`.
    ///
    /// # Panics
    /// When `n` is above the table's order (a bug in the caller: the table is sized from the
    /// polynomials it serves).
    pub fn get(&self, n: u8) -> ExprId {
        self.c[usize::from(n)]
    }
}

/// Taylor coefficients of `c_n(s)`, truncated (see [`truncate`]).
fn stumpff_series(n: u8) -> Vec<f64> {
    let mut coeffs = stumpff_product(&[n], &mut BTreeMap::new());
    truncate(&mut coeffs);
    coeffs
}

/// The size `Σ |c_j| s_max^j` of a series at `φ =` [`SERIES_PHI_MAX`].
fn series_size(coeffs: &[f64]) -> f64 {
    let s_max = SERIES_PHI_MAX * SERIES_PHI_MAX;
    coeffs.iter().enumerate().map(|(j, c)| c.abs() * s_max.powi(j as i32)).sum()
}

/// Drops the trailing terms of a series that fall below [`TRUNCATION`] of its size at
/// `φ =` [`SERIES_PHI_MAX`].
fn truncate(coeffs: &mut Vec<f64>) {
    let s_max = SERIES_PHI_MAX * SERIES_PHI_MAX;
    let size = series_size(coeffs);
    while let Some(&last) = coeffs.last() {
        if last.abs() * s_max.powi(coeffs.len() as i32 - 1) < TRUNCATION * size {
            coeffs.pop();
        } else {
            break;
        }
    }
}

/// `Σ h^a r^b u^i v^j P(s)` with each `P` a truncated power series in `s = u² + v²`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct UvSeries(BTreeMap<(u8, u8, u8, u8), Vec<f64>>);

impl UvSeries {
    /// True when there is no term.
    pub fn is_zero(&self) -> bool {
        self.0.is_empty()
    }
    /// The value at `(u, v)` with `h` and `r` given (summed directly; for tests).
    pub fn eval(&self, u: f64, v: f64, h: f64, r: f64) -> f64 {
        let s = u * u + v * v;
        self.0
            .iter()
            .map(|(&(a, b, i, j), c)| {
                let p = c.iter().rev().fold(0.0, |acc, &x| acc * s + x);
                h.powi(a.into()) * r.powi(b.into()) * u.powi(i.into()) * v.powi(j.into()) * p
            })
            .sum()
    }
    /// The expression of `∂^{order[0]}_u ∂^{order[1]}_v Σ h^a r^b u^i v^j P(s)`, each `P` and
    /// its derivatives `P^{(k)}(s)` in Horner form, by `∂(u^i v^j P^{(k)})/∂u = i u^{i−1} v^j
    /// P^{(k)} + 2 u^{i+1} v^j P^{(k+1)}` (and alike in `v`): `order = [0, 0]` is the value,
    /// `[1, 0]` its derivative in `u`, and so on.
    ///
    /// Each `P` is emitted as `c · P̂` with `P̂` scaled to a leading coefficient of 1, so series
    /// that differ by a sign or a power of two share one Horner chain.
    ///
    /// The chains' own derivatives go to `derivatives` (see [`series_chain`]).
    pub fn emit(
        &self,
        ctx: &mut Context,
        sym: &SegmentSymbols,
        order: [u8; 2],
        derivatives: &mut Vec<(ExprId, [ExprId; 2])>,
    ) -> ExprId {
        let mut terms: Vec<ExprId> = Vec::new();
        for (&(a, b, i, j), c) in &self.0 {
            let Some(&lead) = c.iter().find(|x| **x != 0.0) else { continue };
            let norm: Vec<f64> = c.iter().map(|x| x / lead).collect();
            let scale = ctx.float(lead);
            let ha = ctx.powi(sym.h, a.into());
            let rb = ctx.powi(sym.r, b.into());
            for ((ui, vj, k), factor) in monomial_derivative(i.into(), j.into(), order) {
                // P̂^{(k)}: coefficient m is norm[m + k] (m + k)! / m!.
                let dk: Vec<f64> = norm
                    .iter()
                    .enumerate()
                    .skip(k)
                    .map(|(m, x)| ((m - k + 1)..=m).fold(*x, |acc, f| acc * f as f64))
                    .collect();
                if dk.is_empty() {
                    continue;
                }
                let p = series_chain(ctx, &dk, sym, derivatives);
                let upow = ctx.powi(sym.u, ui);
                let vpow = ctx.powi(sym.v, vj);
                let mono = ctx.mul2(upow, vpow);
                let f = ctx.int(factor);
                terms.push(ctx.mul(&[f, scale, ha, rb, mono, p]));
            }
        }
        ctx.add(&terms)
    }
}

/// `∂^{order[0]}_u ∂^{order[1]}_v (u^i v^j P(s))` as `Σ factor · u^i' v^j' P^{(k)}(s)`, keyed by
/// `(i', j', k)`.
fn monomial_derivative(i: i64, j: i64, order: [u8; 2]) -> BTreeMap<(i64, i64, usize), i64> {
    let mut terms = BTreeMap::from([((i, j, 0usize), 1i64)]);
    for (axis, &times) in order.iter().enumerate() {
        for _ in 0..times {
            let mut next = BTreeMap::new();
            for ((i, j, k), c) in terms {
                let (power, lower, raise) =
                    if axis == 0 { (i, (i - 1, j), (i + 1, j)) } else { (j, (i, j - 1), (i, j + 1)) };
                if power > 0 {
                    *next.entry((lower.0, lower.1, k)).or_insert(0) += c * power;
                }
                *next.entry((raise.0, raise.1, k + 1)).or_insert(0) += 2 * c;
            }
            terms = next;
        }
    }
    terms.retain(|_, c| *c != 0);
    terms
}

/// How many derivatives of a series' Horner chain are written with it: the dynamics use the
/// first (`∂𝕄/∂u`), the Jacobian kernels differentiate those once more.
const CHAIN_DERIVATIVES: u8 = 2;

/// `P(s)` in Horner form, with `(P, [2u P'(s), 2v P'(s)])` pushed to `derivatives` and `P'` in
/// turn written the same way, [`CHAIN_DERIVATIVES`] deep.
fn series_chain(
    ctx: &mut Context,
    c: &[f64],
    sym: &SegmentSymbols,
    derivatives: &mut Vec<(ExprId, [ExprId; 2])>,
) -> ExprId {
    chain_to_depth(ctx, c, sym, derivatives, CHAIN_DERIVATIVES)
}

fn chain_to_depth(
    ctx: &mut Context,
    c: &[f64],
    sym: &SegmentSymbols,
    derivatives: &mut Vec<(ExprId, [ExprId; 2])>,
    depth: u8,
) -> ExprId {
    let p = horner(ctx, c, sym.s);
    if depth > 0 && c.len() > 1 {
        let dc: Vec<f64> = c.iter().enumerate().skip(1).map(|(k, x)| k as f64 * x).collect();
        let dp = chain_to_depth(ctx, &dc, sym, derivatives, depth - 1);
        let two = ctx.int(2);
        let du = ctx.mul(&[two, sym.u, dp]);
        let dv = ctx.mul(&[two, sym.v, dp]);
        derivatives.push((p, [du, dv]));
    }
    p
}

/// `c₀ + s (c₁ + s (c₂ + …))`.
fn horner(ctx: &mut Context, c: &[f64], s: ExprId) -> ExprId {
    let Some((&last, rest)) = c.split_last() else { return ctx.zero() };
    let mut acc = ctx.float(last);
    for &ck in rest.iter().rev() {
        let t = ctx.mul2(s, acc);
        let k = ctx.float(ck);
        acc = ctx.add2(k, t);
    }
    acc
}

/// How a [`Poly`] is reduced to a [`UvSeries`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reduce {
    /// `∫₀¹ … dσ`.
    Integral,
    /// The value at `σ = 1` (the tip).
    Tip,
}

/// Taylor coefficients in `s` of `Π c_{n_i}(σ² s)` (the factor `σ^{2k}` of `s^k` implied).
fn stumpff_product(orders: &[u8], cache: &mut BTreeMap<Vec<u8>, Vec<f64>>) -> Vec<f64> {
    if let Some(c) = cache.get(orders) {
        return c.clone();
    }
    let mut acc = vec![0.0; MAX_ORDER + 1];
    acc[0] = 1.0;
    for &n in orders {
        // c_n(x) = Σ (−x)^k / (n + 2k)!
        let mut series = vec![0.0; MAX_ORDER + 1];
        let mut f = (1..=u32::from(n)).fold(1.0f64, |a, i| a * f64::from(i));
        for (k, sk) in series.iter_mut().enumerate() {
            if k > 0 {
                let m = f64::from(n) + 2.0 * k as f64;
                f *= (m - 1.0) * m;
            }
            *sk = if k % 2 == 0 { 1.0 / f } else { -1.0 / f };
        }
        let mut next = vec![0.0; MAX_ORDER + 1];
        for (i, &a) in acc.iter().enumerate() {
            if a == 0.0 {
                continue;
            }
            for (j, &b) in series.iter().enumerate().take(MAX_ORDER + 1 - i) {
                next[i + j] += a * b;
            }
        }
        acc = next;
    }
    cache.insert(orders.to_vec(), acc.clone());
    acc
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

/// The expressions a segment's closed forms are written in.
#[derive(Clone, Copy, Debug)]
pub struct SegmentSymbols {
    /// First bending coordinate.
    pub u: ExprId,
    /// Second bending coordinate.
    pub v: ExprId,
    /// `u² + v²`.
    pub s: ExprId,
    /// Spine length.
    pub h: ExprId,
    /// Disc radius.
    pub r: ExprId,
}

/// The disc at σ: position, normal and the two angular-velocity Jacobian columns (base frame).
struct Disc {
    p: [Poly; 3],
    z: [Poly; 3],
    jp: [[Poly; 2]; 3],
    jw: [[Poly; 2]; 3],
}

fn disc() -> Disc {
    let (u, v, s, h) = (Poly::u(), Poly::v(), Poly::sigma(), Poly::h());
    let s2 = s.mul(&s);
    let p = [
        h.mul(&s2).mul(&v).mul(&Poly::c(2)),
        h.mul(&s2).mul(&u).mul(&Poly::c(2)).scale(-1.0),
        h.mul(&s).mul(&Poly::c(1)),
    ];
    let z = [s.mul(&v).mul(&Poly::c(1)), s.mul(&u).mul(&Poly::c(1)).scale(-1.0), Poly::c(0)];
    let jp = [0, 1, 2].map(|i| [p[i].diff(0), p[i].diff(1)]);
    // J_ω = σ (I + σ c₂ ŵ₀ + σ² c₃ ŵ₀²) restricted to (u̇, v̇), w₀ = (u, v, 0).
    let c2 = Poly::c(2);
    let c3s2 = Poly::c(3).mul(&s2);
    let one = Poly::constant(1.0);
    let uv = u.mul(&v);
    let jw = [
        [s.mul(&one.sub(&c3s2.mul(&v.mul(&v)))), s.mul(&c3s2.mul(&uv))],
        [s.mul(&c3s2.mul(&uv)), s.mul(&one.sub(&c3s2.mul(&u.mul(&u))))],
        [s2.mul(&c2).mul(&v).scale(-1.0), s2.mul(&c2).mul(&u)],
    ];
    Disc { p, z, jp, jw }
}

fn hat(p: &[Poly; 3]) -> [[Poly; 3]; 3] {
    let z = Poly::default();
    [
        [z.clone(), p[2].scale(-1.0), p[1].clone()],
        [p[2].clone(), z.clone(), p[0].scale(-1.0)],
        [p[1].scale(-1.0), p[0].clone(), z],
    ]
}

/// The integrands of 𝕄 (per unit mass) over `ξ = [v_B; ω_B; u̇; v̇]`, upper triangle filled.
fn inertia_integrands() -> Vec<Vec<Poly>> {
    let d = disc();
    let mut m = vec![vec![Poly::default(); 8]; 8];
    let ph = hat(&d.p);
    let rho = Poly::rho();
    for i in 0..3 {
        m[i][i] = Poly::constant(1.0);
        for j in 0..3 {
            m[i][3 + j] = ph[i][j].scale(-1.0);
        }
        for a in 0..2 {
            m[i][6 + a] = d.jp[i][a].clone();
        }
    }
    for i in 0..3 {
        for j in i..3 {
            // −p̂² + ρ (I + z zᵀ)
            let mut e = Poly::default();
            for k in 0..3 {
                e = e.sub(&ph[i][k].mul(&ph[k][j]));
            }
            let mut rot = d.z[i].mul(&d.z[j]);
            if i == j {
                rot = rot.add(&Poly::constant(1.0));
            }
            m[3 + i][3 + j] = e.add(&rho.mul(&rot));
        }
    }
    let zjw: [Poly; 2] = [0, 1].map(|a| (0..3).fold(Poly::default(), |acc, k| acc.add(&d.z[k].mul(&d.jw[k][a]))));
    for i in 0..3 {
        for a in 0..2 {
            let mut e = Poly::default();
            for k in 0..3 {
                e = e.add(&ph[i][k].mul(&d.jp[k][a]));
            }
            let rot = d.jw[i][a].add(&d.z[i].mul(&zjw[a]));
            m[3 + i][6 + a] = e.add(&rho.mul(&rot));
        }
    }
    for a in 0..2 {
        for b in a..2 {
            let mut lin = Poly::default();
            let mut rot = zjw[a].mul(&zjw[b]);
            for k in 0..3 {
                lin = lin.add(&d.jp[k][a].mul(&d.jp[k][b]));
                rot = rot.add(&d.jw[k][a].mul(&d.jw[k][b]));
            }
            m[6 + a][6 + b] = lin.add(&rho.mul(&rot));
        }
    }
    m
}

/// The segment's inertia 𝕄 and its derivatives, as series (upper triangles filled; mass factor
/// not included).
#[derive(Clone, Debug)]
pub struct InertiaSeries {
    /// 𝕄 / m over `[v_B; ω_B; u̇; v̇]`.
    pub value: Vec<Vec<UvSeries>>,
}

/// The tip pose and motion subspace as series. Emitted are only the linear rows of `S`; the
/// pose and the angular rows are emitted from [`LinearForms`], and their series here are the
/// tests' independent check of those.
#[derive(Clone, Debug)]
pub struct TipSeries {
    /// Rotation of the tip in the base frame.
    pub rotation: Vec<Vec<UvSeries>>,
    /// Position of the tip in the base frame.
    pub position: Vec<UvSeries>,
    /// Tip body Jacobian `S` (6 × 2: linear then angular rows, tip coordinates).
    pub subspace: Vec<Vec<UvSeries>>,
}

/// The inertia series of a segment (computed once; the same for every segment).
pub fn inertia_series() -> InertiaSeries {
    let m = inertia_integrands();
    let red = |m: &Vec<Vec<Poly>>| -> Vec<Vec<UvSeries>> {
        m.iter().map(|row| row.iter().map(|p| reduce(p, Reduce::Integral)).collect()).collect()
    };
    InertiaSeries { value: red(&m) }
}

/// `Ŵ = hat([u, v, 0])` and `Ŵ²`.
fn bend_hat() -> ([[Poly; 3]; 3], [[Poly; 3]; 3]) {
    let w = hat(&[Poly::u(), Poly::v(), Poly::default()]);
    let mut w2: [[Poly; 3]; 3] = Default::default();
    for i in 0..3 {
        for j in 0..3 {
            for k in 0..3 {
                w2[i][j] = w2[i][j].add(&w[i][k].mul(&w[k][j]));
            }
        }
    }
    (w, w2)
}

/// `I + a Ŵ + b Ŵ²`.
fn rodrigues(a: &Poly, b: &Poly) -> Vec<Vec<Poly>> {
    let (w, w2) = bend_hat();
    (0..3)
        .map(|i| {
            (0..3)
                .map(|j| {
                    let mut e = w[i][j].mul(a).add(&w2[i][j].mul(b));
                    if i == j {
                        e = e.add(&Poly::constant(1.0));
                    }
                    e
                })
                .collect()
        })
        .collect()
}

/// The quantities of a segment that are linear in the Stumpff functions, emitted from one
/// [`StumpffTable`] per segment instead of a series each (σ = 1 throughout; see
/// [`Poly::emit_linear`]).
#[derive(Clone, Debug)]
pub struct LinearForms {
    /// Tip rotation `R = I + c₁ Ŵ + c₂ Ŵ²`.
    pub rotation: Vec<Vec<Poly>>,
    /// Tip position `h [v c₂, −u c₂, c₁]`.
    pub position: Vec<Poly>,
    /// `∂p/∂(u, v)` in the base frame (3 × 2).
    pub position_jacobian: Vec<Vec<Poly>>,
    /// The tip's body angular Jacobian over `(u̇, v̇)`: the first two columns of the right
    /// Jacobian `J_r = I − c₂ Ŵ + c₃ Ŵ²` (3 × 2; `Rᵀ J_l`, the angular rows of `S`).
    pub angular: Vec<Vec<Poly>>,
    /// First moment per unit mass, `∫₀¹ p dσ = h [v c₃, −u c₃, c₂]`.
    pub moment: Vec<Poly>,
    /// Highest Stumpff order among the forms and their derivatives up to second order (third
    /// for the moment): the size of the [`StumpffTable`] they need.
    pub max_order: u8,
}

impl LinearForms {
    fn new() -> LinearForms {
        let d = disc();
        let rotation = rodrigues(&Poly::c(1), &Poly::c(2));
        let position: Vec<Poly> = d.p.to_vec();
        let position_jacobian = position.iter().map(|p| vec![p.diff(0), p.diff(1)]).collect();
        let jr = rodrigues(&Poly::c(2).scale(-1.0), &Poly::c(3));
        let angular = jr.iter().map(|row| vec![row[0].clone(), row[1].clone()]).collect();
        let moment: Vec<Poly> =
            d.p.iter().map(|p| p.integrate_sigma().expect("the disc position is linear in c_n")).collect();
        // Each form is emitted with its derivatives up to second order (the dynamics use the
        // first, the Jacobian kernels' known derivatives the second); the moment's derivatives
        // are themselves rows of 𝕄, so it goes to third order.
        let upto = |p: &Poly, d: u8| -> u8 { (0..=d).map(|a| p.derivative([a, d - a]).max_order()).max().unwrap_or(0) };
        let forms = rotation.iter().chain(&position_jacobian).chain(&angular).flatten().chain(&position);
        let max_order = forms.map(|p| upto(p, 2)).chain(moment.iter().map(|p| upto(p, 3))).max().unwrap_or(0);
        LinearForms { rotation, position, position_jacobian, angular, moment, max_order }
    }
}

/// The tip series of a segment.
pub fn tip_series() -> TipSeries {
    let r = rodrigues(&Poly::sigma().mul(&Poly::c(1)), &Poly::sigma().mul(&Poly::sigma()).mul(&Poly::c(2)));
    let d = disc();
    // S = [Rᵀ J_p; Rᵀ J_ω] at σ = 1.
    let mut sub = vec![vec![Poly::default(); 2]; 6];
    for a in 0..2 {
        for i in 0..3 {
            for k in 0..3 {
                sub[i][a] = sub[i][a].add(&r[k][i].mul(&d.jp[k][a]));
                sub[3 + i][a] = sub[3 + i][a].add(&r[k][i].mul(&d.jw[k][a]));
            }
        }
    }
    let tip = |m: &Vec<Vec<Poly>>| -> Vec<Vec<UvSeries>> {
        m.iter().map(|row| row.iter().map(|p| reduce(p, Reduce::Tip)).collect()).collect()
    };
    TipSeries { rotation: tip(&r), position: d.p.iter().map(|p| reduce(p, Reduce::Tip)).collect(), subspace: tip(&sub) }
}

/// A continuum segment's closed forms as expressions.
#[derive(Clone, Debug)]
pub struct Segment {
    /// 𝕄 (8 × 8, symmetric, the same id on both sides), mass included.
    pub inertia: Vec<Vec<ExprId>>,
    /// ∂𝕄/∂u and ∂𝕄/∂v.
    pub inertia_grad: [Vec<Vec<ExprId>>; 2],
    /// Tip rotation in the base frame.
    pub rotation: Mat3,
    /// Tip position in the base frame.
    pub position: Vec3,
    /// `∂p/∂(u, v)`, the tip's linear velocity per bending rate in the base frame (3 × 2): a
    /// wrench `(f, n)` at the tip does work `J_pᵀ (R f) + J_rᵀ n` on the bending coordinates,
    /// which is `Sᵀ (f, n)` without the products of `Rᵀ J_p`.
    pub position_jacobian: Vec<Vec<ExprId>>,
    /// Tip body Jacobian (6 × 2).
    pub subspace: Vec<Vec<ExprId>>,
    /// ∂S/∂u and ∂S/∂v.
    pub subspace_grad: [Vec<Vec<ExprId>>; 2],
    /// `(e, [∂e/∂u, ∂e/∂v])` for the Stumpff table and every Horner chain of the series above
    /// (value and first-derivative chains): `2u P'(s)` written as a chain of its own, and the
    /// table's `u (k c_{k+2} − c_{k+1})`, where the chain rule through the DAG would
    /// differentiate the Horner steps and the recurrence instead. Everything built on these
    /// (products, sums, the monomials in `u, v`) is left to the chain rule: these nodes stay
    /// nodes wherever they are used, while the entries may be merged into larger sums and
    /// products. The known derivatives ([`ocp_cas::KnownDerivatives`]) of the Jacobian kernels.
    pub derivatives: Vec<(ExprId, [ExprId; 2])>,
}

/// The series and linear forms of a segment, computed once per process (they depend on
/// nothing).
pub fn series() -> &'static (InertiaSeries, TipSeries, LinearForms) {
    static SERIES: std::sync::OnceLock<(InertiaSeries, TipSeries, LinearForms)> = std::sync::OnceLock::new();
    SERIES.get_or_init(|| (inertia_series(), tip_series(), LinearForms::new()))
}

/// What a continuum segment is made of: the expressions of its mass, spine length and disc
/// radius (usually parameters of the model).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SegmentBody {
    /// Mass `m`.
    pub mass: ExprId,
    /// Spine length `h`.
    pub height: ExprId,
    /// Disc radius `r`.
    pub radius: ExprId,
}

/// Where one entry of a segment's closed forms comes from.
enum Source<'a> {
    /// A polynomial linear in the Stumpff functions, written from the [`StumpffTable`].
    Linear(Poly),
    /// A series of products of Stumpff functions.
    Series(&'a UvSeries),
}

/// Emits a segment's closed forms for coordinates `(u, v)` (bare symbols) and its body.
///
/// What is linear in the Stumpff functions (the tip pose, `J_p`, the angular rows of `S`, and
/// the rows of 𝕄 over the base's linear velocity: mass, first moment and `m ∫ J_p`) is written
/// from one [`StumpffTable`]; the rest of 𝕄 and the linear rows of `S` (products of Stumpff
/// functions) from their series. The Horner chains and the table come with their derivatives
/// in `(u, v)` ([`Segment::derivatives`]).
pub fn segment(ctx: &mut Context, u: ExprId, v: ExprId, body: &SegmentBody) -> Segment {
    let SegmentBody { mass, height, radius } = *body;
    let (ins, tip, lin) = series();
    let u2 = ctx.powi(u, 2);
    let v2 = ctx.powi(v, 2);
    let s = ctx.add2(u2, v2);
    let sym = SegmentSymbols { u, v, s, h: height, r: radius };
    let table = StumpffTable::new(ctx, &sym, lin.max_order);
    let mut derivatives = table.derivatives.clone();
    // An entry (times `scale`) and its first derivatives. Its derivatives are known at two
    // levels: the entry's (up to second order with `second`, for the entries whose first
    // derivatives the dynamics use), with and without `scale`, where the entry stays a node of
    // what uses it (the chain rule would rebuild `∂𝕄/∂u`, which the dynamics already have), and
    // the chains' and the table's below it, where it is merged into larger sums and products.
    let mut entry = |ctx: &mut Context, src: &Source, scale: Option<ExprId>, second: bool| -> (ExprId, [ExprId; 2]) {
        let mut at = |ctx: &mut Context, order: [u8; 2]| -> ExprId {
            match src {
                Source::Linear(p) => p
                    .derivative(order)
                    .emit_linear(ctx, &sym, &table)
                    .expect("the linear forms have single Stumpff factors"),
                Source::Series(series) => series.emit(ctx, &sym, order, &mut derivatives),
            }
        };
        let value = at(ctx, [0, 0]);
        let grad = [at(ctx, [1, 0]), at(ctx, [0, 1])];
        let mut known = vec![(value, grad)];
        if second {
            let uv = at(ctx, [1, 1]);
            known.push((grad[0], [at(ctx, [2, 0]), uv]));
            known.push((grad[1], [uv, at(ctx, [0, 2])]));
        }
        let mut scaled = |e: ExprId| scale.map_or(e, |m| ctx.mul2(m, e));
        let pairs: Vec<_> = known.iter().map(|&(e, [du, dv])| (scaled(e), [scaled(du), scaled(dv)])).collect();
        derivatives.extend(known);
        derivatives.extend(&pairs);
        (pairs[0].0, pairs[0].1)
    };
    // The rows over the base's linear velocity, per unit mass: [I, −hat(c), ∂c/∂(u, v)].
    let moment_hat = hat(&[lin.moment[0].clone(), lin.moment[1].clone(), lin.moment[2].clone()]);
    let n = ins.value.len();
    let z = ctx.zero();
    let mut inertia = vec![vec![z; n]; n];
    let mut inertia_grad = [vec![vec![z; n]; n], vec![vec![z; n]; n]];
    for i in 0..n {
        for j in i..n {
            let src = match (i, j) {
                (0..=2, 0..=2) => Source::Linear(Poly::constant(if i == j { 1.0 } else { 0.0 })),
                (0..=2, 3..=5) => Source::Linear(moment_hat[i][j - 3].scale(-1.0)),
                (0..=2, _) => Source::Linear(lin.moment[i].diff(j - 6)),
                _ => Source::Series(&ins.value[i][j]),
            };
            let (e, grad) = entry(ctx, &src, Some(mass), true);
            inertia[i][j] = e;
            inertia[j][i] = e;
            for w in 0..2 {
                inertia_grad[w][i][j] = grad[w];
                inertia_grad[w][j][i] = grad[w];
            }
        }
    }
    let rotation =
        [0, 1, 2].map(|i| [0, 1, 2].map(|j| entry(ctx, &Source::Linear(lin.rotation[i][j].clone()), None, false).0));
    let position = [0, 1, 2].map(|i| entry(ctx, &Source::Linear(lin.position[i].clone()), None, false).0);
    let position_jacobian = lin
        .position_jacobian
        .iter()
        .map(|row| row.iter().map(|p| entry(ctx, &Source::Linear(p.clone()), None, false).0).collect())
        .collect();
    // S: linear rows Rᵀ J_p from their series, angular rows J_r from the table.
    let mut subspace = vec![vec![z; 2]; 6];
    let mut subspace_grad = [vec![vec![z; 2]; 6], vec![vec![z; 2]; 6]];
    for i in 0..6 {
        for b in 0..2 {
            let src =
                if i < 3 { Source::Series(&tip.subspace[i][b]) } else { Source::Linear(lin.angular[i - 3][b].clone()) };
            let (e, grad) = entry(ctx, &src, None, true);
            subspace[i][b] = e;
            for w in 0..2 {
                subspace_grad[w][i][b] = grad[w];
            }
        }
    }
    Segment { inertia, inertia_grad, rotation, position, position_jacobian, subspace, subspace_grad, derivatives }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Symbols `u, v, h, r` (their ids) and the segment's expressions of them.
    fn test_symbols(ctx: &mut Context) -> ([ocp_cas::SymId; 4], SegmentSymbols) {
        let ids = ["u", "v", "h", "r"].map(|n| ctx.symbol_id(n));
        let [u, v, h, r] = ids.map(|id| ctx.sym(id));
        let u2 = ctx.powi(u, 2);
        let v2 = ctx.powi(v, 2);
        let s = ctx.add2(u2, v2);
        (ids, SegmentSymbols { u, v, s, h, r })
    }

    #[test]
    fn stumpff_series_match_closed_forms() {
        // c₁(σ²s) c₂(σ²s) at σ = 1 against the CAS's Stumpff functions (series or trig).
        let p = Poly::c(1).mul(&Poly::c(2));
        let s = reduce(&p, Reduce::Tip);
        for phi in [0.0f64, 1e-3, 0.5, 1.5, 3.0] {
            let want = ocp_cas::arc::stumpff(1, phi * phi) * ocp_cas::arc::stumpff(2, phi * phi);
            let got = s.eval(phi, 0.0, 1.0, 1.0);
            assert!((got - want).abs() <= 1e-15, "φ = {phi}: {got} vs {want}");
        }
    }

    /// Every entry of 𝕄 (and its derivatives) as a series against 64-point Gauss–Legendre
    /// quadrature of its integrand, from φ = 0 to a full circle.
    #[test]
    fn inertia_series_match_quadrature_up_to_a_full_circle() {
        let m = inertia_integrands();
        let (x, w) = ocp_cas::quadrature::gauss_legendre(64);
        let (h, r) = (0.25, 0.1);
        let mut worst = 0.0f64;
        for (k, &phi) in
            [0.0, 1e-300, 1e-8, 0.3, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 2.0 * std::f64::consts::PI].iter().enumerate()
        {
            let dir = 0.7 + k as f64;
            let (u, v) = (phi * f64::cos(dir), phi * f64::sin(dir));
            for which in [None, Some(0), Some(1)] {
                let mut got = Vec::new();
                let mut want = Vec::new();
                for row in &m {
                    for p in row {
                        let p = match which {
                            None => p.clone(),
                            Some(w) => p.diff(w),
                        };
                        let series = reduce(&p, Reduce::Integral);
                        got.push(series.eval(u, v, h, r));
                        want.push(
                            x.iter()
                                .zip(&w)
                                .map(|(&t, &wt)| 0.5 * wt * p.eval(u, v, 0.5 * (t + 1.0), h, r))
                                .sum::<f64>(),
                        );
                    }
                }
                let size = want.iter().fold(0.0f64, |a, b| a.max(b.abs()));
                let mut here = 0.0f64;
                for (g, e) in got.iter().zip(&want) {
                    let err = (g - e).abs() / size;
                    here = here.max(err);
                }
                eprintln!("φ = {phi}, {which:?}: {here:e}");
                // Exact to rounding up to π (truncated there), a few ulp more by 4 rad.
                let tol = if phi <= 4.0 { 1e-12 } else { 1e-4 };
                assert!(here <= tol, "φ = {phi}, {which:?}: relative error {here:e}");
                if phi <= 4.0 {
                    worst = worst.max(here);
                }
            }
        }
        eprintln!("largest relative error of the inertia series for φ ≤ 4: {worst:e}");
    }

    /// The table's `c_0 … c_7` against the CAS's Stumpff functions (series or trigonometry),
    /// from φ = 0 to 4 rad, relative to the largest of them; and the derivatives that come with
    /// the table against the CAS's own derivative of `c_n(u² + v²)`.
    #[test]
    fn stumpff_table_matches_closed_forms() {
        let mut ctx = Context::new();
        let (ids, sym) = test_symbols(&mut ctx);
        let table = StumpffTable::new(&mut ctx, &sym, 7);
        for n in 0..=7u8 {
            assert!(table.derivatives.iter().any(|&(e, _)| e == table.get(n)), "c_{n} has its derivatives");
        }
        for phi in [0.0f64, 1e-300, 1e-12, 1e-6, 1e-3, 0.5, 1.5, 3.0, std::f64::consts::PI, 4.0] {
            let (uu, vv) = (phi * 0.6, -phi * 0.8);
            let x = phi * phi;
            for n in 0..=7u8 {
                let got = ctx.eval(table.get(n), &[uu, vv]);
                let want = ocp_cas::arc::stumpff(n.into(), x);
                let tol = if phi <= std::f64::consts::PI { 4e-16 } else { 4e-14 };
                assert!((got - want).abs() <= tol, "c_{n}(φ = {phi}): {got} vs {want}");
            }
            for &(e, d) in &table.derivatives {
                // (the top entries' derivative chains carry derivatives of their own)
                let Some(n) = (0..=7u8).find(|&n| table.get(n) == e) else { continue };
                let exact = ctx.stumpff(n.into(), sym.s);
                for (w, &dw) in d.iter().enumerate() {
                    let want_e = ctx.diff(exact, ids[w]);
                    let got = ctx.eval(dw, &[uu, vv]);
                    let want = ctx.eval(want_e, &[uu, vv]);
                    let tol = if phi <= std::f64::consts::PI { 1e-15 } else { 1e-13 };
                    assert!((got - want).abs() <= tol, "∂c_{n}/∂{} (φ = {phi}): {got} vs {want}", ["u", "v"][w]);
                }
            }
        }
    }

    /// The derivatives that come with the inertia series' Horner chains against central
    /// differences of the chains.
    #[test]
    fn series_chain_derivatives_match_differences() {
        let (ins, _, _) = series();
        let mut ctx = Context::new();
        let (_, sym) = test_symbols(&mut ctx);
        let mut derivatives = Vec::new();
        for row in &ins.value {
            for e in row.iter().skip(3) {
                for order in [[0, 0], [1, 0], [0, 1]] {
                    e.emit(&mut ctx, &sym, order, &mut derivatives);
                }
            }
        }
        assert!(derivatives.len() > 50, "{} chains", derivatives.len());
        let eps = 1e-6;
        for (uu, vv) in [(0.0, 0.0), (0.3, -0.2), (1.1, 0.9), (-2.0, 1.0)] {
            for &(e, d) in &derivatives {
                for (w, &dw) in d.iter().enumerate() {
                    let mut at = [uu, vv, 0.25, 0.1];
                    at[w] += eps;
                    let up = ctx.eval(e, &at);
                    at[w] -= 2.0 * eps;
                    let down = ctx.eval(e, &at);
                    let fd = (up - down) / (2.0 * eps);
                    let got = ctx.eval(dw, &[uu, vv, 0.25, 0.1]);
                    assert!(
                        (got - fd).abs() <= 1e-7 * (1.0 + fd.abs()),
                        "∂/∂{} at ({uu}, {vv}): {got} vs {fd}",
                        ["u", "v"][w]
                    );
                }
            }
        }
    }

    /// Integrating the disc position in σ by `∫₀¹ σⁿ c_n(σ² s) dσ = c_{n+1}(s)` against 32-point
    /// quadrature; a product of Stumpff functions is refused.
    #[test]
    fn first_moment_integral_matches_quadrature() {
        let d = disc();
        let (x, w) = ocp_cas::quadrature::gauss_legendre(32);
        for (u, v) in [(0.0, 0.0), (0.3, -0.2), (1.5, 2.0)] {
            for p in &d.p {
                let got = p.integrate_sigma().expect("linear").eval(u, v, 1.0, 0.25, 0.1);
                let want: f64 =
                    x.iter().zip(&w).map(|(&t, &wt)| 0.5 * wt * p.eval(u, v, 0.5 * (t + 1.0), 0.25, 0.1)).sum();
                assert!((got - want).abs() <= 1e-15, "{got} vs {want}");
            }
        }
        assert!(Poly::c(1).mul(&Poly::c(2)).integrate_sigma().is_none());
    }

    /// The linear forms (tip pose, angular rows of S) against the series of the same quantities
    /// (which reduce the products `Rᵀ J_ω` to `J_r` numerically), emitted and evaluated.
    #[test]
    fn linear_forms_match_the_series() {
        let (_, tip, lin) = series();
        let mut ctx = Context::new();
        let (ids, sym) = test_symbols(&mut ctx);
        let table = StumpffTable::new(&mut ctx, &sym, lin.max_order);
        let mut pairs = Vec::new();
        for i in 0..3 {
            for j in 0..3 {
                pairs.push((lin.rotation[i][j].clone(), tip.rotation[i][j].clone(), None));
            }
            pairs.push((lin.position[i].clone(), tip.position[i].clone(), None));
            for b in 0..2 {
                pairs.push((lin.angular[i][b].clone(), tip.subspace[3 + i][b].clone(), None));
                for w in 0..2 {
                    pairs.push((lin.angular[i][b].diff(w), tip.subspace[3 + i][b].clone(), Some(w)));
                }
            }
        }
        for (uu, vv) in [(0.0, 0.0), (1e-9, 0.0), (0.4, -0.1), (-2.0, 1.5)] {
            let (hh, rr) = (0.25, 0.1);
            let vals: Vec<(ocp_cas::SymId, f64)> = ids.into_iter().zip([uu, vv, hh, rr]).collect();
            for (k, (p, series, which)) in pairs.iter().enumerate() {
                let e = p.emit_linear(&mut ctx, &sym, &table).expect("linear");
                let got = ctx.eval_pairs(e, &vals);
                let order = which.map_or([0, 0], |w: usize| if w == 0 { [1, 0] } else { [0, 1] });
                let d = series.emit(&mut ctx, &sym, order, &mut Vec::new());
                let want = ctx.eval_pairs(d, &vals);
                assert!((got - want).abs() <= 1e-14, "pair {k} at ({uu}, {vv}): {got} vs {want}");
            }
        }
    }

    #[test]
    fn derivative_of_stumpff_argument() {
        // ∂/∂u of c₂(u² + v²) against a central difference.
        let p = Poly::c(2);
        let d = reduce(&p.diff(0), Reduce::Tip);
        let f = reduce(&p, Reduce::Tip);
        let (u, v, e) = (0.7, -0.4, 1e-6);
        let fd = (f.eval(u + e, v, 1.0, 1.0) - f.eval(u - e, v, 1.0, 1.0)) / (2.0 * e);
        assert!((d.eval(u, v, 1.0, 1.0) - fd).abs() < 1e-9);
    }

    #[test]
    fn twist_rate_identity_collapses() {
        // zᵀ J_ω = σ² (v c₂, −u c₂): the series of the three-term form equals the one-term form.
        let d = disc();
        let zjw = (0..3).fold(Poly::default(), |acc, k| acc.add(&d.z[k].mul(&d.jw[k][0])));
        let a = reduce(&zjw, Reduce::Tip);
        let b = reduce(&Poly::v().mul(&Poly::c(2)), Reduce::Tip);
        for (u, v) in [(0.3, 0.2), (1.0, -2.0), (0.0, 0.0)] {
            assert!((a.eval(u, v, 1.0, 1.0) - b.eval(u, v, 1.0, 1.0)).abs() < 1e-14);
        }
    }
}
