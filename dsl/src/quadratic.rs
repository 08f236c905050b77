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

fn quadratic_form(
    program: &mut Program,
    cost: ExprId,
    w: &[SymId],
    pr: &[SymId],
    which: &'static str,
) -> Result<Tape, NotQuadratic> {
    let ctx = &mut program.ctx;
    let n = w.len();
    let grad: Vec<ExprId> = w.iter().map(|&s| ctx.diff(cost, s)).collect();
    let mut hess = vec![None; n * n];
    for i in 0..n {
        for j in i..n {
            let h = ctx.diff(grad[i], w[j]);
            if let Some(&s) = w.iter().find(|&&s| ctx.depends_on(h, s)) {
                return Err(NotQuadratic { which, variable: ctx.symbol_name(s).to_string() });
            }
            hess[i * n + j] = Some(h);
            hess[j * n + i] = Some(h);
        }
    }
    let zero = ctx.zero();
    let pairs: Vec<(SymId, ExprId)> = w.iter().map(|&s| (s, zero)).collect();
    let mut outs = vec![ctx.substitute_symbols(cost, &pairs)];
    for &g in &grad {
        outs.push(ctx.substitute_symbols(g, &pairs));
    }
    outs.extend(hess.into_iter().flatten());
    // anything left must be a parameter or a reference
    if let Some(s) = ctx.free_symbols(&outs).into_iter().find(|s| !pr.contains(s)) {
        return Err(NotQuadratic { which, variable: ctx.symbol_name(s).to_string() });
    }
    Tape::compile(ctx, &outs, pr).map_err(|e| NotQuadratic { which, variable: format!("(tape: {e})") })
}

/// Checks and compiles the quadratic form of `problem`'s stage and terminal costs.
pub fn quadratic_cost(program: &mut Program, problem: usize) -> Result<QuadraticCostKernels, NotQuadratic> {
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
