//! Constant-curvature continuum joints (chapter 3 of the dissertation).
//!
//! Coordinates `q = (u, v)`: the non-zero components of the axis–angle vector `[u, v, 0]` of the
//! rotation from the base disc to the top disc, `φ = √(u² + v²)`, spine length `h`, disc radius
//! `r`, mass `m` spread uniformly along the spine (`μ = m/h`). Conventions, as in
//! `shared/refs/continuum_single.json`:
//!
//! * the disc at arc length `l` has rotation `R(l) = exp(hat(σ [u, v, 0]))`, `σ = l/h`, and
//!   position `p(l) = (h/φ²) [v (1 − cos σφ), −u (1 − cos σφ), φ sin σφ]
//!   = [v l σ c₂(σ²φ²), −u l σ c₂(σ²φ²), l c₁(σ²φ²)]` with the Stumpff functions `c_n`;
//! * the disc's angular velocity in its own frame is `ω = J_r(w) ẇ` with the right Jacobian
//!   `J_r(w) = I − c₂(|w|²) hat(w) + c₃(|w|²) hat(w)²`, `w = σ [u, v, 0]`;
//! * kinetic energy of the discs (eq. 3.8): `dT = ½ μ dl (|ṗ|² + r² (ω_x²/4 + ω_y²/4 + ω_z²/2))`,
//!   so `M = ∫₀ʰ μ (J_pᵀ J_p + r² J_ωᵀ diag(¼, ¼, ½) J_ω) dl` (eqs. 3.10–3.12);
//! * `C` from the Christoffel symbols of `M`; gravity from the centre of mass (eq. 3.21)
//!   `CoM = h [v c₃(φ²), −u c₃(φ²), c₂(φ²)]`, `V = −m gravity · CoM`, `g = ∂V/∂q`.
//!
//! Written with the Stumpff functions, the integrand is an entire function of `(u, v, l)`, with
//! no removable singularity anywhere. Two ways of integrating it are offered:
//!
//! * [`DiscIntegration::ClosedForm`]: the Stumpff nodes are rewritten as `sin`/`cos` of
//!   `θ = l φ / h` over powers of `θ`, expanded with product-to-sum, and integrated exactly by the
//!   CAS. The result carries removable singularities (powers of `1/φ` up to 7 in `M`), so it is
//!   guarded: below `φ < threshold` the Taylor series (in a scaling `ε` of `(u, v)`, to
//!   `series_order`) of the integrand — integrated exactly in `l` — is used instead. Defaults
//!   (order 20, threshold 1.5) reach 1e-13 against the quadrature reference of
//!   `shared/refs/continuum_single.json`.
//! * [`DiscIntegration::GaussLegendre`]: `n`-point Gauss–Legendre quadrature of the smooth
//!   integrand (no guard needed).

use ocp_cas::expand::ExpandOptions;
use ocp_cas::{Context, ExprId, Node, SymId};

/// How the disc integrals of continuum joints are evaluated, and so how chains are built.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum DiscIntegration {
    /// The default: each joint's integrals as exact power series in φ² ([`super::segment`]),
    /// exact at φ = 0 and to rounding up to φ = π; chains by the recursions of
    /// [`super::recursive`].
    #[default]
    Series,
    /// Exact integration in trigonometric form, guarded by a Taylor series below `threshold`
    /// (in φ, radians); a single joint only (chains use the energy method with
    /// `MIXED_CHAIN_NODES` discs).
    ClosedForm {
        /// Degree of the Taylor series in (u, v).
        series_order: usize,
        /// φ below which the series is used.
        threshold: f64,
    },
    /// Gauss–Legendre quadrature with this many nodes; chains by the energy method of
    /// [`super::mixed`] (the reference the recursive path is tested against).
    GaussLegendre(usize),
}

impl DiscIntegration {
    /// The trigonometric closed form with its default guard (order 20 below φ = 1.5).
    pub const CLOSED_FORM: DiscIntegration = DiscIntegration::ClosedForm { series_order: 20, threshold: 1.5 };
}

use super::segment::SegmentBody;
use super::MechanicsError;

/// Equations-of-motion terms of one continuum joint in its base frame.
#[derive(Clone, Debug)]
pub struct ContinuumJoint {
    /// Mass matrix M(q), symmetric (the same id above and below the diagonal).
    pub mass_matrix: [[ExprId; 2]; 2],
    /// Coriolis matrix C(q, q̇) in Christoffel form.
    pub coriolis_matrix: [[ExprId; 2]; 2],
    /// C(q, q̇) q̇.
    pub coriolis: [ExprId; 2],
    /// g(q) = ∂V/∂q, the torque that holds the joint against gravity.
    pub gravity: [ExprId; 2],
    /// Centre of mass in the base frame (eq. 3.21).
    pub com: [ExprId; 3],
}

