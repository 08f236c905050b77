//! Any chain of continuum joints, rigid links and DH rows by recursions over its links, each
//! continuum joint a body whose inertia and motion subspace depend on its own `(u, v)`
//! ([`super::segment`]): O(n) in the chain for `C q̇` and `g`, O(n²) for the entries of `M`.
//!
//! The chain is cut into links: link `k` has a base frame, the bodies attached to it (rigid
//! inertias, and a continuum segment's discs), and the pose `g_k(q_k)` of its tip (the next
//! link's base) with the tip's body Jacobian `S_k(q_k)` over its own coordinates. Base twists
//! propagate as `V_{k+1} = X_k V_k + S_k q̇_k` (`X_k` the twist transform of `g_k`). The kinetic
//! energy is `Σ_k ½ ξ_kᵀ 𝕄_k ξ_k`, `ξ_k = [V_k; q̇_k]`.
//!
//! * **M** (composite inertias, generalized): with `I^c_{k+1}` the composite inertia of
//!   everything beyond link k's tip (a rigid-body inertia about the tip),
//!   `M_kk = 𝕄_k^{qq} + S_kᵀ I^c_{k+1} S_k`, the wrench columns `F_k = 𝕄_k^{Vq} + X_kᵀ I^c_{k+1}
//!   S_k` carried to the base of every earlier link by `X_iᵀ`, `M_ik = S_iᵀ F` there, and
//!   `I^c_k = 𝕄_k^{VV} + X_kᵀ I^c_{k+1} X_k`.
//! * **M q̈ + C q̇ + g** (Newton–Euler, generalized): forward, `A_{k+1} = X_k A_k + ad(V_{k+1})
//!   S_k q̇_k + Ṡ_k q̇_k + S_k q̈_k` from `A_0 = (−gravity, 0)`; each link's momentum `h = 𝕄_k ξ_k`
//!   gives the wrench on its base `W = ḣ_V + (ω × P, ω × L + v × P)` (Boltzmann–Hamel for the
//!   base twist) and the force on its own coordinates `Q = ḣ_q − ½ ξᵀ (∂𝕄/∂q) ξ` (Lagrange),
//!   with `ḣ = 𝕄 [A; q̈_k] + (Σ_a q̇_a ∂𝕄/∂q_a) ξ`; backward, `τ_k = Q_k + S_kᵀ W_{k+1}` and
//!   `W_k += X_kᵀ W_{k+1}`. Gravity is the base accelerating upwards (it acts on every mass
//!   element alike, so this holds for the bending discs too). `C q̇ + g` is the pass at `q̈ = 0`,
//!   `g` at `q̇ = q̈ = 0`.
//!
//! Exact: the only approximation is the segment's series, exact to rounding for `φ ≤ π`.
//! Checked against the energy method of [`super::mixed`] in `tests/recursive_chains.rs`.

use super::segment::{segment, SegmentBody};
use super::spatial::{ad, add6, momentum_bias, scale6, zero6, Pose, Six, SpatialInertia, Vec3};
use super::MechanicsError;
use crate::ir::{DhConvention, Element, JointKind, Mechanism};
use ocp_cas::{Context, ExprId, KnownDerivatives};

