//! The standard set of compiled functions ("kernels") of a model: one [`Tape`] per function with
//! named, sized argument groups. The Tape interpreter in `ocp-backends` and every code generator
//! in `ocp-codegen` consume this one list, so the interpreted and the compiled paths evaluate the
//! same programs.
//!
//! Free-form models get `xdot(x, u, p) → ẋ` and `jacobians(x, u, p) → ẋ, A = ∂ẋ/∂x, B = ∂ẋ/∂u`.
//! Mechanical models get `mass_matrix(q, p)`, `coriolis(q, qd, p) → C q̇`, `gravity(q, p)`,
//! `dynamics_terms(x, u, p) → M, b, ṙ` with `b = τ − C q̇ − g − D q̇ − K q` and ṙ the actuator-state
//! rates (the runtime solves `M q̈ = b`, so no symbolic inverse is formed), and
//! `jacobian_terms(x, u, qdd, p) → ∂r/∂x, ∂r/∂u, ∂ṙ/∂x, ∂ṙ/∂u` of the residual `r = b − M(q) q̈`
//! with q̈ an input: by the implicit-function theorem `∂q̈/∂(x, u) = M⁻¹ ∂r/∂(x, u)` at the q̈ that
//! solves `M q̈ = b`. With adaptive parameters they also get `regressor(q, qd, qd_ref, qdd_ref, p) →
//! Y, f₀` of [`crate::mechanics::regressor`]. Matrices are row-major.

use crate::ir::{Dynamics, Model};
use crate::mechanics::continuum::DiscIntegration;
use crate::mechanics::regressor::{regressor, RegressorError};
use crate::mechanics::BudgetExceeded;
use crate::mechanics::{model_dynamics, MechanicsError};
use ocp_cas::{Context, ExprId, KnownDerivatives, SymId, Tape, TapeError};
use std::fmt;

/// Which function a [`Kernel`] computes (defined in the runtime, which generated code links).
pub use ocp_runtime::{KernelKind, ModelInfo};

/// A named argument group of a kernel (inputs or outputs), `len` scalars.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Arg {
    /// Name (`x`, `u`, `p`, `q`, `qd`, `m`, …).
    pub name: &'static str,
    /// Number of scalars.
    pub len: usize,
}

/// One compiled function: its Tape's inputs are the concatenation of `inputs`, its outputs the
/// concatenation of `outputs`.
#[derive(Clone, Debug)]
pub struct Kernel {
    /// What it computes.
    pub kind: KernelKind,
    /// Input groups in order.
    pub inputs: Vec<Arg>,
    /// Output groups in order.
    pub outputs: Vec<Arg>,
    /// The program.
    pub tape: Tape,
}

/// Sizes, names and defaults of a model, and its kernels.
#[derive(Clone, Debug)]
pub struct ModelKernels {
    /// What the model is: name, states, inputs, parameters with defaults, input bounds, joint
    /// coordinates, regressor columns, and the kinds of [`ModelKernels::kernels`] (the same
    /// [`ModelInfo`] generated code and the interpreter report).
    pub info: ModelInfo,
    /// The kernels.
    pub kernels: Vec<Kernel>,
    /// Kernels that were left out, with the reason (e.g. over the size budget).
    pub omitted: Vec<(KernelKind, String)>,
}

impl ModelKernels {
    /// The kernel of kind `k`, if built.
    pub fn kernel(&self, k: KernelKind) -> Option<&Kernel> {
        self.kernels.iter().find(|x| x.kind == k)
    }

    /// Number of states.
    pub fn nx(&self) -> usize {
        self.info.nx()
    }

    /// Number of inputs.
    pub fn nu(&self) -> usize {
        self.info.nu()
    }

    /// Number of parameters.
    pub fn np(&self) -> usize {
        self.info.np()
    }

    /// Lists the kinds of [`ModelKernels::kernels`] in `info.kernels` (call after changing
    /// `kernels`).
    pub fn sync_kinds(&mut self) {
        self.info.kernels = self.kernels.iter().map(|k| k.kind).collect();
    }
}

