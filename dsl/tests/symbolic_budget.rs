//! The symbolic budget: derivations stop at the context's size limit (nodes plus operands) after
//! bounded work, with an error that names the stage, how far it got and what finishing needs, and
//! a limit one unit above what a model needs lets it through.

use ocp_dsl::kernels::{model_kernels, KernelError, KernelOptions};
use ocp_dsl::mechanics::BudgetExceeded;
use ocp_dsl::quadratic::{quadratic_cost, QuadraticError};
use ocp_dsl::{check_source_with, ir::Program, DEFAULT_NODE_LIMIT};

const NLINK: &str = include_str!("../../models/nlink_planar.ocp");

fn chain(n: usize) -> Program {
    let checked = check_source_with(NLINK, &[("n".to_string(), n as f64)]);
    checked.program.unwrap_or_else(|| panic!("nlink_planar n = {n}: {:?}", checked.diagnostics))
}

fn kernels(program: &mut Program) -> Result<usize, KernelError> {
    let model = program.models[0].clone();
    model_kernels(&mut program.ctx, &model, &KernelOptions::default()).map(|k| k.kernels.len())
}

fn budget_error(e: KernelError) -> BudgetExceeded {
    match e {
        KernelError::Budget(b) => b,
        other => panic!("expected a budget error, got {other}"),
    }
}

#[test]
fn check_source_sets_the_default_limit_above_the_elaborated_program() {
    let p = chain(3);
    assert_eq!(p.ctx.node_limit(), Some(p.ctx.size() + DEFAULT_NODE_LIMIT));
}

/// The limit is exact: the size the 8-link chain's kernels need passes, half of the growth fails.
#[test]
fn a_limit_at_the_needed_size_passes_and_half_of_it_fails() {
    let mut free = chain(8);
    free.ctx.set_node_limit(None);
    let start = free.ctx.size();
    kernels(&mut free).expect("no limit");
    let needed = free.ctx.size();
    assert!(needed > start + 10_000, "the kernels grew the arena by {}", needed - start);

    let mut exact = chain(8);
    exact.ctx.set_node_limit(Some(needed));
    kernels(&mut exact).expect("a limit at the needed size");

    let mut half = chain(8);
    let limit = start + (needed - start) / 2;
    half.ctx.set_node_limit(Some(limit));
    let b = budget_error(kernels(&mut half).expect_err("half the growth"));
    assert_eq!(b.limit, limit);
    assert!(b.nodes > limit, "{b:?}");
    assert!(b.nodes <= needed, "it stopped after the whole derivation: {b:?}");
    assert!(b.of > 0 && b.done <= b.of, "{b:?}");
    assert!(b.estimate() >= b.nodes, "the estimate is below what was built: {b:?}");
}

/// A chain far too large stops with a message naming the stage and the way to go further, having
/// built little more than the budget.
#[test]
fn a_long_chain_stops_near_the_budget_with_a_clear_message() {
    let mut p = chain(40);
    let start = p.ctx.size();
    let limit = start + 300_000;
    p.ctx.set_node_limit(Some(limit));
    let b = budget_error(kernels(&mut p).expect_err("40 links in 300k"));
    assert!(p.ctx.size() < limit + 300_000, "built {} past the limit {limit}", p.ctx.size() - limit);
    let text = b.to_string();
    for needle in ["deriving", "symbolic budget", "--symbolic-nodes", "finishing it needs", &b.stage] {
        assert!(text.contains(needle), "`{needle}` missing from: {text}");
    }
}

/// The dense Hessian of a quadratic cost is refused before it is built when its entries alone
/// pass the budget; within the budget the same problem's form is built.
#[test]
fn a_quadratic_cost_too_large_for_the_budget_is_refused_up_front() {
    let mut p = chain(60);
    let w = 4 * 60; // [x (120); u (60); u₋₁ (60)]
    let start = p.ctx.size();
    p.ctx.set_node_limit(Some(start + w * w / 2));
    match quadratic_cost(&mut p, 0) {
        Err(QuadraticError::Budget(b)) => {
            assert_eq!(b.of, 0, "{b:?}");
            assert!(b.nodes >= start + w * w, "{b:?}");
            assert_eq!(p.ctx.size(), start, "something was built before the refusal");
            assert!(b.to_string().contains("needs at least"), "{b}");
        }
        other => panic!("expected an up-front budget error, got {other:?}"),
    }
    let mut p = chain(60);
    quadratic_cost(&mut p, 0).expect("within the default budget");
}

/// The nonlinear controllers' cost derivatives are optional: over the budget they are left out
/// and the cost itself still compiles.
#[test]
fn cost_derivatives_over_the_budget_are_left_out() {
    let mut p = chain(30);
    let start = p.ctx.size();
    p.ctx.set_node_limit(Some(start + 1_000));
    let k = ocp_dsl::cost::cost_kernels(&mut p, 0).expect("the cost compiles");
    assert!(k.stage_derivatives.is_none() && k.terminal_derivatives.is_none());
    let mut p = chain(3);
    let k = ocp_dsl::cost::cost_kernels(&mut p, 0).expect("the cost compiles");
    assert!(k.stage_derivatives.is_some() && k.terminal_derivatives.is_some());
}