/// Equations-of-motion terms of a chain (the one return type of every chain builder).
#[derive(Clone, Debug)]
pub struct ChainDynamics {
    /// M(q), `dof × dof`, symmetric (the same ids on both sides).
    pub mass_matrix: Vec<Vec<ExprId>>,
    /// C(q, q̇) in Christoffel form.
    pub coriolis_matrix: Vec<Vec<ExprId>>,
    /// C(q, q̇) q̇.
    pub coriolis: Vec<ExprId>,
    /// g(q), the torque that holds the chain.
    pub gravity: Vec<ExprId>,
    /// C(q, q̇) q̇ + g(q), from one pass where the builder has one (what the dynamics use).
    pub bias: Vec<ExprId>,
    /// M(q) q̈ + C(q, q̇) q̇ + g(q) for the builder's accelerations `qdd`, from one pass where the
    /// builder has one (what the Jacobian kernels differentiate: smaller than M q̈ and C q̇ + g
    /// apart).
    pub inverse_dynamics: Vec<ExprId>,
    /// Viscous damping torque D q̇.
    pub damping: Vec<ExprId>,
    /// Spring torque K q.
    pub spring: Vec<ExprId>,
    /// Derivatives of intermediate expressions in closed form (a continuum segment's inertia,
    /// pose and motion subspace in its own coordinates), for the Jacobian kernels; empty where
    /// the chain rule through the DAG is all there is.
    pub known_derivatives: KnownDerivatives,
}

/// `M q̈ + bias`, the inverse dynamics of a builder without a one-pass form.
pub fn composed_inverse_dynamics(
    ctx: &mut Context,
    mass_matrix: &[Vec<ExprId>],
    bias: &[ExprId],
    qdd: &[ExprId],
) -> Vec<ExprId> {
    mass_matrix
        .iter()
        .zip(bias)
        .map(|(row, &b)| {
            let mq = ctx.dot(row, qdd);
            ctx.add2(mq, b)
        })
        .collect()
}

/// A continuum segment's inertia and its derivatives in its own coordinates.
struct Bending {
    /// 𝕄 over `[V; u̇; v̇]` (8 × 8).
    inertia: Vec<Vec<ExprId>>,
    /// ∂𝕄/∂u, ∂𝕄/∂v.
    grad: [Vec<Vec<ExprId>>; 2],
}

struct Link {
    /// Rigid bodies attached at the base frame.
    rigid: SpatialInertia,
    /// The continuum segment whose base is this link's base.
    bending: Option<Bending>,
    /// Tip pose in the base frame.
    pose: Pose,
    /// Own coordinates (indices into q).
    dofs: Vec<usize>,
    /// Tip body Jacobian, one column per own coordinate.
    subspace: Vec<Six>,
    /// `∂S_b/∂q_a` as `[a][b]` (empty when S is constant).
    subspace_grad: Vec<Vec<Six>>,
    /// For a continuum segment, `∂p/∂q_b` in the base frame, one column per own coordinate:
    /// projections onto the coordinates use it (see [`Link::project`]).
    position_jacobian: Option<Vec<Vec3>>,
}

impl Link {
    /// The generalized force of a wrench `W = (f, n)` at the tip (tip coordinates) on own
    /// coordinate `b`: `S_bᵀ W`, for a continuum segment written `J_p,bᵀ (R f) + J_r,bᵀ n`
    /// (`R f` is what [`Pose::wrench_to_parent`] computes anyway, and `J_p` is far smaller than
    /// the linear rows `Rᵀ J_p` of `S`).
    fn project(&self, ctx: &mut Context, b: usize, w: &Six) -> ExprId {
        match &self.position_jacobian {
            None => ctx.dot(&self.subspace[b], w),
            Some(jp) => {
                let f = [w[0], w[1], w[2]];
                let rf = super::spatial::matvec(ctx, &self.pose.r, &f);
                let lin = ctx.dot(&jp[b], &rf);
                let s = &self.subspace[b];
                let ang = ctx.dot(&[s[3], s[4], s[5]], &[w[3], w[4], w[5]]);
                ctx.add2(lin, ang)
            }
        }
    }
}

