//! A problem's controller: the solver it names with the settings of its `solver` block and the
//! overrides, on any implementation of its model, with its cost compiled from the program.

use super::error::SetupError;
use crate::control::{CompiledCost as RustCost, Controller, MpcError, NonlinearProblem};
use crate::ddp::{DdpConstraint, DdpMpc, DdpSettings};
use crate::discretize::Scheme;
use crate::interpreter::TapeKernels;
use crate::lmpc::cost::{CompiledCost, CostSource};
use crate::lmpc::linearize::Discretization;
use crate::lmpc::{Formulation, LinearMpc, LinearMpcController, LinearMpcSettings};
use crate::parameterize::InputParameterization;
use crate::sampling::{
    CpuEngine, Crossover, Evolution, EvolutionDynamics, EvolutionSettings, Mppi, MppiSettings, RolloutEngine,
};
use ocp_dsl::ir::{self, SettingValue};
use ocp_dsl::kernels::{model_kernels, KernelOptions, ModelKernels};
use ocp_runtime::{CompiledModel, Model};
use std::sync::Arc;

/// The nonlinear solvers.
pub const NONLINEAR_SOLVERS: [&str; 4] = ["empc", "nempc", "mppi", "ddp"];

/// Overrides of a problem's solver settings (a command line's).
#[derive(Clone, Debug, Default)]
pub struct Overrides {
    /// Population (EMPC/NEMPC) or samples (MPPI).
    pub population: Option<usize>,
    /// Generations per step (EMPC/NEMPC).
    pub generations: Option<usize>,
    /// Iterations per step (MPPI, DDP).
    pub iterations: Option<usize>,
    /// Seed.
    pub seed: Option<u64>,
    /// `cpu`, `gpu` (any adapter, lavapipe included) or `auto` (a hardware GPU if there is one,
    /// else the CPU without a notice).
    pub device: Option<String>,
    /// Horizon.
    pub horizon: Option<usize>,
    /// Knots (keeps the problem's kind).
    pub knots: Option<usize>,
    /// The problem's cost compiled to Rust (`cost_<problem>::Cost` of a generated model), used
    /// instead of its Tapes where the sampling solvers evaluate it.
    pub compiled_cost: Option<Arc<dyn RustCost>>,
}

/// A built controller with what to report about it.
pub struct Built {
    /// The controller.
    pub controller: Box<dyn Controller>,
    /// The problem it solves.
    pub problem: NonlinearProblem,
    /// Where rollouts run (`cpu (2 threads)`, `gpu: …`), or `cpu` for DDP.
    pub device: String,
    /// A one-line notice (the GPU fallback), if any.
    pub notice: Option<String>,
    /// The parameterization (sampling solvers).
    pub parameterization: InputParameterization,
}

type Interpreted = CompiledModel<TapeKernels>;

struct Settings<'a> {
    pairs: &'a [(String, SettingValue)],
}

impl Settings<'_> {
    fn number(&self, name: &str) -> Option<f64> {
        self.pairs.iter().find(|(n, _)| n == name).and_then(|(_, v)| match v {
            SettingValue::Number(x) => Some(*x),
            SettingValue::Word(_) => None,
        })
    }

    fn word(&self, name: &str) -> Option<&str> {
        self.pairs.iter().find(|(n, _)| n == name).and_then(|(_, v)| match v {
            SettingValue::Word(w) => Some(w.as_str()),
            SettingValue::Number(_) => None,
        })
    }

    fn count(&self, name: &str) -> Option<usize> {
        self.number(name).map(|v| v as usize)
    }
}

/// The checked program of `.ocp` text (`name` names it in diagnostics) with `const` overrides.
pub fn checked(name: &str, source: &str, consts: &[(&str, f64)]) -> Result<ir::Program, SetupError> {
    let consts: Vec<(String, f64)> = consts.iter().map(|&(n, v)| (n.to_string(), v)).collect();
    let c = ocp_dsl::check_source_with(source, &consts);
    match c.program {
        Some(p) => Ok(p),
        None => Err(SetupError::Source {
            rendered: ocp_dsl::diag::render(name, source, &c.diagnostics),
            diagnostics: c.diagnostics,
        }),
    }
}

/// The index of problem `name` of `program`.
pub fn problem_index(program: &ir::Program, name: &str) -> Result<usize, SetupError> {
    program.problems.iter().position(|p| p.name == name).ok_or_else(|| SetupError::NoProblem {
        wanted: name.to_string(),
        available: program.problems.iter().map(|p| p.name.clone()).collect(),
    })
}

