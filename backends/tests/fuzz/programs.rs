//! One valid program through the runtime ([`run_program`]): its models' kernels at random points,
//! the `ocp eval` path, and now and then linear MPC and DDP steps.

use super::checks::{check_point, check_step, random_point, EvalPath, Tally};
use super::seeds::{Rng, Seed};
use ocp_backends::control::{Controller, NonlinearProblem};
use ocp_backends::ddp::{DdpMpc, DdpSettings};
use ocp_backends::lmpc::cost::{CompiledCost, CostSource};
use ocp_backends::lmpc::linearize::Discretization;
use ocp_backends::lmpc::{Formulation, LinearMpc, LinearMpcSettings};
use ocp_backends::qp::SolverOptions;
use ocp_backends::{interpret, Model};
use ocp_dsl::ir::{Dynamics, Program};
use ocp_dsl::kernels::KernelOptions;
use std::sync::Arc;
use std::time::Instant;

/// `ocp plan`'s linear MPC of problem `pi`: two steps from random states towards the defaults.
pub fn lmpc_steps<M: Model>(
    program: &mut Program,
    pi: usize,
    model: M,
    params: &[f64],
    rng: &mut Rng,
    t: &mut Tally,
) -> Result<(), String> {
    let pb = program.problems[pi].clone();
    let quad = match ocp_dsl::quadratic::quadratic_cost(program, pi) {
        Ok(q) => q,
        Err(e) => {
            t.count("lmpc: quadratic form", &e.to_string());
            return Ok(());
        }
    };
    let args: Vec<&str> =
        if pb.solver.kind == "qp" { pb.solver.args.iter().map(String::as_str).collect() } else { vec![] };
    let formulation = if rng.chance(0.5) {
        match args.iter().find(|a| ["dense", "sparse", "partial"].contains(a)) {
            Some(&"sparse") => Formulation::Sparse,
            Some(&"partial") => Formulation::Partial(0),
            _ => Formulation::Condensed,
        }
    } else {
        [Formulation::Condensed, Formulation::Sparse, Formulation::Partial(1 + rng.below(5))][rng.below(3)]
    };
    let solver = match args.iter().find(|a| ["clarabel", "box", "auto"].contains(a)) {
        Some(&"box") => "boxqp",
        Some(other) => other,
        None => "auto",
    };
    let settings = LinearMpcSettings {
        horizon: pb.horizon,
        dt: pb.step,
        parameterization: pb.parameterization,
        formulation,
        solver: solver.to_string(),
        solver_options: SolverOptions::default(),
        discretization: if rng.chance(0.8) { Discretization::ZeroOrderHold } else { Discretization::Euler },
        state_bounds: pb.state_bounds.clone(),
        input_bounds: pb.input_bounds.clone(),
        integral: None,
        relinearize_every: 1,
    };
    let source = CostSource::Compiled(CompiledCost {
        stage: quad.stage,
        terminal: quad.terminal,
        params: params.to_vec(),
        nr: quad.nr,
    });
    let info = model.info().clone();
    let mut mpc = match LinearMpc::new(model, params.to_vec(), source, settings) {
        Ok(m) => m,
        Err(e) => {
            t.count("lmpc: new", &e.to_string());
            return Ok(());
        }
    };
    let goal: Vec<f64> = pb.references.iter().map(|r| r.default).collect();
    for _ in 0..2 {
        let (x, _) = random_point(&info, rng);
        let st = mpc.step(&x, &goal);
        check_step("lmpc step", &st, &pb.input_bounds, t)?;
        if let ocp_backends::lmpc::MpcStatus::Failed(why) = &st.status {
            t.count("lmpc failed", why);
        }
    }
    Ok(())
}

/// One cold DDP step of a few iterations on problem `pi`.
pub fn ddp_step<M: Model>(
    program: &mut Program,
    pi: usize,
    model: M,
    params: &[f64],
    rng: &mut Rng,
    t: &mut Tally,
) -> Result<(), String> {
    let pb = program.problems[pi].clone();
    let cost = match ocp_dsl::cost::cost_kernels(program, pi) {
        Ok(c) => c,
        Err(e) => {
            t.count("ddp: cost kernels", &e.to_string());
            return Ok(());
        }
    };
    let mut problem =
        NonlinearProblem::new(Arc::new(cost), pb.horizon, pb.step, params.to_vec(), pb.input_bounds.clone());
    problem.references = pb.references.iter().map(|r| r.default).collect();
    problem.state_bounds = pb.state_bounds.clone();
    let settings = DdpSettings { iterations: 3, cold_iterations: 5, ..DdpSettings::default() };
    let info = model.info().clone();
    let mut ddp = match DdpMpc::new(model, problem, settings) {
        Ok(d) => d,
        Err(e) => {
            t.count("ddp: new", &e.to_string());
            return Ok(());
        }
    };
    let (x, _) = random_point(&info, rng);
    let st = ddp.control(&x);
    check_step("ddp step", &st, &pb.input_bounds, t)
}

/// Everything for one valid program; `Err` is a property failure.
pub fn run_program(seed: &Seed, mut program: Program, rng: &mut Rng, t: &mut Tally) -> Result<(), String> {
    for mi in 0..program.models.len() {
        let model_ir = program.models[mi].clone();
        let mut clock = Instant::now();
        let mut lap = |t: &mut Tally, phase: usize| {
            t.phases[phase] += clock.elapsed();
            clock = Instant::now();
        };
        let model = match interpret(&mut program, &model_ir, &KernelOptions::default()) {
            Ok(m) => Arc::new(m),
            Err(e) => {
                t.count("kernels", &e.to_string());
                continue;
            }
        };
        lap(t, 0);
        // The eval path of a mechanical model re-derives its equations of motion (a third of
        // the time of the kernels): one program in two.
        let free_form = matches!(model_ir.dynamics, Dynamics::FreeForm { .. });
        let eval = if free_form || rng.chance(0.5) {
            match EvalPath::build(&mut program, &model_ir) {
                Ok(e) => Some(e),
                Err(e) => {
                    t.count("eval path", &e);
                    None
                }
            }
        } else {
            None
        };
        lap(t, 1);
        let info = model.info().clone();
        if info.nx() != model_ir.states.len() || info.nu() != model_ir.inputs.len() {
            return Err(format!("model info has {} states and {} inputs", info.nx(), info.nu()));
        }
        let params = info.param_defaults.clone();
        if params.iter().any(|v| !v.is_finite()) {
            t.count("skipped", "non-finite parameter default");
            continue;
        }
        let mut ws = model.workspace();
        for k in 0..seed.points {
            let (x, u) = random_point(&info, rng);
            check_point(&*model, &mut ws, eval.as_ref(), &x, &u, &params, k < 2, t)
                .map_err(|e| format!("{e}\n  at x = {x:?}\n     u = {u:?}\n     p = {params:?}"))?;
        }
        lap(t, 2);
        let problems: Vec<usize> = (0..program.problems.len()).filter(|&pi| program.problems[pi].model == mi).collect();
        for pi in problems {
            if rng.chance(0.1) {
                lmpc_steps(&mut program, pi, model.clone(), &params, rng, t)
                    .map_err(|e| format!("problem {}: {e}", program.problems[pi].name))?;
            }
            if rng.chance(0.04) {
                ddp_step(&mut program, pi, model.clone(), &params, rng, t)
                    .map_err(|e| format!("problem {}: {e}", program.problems[pi].name))?;
            }
        }
        lap(t, 3);
    }
    Ok(())
}