fn dh_link(ctx: &mut Context, mech: &Mechanism, el: &Element, q: &[ExprId], j: &mut usize) -> Link {
    let Element::Dh { kind, row, .. } = el else { unreachable!("dh_link is called on DH rows") };
    let (mut theta, mut d) = (row.theta, row.d);
    let mut dofs = Vec::new();
    if *kind == JointKind::Revolute {
        theta = ctx.add2(theta, q[*j]);
    } else if *kind == JointKind::Prismatic {
        d = ctx.add2(d, q[*j]);
    }
    if *kind != JointKind::Fixed {
        dofs.push(*j);
        *j += 1;
    }
    let rz = super::spatial::rot_z(ctx, theta);
    let rx = super::spatial::rot_x(ctx, row.alpha);
    let z = ctx.zero();
    let o = ctx.one();
    let (ca, sa) = (rx[1][1], rx[2][1]);
    let pose = match mech.convention {
        DhConvention::Standard => {
            let r = super::spatial::matmul(ctx, &rz, &rx);
            let ax = super::spatial::matvec(ctx, &rz, &[row.a, z, z]);
            Pose { r, p: [ax[0], ax[1], d] }
        }
        DhConvention::Modified => {
            let r = super::spatial::matmul(ctx, &rx, &rz);
            let dz = super::spatial::matvec(ctx, &rx, &[z, z, d]);
            Pose { r, p: [ctx.add2(row.a, dz[0]), dz[1], dz[2]] }
        }
    };
    let subspace = match (kind, mech.convention) {
        (JointKind::Fixed, _) => Vec::new(),
        // Rotation about the base z through the base origin, in tip coordinates.
        (JointKind::Revolute, DhConvention::Standard) => {
            let a_ca = ctx.mul2(row.a, ca);
            let a_sa = ctx.mul2(row.a, sa);
            vec![[z, a_ca, ctx.neg(a_sa), z, sa, ca]]
        }
        (JointKind::Prismatic, DhConvention::Standard) => vec![[z, sa, ca, z, z, z]],
        (JointKind::Revolute, DhConvention::Modified) => vec![[z, z, z, z, z, o]],
        (JointKind::Prismatic, DhConvention::Modified) => vec![[z, z, o, z, z, z]],
    };
    Link {
        rigid: SpatialInertia::zero(ctx),
        bending: None,
        pose,
        dofs,
        subspace,
        subspace_grad: Vec::new(),
        position_jacobian: None,
    }
}

/// The chain's links, and the known derivatives of their segments' closed forms.
fn links(ctx: &mut Context, mech: &Mechanism, q: &[ExprId]) -> Result<(Vec<Link>, KnownDerivatives), MechanicsError> {
    let mut out: Vec<Link> = Vec::new();
    let mut known = KnownDerivatives::default();
    let mut pending = SpatialInertia::zero(ctx);
    let mut j = 0usize;
    for el in &mech.elements {
        match el {
            Element::Dh { body, .. } => {
                let mut link = dh_link(ctx, mech, el, q, &mut j);
                link.rigid = pending;
                out.push(link);
                pending = SpatialInertia::from_body(ctx, body.mass, &body.com, &body.inertia);
            }
            Element::Rigid { length, body, .. } => {
                let b = SpatialInertia::from_body(ctx, body.mass, &body.com, &body.inertia);
                let rigid = pending.add(ctx, &b);
                let z = ctx.zero();
                let pose = Pose::translation(ctx, [z, z, *length]);
                out.push(Link {
                    rigid,
                    bending: None,
                    pose,
                    dofs: Vec::new(),
                    subspace: Vec::new(),
                    subspace_grad: Vec::new(),
                    position_jacobian: None,
                });
                pending = SpatialInertia::zero(ctx);
            }
            Element::Continuum { height, radius, mass, .. } => {
                let (u, v) = (q[j], q[j + 1]);
                let seg = segment(ctx, u, v, &SegmentBody { mass: *mass, height: *height, radius: *radius });
                let (Some(su), Some(sv)) = (ctx.as_sym(u), ctx.as_sym(v)) else {
                    return Err(MechanicsError::Integration(
                        "a continuum joint's coordinates must be bare symbols".into(),
                    ));
                };
                for &(e, [du, dv]) in &seg.derivatives {
                    known.insert((e, su), du);
                    known.insert((e, sv), dv);
                }
                let col = |m: &Vec<Vec<ExprId>>, b: usize| -> Six { [0, 1, 2, 3, 4, 5].map(|i| m[i][b]) };
                let subspace = vec![col(&seg.subspace, 0), col(&seg.subspace, 1)];
                let subspace_grad =
                    (0..2).map(|a| vec![col(&seg.subspace_grad[a], 0), col(&seg.subspace_grad[a], 1)]).collect();
                out.push(Link {
                    rigid: pending,
                    bending: Some(Bending { inertia: seg.inertia, grad: seg.inertia_grad }),
                    pose: Pose { r: seg.rotation, p: seg.position },
                    dofs: vec![j, j + 1],
                    subspace,
                    subspace_grad,
                    position_jacobian: Some((0..2).map(|b| [0, 1, 2].map(|i| seg.position_jacobian[i][b])).collect()),
                });
                pending = SpatialInertia::zero(ctx);
                j += 2;
            }
        }
    }
    // Bodies attached to the last tip.
    let pose = Pose::identity(ctx);
    out.push(Link {
        rigid: pending,
        bending: None,
        pose,
        dofs: Vec::new(),
        subspace: Vec::new(),
        subspace_grad: Vec::new(),
        position_jacobian: None,
    });
    Ok((out, known))
}