/// The problem's references at their defaults (what `ocp plan` steers towards without `--goal`).
pub fn default_references(program: &ir::Program, pi: usize) -> Vec<f64> {
    program.problems[pi].references.iter().map(|r| r.default).collect()
}

/// The model's kernels (without the regressor), compiled to Tapes.
pub fn kernels_of(program: &mut ir::Program, model: usize) -> Result<ModelKernels, SetupError> {
    let model_ir = program.models[model].clone();
    model_kernels(&mut program.ctx, &model_ir, &KernelOptions { regressor: false, ..KernelOptions::default() })
        .map_err(|e| SetupError::Model { model: model_ir.name.clone(), source: e })
}

/// The model of problem `pi` through the Tape interpreter.
pub fn interpreted(program: &mut ir::Program, pi: usize) -> Result<Arc<Interpreted>, SetupError> {
    let k = kernels_of(program, program.problems[pi].model)?;
    Ok(Arc::new(CompiledModel::new(TapeKernels::new(k))))
}

/// Where the rollouts of a sampling controller run: the engine, its description (`cpu (2
/// threads)`, `gpu: …`) and a one-line notice (a fallback), if any.
pub type EngineChoice = (Box<dyn RolloutEngine>, String, Option<String>);

/// Rollouts on the CPU, on all cores: the engine of [`nonlinear`] where no GPU engine is wired in
/// (`device` other than `cpu` gets a notice saying so).
pub fn cpu_engine<M: Model + 'static>(
    _program: &mut ir::Program,
    _model_index: usize,
    model: &Arc<M>,
    _problem: &NonlinearProblem,
    device: &str,
) -> Result<EngineChoice, SetupError> {
    let e: Box<dyn RolloutEngine> = Box::new(CpuEngine::new(model.clone()));
    let d = e.describe();
    let notice =
        (device == "gpu").then(|| "notice: no GPU engine in this build; running the rollouts on the CPU".to_string());
    Ok((e, d, notice))
}