/// The names, sizes and defaults of `model` (no joint count, regressor columns or kernels yet).
pub fn model_info(model: &Model) -> ModelInfo {
    ModelInfo {
        name: model.name.clone(),
        states: model.states.vars.iter().map(|v| v.name.clone()).collect(),
        inputs: model.inputs.vars.iter().map(|v| v.name.clone()).collect(),
        params: model.params.iter().map(|p| p.var.name.clone()).collect(),
        param_defaults: model.param_defaults(),
        input_bounds: model.input_bounds.clone(),
        dof: None,
        regressor_columns: Vec::new(),
        kernels: Vec::new(),
    }
}

/// What to build.
#[derive(Clone, Debug)]
pub struct KernelOptions {
    /// Build the Jacobian kernels.
    pub jacobians: bool,
    /// Build the regressor when the model has adaptive parameters.
    pub regressor: bool,
    /// Leave out a Jacobian kernel whose Tape would exceed this many instructions (its
    /// derivation time grows with it); the runtime then differentiates numerically.
    pub jacobian_op_budget: usize,
    /// How continuum-joint disc integrals are formed.
    pub disc: DiscIntegration,
    /// Only these kernels (default: every kernel the model has). Kernels left out this way are
    /// not derived at all.
    pub only: Option<Vec<KernelKind>>,
}

impl KernelOptions {
    /// Whether kernel `k` is wanted.
    pub fn wants(&self, k: KernelKind) -> bool {
        self.only.as_ref().is_none_or(|o| o.contains(&k))
    }
}

impl Default for KernelOptions {
    fn default() -> Self {
        KernelOptions {
            jacobians: true,
            regressor: true,
            jacobian_op_budget: 200_000,
            disc: DiscIntegration::default(),
            only: None,
        }
    }
}

/// Why the kernels of a model could not be built.
#[derive(Clone, Debug, PartialEq)]
pub enum KernelError {
    /// The equations of motion could not be built.
    Mechanics(MechanicsError),
    /// A Tape could not be compiled.
    Tape(KernelKind, TapeError),
    /// The regressor could not be built.
    Regressor(RegressorError),
    /// Internal inconsistency (sizes).
    Internal(String),
    /// Deriving a kernel went over the context's node limit.
    Budget(BudgetExceeded),
}

