//! Rigid chains of DH joints: M(q), C(q, q̇) q̇, g(q), b q̇, k q as CAS expressions.
//!
//! # Conventions
//!
//! * Element `i` (base to tip, fixed elements included) has a link frame {i}; {0} is the base.
//!   The element's transform gives frame {i} in frame {i−1}:
//!   standard DH `T = Rz(θ + q) Tz(d) Tx(a) Rx(α)` (frame {i} at the distal end of the link, the
//!   joint axis is z of {i−1}); modified DH (Craig) `T = Rx(α) Tx(a) Rz(θ + q) Tz(d)` (the joint
//!   axis is z of {i}). A prismatic joint adds q to d instead of θ; a fixed element adds nothing.
//! * Each body's `com` and `inertia` (about the centre of mass) are in its link frame {i}.
//! * `gravity` is the gravitational acceleration in the base frame; [`RigidDynamics::gravity`] is
//!   the torque that holds the robot still (g = ∂V/∂q with V = −Σ m_i gravity · c_i), so
//!   `M q̈ + C q̇ + g + b q̇ + k q = τ`.
//! * The sine and cosine of constant angles (θ offsets, α twists) within 1e-12 of a multiple of
//!   π/2 are exact 0 and ±1, so `cos(π/2) = 6e-17` never reaches the equations.
//!
//! # Algorithms
//!
//! Spatial vectors in body coordinates (Featherstone's notation; a motion vector is (ω, v), a
//! force vector (n, f), both about the body frame's origin). The motion subspace `S_i` of each
//! joint is constant in its body frame for both DH conventions, so the velocity-product term is
//! `v_i × S_i q̇_i`.
//!
//! * `C q̇` and `g`: recursive Newton–Euler (outward velocities and accelerations, inward forces),
//!   once with q̈ = 0 and no gravity, once with q̇ = q̈ = 0 and the base accelerating by −gravity.
//! * `M`: composite rigid bodies (composite inertias inward, then `M_ij = S_jᵀ Xᵀ… I^c_i S_i`).
//! * The Coriolis matrix in Christoffel form ([`coriolis_matrix`]) from ∂M/∂q by
//!   symbolic differentiation.
//!
//! Every step is a constant number of scalar operations per element, and the CAS shares every
//! repeated sub-expression, so the DAG of `C q̇` and `g` grows linearly with the number of
//! elements and that of M with its n² entries. The CAS flattens nested sums, so a force carried
//! inward becomes one flat sum per joint; each body's force is built just before it joins that sum
//! (in the inward pass), so the sums only grow at their end and the Tape's left-to-right lowering
//! shares their partial sums: the Tape, too, grows linearly (about 37 operations per link for g
//! and 90 for C q̇ on a planar chain).

use super::MechanicsError;
use crate::ir::{DhConvention, Element, JointKind, Mechanism};
use ocp_cas::{Context, ExprId, SymId};

type V3 = [ExprId; 3];
/// Row-major 3×3.
type M3 = [ExprId; 9];

/// A frame in base coordinates: `x_base = rotation · x_frame + origin`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Frame {
    /// Rotation from the frame to the base, row-major 3×3.
    pub rotation: [ExprId; 9],
    /// The frame's origin in base coordinates.
    pub origin: [ExprId; 3],
}

/// The equations of motion `M(q) q̈ + C(q, q̇) q̇ + g(q) + b q̇ + k q = τ` of a rigid chain.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RigidDynamics {
    /// Number of joint coordinates n.
    pub dof: usize,
    /// M(q), n × n, symmetric (`mass_matrix[i][j]` and `[j][i]` are the same expression).
    pub mass_matrix: Vec<Vec<ExprId>>,
    /// C(q, q̇) q̇: Coriolis and centrifugal torques (no gravity, no damping).
    pub coriolis: Vec<ExprId>,
    /// g(q): the torque that holds the robot still against gravity.
    pub gravity: Vec<ExprId>,
    /// C(q, q̇) q̇ + g(q).
    pub bias: Vec<ExprId>,
    /// b q̇: each joint's viscous damping times its velocity (the friction torque is −b q̇).
    pub damping: Vec<ExprId>,
    /// k q: each joint's spring stiffness times its coordinate (springs pull towards q = 0).
    pub spring: Vec<ExprId>,
    /// M q̈ + C q̇ + g (recursive Newton–Euler with the given q̈), when q̈ was given; without the
    /// damping and spring terms.
    pub inverse_dynamics: Option<Vec<ExprId>>,
}

