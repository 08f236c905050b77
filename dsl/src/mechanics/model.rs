//! Equations of motion of a whole mechanical model: dispatch to the chain builders, damping and
//! springs, and the generalized force of the model's actuator.

use super::continuum::{continuum_joint, DiscIntegration};
use super::mixed::mixed_chain_dynamics;
use super::recursive::{composed_inverse_dynamics, recursive_chain_dynamics, ChainDynamics};
use super::rigid::{coriolis_matrix, rigid_dynamics};
use super::segment::SegmentBody;
use super::MechanicsError;
use crate::ir::{Actuation, Dynamics, Element, Model};
use ocp_cas::{Context, ExprId, KnownDerivatives, SymId};

/// M(q) q̈ + C(q, q̇) q̇ + g(q) + D q̇ + K q = τ(x, u) for one model, as expressions of the model's
/// state and input symbols (and its parameters).
#[derive(Clone, Debug)]
pub struct ModelDynamics {
    /// Number of joint coordinates.
    pub dof: usize,
    /// Joint coordinates q (the first `dof` states).
    pub q: Vec<ExprId>,
    /// Joint velocities q̇ (the next `dof` states).
    pub qd: Vec<ExprId>,
    /// M(q), `dof × dof`.
    pub mass_matrix: Vec<Vec<ExprId>>,
    /// C(q, q̇) in Christoffel form, `dof × dof`.
    pub coriolis_matrix: Vec<Vec<ExprId>>,
    /// C(q, q̇) q̇.
    pub coriolis: Vec<ExprId>,
    /// g(q), the torque that holds the robot.
    pub gravity: Vec<ExprId>,
    /// C(q, q̇) q̇ + g(q) (one Newton–Euler pass for chains with continuum joints; what the
    /// dynamics kernels use).
    pub bias: Vec<ExprId>,
    /// Joint accelerations q̈: fresh symbols (`#qdd[i]`), the arguments of `inverse_dynamics`.
    pub qdd: Vec<SymId>,
    /// M(q) q̈ + C(q, q̇) q̇ + g(q) at the accelerations `qdd` (one Newton–Euler pass for chains;
    /// what the Jacobian kernels differentiate).
    pub inverse_dynamics: Vec<ExprId>,
    /// Viscous damping torque D q̇.
    pub damping: Vec<ExprId>,
    /// Spring torque K q.
    pub spring: Vec<ExprId>,
    /// Generalized force τ of the actuator (torque inputs, impedance law or K_prs p).
    pub actuation: Vec<ExprId>,
    /// Derivatives of actuator states (ṗ = α (p_ref − p) for pressures; empty otherwise).
    pub actuator_rates: Vec<ExprId>,
    /// Closed-form derivatives of intermediate expressions, for the Jacobian kernels (see
    /// [`ChainDynamics::known_derivatives`]).
    pub known_derivatives: KnownDerivatives,
}

/// Gauss–Legendre nodes per continuum joint in a mixed chain. The disc integrands are polynomials
/// of low degree times sin/cos of at most 2φσ, which 8 nodes (exact to degree 15) integrate to
/// rounding: on the orange arm at |q| ≈ 1 rad, M, C q̇, g and q̈ with 8 nodes differ from 16
/// nodes by ≤ 4e-16 relative (6 nodes: 4e-12), and the Tapes are half the size.
pub const MIXED_CHAIN_NODES: usize = 8;