/// The rigid-body part (the base-twist block) of a segment's 𝕄.
fn base_block(m: &[Vec<ExprId>]) -> SpatialInertia {
    // 𝕄_vω = −hat(c): c = (𝕄[1][5], 𝕄[2][3], 𝕄[0][4]).
    SpatialInertia {
        mass: m[0][0],
        moment: [m[1][5], m[2][3], m[0][4]],
        rot: [0, 1, 2].map(|i| [0, 1, 2].map(|j| m[3 + i][3 + j])),
    }
}

/// `m x` for a square matrix of expressions.
fn mat_vec(ctx: &mut Context, m: &[Vec<ExprId>], x: &[ExprId]) -> Vec<ExprId> {
    m.iter()
        .map(|row| {
            let t: Vec<ExprId> = row.iter().zip(x).map(|(&a, &b)| ctx.mul2(a, b)).collect();
            ctx.add(&t)
        })
        .collect()
}

fn mass_matrix(ctx: &mut Context, links: &[Link], n: usize) -> Result<Vec<Vec<ExprId>>, super::BudgetExceeded> {
    let start = ctx.size();
    let z = ctx.zero();
    let mut m = vec![vec![z; n]; n];
    let mut composite = SpatialInertia::zero(ctx);
    // Wrench columns of the dofs beyond the current tip, at the current tip.
    let mut columns: Vec<(usize, Six)> = Vec::new();
    for (done, link) in links.iter().rev().enumerate() {
        super::check_budget(ctx, "the mass matrix (composite inertias)", (done, links.len(), "links"), start)?;
        let forces: Vec<Six> = link.subspace.iter().map(|s| composite.apply(ctx, s)).collect();
        for (a, &ja) in link.dofs.iter().enumerate() {
            for (b, &jb) in link.dofs.iter().enumerate().skip(a) {
                let mut e = link.project(ctx, a, &forces[b]);
                if let Some(bend) = &link.bending {
                    e = ctx.add2(e, bend.inertia[6 + a][6 + b]);
                }
                m[ja][jb] = e;
                m[jb][ja] = e;
            }
            for (jc, f) in &columns {
                let e = link.project(ctx, a, f);
                m[ja][*jc] = e;
                m[*jc][ja] = e;
            }
        }
        for (_, f) in columns.iter_mut() {
            *f = link.pose.wrench_to_parent(ctx, f);
        }
        for (b, &jb) in link.dofs.iter().enumerate() {
            let mut f = link.pose.wrench_to_parent(ctx, &forces[b]);
            if let Some(bend) = &link.bending {
                let own: Six = [0, 1, 2, 3, 4, 5].map(|i| bend.inertia[i][6 + b]);
                f = add6(ctx, &f, &own);
            }
            columns.push((jb, f));
        }
        composite = composite.to_parent(ctx, &link.pose);
        composite = composite.add(ctx, &link.rigid);
        if let Some(bend) = &link.bending {
            let b = base_block(&bend.inertia);
            composite = composite.add(ctx, &b);
        }
    }
    super::check_budget(ctx, "the mass matrix (composite inertias)", (links.len(), links.len(), "links"), start)?;
    Ok(m)
}