/// Builds the `kind` controller (one of [`NONLINEAR_SOLVERS`]) of problem `pi` of `program` with
/// the problem's settings and the overrides, `model` implementing the problem's model (the Tape
/// interpreter, [`interpreted`], or generated Rust), steering towards `references`; `engine`
/// chooses where rollouts run ([`cpu_engine`], or a GPU engine with a shader of the same
/// kernels), given the program, the model's index, the model, the problem and the device asked
/// for (`cpu`, `gpu`, `auto`).
#[allow(clippy::too_many_arguments)]
pub fn nonlinear<M, E>(
    program: &mut ir::Program,
    pi: usize,
    kind: &str,
    params: Vec<f64>,
    references: Vec<f64>,
    o: &Overrides,
    model: Arc<M>,
    engine: E,
) -> Result<Built, SetupError>
where
    M: Model + 'static,
    E: FnOnce(&mut ir::Program, usize, &Arc<M>, &NonlinearProblem, &str) -> Result<EngineChoice, SetupError>,
{
    let pb = program.problems[pi].clone();
    let cost = ocp_dsl::cost::cost_kernels(program, pi)
        .map_err(|e| SetupError::Cost { problem: pb.name.clone(), source: e })?;
    let own = if pb.solver.kind == kind { pb.solver.settings.as_slice() } else { &[] };
    let s = Settings { pairs: own };
    let horizon = o.horizon.unwrap_or(pb.horizon);
    if horizon == 0 {
        return Err(SetupError::invalid("horizon", "the horizon must have at least one step"));
    }
    let mut problem = NonlinearProblem::new(Arc::new(cost), horizon, pb.step, params, pb.input_bounds.clone());
    problem.references = references;
    problem.state_bounds = pb.state_bounds.clone();
    problem.scheme = match s.word("integrator") {
        Some("euler") => Scheme::Euler,
        Some("semi_implicit") => Scheme::SemiImplicitEuler,
        _ => Scheme::Rk4,
    };
    problem.substeps = s.count("substeps").unwrap_or(1).max(1);
    problem.compiled_cost = o.compiled_cost.clone();
    let parameterization = knots_override(pb.parameterization, o.knots, horizon)?;
    let seed = o.seed.or(s.count("seed").map(|v| v as u64)).unwrap_or(0);
    let device = o.device.clone().or(s.word("device").map(str::to_string)).unwrap_or_else(|| "cpu".into());
    if !["cpu", "gpu", "auto"].contains(&device.as_str()) {
        return Err(SetupError::invalid("device", format!("expected cpu, gpu or auto, got `{device}`")));
    }
    let err = |e: MpcError| SetupError::Problem { problem: pb.name.clone(), source: e };
    match kind {
        "empc" | "nempc" => {
            let d = EvolutionSettings::default();
            let population = o.population.or(s.count("population")).unwrap_or(d.population);
            let settings = EvolutionSettings {
                population,
                parents: s.count("parents").unwrap_or(d.parents.min(population.saturating_sub(1)).max(1)),
                generations: o.generations.or(s.count("generations")).unwrap_or(d.generations),
                sigma: s.number("sigma").unwrap_or(d.sigma),
                sigma_min: s.number("sigma_min").unwrap_or(d.sigma_min),
                crossover: match s.word("crossover") {
                    Some("per_dof") => Crossover::PerDof,
                    _ => Crossover::Uniform,
                },
                seed,
                parameterization,
                feedback: s.word("feedback") == Some("on"),
                ilqr_steps: s.count("ilqr_steps").unwrap_or(if s.word("feedback") == Some("on") { 4 } else { 0 }),
                cold_generations: s.count("cold_generations").unwrap_or(d.cold_generations),
                dynamics: if kind == "empc" {
                    EvolutionDynamics::Linearized(Discretization::ZeroOrderHold)
                } else {
                    EvolutionDynamics::Nonlinear
                },
                ..d
            };
            let (engine, device, notice) = engine(program, pb.model, &model, &problem, &device)?;
            let generations = settings.generations.max(settings.cold_generations);
            let work = work_notice(
                kind,
                &[settings.population, horizon, problem.substeps, generations],
                "population × horizon × substeps × generations (the first call's)",
            );
            let notice = join_notices(notice, work);
            let c = Evolution::new(model, problem.clone(), settings, engine).map_err(err)?;
            Ok(Built { controller: Box::new(c), problem, device, notice, parameterization })
        }
        "mppi" => {
            let d = MppiSettings::default();
            let settings = MppiSettings {
                samples: o.population.or(s.count("samples")).unwrap_or(d.samples),
                lambda: s.number("lambda").unwrap_or(d.lambda),
                sigma: s.number("sigma").unwrap_or(d.sigma),
                iterations: o.iterations.or(s.count("iterations")).unwrap_or(d.iterations),
                seed,
            };
            let (engine, device, notice) = engine(program, pb.model, &model, &problem, &device)?;
            let work = work_notice(
                kind,
                &[settings.samples, horizon, problem.substeps, settings.iterations],
                "samples × horizon × substeps × iterations",
            );
            let notice = join_notices(notice, work);
            let c = Mppi::new(model, problem.clone(), settings, engine).map_err(err)?;
            Ok(Built {
                controller: Box::new(c),
                problem,
                device,
                notice,
                parameterization: InputParameterization::Full,
            })
        }
        "ddp" => {
            let d = DdpSettings::default();
            let iterations = o.iterations.or(s.count("iterations"));
            let settings = DdpSettings {
                iterations: iterations.unwrap_or(d.iterations),
                cold_iterations: iterations.unwrap_or(d.cold_iterations).max(iterations.unwrap_or(0)),
                tolerance: s.number("tolerance").unwrap_or(d.tolerance),
                regularization: s.number("regularization").unwrap_or(d.regularization),
                constraint: DdpConstraint::BoxQp,
                ..d
            };
            let notice =
                (device == "gpu").then(|| "ddp runs on the CPU (--device gpu applies to sampling solvers)".into());
            let work = work_notice(
                kind,
                &[settings.cold_iterations, horizon, problem.substeps],
                "iterations × horizon × substeps, each step with its Jacobian",
            );
            let notice = join_notices(notice, work);
            let c = DdpMpc::new(model, problem.clone(), settings).map_err(err)?;
            Ok(Built {
                controller: Box::new(c),
                problem,
                device: "cpu".into(),
                notice,
                parameterization: InputParameterization::Full,
            })
        }
        other => Err(SetupError::invalid(
            "solver",
            format!("unknown nonlinear solver `{other}` (use {})", NONLINEAR_SOLVERS.join(", ")),
        )),
    }
}

