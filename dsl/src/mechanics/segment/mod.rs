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
//!
//! Where things are: `poly.rs` holds the term algebra [`Poly`] and its reduction to series,
//! `series.rs` the power series, their Horner expressions and the [`StumpffTable`]; this file
//! the disc's geometry, the integrands of 𝕄 and of the tip, and [`segment`], which emits them.

#![allow(clippy::needless_range_loop)] // index notation follows the matrices of the docs

mod poly;
mod series;

pub use poly::{reduce, Poly, Reduce};
pub use series::{SegmentSymbols, StumpffTable, UvSeries, SERIES_PHI_MAX};

use super::spatial::{Mat3, Vec3};
use ocp_cas::{Context, ExprId};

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
