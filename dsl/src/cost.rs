//! A problem's cost as compiled functions for the sampling solvers (EMPC, NEMPC, MPPI) and for
//! DDP: any cost expression of the `.ocp` — wrapped angles, `if`, piecewise terms — as Tapes of
//! its value and of its first and second derivatives in the states and inputs.
//!
//! Argument order of every Tape: the stage Tapes take `[x, u, u⁻, p, r]` (u⁻ = `prev(u)`, the
//! previous step's input), the terminal Tapes `[x, p, r]`, with `p` the model's parameters and
//! `r` the problem's references.
//!
//! The derivative Tapes (for DDP) differentiate in `z = [x; u]` only, holding `u⁻` fixed:
//! `stage_derivatives → [ℓ, ∇_z ℓ (nx + nu), ∇²_z ℓ ((nx + nu)², row-major)]` and
//! `terminal_derivatives → [ℓ_T, ∇_x ℓ_T (nx), ∇²_x ℓ_T (nx²)]`. Where the symbolic Hessian would
//! be too large (more than `derivative_op_budget` instructions) the derivative Tapes are left out
//! and DDP differentiates the value Tapes numerically.

use crate::ir::{Problem, Program};
use ocp_cas::{ExprId, SymId, Tape, TapeError};
use std::fmt;

/// Instruction budget for one derivative Tape; larger ones are left out.
pub const DERIVATIVE_OP_BUDGET: usize = 100_000;

/// The compiled cost of one problem.
#[derive(Clone, Debug)]
pub struct CostKernels {
    /// States.
    pub nx: usize,
    /// Inputs.
    pub nu: usize,
    /// Model parameters.
    pub np: usize,
    /// References.
    pub nr: usize,
    /// Names of the references, in Tape order.
    pub reference_names: Vec<String>,
    /// Default values of the references.
    pub reference_defaults: Vec<f64>,
    /// `stage(x, u, u⁻, p, r) → [ℓ]`.
    pub stage: Tape,
    /// `terminal(x, p, r) → [ℓ_T]`.
    pub terminal: Tape,
    /// `stage_derivatives(x, u, u⁻, p, r) → [ℓ, ∇_z ℓ, ∇²_z ℓ]` with z = [x; u]; `None` when over
    /// the budget.
    pub stage_derivatives: Option<Tape>,
    /// `terminal_derivatives(x, p, r) → [ℓ_T, ∇_x ℓ_T, ∇²_x ℓ_T]`; `None` when over the budget.
    pub terminal_derivatives: Option<Tape>,
}

impl CostKernels {
    /// Length of a stage Tape's input vector.
    pub fn stage_inputs(&self) -> usize {
        self.nx + 2 * self.nu + self.np + self.nr
    }

    /// Length of a terminal Tape's input vector.
    pub fn terminal_inputs(&self) -> usize {
        self.nx + self.np + self.nr
    }
}

/// Why a cost could not be compiled.
#[derive(Clone, Debug, PartialEq)]
pub struct CostError {
    /// Which cost (`stage` or `terminal`).
    pub which: &'static str,
    /// What went wrong.
    pub message: String,
}

impl fmt::Display for CostError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "the {} cost cannot be compiled: {}", self.which, self.message)
    }
}

impl std::error::Error for CostError {}

/// The stage and terminal cost Tapes alone (no derivatives), inputs `[x, u, u⁻, p, r]` and
/// `[x, p, r]` as in [`CostKernels`]: what compiled code is generated from.
pub fn cost_tapes(program: &Program, problem: usize) -> Result<(Tape, Tape), CostError> {
    let pb = &program.problems[problem];
    let stage = compile(program, &[pb.stage_cost], &stage_inputs(program, pb), "stage")?;
    let terminal = compile(program, &[pb.terminal_cost], &terminal_inputs(program, pb), "terminal")?;
    Ok((stage, terminal))
}

/// The stage cost's inputs: x, u, u⁻, p, r.
fn stage_inputs(program: &Program, pb: &Problem) -> Vec<SymId> {
    let model = &program.models[pb.model];
    let mut v = model.states.syms();
    v.extend(model.inputs.syms());
    v.extend(pb.prev_inputs.iter().map(|v| v.sym));
    v.extend(model.param_syms());
    v.extend(pb.references.iter().map(|r| r.var.sym));
    v
}

/// The terminal cost's inputs: x, p, r.
fn terminal_inputs(program: &Program, pb: &Problem) -> Vec<SymId> {
    let model = &program.models[pb.model];
    let mut v = model.states.syms();
    v.extend(model.param_syms());
    v.extend(pb.references.iter().map(|r| r.var.sym));
    v
}

fn compile(program: &Program, outs: &[ExprId], inputs: &[SymId], which: &'static str) -> Result<Tape, CostError> {
    let ctx = &program.ctx;
    if let Some(s) = ctx.free_symbols(outs).into_iter().find(|s| !inputs.contains(s)) {
        return Err(CostError {
            which,
            message: format!(
                "it depends on `{}`, which is not a state, input, parameter or reference",
                ctx.symbol_name(s)
            ),
        });
    }
    Tape::compile(ctx, outs, inputs).map_err(|e: TapeError| CostError { which, message: e.to_string() })
}

/// `[cost, ∇cost, ∇²cost]`, or `None` when the derivatives would pass the symbolic budget (they
/// are optional: the controllers then difference the cost).
fn with_derivatives(program: &mut Program, cost: ExprId, z: &[SymId], which: &str) -> Option<Vec<ExprId>> {
    let stage = format!("the derivatives of the {which} cost");
    let (grad, hess) = crate::quadratic::gradient_and_hessian(&mut program.ctx, cost, z, &stage).ok()?;
    let mut outs = vec![cost];
    outs.extend(grad);
    outs.extend(hess);
    Some(outs)
}

/// Compiles `problem`'s stage and terminal costs and their derivatives.
pub fn cost_kernels(program: &mut Program, problem: usize) -> Result<CostKernels, CostError> {
    let pb: Problem = program.problems[problem].clone();
    let model = &program.models[pb.model];
    let xs = model.states.syms();
    let us = model.inputs.syms();
    let ps = model.param_syms();
    let (nx, nu, np, nr) = (xs.len(), us.len(), ps.len(), pb.references.len());
    let (stage, terminal) = cost_tapes(program, problem)?;
    let stage_in: Vec<SymId> = stage_inputs(program, &pb);
    let terminal_in: Vec<SymId> = terminal_inputs(program, &pb);
    let z: Vec<SymId> = xs.iter().chain(&us).copied().collect();
    let stage_derivatives = with_derivatives(program, pb.stage_cost, &z, "stage")
        .and_then(|outs| compile(program, &outs, &stage_in, "stage").ok())
        .filter(|t| t.ops().len() <= DERIVATIVE_OP_BUDGET);
    let terminal_derivatives = with_derivatives(program, pb.terminal_cost, &xs, "terminal")
        .and_then(|outs| compile(program, &outs, &terminal_in, "terminal").ok())
        .filter(|t| t.ops().len() <= DERIVATIVE_OP_BUDGET);
    Ok(CostKernels {
        nx,
        nu,
        np,
        nr,
        reference_names: pb.references.iter().map(|r| r.var.name.clone()).collect(),
        reference_defaults: pb.references.iter().map(|r| r.default).collect(),
        stage,
        terminal,
        stage_derivatives,
        terminal_derivatives,
    })
}