impl fmt::Display for KernelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            KernelError::Mechanics(e) => write!(f, "{e}"),
            KernelError::Tape(k, e) => write!(f, "cannot compile `{}`: {e}", k.name()),
            KernelError::Regressor(e) => write!(f, "regressor: {e}"),
            KernelError::Internal(s) => write!(f, "internal error: {s}"),
            KernelError::Budget(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for KernelError {}

/// The Jacobian of `fs` with respect to `vars`, stopping at the context's node limit.
fn jacobian_within_budget(
    ctx: &mut Context,
    stage: &str,
    fs: &[ExprId],
    vars: &[SymId],
    known: &KnownDerivatives,
) -> Result<Vec<Vec<ExprId>>, KernelError> {
    let start = ctx.size();
    ctx.try_jacobian_known(fs, vars, known).map_err(|(done, e)| {
        KernelError::Budget(BudgetExceeded {
            stage: stage.to_string(),
            done,
            of: vars.len(),
            unit: "columns",
            start,
            nodes: e.nodes,
            limit: e.limit,
        })
    })
}

/// Builds the kernels of `model` (whose expressions live in `ctx`).
///
/// Derivations stop with [`KernelError::Budget`] when `ctx` goes over its node limit
/// ([`Context::set_node_limit`]; [`crate::check_source`] sets [`crate::DEFAULT_NODE_LIMIT`]).
pub fn model_kernels(ctx: &mut Context, model: &Model, options: &KernelOptions) -> Result<ModelKernels, KernelError> {
    let mut out = ModelKernels { info: model_info(model), kernels: Vec::new(), omitted: Vec::new() };
    let (nx, nu, np) = (out.nx(), out.nu(), out.np());
    let xs = model.states.syms();
    let us = model.inputs.syms();
    let ps = model.param_syms();
    let cat = |parts: &[&[SymId]]| parts.iter().flat_map(|p| p.iter().copied()).collect::<Vec<SymId>>();
    let arg = |name: &'static str, len: usize| Arg { name, len };
    match &model.dynamics {
        Dynamics::FreeForm { rhs } => {
            let rhs = rhs.clone();
            let ins = cat(&[&xs, &us, &ps]);
            let args = vec![arg("x", nx), arg("u", nu), arg("p", np)];
            if options.wants(KernelKind::Xdot) {
                out.kernels.push(compile(ctx, KernelKind::Xdot, &rhs, &ins, args.clone(), vec![arg("xdot", nx)])?);
            }
            if options.jacobians && options.wants(KernelKind::Jacobians) {
                let no = KnownDerivatives::default();
                let a = jacobian_within_budget(ctx, "∂f/∂x of `jacobians`", &rhs, &xs, &no)?;
                let b = jacobian_within_budget(ctx, "∂f/∂u of `jacobians`", &rhs, &us, &no)?;
                let mut outs = rhs.clone();
                outs.extend(a.iter().flatten());
                outs.extend(b.iter().flatten());
                let k = compile(
                    ctx,
                    KernelKind::Jacobians,
                    &outs,
                    &ins,
                    args,
                    vec![arg("xdot", nx), arg("a", nx * nx), arg("b", nx * nu)],
                )?;
                push_within_budget(&mut out, k, options.jacobian_op_budget);
            }
        }
        Dynamics::Mechanical(_) => {
            let d = model_dynamics(ctx, model, options.disc).map_err(|e| match e {
                MechanicsError::Budget(b) => KernelError::Budget(b),
                e => KernelError::Mechanics(e),
            })?;
            let n = d.dof;
            let na = nx.checked_sub(2 * n).ok_or_else(|| KernelError::Internal("fewer states than 2 dof".into()))?;
            if d.actuator_rates.len() != na || d.mass_matrix.len() != n || d.coriolis.len() != n {
                return Err(KernelError::Internal(format!("equations of motion of {} have wrong sizes", model.name)));
            }
            out.info.dof = Some(n);
            let (q, qd) = (&xs[..n], &xs[n..2 * n]);
            let m: Vec<ExprId> = d.mass_matrix.iter().flatten().copied().collect();
            let qp = cat(&[q, &ps]);
            let (aq, aqd, ap) = (arg("q", n), arg("qd", n), arg("p", np));
            let want = |k| options.wants(k);
            if want(KernelKind::MassMatrix) {
                out.kernels.push(compile(
                    ctx,
                    KernelKind::MassMatrix,
                    &m,
                    &qp,
                    vec![aq.clone(), ap.clone()],
                    vec![arg("m", n * n)],
                )?);
            }
            if want(KernelKind::Coriolis) {
                out.kernels.push(compile(
                    ctx,
                    KernelKind::Coriolis,
                    &d.coriolis,
                    &cat(&[q, qd, &ps]),
                    vec![aq.clone(), aqd.clone(), ap.clone()],
                    vec![arg("cqd", n)],
                )?);
            }
            if want(KernelKind::Gravity) {
                out.kernels.push(compile(
                    ctx,
                    KernelKind::Gravity,
                    &d.gravity,
                    &qp,
                    vec![aq.clone(), ap.clone()],
                    vec![arg("g", n)],
                )?);
            }
            // b = τ − C q̇ − g − D q̇ − K q
            let b: Vec<ExprId> = (0..n)
                .map(|i| {
                    let loss = ctx.add(&[d.bias[i], d.damping[i], d.spring[i]]);
                    ctx.sub(d.actuation[i], loss)
                })
                .collect();
            let mut outs = m.clone();
            outs.extend(&b);
            outs.extend(&d.actuator_rates);
            let xup = cat(&[&xs, &us, &ps]);
            let xup_args = vec![arg("x", nx), arg("u", nu), ap.clone()];
            if want(KernelKind::DynamicsTerms) {
                out.kernels.push(compile(
                    ctx,
                    KernelKind::DynamicsTerms,
                    &outs,
                    &xup,
                    xup_args,
                    vec![arg("m", n * n), arg("b", n), arg("rates", na)],
                )?);
            }
            if options.jacobians && want(KernelKind::JacobianTerms) {
                // r = τ − D q̇ − K q − (M q̈ + C q̇ + g) = b − M q̈, from the one-pass inverse
                // dynamics (its derivatives are far smaller than those of M q̈ and C q̇ + g apart).
                let qdd = d.qdd.clone();
                let r: Vec<ExprId> = (0..n)
                    .map(|i| {
                        let loss = ctx.add(&[d.inverse_dynamics[i], d.damping[i], d.spring[i]]);
                        ctx.sub(d.actuation[i], loss)
                    })
                    .collect();
                // The segments' closed forms come with their derivatives (far smaller than the
                // chain rule through their Horner chains).
                let known = &d.known_derivatives;
                let no = KnownDerivatives::default();
                let rx = jacobian_within_budget(ctx, "∂r/∂x of `jacobian_terms`", &r, &xs, known)?;
                let ru = jacobian_within_budget(ctx, "∂r/∂u of `jacobian_terms`", &r, &us, known)?;
                let sx = jacobian_within_budget(ctx, "∂(rates)/∂x of `jacobian_terms`", &d.actuator_rates, &xs, &no)?;
                let su = jacobian_within_budget(ctx, "∂(rates)/∂u of `jacobian_terms`", &d.actuator_rates, &us, &no)?;
                let mut outs: Vec<ExprId> = rx.iter().flatten().copied().collect();
                outs.extend(ru.iter().flatten());
                outs.extend(sx.iter().flatten());
                outs.extend(su.iter().flatten());
                let k = compile(
                    ctx,
                    KernelKind::JacobianTerms,
                    &outs,
                    &cat(&[&xs, &us, &qdd, &ps]),
                    vec![arg("x", nx), arg("u", nu), arg("qdd", n), ap.clone()],
                    vec![arg("rx", n * nx), arg("ru", n * nu), arg("ratesx", na * nx), arg("ratesu", na * nu)],
                )?;
                push_within_budget(&mut out, k, options.jacobian_op_budget);
            }
            if options.regressor && want(KernelKind::Regressor) && model.params.iter().any(|p| p.adaptive) {
                let qd_ref = ctx.fresh_symbols("qd_ref", n);
                let qdd_ref = ctx.fresh_symbols("qdd_ref", n);
                let qd_e: Vec<ExprId> = qd_ref.iter().map(|&s| ctx.sym(s)).collect();
                let qdd_e: Vec<ExprId> = qdd_ref.iter().map(|&s| ctx.sym(s)).collect();
                let start = ctx.size();
                let built = regressor(ctx, model, &d, &qd_e, &qdd_e);
                crate::mechanics::check_budget(ctx, "the regressor", (1, 1, "passes"), start)
                    .map_err(KernelError::Budget)?;
                match built {
                    Ok(reg) => {
                        let k = reg.columns.len();
                        let mut outs: Vec<ExprId> = reg.y.iter().flatten().copied().collect();
                        outs.extend(&reg.known);
                        out.kernels.push(compile(
                            ctx,
                            KernelKind::Regressor,
                            &outs,
                            &cat(&[q, qd, &qd_ref, &qdd_ref, &ps]),
                            vec![aq, aqd, arg("qd_ref", n), arg("qdd_ref", n), ap],
                            vec![arg("y", n * k), arg("known", n)],
                        )?);
                        out.info.regressor_columns = reg.columns;
                    }
                    Err(e @ RegressorError::NotPolynomial { .. }) => {
                        out.omitted.push((KernelKind::Regressor, e.to_string()))
                    }
                    Err(e) => return Err(KernelError::Regressor(e)),
                }
            }
        }
    }
    out.sync_kinds();
    Ok(out)
}

fn push_within_budget(out: &mut ModelKernels, k: Kernel, budget: usize) {
    let ops = k.tape.ops().len();
    if ops > budget {
        out.omitted.push((k.kind, format!("{ops} instructions exceed the budget of {budget}")));
    } else {
        out.kernels.push(k);
    }
}

fn compile(
    ctx: &Context,
    kind: KernelKind,
    outputs: &[ExprId],
    inputs: &[SymId],
    input_args: Vec<Arg>,
    output_args: Vec<Arg>,
) -> Result<Kernel, KernelError> {
    let sizes_ok = input_args.iter().map(|a| a.len).sum::<usize>() == inputs.len()
        && output_args.iter().map(|a| a.len).sum::<usize>() == outputs.len();
    if !sizes_ok {
        return Err(KernelError::Internal(format!("argument sizes of `{}` do not add up", kind.name())));
    }
    let tape = Tape::compile(ctx, outputs, inputs).map_err(|e| KernelError::Tape(kind, e))?;
    Ok(Kernel { kind, inputs: input_args, outputs: output_args, tape })
}