/// τ of the Newton–Euler recursion: `M q̈ + C q̇ + g` with `qdd` and `gravity` given, `C q̇ + g`
/// without `qdd`, `C q̇` with zero gravity, `g` with `qd` zero.
fn newton_euler(
    ctx: &mut Context,
    links: &[Link],
    qd: &[ExprId],
    qdd: Option<&[ExprId]>,
    gravity: &Vec3,
    n: usize,
) -> Vec<ExprId> {
    let z = ctx.zero();
    let half = ctx.rational(1, 2);
    let mut twist = zero6(ctx);
    let mut acc: Six = [ctx.neg(gravity[0]), ctx.neg(gravity[1]), ctx.neg(gravity[2]), z, z, z];
    let mut own_wrench: Vec<Six> = Vec::with_capacity(links.len());
    let mut tau = vec![z; n];
    for link in links {
        let qd_own: Vec<ExprId> = link.dofs.iter().map(|&j| qd[j]).collect();
        let qdd_own: Vec<ExprId> = link.dofs.iter().map(|&j| qdd.map_or(z, |a| a[j])).collect();
        // The rigid bodies at the base.
        let h = link.rigid.apply(ctx, &twist);
        let ia = link.rigid.apply(ctx, &acc);
        let hb = momentum_bias(ctx, &twist, &h);
        let mut w = add6(ctx, &ia, &hb);
        if let Some(bend) = &link.bending {
            let xi: Vec<ExprId> = twist.iter().chain(&qd_own).copied().collect();
            let xi_dot: Vec<ExprId> = acc.iter().chain(&qdd_own).copied().collect();
            let h = mat_vec(ctx, &bend.inertia, &xi);
            let mut h_dot = mat_vec(ctx, &bend.inertia, &xi_dot);
            let g: Vec<Vec<ExprId>> = bend.grad.iter().map(|dm| mat_vec(ctx, dm, &xi)).collect();
            for (a, ga) in g.iter().enumerate() {
                for (hd, &x) in h_dot.iter_mut().zip(ga) {
                    let t = ctx.mul2(qd_own[a], x);
                    *hd = ctx.add2(*hd, t);
                }
            }
            let hv: Six = [h[0], h[1], h[2], h[3], h[4], h[5]];
            let hb = momentum_bias(ctx, &twist, &hv);
            let hd: Six = [h_dot[0], h_dot[1], h_dot[2], h_dot[3], h_dot[4], h_dot[5]];
            let ws = add6(ctx, &hd, &hb);
            w = add6(ctx, &w, &ws);
            for (b, &jb) in link.dofs.iter().enumerate() {
                let quad = ctx.dot(&xi, &g[b]);
                let hq = ctx.mul2(half, quad);
                tau[jb] = ctx.sub(h_dot[6 + b], hq);
            }
        }
        own_wrench.push(w);
        // The tip's twist and acceleration.
        let mut s_qd = zero6(ctx);
        for (s, &x) in link.subspace.iter().zip(&qd_own) {
            let t = scale6(ctx, x, s);
            s_qd = add6(ctx, &s_qd, &t);
        }
        let moved = link.pose.twist_to_child(ctx, &twist);
        let next_twist = add6(ctx, &moved, &s_qd);
        let moved_acc = link.pose.twist_to_child(ctx, &acc);
        let coriolis = ad(ctx, &next_twist, &s_qd);
        let mut next_acc = add6(ctx, &moved_acc, &coriolis);
        for (s, &x) in link.subspace.iter().zip(&qdd_own) {
            let t = scale6(ctx, x, s);
            next_acc = add6(ctx, &next_acc, &t);
        }
        for (a, row) in link.subspace_grad.iter().enumerate() {
            for (b, ds) in row.iter().enumerate() {
                let w = ctx.mul2(qd_own[a], qd_own[b]);
                let t = scale6(ctx, w, ds);
                next_acc = add6(ctx, &next_acc, &t);
            }
        }
        twist = next_twist;
        acc = next_acc;
    }
    let mut beyond = zero6(ctx);
    for (link, w) in links.iter().zip(own_wrench).rev() {
        for (b, &j) in link.dofs.iter().enumerate() {
            let t = link.project(ctx, b, &beyond);
            tau[j] = ctx.add2(tau[j], t);
        }
        let moved = link.pose.wrench_to_parent(ctx, &beyond);
        beyond = add6(ctx, &w, &moved);
    }
    tau
}