impl RigidDynamics {
    /// M row-major as one vector of n² expressions.
    pub fn mass_matrix_flat(&self) -> Vec<ExprId> {
        self.mass_matrix.iter().flatten().copied().collect()
    }
}

/// The equations of motion of a chain of DH joints (see the [module docs](self) for the
/// conventions), with joint coordinates `q`, velocities `qd` and, optionally, accelerations `qdd`
/// (for [`RigidDynamics::inverse_dynamics`]). `q`, `qd`, `qdd` may be any expressions (usually
/// the model's state symbols) and must have `mech.dof` elements.
///
/// Errors: [`MechanicsError::Unsupported`] for continuum joints and rigid links,
/// [`MechanicsError::Dimension`] for slices of the wrong length.
pub fn rigid_dynamics(
    ctx: &mut Context,
    mech: &Mechanism,
    q: &[ExprId],
    qd: &[ExprId],
    qdd: Option<&[ExprId]>,
) -> Result<RigidDynamics, MechanicsError> {
    let chain = Chain::new(ctx, mech, q)?;
    check_len("qd", chain.dof, qd.len())?;
    if let Some(a) = qdd {
        check_len("qdd", chain.dof, a.len())?;
    }
    let mut s = Sx::new(ctx);
    let gravity = mech.gravity;
    let mass_matrix = s.crba(&chain)?;
    let start = s.ctx.size();
    let coriolis = s.rnea(&chain, Some(qd), None, None);
    super::check_budget(s.ctx, "C q̇ and g (Newton–Euler)", (1, 3, "passes"), start)?;
    let gravity_torque = s.rnea(&chain, None, None, Some(gravity));
    super::check_budget(s.ctx, "C q̇ and g (Newton–Euler)", (2, 3, "passes"), start)?;
    let inverse_dynamics = qdd.map(|a| s.rnea(&chain, Some(qd), Some(a), Some(gravity)));
    super::check_budget(s.ctx, "C q̇ and g (Newton–Euler)", (3, 3, "passes"), start)?;
    let bias = coriolis.iter().zip(&gravity_torque).map(|(&c, &g)| s.add(c, g)).collect();
    let mut damping = vec![s.zero; chain.dof];
    let mut spring = vec![s.zero; chain.dof];
    for link in &chain.links {
        if let Some((j, _)) = link.joint {
            damping[j] = s.mul(link.damping, qd[j]);
            spring[j] = s.mul(link.spring, q[j]);
        }
    }
    Ok(RigidDynamics {
        dof: chain.dof,
        mass_matrix,
        coriolis,
        gravity: gravity_torque,
        bias,
        damping,
        spring,
        inverse_dynamics,
    })
}

/// The link frame {i} of every element in base coordinates (element order; the last one is the
/// tip frame).
pub fn forward_kinematics(ctx: &mut Context, mech: &Mechanism, q: &[ExprId]) -> Result<Vec<Frame>, MechanicsError> {
    let chain = Chain::new(ctx, mech, q)?;
    let mut s = Sx::new(ctx);
    Ok(s.frames(&chain))
}

/// The gravitational potential energy V(q) = −Σ m_i gravity · c_i(q) (c_i: the centre of mass of
/// body i in the base frame; V = 0 with every mass at the base origin). Its gradient is
/// [`RigidDynamics::gravity`].
pub fn potential_energy(ctx: &mut Context, mech: &Mechanism, q: &[ExprId]) -> Result<ExprId, MechanicsError> {
    let chain = Chain::new(ctx, mech, q)?;
    let mut s = Sx::new(ctx);
    let frames = s.frames(&chain);
    let mut terms = Vec::new();
    for (link, fr) in chain.links.iter().zip(&frames) {
        let rc = s.rot(&fr.rotation, &link.com);
        let c = s.v_add(&fr.origin, &rc);
        let gc = s.dot(&mech.gravity, &c);
        let t = s.mul(link.body.m, gc);
        terms.push(s.ctx.neg(t));
    }
    Ok(s.ctx.add(&terms))
}

