//! The command line's side of building a problem's controller: the flags of the sampling and DDP
//! solvers, the GPU rollout engine (a shader generated from the same kernels, falling back to the
//! CPU with a one-line notice when no adapter exists), and the errors as [`Failure`]s. The
//! construction itself — solver, settings, cost, parameterization — is `ocp_backends::setup`'s,
//! shared with the crates `ocp build` writes.

use crate::Failure;
use ocp_backends::control::{Controller, NonlinearProblem};
use ocp_backends::lmpc::LinearMpcSettings;
use ocp_backends::sampling::{CpuEngine, FallbackEngine, GpuEngine, GpuOptions, RolloutEngine};
use ocp_backends::setup::{self, EngineChoice, SetupError};
pub use ocp_backends::setup::{qp_settings, Built, Overrides, QpOverrides, NONLINEAR_SOLVERS};
use ocp_backends::{CompiledModel, Model, TapeKernels};
use ocp_dsl::ir;
use std::sync::Arc;

impl From<SetupError> for Failure {
    fn from(e: SetupError) -> Failure {
        Failure::new(e.to_string())
    }
}

/// The command-line flags of the sampling and DDP solvers (`ocp plan`, `ocp simulate`).
#[derive(clap::Args, Clone, Debug, Default)]
pub struct SamplingFlags {
    /// Population (empc, nempc) or samples (mppi). Default: the problem's setting, else 512 / 500.
    #[arg(long, value_name = "N")]
    pub population: Option<usize>,
    /// Generations per step (empc, nempc). Default: the problem's setting, else 1.
    #[arg(long, value_name = "N")]
    pub generations: Option<usize>,
    /// Iterations per step (mppi, ddp). Default: the problem's setting, else 1 (mppi) or 100 (ddp, cold).
    #[arg(long, value_name = "N")]
    pub iterations: Option<usize>,
    /// Seed of the random streams (empc, nempc, mppi). Default: the problem's, else 0.
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    /// Where rollouts run: cpu (all cores), gpu (wgpu, lavapipe included; falls back to the CPU
    /// with a notice when there is no adapter) or auto (a hardware GPU if there is one, else the
    /// CPU). Default: the problem's, else cpu.
    #[arg(long, value_name = "cpu|gpu|auto")]
    pub device: Option<String>,
}

impl SamplingFlags {
    /// These flags with `--horizon` and `--knots` as the builder's overrides.
    pub fn overrides(&self, horizon: Option<usize>, knots: Option<usize>) -> Overrides {
        Overrides {
            population: self.population,
            generations: self.generations,
            iterations: self.iterations,
            seed: self.seed,
            device: self.device.clone(),
            horizon,
            knots,
            compiled_cost: None,
        }
    }
}

type Interpreted = CompiledModel<TapeKernels>;

/// The model of problem `pi` through the Tape interpreter.
pub fn interpreted(program: &mut ir::Program, pi: usize) -> Result<Arc<Interpreted>, Failure> {
    Ok(setup::interpreted(program, pi)?)
}

/// Builds the `kind` controller (one of [`NONLINEAR_SOLVERS`]) of problem `pi` of `program`,
/// with the model through the Tape interpreter.
pub fn build(
    program: &mut ir::Program,
    pi: usize,
    kind: &str,
    params: Vec<f64>,
    references: Vec<f64>,
    o: &Overrides,
) -> Result<Built, Failure> {
    let model = interpreted(program, pi)?;
    build_with(program, pi, kind, params, references, o, model)
}

/// [`build`] with a given implementation of the problem's model (generated Rust, say); the GPU
/// shader is still generated from the file's kernels.
pub fn build_with<M: Model + 'static>(
    program: &mut ir::Program,
    pi: usize,
    kind: &str,
    params: Vec<f64>,
    references: Vec<f64>,
    o: &Overrides,
    model: Arc<M>,
) -> Result<Built, Failure> {
    Ok(setup::nonlinear(program, pi, kind, params, references, o, model, engine)?)
}

/// Linear MPC of problem `pi` with explicit `settings` (see `ocp_backends::setup::linear_controller`).
pub fn linear_controller<M: Model + 'static>(
    program: &mut ir::Program,
    pi: usize,
    params: Vec<f64>,
    references: Vec<f64>,
    settings: LinearMpcSettings,
    model: M,
) -> Result<Box<dyn Controller>, Failure> {
    Ok(setup::linear_controller(program, pi, params, references, settings, model)?)
}

/// The rollout engine for `device`: the GPU when asked for and available (for `auto`, only a
/// hardware one), else the CPU.
pub fn engine<M: Model + 'static>(
    program: &mut ir::Program,
    model_index: usize,
    model: &Arc<M>,
    problem: &NonlinearProblem,
    device: &str,
) -> Result<EngineChoice, SetupError> {
    let cpu = || -> Box<dyn RolloutEngine> { Box::new(CpuEngine::new(model.clone())) };
    if device == "cpu" {
        return setup::cpu_engine(program, model_index, model, problem, device);
    }
    let auto = device == "auto";
    // One probe: `auto` wants a hardware adapter; on a software one (lavapipe) the model step is one
    // dispatch per evaluation, since llvmpipe stops all loops of an invocation after 65 535
    // iterations, which a whole rollout in one dispatch can exceed.
    let adapter = GpuEngine::probe(&GpuOptions::default());
    if auto && !adapter.as_ref().is_ok_and(|a| !a.software) {
        let e = cpu();
        let d = e.describe();
        return Ok((e, d, None));
    }
    let software = adapter.is_ok_and(|a| a.software);
    let kernels = setup::kernels_of(program, model_index)?;
    let rollout_options = ocp_codegen::RolloutOptions {
        passes_above_ops: if software { 0 } else { ocp_codegen::RolloutOptions::default().passes_above_ops },
        ..Default::default()
    };
    let src = ocp_codegen::rollout::emit_rollout_shader(&kernels, &problem.cost, &rollout_options)
        .map_err(|e| SetupError::invalid("device", format!("the rollout shader could not be generated: {e}")))?;
    let options = GpuOptions { hardware_only: auto, ..GpuOptions::default() };
    match GpuEngine::with_options(src, &options) {
        Ok(g) => {
            let d = g.describe();
            // A GPU that fails mid-run hands over to the CPU (the step's status says so).
            Ok((Box::new(FallbackEngine::new(Box::new(g), cpu())), d, None))
        }
        Err(e) => {
            let c = cpu();
            let d = c.describe();
            let notice = (!auto).then(|| format!("notice: {e}; running the rollouts on the CPU instead"));
            Ok((c, d, notice))
        }
    }
}
