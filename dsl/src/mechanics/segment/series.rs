//! Power series in `s = u² + v²` and their expressions: the Stumpff functions' Taylor
//! coefficients and products, truncation at [`SERIES_PHI_MAX`], [`UvSeries`] (sums of monomials
//! in `(u, v)` times series) emitted in Horner form with their derivatives, and the
//! [`StumpffTable`] of one segment.

use ocp_cas::{Context, ExprId};
use std::collections::BTreeMap;

/// Largest bending angle (rad) at which the series are exact to rounding.
pub const SERIES_PHI_MAX: f64 = std::f64::consts::PI;

/// Highest power of `s` computed before truncation.
pub(super) const MAX_ORDER: usize = 48;

/// Relative size below which trailing series terms (at `φ = SERIES_PHI_MAX`) are dropped.
const TRUNCATION: f64 = 1e-17;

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
    /// `(c_k, [∂c_k/∂u, ∂c_k/∂v])`, see [`Segment::derivatives`](super::Segment::derivatives).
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
pub(super) fn series_size(coeffs: &[f64]) -> f64 {
    let s_max = SERIES_PHI_MAX * SERIES_PHI_MAX;
    coeffs.iter().enumerate().map(|(j, c)| c.abs() * s_max.powi(j as i32)).sum()
}

/// Drops the trailing terms of a series that fall below [`TRUNCATION`] of its size at
/// `φ =` [`SERIES_PHI_MAX`].
pub(super) fn truncate(coeffs: &mut Vec<f64>) {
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
pub struct UvSeries(pub(super) BTreeMap<(u8, u8, u8, u8), Vec<f64>>);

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
    /// The chains' own derivatives go to `derivatives` (see `series_chain`).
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

/// Taylor coefficients in `s` of `Π c_{n_i}(σ² s)` (the factor `σ^{2k}` of `s^k` implied).
pub(super) fn stumpff_product(orders: &[u8], cache: &mut BTreeMap<Vec<u8>, Vec<f64>>) -> Vec<f64> {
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
