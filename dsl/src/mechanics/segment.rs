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
    /// The expression `Σ h^a r^b u^i v^j P(s)`, each `P` in Horner form (`which = None`), or its
    /// derivative in `u` (`Some(0)`) or `v` (`Some(1)`), written with the same `P(s)` and their
    /// `P'(s)`: `∂(u^i v^j P)/∂u = i u^{i−1} v^j P + 2 u^{i+1} v^j P'`.
    ///
    /// Each `P` is emitted as `c · P̂` with `P̂` scaled to a leading coefficient of 1, so series
    /// that differ by a sign or a power of two share one Horner chain.
    pub fn emit(&self, ctx: &mut Context, sym: &SegmentSymbols, which: Option<usize>) -> ExprId {
        let mut terms: Vec<ExprId> = Vec::new();
        for (&(a, b, i, j), c) in &self.0 {
            let Some(&lead) = c.iter().find(|x| **x != 0.0) else { continue };
            let norm: Vec<f64> = c.iter().map(|x| x / lead).collect();
            let scale = ctx.float(lead);
            let ha = ctx.powi(sym.h, a.into());
            let rb = ctx.powi(sym.r, b.into());
            let p = horner(ctx, &norm, sym.s);
            let mono = |ctx: &mut Context, i: i64, j: i64| {
                let ui = ctx.powi(sym.u, i);
                let vj = ctx.powi(sym.v, j);
                ctx.mul2(ui, vj)
            };
            let (i, j) = (i64::from(i), i64::from(j));
            match which {
                None => {
                    let m = mono(ctx, i, j);
                    terms.push(ctx.mul(&[scale, ha, rb, m, p]));
                }
                Some(w) => {
                    let (power, di, dj) = if w == 0 { (i, 1, 0) } else { (j, 0, 1) };
                    if power > 0 {
                        let m = mono(ctx, i - di, j - dj);
                        let k = ctx.int(power);
                        terms.push(ctx.mul(&[k, scale, ha, rb, m, p]));
                    }
                    let dnorm: Vec<f64> = norm.iter().enumerate().skip(1).map(|(k, x)| k as f64 * x).collect();
                    if !dnorm.is_empty() {
                        let dp = horner(ctx, &dnorm, sym.s);
                        let m = mono(ctx, i + di, j + dj);
                        let two = ctx.int(2);
                        terms.push(ctx.mul(&[two, scale, ha, rb, m, dp]));
                    }
                }
            }
        }
        ctx.add(&terms)
    }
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
        let size: f64 = coeffs.iter().enumerate().map(|(j, c)| c.abs() * s_max.powi(j as i32)).sum();
        if size <= CANCELLED * gross_size {
            continue;
        }
        while let Some(&last) = coeffs.last() {
            if last.abs() * s_max.powi(coeffs.len() as i32 - 1) < TRUNCATION * size {
                coeffs.pop();
            } else {
                break;
            }
        }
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

/// The tip pose and motion subspace as series.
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

/// The tip series of a segment.
pub fn tip_series() -> TipSeries {
    let (u, v, s) = (Poly::u(), Poly::v(), Poly::sigma());
    let zero = Poly::default();
    // R(σ) = I + σ c₁ Ŵ + σ² c₂ Ŵ², Ŵ = hat([u, v, 0]).
    let w = [
        [zero.clone(), zero.clone(), v.clone()],
        [zero.clone(), zero.clone(), u.scale(-1.0)],
        [v.scale(-1.0), u.clone(), zero.clone()],
    ];
    let mut w2 = vec![vec![Poly::default(); 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            for k in 0..3 {
                w2[i][j] = w2[i][j].add(&w[i][k].mul(&w[k][j]));
            }
        }
    }
    let sc1 = s.mul(&Poly::c(1));
    let s2c2 = s.mul(&s).mul(&Poly::c(2));
    let r: Vec<Vec<Poly>> = (0..3)
        .map(|i| {
            (0..3)
                .map(|j| {
                    let mut e = w[i][j].mul(&sc1).add(&w2[i][j].mul(&s2c2));
                    if i == j {
                        e = e.add(&Poly::constant(1.0));
                    }
                    e
                })
                .collect()
        })
        .collect();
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
    /// Tip body Jacobian (6 × 2).
    pub subspace: Vec<Vec<ExprId>>,
    /// ∂S/∂u and ∂S/∂v.
    pub subspace_grad: [Vec<Vec<ExprId>>; 2],
}

/// The series of a segment, computed once per process (they depend on nothing).
pub fn series() -> &'static (InertiaSeries, TipSeries) {
    static SERIES: std::sync::OnceLock<(InertiaSeries, TipSeries)> = std::sync::OnceLock::new();
    SERIES.get_or_init(|| (inertia_series(), tip_series()))
}

/// Emits a segment's closed forms for coordinates `(u, v)` (bare symbols), mass, spine length
/// and disc radius.
pub fn segment(ctx: &mut Context, u: ExprId, v: ExprId, mass: ExprId, height: ExprId, radius: ExprId) -> Segment {
    let (ins, tip) = series();
    let u2 = ctx.powi(u, 2);
    let v2 = ctx.powi(v, 2);
    let s = ctx.add2(u2, v2);
    let sym = SegmentSymbols { u, v, s, h: height, r: radius };
    let sym_mat = |ctx: &mut Context, m: &Vec<Vec<UvSeries>>, which: Option<usize>| -> Vec<Vec<ExprId>> {
        let n = m.len();
        let mut out = vec![vec![ctx.zero(); n]; n];
        for i in 0..n {
            for j in i..n {
                let e = m[i][j].emit(ctx, &sym, which);
                out[i][j] = ctx.mul2(mass, e);
                out[j][i] = out[i][j];
            }
        }
        out
    };
    let inertia = sym_mat(ctx, &ins.value, None);
    let inertia_grad = [sym_mat(ctx, &ins.value, Some(0)), sym_mat(ctx, &ins.value, Some(1))];
    let mat = |ctx: &mut Context, m: &Vec<Vec<UvSeries>>, which: Option<usize>| -> Vec<Vec<ExprId>> {
        m.iter().map(|row| row.iter().map(|p| p.emit(ctx, &sym, which)).collect()).collect()
    };
    let r = mat(ctx, &tip.rotation, None);
    let rotation = [0, 1, 2].map(|i| [0, 1, 2].map(|j| r[i][j]));
    let position = [0, 1, 2].map(|i| tip.position[i].emit(ctx, &sym, None));
    let subspace = mat(ctx, &tip.subspace, None);
    let subspace_grad = [mat(ctx, &tip.subspace, Some(0)), mat(ctx, &tip.subspace, Some(1))];
    Segment { inertia, inertia_grad, rotation, position, subspace, subspace_grad }
}

#[cfg(test)]
mod tests {
    use super::*;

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