/// Builds M, C, C q̇, g and the inverse dynamics at accelerations `qdd` of any chain by the
/// recursions of this module. `q` and `qd` must be bare symbols (C's Christoffel form
/// differentiates with respect to them).
pub fn recursive_chain_dynamics(
    ctx: &mut Context,
    mech: &Mechanism,
    q: &[ExprId],
    qd: &[ExprId],
    qdd: &[ExprId],
) -> Result<ChainDynamics, MechanicsError> {
    let n = mech.dof;
    for (what, v) in [("q", q), ("qd", qd), ("qdd", qdd)] {
        if v.len() != n {
            return Err(MechanicsError::Dimension { what, expected: n, got: v.len() });
        }
    }
    let (links, known_derivatives) = links(ctx, mech, q)?;
    let mass_matrix = mass_matrix(ctx, &links, n)?;
    let z = ctx.zero();
    let no_gravity = [z; 3];
    let start = ctx.size();
    let stage = "C q̇, g and the inverse dynamics (Newton–Euler)";
    let coriolis = newton_euler(ctx, &links, qd, None, &no_gravity, n);
    super::check_budget(ctx, stage, (1, 4, "passes"), start)?;
    let at_rest = vec![z; n];
    let gravity = newton_euler(ctx, &links, &at_rest, None, &mech.gravity, n);
    super::check_budget(ctx, stage, (2, 4, "passes"), start)?;
    let both = newton_euler(ctx, &links, qd, None, &mech.gravity, n);
    super::check_budget(ctx, stage, (3, 4, "passes"), start)?;
    let inverse_dynamics = newton_euler(ctx, &links, qd, Some(qdd), &mech.gravity, n);
    super::check_budget(ctx, stage, (4, 4, "passes"), start)?;
    let mut damping = vec![z; n];
    let mut spring = vec![z; n];
    let mut j = 0usize;
    for el in &mech.elements {
        match el {
            Element::Dh { kind, damping: b, spring: s, .. } if *kind != JointKind::Fixed => {
                damping[j] = ctx.mul2(*b, qd[j]);
                spring[j] = ctx.mul2(*s, q[j]);
                j += 1;
            }
            Element::Continuum { spring: ks, damping: kd, .. } => {
                for a in 0..2 {
                    damping[j + a] = ctx.mul2(*kd, qd[j + a]);
                    spring[j + a] = ctx.mul2(*ks, q[j + a]);
                }
                j += 2;
            }
            _ => {}
        }
    }
    let coriolis_matrix = super::rigid::coriolis_matrix(ctx, &mass_matrix, q, qd)?;
    Ok(ChainDynamics {
        mass_matrix,
        coriolis_matrix,
        coriolis,
        gravity,
        bias: both,
        inverse_dynamics,
        damping,
        spring,
        known_derivatives,
    })
}
