//! Chains that mix continuum joints, rigid links and DH joints, by the energy method: every body's
//! pose is composed along the chain, its velocity Jacobians are taken symbolically, and
//! `M = Σ_bodies (m J_vᵀ J_v + J_ωᵀ I J_ω)`; the discs of each continuum joint are integrated by
//! Gauss–Legendre quadrature along the spine (the integrand is smooth, written with the Stumpff
//! functions, so no guard is needed). `C q̇` is the sum of the bodies' velocity-product forces
//! (Kane's form), `C` itself follows from the Christoffel symbols of `M`, and `g` from the
//! potential energy of the centres of mass.
//!
//! Frames (see LANGUAGE.md, "Frame conventions"): each element's base frame is the previous
//! element's tip frame. A continuum joint's tip is its top disc, `R = exp(hat([u, v, 0]))`,
//! `p = h [v c₂(φ²), −u c₂(φ²), c₁(φ²)]`; a rigid link's tip is `length` along its local z; a DH
//! row's tip is its link frame {i}.
//!
//! This is the quadrature-based reference path (a joint's `quadrature = n` selects it): chains with
//! continuum joints are built by default by the recursions of [`super::recursive`] over the
//! closed-form segments, and pure DH chains by those of [`super::rigid`].

use super::MechanicsError;
use crate::ir::{DhConvention, Element, JointKind, Mechanism};
use ocp_cas::quadrature::gauss_legendre;
use ocp_cas::{Context, ExprId, SymId};

use super::spatial::{self, Mat3, Vec3};

/// The energy method's result has the one chain return type.
pub use super::recursive::ChainDynamics as MixedDynamics;

struct K<'c> {
    c: &'c mut Context,
}

impl K<'_> {
    fn eye(&mut self) -> Mat3 {
        spatial::eye(self.c)
    }
    fn matmul(&mut self, a: &Mat3, b: &Mat3) -> Mat3 {
        spatial::matmul(self.c, a, b)
    }
    fn matvec(&mut self, a: &Mat3, v: &Vec3) -> Vec3 {
        spatial::matvec(self.c, a, v)
    }
    fn add3(&mut self, a: &Vec3, b: &Vec3) -> Vec3 {
        spatial::add3(self.c, a, b)
    }
    /// `exp(hat([u, v, 0]) σ)` by Rodrigues with Stumpff coefficients (smooth at 0).
    fn rot_uv(&mut self, u: ExprId, v: ExprId) -> Mat3 {
        let z = self.c.zero();
        let u2 = self.c.powi(u, 2);
        let v2 = self.c.powi(v, 2);
        let s = self.c.add2(u2, v2);
        let c1 = self.c.stumpff(1, s);
        let c2 = self.c.stumpff(2, s);
        let nu = self.c.neg(u);
        let nv = self.c.neg(v);
        let w = [[z, z, v], [z, z, nu], [nv, u, z]];
        let w2 = self.matmul(&w, &w);
        let mut r = self.eye();
        for i in 0..3 {
            for j in 0..3 {
                let a = self.c.mul2(c1, w[i][j]);
                let b = self.c.mul2(c2, w2[i][j]);
                r[i][j] = self.c.add(&[r[i][j], a, b]);
            }
        }
        r
    }
    fn rot_z(&mut self, t: ExprId) -> Mat3 {
        spatial::rot_z(self.c, t)
    }
    fn rot_x(&mut self, t: ExprId) -> Mat3 {
        spatial::rot_x(self.c, t)
    }
}

/// A body: world rotation, world position of its frame, centre of mass (local), inertia about
/// the centre of mass (local, row-major), mass (or mass density × weight for a disc).
struct BodyPose {
    r: Mat3,
    p: Vec3,
    com: Vec3,
    inertia: [ExprId; 9],
    mass: ExprId,
}

