//! Building the nonlinear controllers (EMPC, NEMPC, MPPI, DDP) of a file's problem: the model
//! through the Tape interpreter, the cost compiled by `ocp_dsl::cost`, the settings from the
//! problem's `solver` block with command-line overrides, and the rollout engine — the CPU on all
//! cores, or a GPU through wgpu with a shader generated from the same kernels (falling back to
//! the CPU with a one-line notice when no adapter exists).

use crate::Failure;
use ocp_backends::control::{Controller, NonlinearProblem};
use ocp_backends::ddp::{DdpConstraint, DdpMpc, DdpSettings};
use ocp_backends::discretize::Scheme;
use ocp_backends::lmpc::linearize::Discretization;
use ocp_backends::parameterize::InputParameterization;
use ocp_backends::sampling::{
    CpuEngine, Crossover, Evolution, EvolutionDynamics, EvolutionSettings, GpuEngine, GpuShader, Mppi, MppiSettings,
    RolloutEngine,
};
use ocp_backends::{CompiledModel, TapeKernels};
use ocp_dsl::ir::{self, SettingValue};
use ocp_dsl::kernels::{model_kernels, KernelOptions, ModelKernels};
use std::sync::Arc;

/// The nonlinear solvers.
pub const NONLINEAR_SOLVERS: [&str; 4] = ["empc", "nempc", "mppi", "ddp"];

/// Command-line overrides of a problem's solver settings.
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
    /// `cpu` or `gpu`.
    pub device: Option<String>,
    /// Horizon.
    pub horizon: Option<usize>,
    /// Knots (keeps the problem's kind).
    pub knots: Option<usize>,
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

/// Builds the `kind` controller (one of [`NONLINEAR_SOLVERS`]) of problem `pi` of `program`.
pub fn build(
    program: &mut ir::Program,
    pi: usize,
    kind: &str,
    params: Vec<f64>,
    references: Vec<f64>,
    o: &Overrides,
) -> Result<Built, Failure> {
    let pb = program.problems[pi].clone();
    let model_ir = program.models[pb.model].clone();
    let cost =
        ocp_dsl::cost::cost_kernels(program, pi).map_err(|e| Failure::new(format!("problem {}: {e}", pb.name)))?;
    let kernels =
        model_kernels(&mut program.ctx, &model_ir, &KernelOptions { regressor: false, ..KernelOptions::default() })
            .map_err(|e| Failure::new(format!("model {}: {e}", model_ir.name)))?;
    let own = if pb.solver.kind == kind { pb.solver.settings.as_slice() } else { &[] };
    let s = Settings { pairs: own };
    let horizon = o.horizon.unwrap_or(pb.horizon);
    if horizon == 0 {
        return Err(Failure::new("--horizon: the horizon must have at least one step"));
    }
    let mut problem = NonlinearProblem::new(Arc::new(cost), horizon, pb.step, params, pb.input_bounds.clone());
    problem.references = references;
    problem.state_bounds = pb.state_bounds.clone();
    problem.scheme = match s.word("integrator") {
        Some("euler") => Scheme::Euler,
        _ => Scheme::Rk4,
    };
    let model = Arc::new(CompiledModel::new(TapeKernels::new(kernels.clone())));
    let parameterization = match (o.knots, pb.parameterization) {
        (None, p) => p,
        (Some(k), InputParameterization::CubicKnots(_)) => InputParameterization::CubicKnots(k),
        (Some(k), InputParameterization::Hold(_)) => InputParameterization::Hold(k),
        (Some(k), _) => InputParameterization::LinearKnots(k),
    };
    if let Err(e) = ocp_backends::parameterize::interpolation_matrix(parameterization, horizon) {
        return Err(Failure::new(format!("--knots/--horizon: {e}")));
    }
    let seed = o.seed.or(s.count("seed").map(|v| v as u64)).unwrap_or(0);
    let device = o.device.clone().or(s.word("device").map(str::to_string)).unwrap_or_else(|| "cpu".into());
    if device != "cpu" && device != "gpu" {
        return Err(Failure::new(format!("--device: expected cpu or gpu, got `{device}`")));
    }
    let err = |e: ocp_backends::control::MpcError| Failure::new(format!("problem {}: {e}", pb.name));
    match kind {
        "empc" | "nempc" => {
            let d = EvolutionSettings::default();
            let population = o.population.or(s.count("population")).unwrap_or(d.population);
            let settings = EvolutionSettings {
                population,
                parents: s.count("parents").unwrap_or(d.parents.min(population.saturating_sub(1)).max(1)),
                generations: o.generations.or(s.count("generations")).unwrap_or(d.generations),
                sigma: s.number("sigma").unwrap_or(d.sigma),
                crossover: match s.word("crossover") {
                    Some("per_dof") => Crossover::PerDof,
                    _ => Crossover::Uniform,
                },
                seed,
                parameterization,
                dynamics: if kind == "empc" {
                    EvolutionDynamics::Linearized(Discretization::ZeroOrderHold)
                } else {
                    EvolutionDynamics::Nonlinear
                },
                ..d
            };
            let (engine, device, notice) = engine(&model, &kernels, &problem, &device)?;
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
            let (engine, device, notice) = engine(&model, &kernels, &problem, &device)?;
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
            drop(model);
            let c =
                DdpMpc::new(CompiledModel::new(TapeKernels::new(kernels)), problem.clone(), settings).map_err(err)?;
            Ok(Built {
                controller: Box::new(c),
                problem,
                device: "cpu".into(),
                notice,
                parameterization: InputParameterization::Full,
            })
        }
        other => {
            Err(Failure::new(format!("unknown nonlinear solver `{other}` (use {})", NONLINEAR_SOLVERS.join(", "))))
        }
    }
}

/// An engine, where it runs, and the fallback notice if any.
type EngineChoice = (Box<dyn RolloutEngine>, String, Option<String>);

/// The rollout engine for `device`: the GPU when asked for and available, else the CPU.
fn engine(
    model: &Arc<Interpreted>,
    kernels: &ModelKernels,
    problem: &NonlinearProblem,
    device: &str,
) -> Result<EngineChoice, Failure> {
    let cpu = || -> Box<dyn RolloutEngine> { Box::new(CpuEngine::new(model.clone())) };
    if device != "gpu" {
        let e = cpu();
        let d = e.describe();
        return Ok((e, d, None));
    }
    let src = ocp_codegen::rollout::emit_rollout_shader(kernels, &problem.cost, &Default::default())
        .map_err(|e| Failure::new(format!("the rollout shader could not be generated: {e}")))?;
    let shader = GpuShader {
        source: src.source,
        nx: src.nx,
        nu: src.nu,
        np: src.np,
        nr: src.nr,
        model_entry: src.model_entry,
        model_passes: src.model_passes,
        affine_entry: src.affine_entry,
        workgroup_size: src.workgroup_size,
    };
    match GpuEngine::new(shader) {
        Ok(g) => {
            let d = g.describe();
            Ok((Box::new(g), d, None))
        }
        Err(e) => {
            let c = cpu();
            let d = c.describe();
            Ok((c, d, Some(format!("notice: {e}; running the rollouts on the CPU instead"))))
        }
    }
}
