//! The quadratic form of a problem's cost, for the QP formulations: with `w = [x; u; u⁻]`
//! (u⁻ = `prev(u)`), the stage cost is `ℓ(w) = ℓ(0) + ∇ℓ(0)ᵀ w + ½ wᵀ H w` exactly when every
//! second derivative is free of w. This module checks that symbolically and compiles two Tapes of
//! the parameters and references: `stage(p, r) → [ℓ(0), ∇ℓ(0), H]` and
//! `terminal(p, r) → [ℓ_T(0), ∇ℓ_T(0), H_T]` (Hessians row-major, full).
//!
//! A cost that is not quadratic (a `sin`, an `if` on a state, a wrapped angle) is reported by
//! naming the first variable whose curvature varies, so the user knows to choose a sampling
//! solver instead.

use crate::ir::{Problem, Program};
use crate::mechanics::BudgetExceeded;
use ocp_cas::{ExprId, SymId, Tape};
use std::fmt;

/// The compiled quadratic form of one problem's cost.
#[derive(Clone, Debug)]
pub struct QuadraticCostKernels {
    /// States.
    pub nx: usize,
    /// Inputs.
    pub nu: usize,
    /// Model parameters (first Tape inputs).
    pub np: usize,
    /// References (next Tape inputs).
    pub nr: usize,
    /// `stage(p, r) → [ℓ(0), ∇ℓ(0) (nx + 2 nu), H ((nx + 2 nu)²)]`.
    pub stage: Tape,
    /// `terminal(p, r) → [ℓ_T(0), ∇ℓ_T(0) (nx), H_T (nx²)]`.
    pub terminal: Tape,
}

/// Why a cost has no quadratic form.
#[derive(Clone, Debug, PartialEq)]
pub struct NotQuadratic {
    /// Which cost.
    pub which: &'static str,
    /// A variable on which a second derivative depends.
    pub variable: String,
}

impl fmt::Display for NotQuadratic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "the {} cost is not quadratic in states and inputs (its curvature changes with `{}`); the QP \
             formulations need a quadratic cost — use a sampling solver (empc, nempc, mppi) or ddp for this cost",
            self.which, self.variable
        )
    }
}

impl std::error::Error for NotQuadratic {}

/// Why a problem's quadratic form could not be built.
#[derive(Clone, Debug, PartialEq)]
pub enum QuadraticError {
    /// The cost is not quadratic.
    NotQuadratic(NotQuadratic),
    /// Its derivatives went over the context's node limit.
    Budget(BudgetExceeded),
}

impl fmt::Display for QuadraticError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            QuadraticError::NotQuadratic(e) => write!(f, "{e}"),
            QuadraticError::Budget(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for QuadraticError {}

impl From<NotQuadratic> for QuadraticError {
    fn from(e: NotQuadratic) -> Self {
        QuadraticError::NotQuadratic(e)
    }
}

/// The gradient of `e` with respect to `vars` and its Hessian (row-major, dense) within the
/// context's size limit ([`ocp_cas::Context::try_gradient_hessian`]): refused up front when the
/// dense Hessian's n² entries alone would pass it, stopped at the first column that does.
pub(crate) fn gradient_and_hessian(
    ctx: &mut ocp_cas::Context,
    e: ExprId,
    vars: &[SymId],
    stage: &str,
) -> Result<(Vec<ExprId>, Vec<ExprId>), BudgetExceeded> {
    let n = vars.len();
    let start = ctx.size();
    if let Some(limit) = ctx.node_limit() {
        let need = start.saturating_add(n.saturating_mul(n));
        if need > limit {
            return Err(BudgetExceeded {
                stage: stage.to_string(),
                done: 0,
                of: 0,
                unit: "",
                start,
                nodes: need,
                limit,
            });
        }
    }
    ctx.try_gradient_hessian(e, vars).map_err(|(done, e)| BudgetExceeded {
        stage: stage.to_string(),
        done,
        of: n,
        unit: "columns",
        start,
        nodes: e.nodes,
        limit: e.limit,
    })
}

fn quadratic_form(
    program: &mut Program,
    cost: ExprId,
    w: &[SymId],
    pr: &[SymId],
    which: &'static str,
) -> Result<Tape, QuadraticError> {
    let ctx = &mut program.ctx;
    let (grad, hess) =
        gradient_and_hessian(ctx, cost, w, &format!("the {which} cost's Hessian")).map_err(QuadraticError::Budget)?;
    // One scan of every second derivative for the variables (not one per entry and variable).
    let curved = ctx.free_symbols(&hess);
    if let Some(&s) = w.iter().find(|s| curved.binary_search(s).is_ok()) {
        return Err(NotQuadratic { which, variable: ctx.symbol_name(s).to_string() }.into());
    }
    let zero = ctx.zero();
    let pairs: Vec<(SymId, ExprId)> = w.iter().map(|&s| (s, zero)).collect();
    let mut outs = vec![ctx.substitute_symbols(cost, &pairs)];
    for &g in &grad {
        outs.push(ctx.substitute_symbols(g, &pairs));
    }
    outs.extend(hess);
    // anything left must be a parameter or a reference
    if let Some(s) = ctx.free_symbols(&outs).into_iter().find(|s| !pr.contains(s)) {
        return Err(NotQuadratic { which, variable: ctx.symbol_name(s).to_string() }.into());
    }
    Tape::compile(ctx, &outs, pr).map_err(|e| NotQuadratic { which, variable: format!("(tape: {e})") }.into())
}

/// Checks and compiles the quadratic form of `problem`'s stage and terminal costs.
pub fn quadratic_cost(program: &mut Program, problem: usize) -> Result<QuadraticCostKernels, QuadraticError> {
    let pb: Problem = program.problems[problem].clone();
    let model = &program.models[pb.model];
    let xs = model.states.syms();
    let us = model.inputs.syms();
    let ps = model.param_syms();
    let rs: Vec<SymId> = pb.references.iter().map(|r| r.var.sym).collect();
    let ups: Vec<SymId> = pb.prev_inputs.iter().map(|v| v.sym).collect();
    let (nx, nu, np, nr) = (xs.len(), us.len(), ps.len(), rs.len());
    let pr: Vec<SymId> = ps.iter().chain(&rs).copied().collect();
    let w: Vec<SymId> = xs.iter().chain(&us).chain(&ups).copied().collect();
    let stage = quadratic_form(program, pb.stage_cost, &w, &pr, "stage")?;
    let terminal = quadratic_form(program, pb.terminal_cost, &xs, &pr, "terminal")?;
    Ok(QuadraticCostKernels { nx, nu, np, nr, stage, terminal })
}