fn sym_of(ctx: &Context, e: ExprId, what: &'static str, index: usize) -> Result<SymId, MechanicsError> {
    ctx.as_sym(e).ok_or(MechanicsError::NotASymbol { what, index })
}

/// Rewrites every `c_n(S)` whose argument is `S = l² K` (K free of `l`) in trig form of
/// `θ = l √K`: `c₀ = cos θ`, `c₁ = sin θ / θ`, `c_{k+2} = (1/k! − c_k)/θ²`.
fn stumpff_to_trig(ctx: &mut Context, e: ExprId, l: SymId) -> ExprId {
    let le = ctx.sym(l);
    ctx.rewrite(&[e], |c, id| {
        let Node::Stumpff(n, s) = c.node(id).clone() else { return None };
        let l_m2 = c.powi(le, -2);
        let k = c.mul2(s, l_m2);
        if c.depends_on(k, l) {
            return None;
        }
        let root = c.sqrt(k);
        let theta = c.mul2(le, root);
        let theta_m2 = c.powi(theta, -2);
        let sin = c.sin(theta);
        let inv = c.recip(theta);
        // (lo, hi) = (c_k, c_{k+1}), starting at k = 0.
        let (mut lo, mut hi) = (c.cos(theta), c.mul2(sin, inv));
        let mut k_fact = 1i64;
        for k in 0..n.saturating_sub(1) {
            let inv_fact = c.rational(1, k_fact);
            let d = c.sub(inv_fact, lo);
            let next = c.mul2(d, theta_m2);
            lo = hi;
            hi = next;
            k_fact = k_fact.saturating_mul(i64::from(k + 1));
        }
        Some(if n == 0 { lo } else { hi })
    })[0]
}