/// Builds the equations of motion of a mechanical model: DH chains by recursive Newton–Euler and
/// CRBA; chains with continuum joints by the recursions of [`super::recursive`] over closed-form
/// segments (the default, [`DiscIntegration::Series`]), or by the energy method of
/// [`super::mixed`] when the caller asks for Gauss–Legendre discs or a joint sets `quadrature`;
/// a single joint also by the trigonometric closed form ([`DiscIntegration::ClosedForm`]).
pub fn model_dynamics(
    ctx: &mut Context,
    model: &Model,
    method: DiscIntegration,
) -> Result<ModelDynamics, MechanicsError> {
    let Dynamics::Mechanical(mech) = &model.dynamics else {
        return Err(MechanicsError::NotMechanical(model.name.clone()));
    };
    let n = mech.dof;
    let states: Vec<ExprId> = model.states.vars.iter().map(|v| ctx.sym(v.sym)).collect();
    let inputs: Vec<ExprId> = model.inputs.vars.iter().map(|v| ctx.sym(v.sym)).collect();
    let (q, qd) = (states[..n].to_vec(), states[n..2 * n].to_vec());
    let qdd_syms = ctx.fresh_symbols("qdd", n);
    let qdd: Vec<ExprId> = qdd_syms.iter().map(|&s| ctx.sym(s)).collect();
    let all_dh = mech.elements.iter().all(|e| matches!(e, Element::Dh { .. }));
    // A joint that asks for quadrature gets the energy method (the reference path).
    let quadrature = mech.elements.iter().find_map(|e| match e {
        Element::Continuum { quadrature: Some(m), .. } => Some(*m),
        _ => None,
    });
    let method = quadrature.map_or(method, DiscIntegration::GaussLegendre);
    let d: ChainDynamics = if all_dh {
        let d = rigid_dynamics(ctx, mech, &q, &qd, Some(&qdd))?;
        let c = coriolis_matrix(ctx, &d.mass_matrix, &q, &qd)?;
        ChainDynamics {
            mass_matrix: d.mass_matrix,
            coriolis_matrix: c,
            bias: d.coriolis.iter().zip(&d.gravity).map(|(&c, &g)| ctx.add2(c, g)).collect(),
            inverse_dynamics: d
                .inverse_dynamics
                .ok_or(MechanicsError::Integration("the rigid chain's inverse dynamics were not built".into()))?,
            coriolis: d.coriolis,
            gravity: d.gravity,
            damping: d.damping,
            spring: d.spring,
            known_derivatives: KnownDerivatives::default(),
        }
    } else if let (
        [Element::Continuum { mass, height, radius, spring, damping, .. }],
        DiscIntegration::ClosedForm { .. } | DiscIntegration::GaussLegendre(_),
    ) = (mech.elements.as_slice(), method)
    {
        let body = SegmentBody { mass: *mass, height: *height, radius: *radius };
        let j = continuum_joint(ctx, [q[0], q[1]], [qd[0], qd[1]], &body, mech.gravity, method)?;
        let m: Vec<Vec<ExprId>> = j.mass_matrix.iter().map(|r| r.to_vec()).collect();
        let bias: Vec<ExprId> = j.coriolis.iter().zip(&j.gravity).map(|(&c, &g)| ctx.add2(c, g)).collect();
        ChainDynamics {
            inverse_dynamics: composed_inverse_dynamics(ctx, &m, &bias, &qdd),
            coriolis_matrix: j.coriolis_matrix.iter().map(|r| r.to_vec()).collect(),
            mass_matrix: m,
            coriolis: j.coriolis.to_vec(),
            gravity: j.gravity.to_vec(),
            bias,
            damping: qd.iter().map(|&x| ctx.mul2(*damping, x)).collect(),
            spring: q.iter().map(|&x| ctx.mul2(*spring, x)).collect(),
            known_derivatives: KnownDerivatives::default(),
        }
    } else {
        match method {
            DiscIntegration::Series => recursive_chain_dynamics(ctx, mech, &q, &qd, &qdd)?,
            DiscIntegration::GaussLegendre(nodes) => mixed_chain_dynamics(ctx, mech, &q, &qd, &qdd, nodes)?,
            DiscIntegration::ClosedForm { .. } => mixed_chain_dynamics(ctx, mech, &q, &qd, &qdd, MIXED_CHAIN_NODES)?,
        }
    };
    let ChainDynamics {
        mass_matrix,
        coriolis_matrix,
        coriolis,
        gravity,
        bias,
        inverse_dynamics,
        damping,
        spring,
        known_derivatives,
    } = d;
    let (actuation, actuator_rates) = match &mech.actuation {
        Actuation::Torque { input } => (inputs[input.range()].to_vec(), Vec::new()),
        Actuation::Impedance { input, kp, kd } => {
            let cmd = &inputs[input.range()];
            let tau = (0..n)
                .map(|i| {
                    let e = ctx.sub(cmd[i], q[i]);
                    let p = ctx.mul2(kp[i], e);
                    let d = ctx.mul2(kd[i], qd[i]);
                    ctx.sub(p, d)
                })
                .collect();
            (tau, Vec::new())
        }
        Actuation::Pressure { input, state, fill_rate, torque_map, .. } => {
            let p = &states[state.range()];
            let p_ref = &inputs[input.range()];
            let m = p.len();
            let tau = (0..n).map(|i| ctx.dot(&torque_map[i * m..(i + 1) * m], p)).collect();
            let rates = (0..m)
                .map(|k| {
                    let e = ctx.sub(p_ref[k], p[k]);
                    ctx.mul2(fill_rate[k], e)
                })
                .collect();
            (tau, rates)
        }
    };
    Ok(ModelDynamics {
        dof: n,
        q,
        qd,
        mass_matrix,
        coriolis_matrix,
        coriolis,
        gravity,
        bias,
        qdd: qdd_syms,
        inverse_dynamics,
        damping,
        spring,
        actuation,
        actuator_rates,
        known_derivatives,
    })
}