/// Model steps of one controller call above which the user is told up front what it will cost.
pub const LARGE_CALL_STEPS: f64 = 1e8;

/// A notice when one call of a `kind` controller takes more than [`LARGE_CALL_STEPS`] model steps,
/// the product of `factors` (named by `what`).
fn work_notice(kind: &str, factors: &[usize], what: &str) -> Option<String> {
    let steps: f64 = factors.iter().map(|&f| f as f64).product();
    steps_notice(&format!("one {kind} call"), steps, what)
}

/// A notice when `subject` takes more than [`LARGE_CALL_STEPS`] model steps (`steps`, the product
/// named by `what`), with the time that takes at the 10⁶–10⁷ steps a second the CPU engines reach
/// on the built-in models.
pub fn steps_notice(subject: &str, steps: f64, what: &str) -> Option<String> {
    (steps > LARGE_CALL_STEPS).then(|| {
        format!(
            "notice: {subject} takes about {steps:.1e} model steps ({what}); at the 1e6 to 1e7 steps a \
             second of the CPU engines that is {} to {} — lower them for a faster run",
            duration_words(steps / 1e7),
            duration_words(steps / 1e6)
        )
    })
}

fn duration_words(s: f64) -> String {
    if s < 120.0 {
        format!("{s:.0} s")
    } else if s < 7200.0 {
        format!("{:.0} min", s / 60.0)
    } else if s < 2.0 * 86400.0 {
        format!("{:.0} h", s / 3600.0)
    } else {
        format!("{:.0} days", s / 86400.0)
    }
}

fn join_notices(a: Option<String>, b: Option<String>) -> Option<String> {
    match (a, b) {
        (Some(a), Some(b)) => Some(format!("{a}\n{b}")),
        (a, b) => a.or(b),
    }
}

/// Overrides of a problem's QP (linear MPC) settings (a command line's).
#[derive(Clone, Debug, Default)]
pub struct QpOverrides {
    /// Horizon.
    pub horizon: Option<usize>,
    /// Knots (keeps the problem's kind).
    pub knots: Option<usize>,
    /// `sparse`, `dense` or `partial[:N]`.
    pub formulation: Option<String>,
    /// `clarabel`, `boxqp` or `auto`.
    pub solver: Option<String>,
    /// `zoh` or `euler` (default zoh).
    pub discretization: Option<String>,
}

/// The problem's parameterization with `--knots` applied (keeping the kind), checked against the horizon.
fn knots_override(
    p: InputParameterization,
    knots: Option<usize>,
    horizon: usize,
) -> Result<InputParameterization, SetupError> {
    let parameterization = match (knots, p) {
        (None, p) => p,
        (Some(k), InputParameterization::CubicKnots(_)) => InputParameterization::CubicKnots(k),
        (Some(k), InputParameterization::Hold(_)) => InputParameterization::Hold(k),
        (Some(k), _) => InputParameterization::LinearKnots(k),
    };
    crate::parameterize::interpolation_matrix(parameterization, horizon)
        .map_err(|e| SetupError::invalid("knots", format!("{e} (with the horizon {horizon})")))?;
    Ok(parameterization)
}