/// The Coriolis matrix in Christoffel form, `C_ij = Σ_k Γ_ijk q̇_k` with
/// `Γ_ijk = ½ (∂M_ij/∂q_k + ∂M_ik/∂q_j − ∂M_jk/∂q_i)`, from a mass matrix `m` (n × n) in the
/// coordinates `q` (which must be bare symbols) and velocities `qd`. It satisfies
/// `C q̇ = ` [`RigidDynamics::coriolis`] and makes `Ṁ − 2C` skew-symmetric.
pub fn coriolis_matrix(
    ctx: &mut Context,
    m: &[Vec<ExprId>],
    q: &[ExprId],
    qd: &[ExprId],
) -> Result<Vec<Vec<ExprId>>, MechanicsError> {
    let n = m.len();
    check_len("q", n, q.len())?;
    check_len("qd", n, qd.len())?;
    for row in m {
        check_len("mass matrix row", n, row.len())?;
    }
    let syms: Vec<SymId> = q
        .iter()
        .enumerate()
        .map(|(i, &e)| ctx.as_sym(e).ok_or(MechanicsError::NotASymbol { what: "q", index: i }))
        .collect::<Result<_, _>>()?;
    let flat: Vec<ExprId> = m.iter().flatten().copied().collect();
    let start = ctx.size();
    // dm[k][i * n + j] = ∂M_ij / ∂q_k
    let mut dm: Vec<Vec<ExprId>> = Vec::with_capacity(n);
    for (k, &s) in syms.iter().enumerate() {
        super::check_budget(ctx, "∂M/∂q (for the Christoffel symbols)", (k, n, "coordinates"), start)?;
        dm.push(ctx.diff_many(&flat, s));
    }
    let half = ctx.rational(1, 2);
    let mut c = vec![vec![ctx.zero(); n]; n];
    let start = ctx.size();
    for i in 0..n {
        super::check_budget(ctx, "the Coriolis matrix (Christoffel symbols)", (i, n, "rows"), start)?;
        for j in 0..n {
            let mut terms = Vec::with_capacity(n);
            for k in 0..n {
                let a = dm[k][i * n + j];
                let b = dm[j][i * n + k];
                let d = dm[i][j * n + k];
                let nd = ctx.neg(d);
                let g = ctx.add(&[a, b, nd]);
                terms.push(ctx.mul(&[half, g, qd[k]]));
            }
            c[i][j] = ctx.add(&terms);
        }
    }
    Ok(c)
}

/// `(cos a, sin a)`, exact 0 or ±1 when `a` is a constant within 1e-12 of a multiple of π/2.
pub fn snapped_cos_sin(ctx: &mut Context, a: ExprId) -> (ExprId, ExprId) {
    if let Some(x) = ctx.as_num(a).map(|n| n.to_f64()) {
        if let Some(k) = quarter_turns(x) {
            let (c, s) = [(1, 0), (0, 1), (-1, 0), (0, -1)][k];
            return (ctx.int(c), ctx.int(s));
        }
        let xf = ctx.float(x);
        return (ctx.cos(xf), ctx.sin(xf));
    }
    (ctx.cos(a), ctx.sin(a))
}

/// `k mod 4` when `x` is within 1e-12 of `k π/2`.
fn quarter_turns(x: f64) -> Option<usize> {
    if !x.is_finite() {
        return None;
    }
    let k = (x / std::f64::consts::FRAC_PI_2).round();
    if (x - k * std::f64::consts::FRAC_PI_2).abs() <= 1e-12 && k.abs() < 1e15 {
        Some(k.rem_euclid(4.0) as usize)
    } else {
        None
    }
}

fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), MechanicsError> {
    if expected == got {
        Ok(())
    } else {
        Err(MechanicsError::Dimension { what, expected, got })
    }
}

// ------------------------------------------------------------------------------------------------
// The chain in spatial form
// ------------------------------------------------------------------------------------------------

/// A spatial motion vector (angular, linear) about a frame's origin.
#[derive(Clone, Copy)]
struct Motion {
    w: V3,
    v: V3,
}

/// A spatial force vector (moment about the origin, force).
#[derive(Clone, Copy)]
struct Force {
    n: V3,
    f: V3,
}