/// Builds M, C, C q̇, g and the centre of mass of a continuum joint with coordinates `q = (u, v)`
/// (bare symbols), velocities `qd` (bare symbols), its body (mass, spine length, disc radius) and
/// a gravity vector in the base frame.
pub fn continuum_joint(
    ctx: &mut Context,
    q: [ExprId; 2],
    qd: [ExprId; 2],
    body: &SegmentBody,
    gravity: [ExprId; 3],
    method: DiscIntegration,
) -> Result<ContinuumJoint, MechanicsError> {
    let SegmentBody { mass, height, radius } = *body;
    let qs = [sym_of(ctx, q[0], "q", 0)?, sym_of(ctx, q[1], "q", 1)?];
    let qds = [sym_of(ctx, qd[0], "qd", 0)?, sym_of(ctx, qd[1], "qd", 1)?];
    let [u, v] = q;
    let l = ctx.symbol("\u{2113}__disc");
    let ls = ctx.as_sym(l).expect("symbol");
    let h_inv = ctx.recip(height);
    let sigma = ctx.mul2(l, h_inv);
    let u2 = ctx.powi(u, 2);
    let v2 = ctx.powi(v, 2);
    let phi2 = ctx.add2(u2, v2);
    let sigma2 = ctx.powi(sigma, 2);
    let s_l = ctx.mul2(sigma2, phi2);
    let (c1, c2, c3) = (ctx.stumpff(1, s_l), ctx.stumpff(2, s_l), ctx.stumpff(3, s_l));
    // Disc position p(l) and body angular velocity ω(l).
    let l_sigma_c2 = ctx.mul(&[l, sigma, c2]);
    let px = ctx.mul2(v, l_sigma_c2);
    let py = {
        let t = ctx.mul2(u, l_sigma_c2);
        ctx.neg(t)
    };
    let pz = ctx.mul2(l, c1);
    let p = [px, py, pz];
    let zero = ctx.zero();
    let w = [ctx.mul2(sigma, u), ctx.mul2(sigma, v), zero];
    let wd = [ctx.mul2(sigma, qd[0]), ctx.mul2(sigma, qd[1]), zero];
    let w_wd = super::spatial::cross(ctx, &w, &wd);
    let w_w_wd = super::spatial::cross(ctx, &w, &w_wd);
    let omega: Vec<ExprId> = (0..3)
        .map(|k| {
            let a = ctx.mul2(c2, w_wd[k]);
            let b = ctx.mul2(c3, w_w_wd[k]);
            let t = ctx.sub(wd[k], a);
            ctx.add2(t, b)
        })
        .collect();
    let jp: Vec<[ExprId; 2]> = p.iter().map(|&pk| [ctx.diff(pk, qs[0]), ctx.diff(pk, qs[1])]).collect();
    let jw: Vec<[ExprId; 2]> = omega.iter().map(|&wk| [ctx.diff(wk, qds[0]), ctx.diff(wk, qds[1])]).collect();
    let mu = ctx.mul2(mass, h_inv);
    let r2 = ctx.powi(radius, 2);
    let weights = [ctx.rational(1, 4), ctx.rational(1, 4), ctx.rational(1, 2)];
    let mut mm = [[zero; 2]; 2];
    // The segment series give all three entries at once.
    let series = (method == DiscIntegration::Series).then(|| super::segment::segment(ctx, u, v, body));
    let opts = ExpandOptions { trig_products: true, max_terms: 1_000_000 };
    let integration = |e: String| MechanicsError::Integration(e);
    for i in 0..2 {
        for j in i..2 {
            let mut terms = Vec::with_capacity(6);
            for k in 0..3 {
                terms.push(ctx.mul2(jp[k][i], jp[k][j]));
                terms.push(ctx.mul(&[r2, weights[k], jw[k][i], jw[k][j]]));
            }
            let s = ctx.add(&terms);
            let integrand = ctx.mul2(mu, s);
            mm[i][j] = match method {
                DiscIntegration::Series => series.as_ref().map_or(zero, |seg| seg.inertia[6 + i][6 + j]),
                DiscIntegration::GaussLegendre(n) => ctx.integrate_gauss_legendre(integrand, ls, zero, height, n),
                DiscIntegration::ClosedForm { series_order, threshold } => {
                    let trig = stumpff_to_trig(ctx, integrand, ls);
                    let expanded = ctx.expand_with(trig, &opts).map_err(|e| integration(e.to_string()))?;
                    let closed =
                        ctx.integrate_definite(expanded, ls, zero, height).map_err(|e| integration(e.to_string()))?;
                    // Series in a scale ε of (u, v): the integrand is entire, so its Taylor
                    // polynomial integrates exactly in l.
                    let eps = ctx.symbol("\u{3b5}__scale");
                    let eps_s = ctx.as_sym(eps).expect("symbol");
                    let ue = ctx.mul2(eps, u);
                    let ve = ctx.mul2(eps, v);
                    let scaled = ctx.substitute_symbols(integrand, &[(qs[0], ue), (qs[1], ve)]);
                    let poly = ctx.taylor(scaled, eps_s, series_order).map_err(|e| integration(e.to_string()))?;
                    let one = ctx.one();
                    let poly = ctx.substitute(poly, eps_s, one);
                    let poly = ctx.expand(poly);
                    let series =
                        ctx.integrate_definite(poly, ls, zero, height).map_err(|e| integration(e.to_string()))?;
                    let t2 = ctx.float(threshold * threshold);
                    let near_straight = ctx.lt(phi2, t2);
                    ctx.select(near_straight, series, closed)
                }
            };
        }
    }
    mm[1][0] = mm[0][1];
    let rows: Vec<Vec<ExprId>> = mm.iter().map(|r| r.to_vec()).collect();
    let c = super::rigid::coriolis_matrix(ctx, &rows, &q, &qd)?;
    let coriolis_matrix = [[c[0][0], c[0][1]], [c[1][0], c[1][1]]];
    let coriolis = [0, 1].map(|i| {
        let a = ctx.mul2(coriolis_matrix[i][0], qd[0]);
        let b = ctx.mul2(coriolis_matrix[i][1], qd[1]);
        ctx.add2(a, b)
    });
    // Centre of mass (eq. 3.21) and gravity torques.
    let c2s = ctx.stumpff(2, phi2);
    let c3s = ctx.stumpff(3, phi2);
    let com_y = {
        let t = ctx.mul(&[height, u, c3s]);
        ctx.neg(t)
    };
    let com = [ctx.mul(&[height, v, c3s]), com_y, ctx.mul2(height, c2s)];
    let g_dot = ctx.dot(&gravity, &com);
    let potential = {
        let t = ctx.mul2(mass, g_dot);
        ctx.neg(t)
    };
    let gravity_torque = [ctx.diff(potential, qs[0]), ctx.diff(potential, qs[1])];
    Ok(ContinuumJoint { mass_matrix: mm, coriolis_matrix, coriolis, gravity: gravity_torque, com })
}