/// Linear-MPC settings of `problem`: its `solver qp(dense|sparse|partial, clarabel|box|auto) {
/// block, tolerance, max_iter }` choices, with the overrides applied.
pub fn qp_settings(problem: &ir::Problem, o: &QpOverrides) -> Result<LinearMpcSettings, SetupError> {
    let horizon = o.horizon.unwrap_or(problem.horizon);
    if horizon == 0 {
        return Err(SetupError::invalid("horizon", "the horizon must have at least one step"));
    }
    let parameterization = knots_override(problem.parameterization, o.knots, horizon)?;
    let (qp_args, qp_settings) = if problem.solver.kind == "qp" {
        (problem.solver.args.clone(), problem.solver.settings.clone())
    } else {
        (Vec::new(), Vec::new())
    };
    let s = Settings { pairs: &qp_settings };
    let formulation = match o.formulation.as_deref() {
        Some(f) => f.parse::<Formulation>().map_err(|e| SetupError::invalid("formulation", e.to_string()))?,
        None => match qp_args.iter().map(String::as_str).find(|a| ["dense", "sparse", "partial"].contains(a)) {
            Some("sparse") => Formulation::Sparse,
            Some("partial") => Formulation::Partial(s.count("block").unwrap_or(0)),
            _ => Formulation::Condensed,
        },
    };
    let solver = match &o.solver {
        Some(s) => s.clone(),
        None => match qp_args.iter().map(String::as_str).find(|a| ["clarabel", "box", "auto"].contains(a)) {
            Some("box") => "boxqp".to_string(),
            Some(other) => other.to_string(),
            None => "auto".to_string(),
        },
    };
    if crate::qp::solver_by_name(&solver).is_none() {
        return Err(SetupError::invalid(
            "solver",
            format!("unknown QP solver `{solver}` (use {})", crate::qp::SOLVER_NAMES.join(", ")),
        ));
    }
    let solver_options =
        crate::qp::SolverOptions { tolerance: s.number("tolerance"), max_iter: s.number("max_iter").map(|m| m as u32) };
    let discretization: Discretization = o
        .discretization
        .as_deref()
        .unwrap_or("zoh")
        .parse()
        .map_err(|e: String| SetupError::invalid("discretization", e))?;
    Ok(LinearMpcSettings {
        horizon,
        dt: problem.step,
        parameterization,
        formulation,
        solver,
        solver_options,
        discretization,
        state_bounds: problem.state_bounds.clone(),
        input_bounds: problem.input_bounds.clone(),
        integral: None,
        relinearize_every: 1,
    })
}

/// Linear MPC of problem `pi` with explicit `settings` (from [`qp_settings`], possibly changed)
/// and `model` implementing the problem's model, as a [`Controller`] steering towards
/// `references`; the cost is the problem's, compiled by `ocp_dsl::quadratic`.
pub fn linear_controller<M: Model + 'static>(
    program: &mut ir::Program,
    pi: usize,
    params: Vec<f64>,
    references: Vec<f64>,
    settings: LinearMpcSettings,
    model: M,
) -> Result<Box<dyn Controller>, SetupError> {
    let name = program.problems[pi].name.clone();
    let quad = ocp_dsl::quadratic::quadratic_cost(program, pi)
        .map_err(|e| SetupError::QuadraticCost { problem: name.clone(), source: e })?;
    let source = CostSource::Compiled(CompiledCost {
        stage: quad.stage,
        terminal: quad.terminal,
        params: params.clone(),
        nr: quad.nr,
    });
    let mpc = LinearMpc::new(model, params, source, settings)
        .map_err(|e| SetupError::Problem { problem: name, source: e })?;
    Ok(Box::new(LinearMpcController::new(mpc, references)))
}

/// Builds the QP (linear MPC) controller of problem `pi` with its settings and the overrides,
/// steering towards `references`, with `model` implementing the problem's model; its `problem`
/// carries the same cost for the actual-cost sums of a simulation.
pub fn qp<M: Model + 'static>(
    program: &mut ir::Program,
    pi: usize,
    params: Vec<f64>,
    references: Vec<f64>,
    o: &QpOverrides,
    model: Arc<M>,
) -> Result<Built, SetupError> {
    let pb = program.problems[pi].clone();
    let settings = qp_settings(&pb, o)?;
    let cost = ocp_dsl::cost::cost_kernels(program, pi)
        .map_err(|e| SetupError::Cost { problem: pb.name.clone(), source: e })?;
    let mut problem =
        NonlinearProblem::new(Arc::new(cost), settings.horizon, pb.step, params.clone(), pb.input_bounds.clone());
    problem.references = references.clone();
    problem.state_bounds = pb.state_bounds.clone();
    let parameterization = settings.parameterization;
    let controller = linear_controller(program, pi, params, references, settings, model)?;
    Ok(Built { controller, problem, device: "cpu".into(), notice: None, parameterization })
}

#[cfg(test)]
mod tests {
    use super::work_notice;

    #[test]
    fn large_calls_are_announced_with_their_size_and_time() {
        assert_eq!(work_notice("nempc", &[512, 100, 1, 1], "p × T"), None);
        let n = work_notice("nempc", &[100_000, 100_000, 1, 1], "p × T").expect("1e10 steps");
        assert!(n.contains("1.0e10 model steps") && n.contains("17 min to 3 h"), "{n}");
        let n = work_notice("mppi", &[1_000_000, 1_000, 1, 1_000], "s × T × i").expect("1e12 steps");
        assert!(n.contains("days"), "{n}");
    }
}