/// Rigid-body inertia about a frame's origin: mass, first moment m·c, rotational inertia about
/// the origin as (xx, yy, zz, xy, xz, yz).
#[derive(Clone, Copy)]
struct Inertia {
    m: ExprId,
    h: V3,
    i: [ExprId; 6],
}

/// Index into the (xx, yy, zz, xy, xz, yz) layout.
const SYM: [[usize; 3]; 3] = [[0, 3, 4], [3, 1, 5], [4, 5, 2]];

struct Link {
    /// Rotation from {i} to {i−1}.
    rot: M3,
    /// Origin of {i} in {i−1}.
    pos: V3,
    /// Joint index and motion subspace (in {i}), or `None` for a fixed element.
    joint: Option<(usize, Motion)>,
    body: Inertia,
    /// Centre of mass in {i}.
    com: V3,
    damping: ExprId,
    spring: ExprId,
}

struct Chain {
    links: Vec<Link>,
    dof: usize,
}

impl Chain {
    fn new(ctx: &mut Context, mech: &Mechanism, q: &[ExprId]) -> Result<Chain, MechanicsError> {
        let mut dof = 0;
        for (k, el) in mech.elements.iter().enumerate() {
            match el {
                Element::Dh { kind, .. } => dof += usize::from(*kind != JointKind::Fixed),
                Element::Continuum { name, .. } => {
                    return Err(MechanicsError::Unsupported { element: k, what: "continuum joint", name: name.clone() })
                }
                Element::Rigid { name, .. } => {
                    return Err(MechanicsError::Unsupported {
                        element: k,
                        what: "rigid link of a continuum chain",
                        name: name.clone(),
                    })
                }
            }
        }
        check_len("mechanism dof", dof, mech.dof)?;
        check_len("q", dof, q.len())?;
        let mut s = Sx::new(ctx);
        let mut links = Vec::with_capacity(mech.elements.len());
        let mut j = 0;
        for el in &mech.elements {
            let Element::Dh { kind, row, body, damping, spring, .. } = el else { continue };
            let qj = (*kind != JointKind::Fixed).then(|| q[j]);
            let (ca, sa) = snapped_cos_sin(s.ctx, row.alpha);
            let (ct, st) = match kind {
                JointKind::Revolute => s.joint_angle(row.theta, q[j]),
                _ => snapped_cos_sin(s.ctx, row.theta),
            };
            let d = match kind {
                JointKind::Prismatic => s.add(row.d, q[j]),
                _ => row.d,
            };
            let a = row.a;
            let (z, one) = (s.zero, s.one);
            let (rot, pos, motion) = match mech.convention {
                DhConvention::Standard => {
                    // R = Rz(ϑ) Rx(α), p = Rz(ϑ) (a, 0, d).
                    let rot = [ct, s.nmul(st, ca), s.mul(st, sa), st, s.mul(ct, ca), s.nmul(ct, sa), z, sa, ca];
                    let pos = [s.mul(a, ct), s.mul(a, st), d];
                    // The joint axis z_{i−1} in {i}: (0, sin α, cos α) through −(a, d sin α, d cos α).
                    let motion = match kind {
                        JointKind::Revolute => Motion { w: [z, sa, ca], v: [z, s.mul(a, ca), s.nmul(a, sa)] },
                        _ => Motion { w: [z, z, z], v: [z, sa, ca] },
                    };
                    (rot, pos, motion)
                }
                DhConvention::Modified => {
                    // R = Rx(α) Rz(ϑ), p = (a, −d sin α, d cos α).
                    let rot = [
                        ct,
                        s.ctx.neg(st),
                        z,
                        s.mul(ca, st),
                        s.mul(ca, ct),
                        s.ctx.neg(sa),
                        s.mul(sa, st),
                        s.mul(sa, ct),
                        ca,
                    ];
                    let pos = [a, s.nmul(d, sa), s.mul(d, ca)];
                    let motion = match kind {
                        JointKind::Revolute => Motion { w: [z, z, one], v: [z, z, z] },
                        _ => Motion { w: [z, z, z], v: [z, z, one] },
                    };
                    (rot, pos, motion)
                }
            };
            let joint = qj.map(|_| {
                j += 1;
                (j - 1, motion)
            });
            let inertia = s.body_inertia(body.mass, &body.com, &body.inertia);
            links.push(Link { rot, pos, joint, body: inertia, com: body.com, damping: *damping, spring: *spring });
        }
        Ok(Chain { links, dof })
    }
}