/// Builds M, C, g of any chain by composing poses (quadrature with `nodes` points per continuum
/// joint), and `M q̈ + C q̇ + g` at accelerations `qdd`. `q` and `qd` must be bare symbols.
pub fn mixed_chain_dynamics(
    ctx: &mut Context,
    mech: &Mechanism,
    q: &[ExprId],
    qd: &[ExprId],
    qdd: &[ExprId],
    nodes: usize,
) -> Result<MixedDynamics, MechanicsError> {
    let n = mech.dof;
    for (what, v) in [("q", q), ("qd", qd), ("qdd", qdd)] {
        if v.len() != n {
            return Err(MechanicsError::Dimension { what, expected: n, got: v.len() });
        }
    }
    let qs: Vec<SymId> = q
        .iter()
        .enumerate()
        .map(|(i, &e)| ctx.as_sym(e).ok_or(MechanicsError::NotASymbol { what: "q", index: i }))
        .collect::<Result<_, _>>()?;
    let (gl_t, gl_w) = gauss_legendre(nodes.max(1));
    let mut k = K { c: ctx };
    let mut r = k.eye();
    let z = k.c.zero();
    let mut p = [z; 3];
    let mut bodies: Vec<BodyPose> = Vec::new();
    let mut damping = vec![z; n];
    let mut spring = vec![z; n];
    let mut j = 0usize;
    for el in &mech.elements {
        match el {
            Element::Dh { kind, row, body, damping: b, spring: s, .. } => {
                let (mut theta, mut d) = (row.theta, row.d);
                if *kind == JointKind::Revolute {
                    theta = k.c.add2(theta, q[j]);
                } else if *kind == JointKind::Prismatic {
                    d = k.c.add2(d, q[j]);
                }
                if *kind != JointKind::Fixed {
                    damping[j] = k.c.mul2(*b, qd[j]);
                    spring[j] = k.c.mul2(*s, q[j]);
                    j += 1;
                }
                let rz = k.rot_z(theta);
                let rx = k.rot_x(row.alpha);
                match mech.convention {
                    DhConvention::Standard => {
                        // Rz(θ) Tz(d) Tx(a) Rx(α)
                        let rrz = k.matmul(&r, &rz);
                        let off_z = [z, z, d];
                        let t1 = k.matvec(&r, &off_z);
                        let xa = [row.a, z, z];
                        let t2 = k.matvec(&rrz, &xa);
                        p = k.add3(&p, &t1);
                        p = k.add3(&p, &t2);
                        r = k.matmul(&rrz, &rx);
                    }
                    DhConvention::Modified => {
                        // Rx(α) Tx(a) Rz(θ) Tz(d)
                        let rrx = k.matmul(&r, &rx);
                        let xa = [row.a, z, z];
                        let t1 = k.matvec(&r, &xa);
                        p = k.add3(&p, &t1);
                        let rr = k.matmul(&rrx, &rz);
                        let zd = [z, z, d];
                        let t2 = k.matvec(&rr, &zd);
                        p = k.add3(&p, &t2);
                        r = rr;
                    }
                }
                bodies.push(BodyPose { r, p, com: body.com, inertia: body.inertia, mass: body.mass });
            }
            Element::Rigid { length, body, .. } => {
                bodies.push(BodyPose { r, p, com: body.com, inertia: body.inertia, mass: body.mass });
                let zl = [z, z, *length];
                let t = k.matvec(&r, &zl);
                p = k.add3(&p, &t);
            }
            Element::Continuum { height, radius, mass, spring: ks, damping: kd, quadrature, .. } => {
                let (u, v) = (q[j], q[j + 1]);
                for a in 0..2 {
                    damping[j + a] = k.c.mul2(*kd, qd[j + a]);
                    spring[j + a] = k.c.mul2(*ks, q[j + a]);
                }
                j += 2;
                let r2 = k.c.powi(*radius, 2);
                let quarter = k.c.rational(1, 4);
                let half = k.c.rational(1, 2);
                let ixy = k.c.mul2(quarter, r2);
                let izz = k.c.mul2(half, r2);
                let disc_inertia = [ixy, z, z, z, ixy, z, z, z, izz];
                // Discs at Gauss–Legendre nodes σ ∈ (0, 1) (σ = l/h), weight w/2 of the mass; a
                // joint's own `quadrature` setting overrides the chain-wide node count.
                let own;
                let (gl_t, gl_w) = match quadrature {
                    Some(m) if *m != gl_t.len() => {
                        own = gauss_legendre(*m);
                        (&own.0, &own.1)
                    }
                    _ => (&gl_t, &gl_w),
                };
                for (&t, &w) in gl_t.iter().zip(gl_w) {
                    let sigma = k.c.float(0.5 * (t + 1.0));
                    let su = k.c.mul2(sigma, u);
                    let sv = k.c.mul2(sigma, v);
                    let (rl, pl) = continuum_pose(&mut k, su, sv, *height, sigma);
                    let rw = k.matmul(&r, &rl);
                    let pw0 = k.matvec(&r, &pl);
                    let pw = k.add3(&p, &pw0);
                    let wm = k.c.float(0.5 * w);
                    let m_disc = k.c.mul2(wm, *mass);
                    let inertia = disc_inertia.map(|x| k.c.mul2(m_disc, x));
                    bodies.push(BodyPose { r: rw, p: pw, com: [z; 3], inertia, mass: m_disc });
                }
                let one = k.c.one();
                let (rt, pt) = continuum_pose(&mut k, u, v, *height, one);
                let pw0 = k.matvec(&r, &pt);
                p = k.add3(&p, &pw0);
                r = k.matmul(&r, &rt);
            }
        }
    }
    let ctx = k.c;
    // M from the bodies' Jacobians.
    let mut m = vec![vec![z; n]; n];
    let mut bias_terms: Vec<Vec<ExprId>> = vec![Vec::new(); n];
    let mut potential_terms = Vec::new();
    let start = ctx.size();
    for (done, b) in bodies.iter().enumerate() {
        super::check_budget(ctx, "the bodies' energy (energy method)", (done, bodies.len(), "bodies"), start)?;
        let mut kk = K { c: ctx };
        let rc = kk.matvec(&b.r, &b.com);
        let x = kk.add3(&b.p, &rc);
        let ctx = kk.c;
        // J_v: ∂x/∂q_j; J_ω (body frame): vee(Rᵀ ∂R/∂q_j).
        let rflat: Vec<ExprId> = b.r.iter().flatten().copied().collect();
        let mut jv = Vec::with_capacity(n);
        let mut jw = Vec::with_capacity(n);
        for &s in &qs {
            jv.push([ctx.diff(x[0], s), ctx.diff(x[1], s), ctx.diff(x[2], s)]);
            let dr: Vec<ExprId> = ctx.diff_many(&rflat, s);
            // (Rᵀ dR)_{ab} = Σ_k R_{ka} dR_{kb}; vee = [(.)_{21}, (.)_{02}, (.)_{10}].
            let entry = |c: &mut Context, a: usize, bb: usize| {
                let t: Vec<ExprId> = (0..3).map(|kk| c.mul2(rflat[kk * 3 + a], dr[kk * 3 + bb])).collect();
                c.add(&t)
            };
            jw.push([entry(ctx, 2, 1), entry(ctx, 0, 2), entry(ctx, 1, 0)]);
        }
        for a in 0..n {
            for bb in a..n {
                let lin = ctx.dot(&jv[a], &jv[bb]);
                let mut terms = vec![ctx.mul2(b.mass, lin)];
                for i in 0..3 {
                    for jj in 0..3 {
                        let iij = b.inertia[i * 3 + jj];
                        if ctx.is_zero(iij) {
                            continue;
                        }
                        terms.push(ctx.mul(&[jw[a][i], iij, jw[bb][jj]]));
                    }
                }
                let t = ctx.add(&terms);
                m[a][bb] = ctx.add2(m[a][bb], t);
            }
        }
        // Velocity-product forces of this body (Kane / projected Newton–Euler): with v = J_v q̇
        // and ω = J_ω q̇ (body frame), the body's share of C q̇ is
        // J_vᵀ m (J̇_v q̇) + J_ωᵀ (I (J̇_ω q̇) + ω × I ω), where J̇ q̇ = Σ_k ∂(J q̇)/∂q_k q̇_k.
        let vel: Vec<ExprId> = (0..3)
            .map(|i| {
                let col: Vec<ExprId> = jv.iter().map(|c| c[i]).collect();
                ctx.dot(&col, qd)
            })
            .collect();
        let omega: Vec<ExprId> = (0..3)
            .map(|i| {
                let col: Vec<ExprId> = jw.iter().map(|c| c[i]).collect();
                ctx.dot(&col, qd)
            })
            .collect();
        let rate = |ctx: &mut Context, e: ExprId| {
            let d: Vec<ExprId> = qs.iter().map(|&s| ctx.diff(e, s)).collect();
            ctx.dot(&d, qd)
        };
        let acc: Vec<ExprId> = vel.iter().map(|&e| rate(ctx, e)).collect();
        let alpha: Vec<ExprId> = omega.iter().map(|&e| rate(ctx, e)).collect();
        let inertia_times = |ctx: &mut Context, w: &[ExprId]| -> Vec<ExprId> {
            (0..3).map(|i| ctx.dot(&b.inertia[i * 3..i * 3 + 3], w)).collect()
        };
        let iw = inertia_times(ctx, &omega);
        let ia = inertia_times(ctx, &alpha);
        let cross = spatial::cross(ctx, &[omega[0], omega[1], omega[2]], &[iw[0], iw[1], iw[2]]);
        let force: Vec<ExprId> = acc.iter().map(|&a| ctx.mul2(b.mass, a)).collect();
        let torque: Vec<ExprId> = (0..3).map(|i| ctx.add2(ia[i], cross[i])).collect();
        for (a, terms) in bias_terms.iter_mut().enumerate() {
            terms.push(ctx.dot(&jv[a], &force));
            terms.push(ctx.dot(&jw[a], &torque));
        }
        let gx = ctx.dot(&mech.gravity, &x);
        let t = ctx.mul2(b.mass, gx);
        potential_terms.push(ctx.neg(t));
    }
    // Mirror the upper triangle (the same expression ids on both sides).
    for a in 1..n {
        let (upper, lower) = m.split_at_mut(a);
        for (bb, row) in upper.iter().enumerate() {
            lower[0][bb] = row[a];
        }
    }
    let potential = ctx.add(&potential_terms);
    let gravity: Vec<ExprId> = qs.iter().map(|&s| ctx.diff(potential, s)).collect();
    // C in Christoffel form (for the regressor's C q̇_ref); C q̇ itself from the velocity-product
    // forces above (on the orange arm 83k instructions instead of 131k for the Christoffel sums).
    let coriolis_matrix = super::rigid::coriolis_matrix(ctx, &m, q, qd)?;
    let coriolis: Vec<ExprId> = bias_terms.iter().map(|t| ctx.add(t)).collect();
    let bias: Vec<ExprId> = coriolis.iter().zip(&gravity).map(|(&c, &g)| ctx.add2(c, g)).collect();
    let inverse_dynamics = super::recursive::composed_inverse_dynamics(ctx, &m, &bias, qdd);
    Ok(MixedDynamics {
        mass_matrix: m,
        coriolis_matrix,
        coriolis,
        gravity,
        bias,
        inverse_dynamics,
        damping,
        spring,
        known_derivatives: ocp_cas::KnownDerivatives::default(),
    })
}

/// Rotation and position of the disc at `σ = l/h` of a continuum joint whose scaled coordinates
/// are `(su, sv) = σ (u, v)`: `R = exp(hat([su, sv, 0]))`, `p = h σ [sv c₂, −su c₂, c₁]`.
fn continuum_pose(k: &mut K, su: ExprId, sv: ExprId, h: ExprId, sigma: ExprId) -> (Mat3, Vec3) {
    let r = k.rot_uv(su, sv);
    let u2 = k.c.powi(su, 2);
    let v2 = k.c.powi(sv, 2);
    let s = k.c.add2(u2, v2);
    let c1 = k.c.stumpff(1, s);
    let c2 = k.c.stumpff(2, s);
    let hs = k.c.mul2(h, sigma);
    let px = k.c.mul(&[hs, sv, c2]);
    let py = {
        let t = k.c.mul(&[hs, su, c2]);
        k.c.neg(t)
    };
    let pz = k.c.mul2(hs, c1);
    (r, [px, py, pz])
}