// ------------------------------------------------------------------------------------------------
// Symbolic arithmetic on 3-vectors and spatial quantities
// ------------------------------------------------------------------------------------------------

/// Builders over a context with shortcuts for the exact zeros and ones that DH chains are full of.
struct Sx<'c> {
    ctx: &'c mut Context,
    zero: ExprId,
    one: ExprId,
}

impl<'c> Sx<'c> {
    fn new(ctx: &'c mut Context) -> Sx<'c> {
        let zero = ctx.zero();
        let one = ctx.one();
        Sx { ctx, zero, one }
    }

    fn add(&mut self, a: ExprId, b: ExprId) -> ExprId {
        if a == self.zero {
            b
        } else if b == self.zero {
            a
        } else {
            self.ctx.add2(a, b)
        }
    }

    /// Sum of the non-zero terms.
    fn sum(&mut self, terms: &[ExprId]) -> ExprId {
        let nz: Vec<ExprId> = terms.iter().copied().filter(|&t| t != self.zero).collect();
        match nz.len() {
            0 => self.zero,
            1 => nz[0],
            _ => self.ctx.add(&nz),
        }
    }

    fn sub(&mut self, a: ExprId, b: ExprId) -> ExprId {
        if b == self.zero {
            a
        } else {
            self.ctx.sub(a, b)
        }
    }

    fn mul(&mut self, a: ExprId, b: ExprId) -> ExprId {
        if a == self.zero || b == self.zero {
            self.zero
        } else if a == self.one {
            b
        } else if b == self.one {
            a
        } else {
            self.ctx.mul2(a, b)
        }
    }

    /// `−a·b`.
    fn nmul(&mut self, a: ExprId, b: ExprId) -> ExprId {
        let p = self.mul(a, b);
        if p == self.zero {
            p
        } else {
            self.ctx.neg(p)
        }
    }

    /// `(cos(θ + q), sin(θ + q))`, expanded with exact values when θ is a quarter turn.
    fn joint_angle(&mut self, theta: ExprId, q: ExprId) -> (ExprId, ExprId) {
        let quarter = self.ctx.as_num(theta).and_then(|n| quarter_turns(n.to_f64()));
        match quarter {
            Some(k) => {
                let (c, s) = (self.ctx.cos(q), self.ctx.sin(q));
                let (ns, nc) = (self.ctx.neg(s), self.ctx.neg(c));
                [(c, s), (ns, c), (nc, ns), (s, nc)][k]
            }
            None => {
                let a = self.ctx.add2(theta, q);
                (self.ctx.cos(a), self.ctx.sin(a))
            }
        }
    }

    fn v_add(&mut self, a: &V3, b: &V3) -> V3 {
        [self.add(a[0], b[0]), self.add(a[1], b[1]), self.add(a[2], b[2])]
    }

    fn v_sub(&mut self, a: &V3, b: &V3) -> V3 {
        [self.sub(a[0], b[0]), self.sub(a[1], b[1]), self.sub(a[2], b[2])]
    }

    fn v_scale(&mut self, k: ExprId, a: &V3) -> V3 {
        [self.mul(k, a[0]), self.mul(k, a[1]), self.mul(k, a[2])]
    }

    fn dot(&mut self, a: &V3, b: &V3) -> ExprId {
        let t = [self.mul(a[0], b[0]), self.mul(a[1], b[1]), self.mul(a[2], b[2])];
        self.sum(&t)
    }

    fn cross(&mut self, a: &V3, b: &V3) -> V3 {
        let mut out = [self.zero; 3];
        for (i, o) in out.iter_mut().enumerate() {
            let (j, k) = ((i + 1) % 3, (i + 2) % 3);
            let p = self.mul(a[j], b[k]);
            let m = self.mul(a[k], b[j]);
            *o = self.sub(p, m);
        }
        out
    }

    /// `R v`.
    fn rot(&mut self, r: &M3, v: &V3) -> V3 {
        let mut out = [self.zero; 3];
        for (i, o) in out.iter_mut().enumerate() {
            let t = [self.mul(r[3 * i], v[0]), self.mul(r[3 * i + 1], v[1]), self.mul(r[3 * i + 2], v[2])];
            *o = self.sum(&t);
        }
        out
    }

    /// `Rᵀ v`.
    fn rot_t(&mut self, r: &M3, v: &V3) -> V3 {
        let mut out = [self.zero; 3];
        for (i, o) in out.iter_mut().enumerate() {
            let t = [self.mul(r[i], v[0]), self.mul(r[3 + i], v[1]), self.mul(r[6 + i], v[2])];
            *o = self.sum(&t);
        }
        out
    }

    fn mat_mul(&mut self, a: &M3, b: &M3) -> M3 {
        let mut out = [self.zero; 9];
        for i in 0..3 {
            for j in 0..3 {
                let t = [self.mul(a[3 * i], b[j]), self.mul(a[3 * i + 1], b[3 + j]), self.mul(a[3 * i + 2], b[6 + j])];
                out[3 * i + j] = self.sum(&t);
            }
        }
        out
    }

    /// A body's inertia about its frame origin from mass, centre of mass and the (row-major,
    /// symmetrized) inertia about the centre of mass: `Ī = I_c + m (|c|² 1 − c cᵀ)`.
    fn body_inertia(&mut self, m: ExprId, c: &V3, ic: &[ExprId; 9]) -> Inertia {
        let h = self.v_scale(m, c);
        let mut i = [self.zero; 6];
        for r in 0..3 {
            for col in r..3 {
                let a = ic[3 * r + col];
                let b = ic[3 * col + r];
                let sym = if a == b {
                    a
                } else {
                    let half = self.ctx.rational(1, 2);
                    let s = self.add(a, b);
                    self.mul(half, s)
                };
                let shift = if r == col {
                    let (j, k) = ((r + 1) % 3, (r + 2) % 3);
                    let cj = self.mul(c[j], c[j]);
                    let ck = self.mul(c[k], c[k]);
                    let s = self.add(cj, ck);
                    self.mul(m, s)
                } else {
                    let p = self.mul(h[r], c[col]);
                    self.ctx.neg(p)
                };
                i[SYM[r][col]] = self.add(sym, shift);
            }
        }
        Inertia { m, h, i }
    }

    fn inertia_add(&mut self, a: &Inertia, b: &Inertia) -> Inertia {
        let mut i = [self.zero; 6];
        for (k, x) in i.iter_mut().enumerate() {
            *x = self.add(a.i[k], b.i[k]);
        }
        Inertia { m: self.add(a.m, b.m), h: self.v_add(&a.h, &b.h), i }
    }

    /// A body's inertia in the parent's coordinates: `Xᵀ I X` for the link's transform, i.e.
    /// `h' = R h + m p`, `Ī' = R Ī Rᵀ + 2 (R h · p) 1 − R h pᵀ − p (R h)ᵀ + m (|p|² 1 − p pᵀ)`.
    fn inertia_to_parent(&mut self, link: &Link, b: &Inertia) -> Inertia {
        let r = &link.rot;
        let p = &link.pos;
        // B = Ī Rᵀ (full), A = R B (symmetric: six entries).
        let mut bm = [self.zero; 9];
        for k in 0..3 {
            for c in 0..3 {
                let t = [
                    self.mul(b.i[SYM[k][0]], r[3 * c]),
                    self.mul(b.i[SYM[k][1]], r[3 * c + 1]),
                    self.mul(b.i[SYM[k][2]], r[3 * c + 2]),
                ];
                bm[3 * k + c] = self.sum(&t);
            }
        }
        let hr = self.rot(r, &b.h);
        let mut i = [self.zero; 6];
        for row in 0..3 {
            for col in row..3 {
                let t = [
                    self.mul(r[3 * row], bm[col]),
                    self.mul(r[3 * row + 1], bm[3 + col]),
                    self.mul(r[3 * row + 2], bm[6 + col]),
                ];
                let a = self.sum(&t);
                let mut terms = vec![a];
                if row == col {
                    for k in 0..3 {
                        if k != row {
                            let hp = self.mul(hr[k], p[k]);
                            let two = self.ctx.int(2);
                            terms.push(self.mul(two, hp));
                            let pp = self.mul(p[k], p[k]);
                            terms.push(self.mul(b.m, pp));
                        }
                    }
                } else {
                    let x = self.nmul(hr[row], p[col]);
                    let y = self.nmul(hr[col], p[row]);
                    let pp = self.mul(p[row], p[col]);
                    let z = self.nmul(b.m, pp);
                    terms.extend([x, y, z]);
                }
                i[SYM[row][col]] = self.sum(&terms);
            }
        }
        let mp = self.v_scale(b.m, p);
        let h = self.v_add(&hr, &mp);
        Inertia { m: b.m, h, i }
    }

    /// `I · m` (a force: momentum).
    fn inertia_apply(&mut self, b: &Inertia, m: &Motion) -> Force {
        let mv = self.v_scale(b.m, &m.v);
        let hw = self.cross(&b.h, &m.w);
        let f = self.v_sub(&mv, &hw);
        let mut iw = [self.zero; 3];
        for (r, x) in iw.iter_mut().enumerate() {
            let t =
                [self.mul(b.i[SYM[r][0]], m.w[0]), self.mul(b.i[SYM[r][1]], m.w[1]), self.mul(b.i[SYM[r][2]], m.w[2])];
            *x = self.sum(&t);
        }
        let hv = self.cross(&b.h, &m.v);
        let n = self.v_add(&iw, &hv);
        Force { n, f }
    }

    /// A motion vector from the parent's coordinates to the link's: `(Rᵀ ω, Rᵀ (v − p × ω))`.
    fn motion_to_child(&mut self, link: &Link, m: &Motion) -> Motion {
        let w = self.rot_t(&link.rot, &m.w);
        let pw = self.cross(&link.pos, &m.w);
        let vp = self.v_sub(&m.v, &pw);
        let v = self.rot_t(&link.rot, &vp);
        Motion { w, v }
    }

    /// A force vector from the link's coordinates to the parent's: `(R n + p × R f, R f)`.
    fn force_to_parent(&mut self, link: &Link, f: &Force) -> Force {
        let ff = self.rot(&link.rot, &f.f);
        let rn = self.rot(&link.rot, &f.n);
        let pf = self.cross(&link.pos, &ff);
        Force { n: self.v_add(&rn, &pf), f: ff }
    }

    fn motion_add(&mut self, a: &Motion, b: &Motion) -> Motion {
        Motion { w: self.v_add(&a.w, &b.w), v: self.v_add(&a.v, &b.v) }
    }

    fn motion_scale(&mut self, k: ExprId, a: &Motion) -> Motion {
        Motion { w: self.v_scale(k, &a.w), v: self.v_scale(k, &a.v) }
    }

    /// `a ×ₘ b = (ωa × ωb, ωa × vb + va × ωb)`.
    fn cross_motion(&mut self, a: &Motion, b: &Motion) -> Motion {
        let w = self.cross(&a.w, &b.w);
        let x = self.cross(&a.w, &b.v);
        let y = self.cross(&a.v, &b.w);
        Motion { w, v: self.v_add(&x, &y) }
    }

    /// `a ×* f = (ωa × n + va × f, ωa × f)`.
    fn cross_force(&mut self, a: &Motion, f: &Force) -> Force {
        let x = self.cross(&a.w, &f.n);
        let y = self.cross(&a.v, &f.f);
        let ff = self.cross(&a.w, &f.f);
        Force { n: self.v_add(&x, &y), f: ff }
    }

    fn force_add(&mut self, a: &Force, b: &Force) -> Force {
        Force { n: self.v_add(&a.n, &b.n), f: self.v_add(&a.f, &b.f) }
    }

    /// `Sᵀ f`.
    fn power(&mut self, s: &Motion, f: &Force) -> ExprId {
        let a = self.dot(&s.w, &f.n);
        let b = self.dot(&s.v, &f.f);
        self.add(a, b)
    }

    /// Recursive Newton–Euler: the joint torques for velocities `qd` (zero if `None`),
    /// accelerations `qdd` (zero if `None`) and gravity (none if `None`).
    fn rnea(
        &mut self,
        chain: &Chain,
        qd: Option<&[ExprId]>,
        qdd: Option<&[ExprId]>,
        gravity: Option<V3>,
    ) -> Vec<ExprId> {
        let z = self.zero;
        let zero_m = Motion { w: [z; 3], v: [z; 3] };
        let mut vel = zero_m;
        // The base accelerates upwards by −gravity: gravity acts on every body.
        let mut acc = match gravity {
            Some(g) => {
                let ng = [self.ctx.neg(g[0]), self.ctx.neg(g[1]), self.ctx.neg(g[2])];
                Motion { w: [z; 3], v: ng }
            }
            None => zero_m,
        };
        let mut motions = Vec::with_capacity(chain.links.len());
        for link in &chain.links {
            let v_in = self.motion_to_child(link, &vel);
            let mut a = self.motion_to_child(link, &acc);
            let mut v = v_in;
            if let Some((j, s)) = &link.joint {
                if let Some(qd) = qd {
                    let vj = self.motion_scale(qd[*j], s);
                    v = self.motion_add(&v_in, &vj);
                    let c = self.cross_motion(&v_in, &vj);
                    a = self.motion_add(&a, &c);
                }
                if let Some(qdd) = qdd {
                    let aj = self.motion_scale(qdd[*j], s);
                    a = self.motion_add(&a, &aj);
                }
            }
            motions.push((v, a));
            vel = v;
            acc = a;
        }
        // Inward: each body's force is built here, just before it joins the forces carried from
        // the tip, so that the carried sums only ever grow at their end (the Tape then shares
        // their partial sums instead of re-adding them for every joint).
        let mut tau = vec![z; chain.dof];
        let mut carried: Option<Force> = None;
        for (link, (v, a)) in chain.links.iter().zip(motions).rev() {
            let ia = self.inertia_apply(&link.body, &a);
            let iv = self.inertia_apply(&link.body, &v);
            let gyro = self.cross_force(&v, &iv);
            let f = self.force_add(&ia, &gyro);
            let f = match carried {
                Some(c) => self.force_add(&f, &c),
                None => f,
            };
            if let Some((j, s)) = &link.joint {
                tau[*j] = self.power(s, &f);
            }
            carried = Some(self.force_to_parent(link, &f));
        }
        tau
    }

    /// Composite rigid bodies: the mass matrix.
    fn crba(&mut self, chain: &Chain) -> Result<Vec<Vec<ExprId>>, super::BudgetExceeded> {
        let n = chain.dof;
        let links = &chain.links;
        let start = self.ctx.size();
        let mut m = vec![vec![self.zero; n]; n];
        // Composite inertia of the subtree from element k to the tip, in {k}.
        let mut composite: Vec<Inertia> = links.iter().map(|l| l.body).collect();
        for k in (0..links.len().saturating_sub(1)).rev() {
            let done = links.len() - 1 - k;
            super::check_budget(self.ctx, "the composite inertias", (done, links.len() - 1, "links"), start)?;
            let child = self.inertia_to_parent(&links[k + 1], &composite[k + 1]);
            composite[k] = self.inertia_add(&composite[k], &child);
        }
        for (k, link) in links.iter().enumerate() {
            super::check_budget(
                self.ctx,
                "the mass matrix (composite rigid bodies)",
                (k, links.len(), "links"),
                start,
            )?;
            let Some((i, s)) = &link.joint else { continue };
            let mut f = self.inertia_apply(&composite[k], s);
            m[*i][*i] = self.power(s, &f);
            for kk in (0..k).rev() {
                f = self.force_to_parent(&links[kk + 1], &f);
                if let Some((j, sj)) = &links[kk].joint {
                    let x = self.power(sj, &f);
                    m[*i][*j] = x;
                    m[*j][*i] = x;
                }
            }
        }
        super::check_budget(
            self.ctx,
            "the mass matrix (composite rigid bodies)",
            (links.len(), links.len(), "links"),
            start,
        )?;
        Ok(m)
    }

    /// Link frames in base coordinates.
    fn frames(&mut self, chain: &Chain) -> Vec<Frame> {
        let (z, one) = (self.zero, self.one);
        let mut rot: M3 = [one, z, z, z, one, z, z, z, one];
        let mut origin: V3 = [z; 3];
        let mut out = Vec::with_capacity(chain.links.len());
        for link in &chain.links {
            let rp = self.rot(&rot, &link.pos);
            origin = self.v_add(&origin, &rp);
            rot = self.mat_mul(&rot, &link.rot);
            out.push(Frame { rotation: rot, origin });
        }
        out
    }
}
