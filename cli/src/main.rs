//! The `ocp` command-line tool.
//!
//! Commands:
//! * `ocp check FILE...`: parse and elaborate `.ocp` files, print diagnostics and a one-line
//!   summary of every model, problem and scenario;
//! * `ocp eval FILE --x … [--u …] [--p …] [--json]`: evaluate a free-form model's ẋ = f(x, u, p)
//!   and its Jacobians A = ∂f/∂x, B = ∂f/∂u at a point, through a compiled Tape;
//!   `ocp eval FILE --q … [--qd …] [--tau …] [--p …] [--json]` (or `--x`/`--u` as the full state
//!   and input vectors): a mechanical model's M, C, C q̇, g, D q̇, K q, τ and q̈;
//! * `ocp export FILE --what dynamics|mass|coriolis|gravity|regressor --format
//!   rust|c|latex|sympy|json`: one quantity of a model as source text;
//! * `ocp build FILE --out DIR`: a standalone controller crate with the model compiled to Rust;
//! * `ocp plan FILE --x0 … --goal …`: one linear-MPC solve of the file's problem (linearize,
//!   discretize, formulate as a QP — dense, sparse or partially condensed — and solve), or with
//!   `--solver empc|nempc|mppi|ddp` one step of that nonlinear controller (CPU or `--device gpu`);
//! * `ocp experiment qp-scaling`: the chapter-5 solve-time study on n-link planar robots;
//! * `ocp simulate FILE`: a closed-loop run of a problem's controller against its scenario's
//!   plant, with metrics, CSV, JSON and plots;
//! * `ocp experiment knots|horizon|robustness|scaling|swingup`: the closed-loop studies of
//!   chapters 5 and 6;
//! * `ocp demo`: the orange arm following Table 4.2's step commands with QP MPC and NEMPC.
//!
//! Exit codes: 0 success, 1 invalid input (a file with errors, bad values, an unknown name),
//! 2 usage error (from clap). No input makes the tool panic.

mod build;
mod check;
mod closed_loop;
mod controllers;
mod demo;
mod eval;
mod experiment;
mod export;
mod plan;
mod private_dir;
mod simulate;
mod source;
mod studies;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "ocp", version, about = "Model predictive control toolchain for soft and high-DoF robots")]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Budget of the symbolic derivations in expression nodes and operands (about 60 bytes each;
    /// default 10,000,000, the orange arm needs 0.28 million); a model that needs more is refused.
    #[arg(long, global = true, value_name = "NODES")]
    symbolic_nodes: Option<usize>,
}

#[derive(Subcommand)]
enum Command {
    /// Check .ocp files: print diagnostics and one summary line per model, problem and scenario.
    Check {
        /// The files to check.
        #[arg(required = true, value_name = "FILE")]
        files: Vec<PathBuf>,
    },
    /// Evaluate a model at a point: a free-form model's ẋ = f(x, u, p) and Jacobians A = ∂f/∂x,
    /// B = ∂f/∂u (--x, --u); a mechanical model's M, C, C q̇, g, D q̇, K q, τ and
    /// q̈ = M⁻¹(τ − C q̇ − g − D q̇ − K q) (--q, --qd, --tau, or --x/--u as full state and inputs).
    #[command(after_help = "Mechanical models: --q is required unless --x gives the full state [q, qd, actuator \
states]; --qd, actuator states and inputs default to zeros. --tau is only for torque actuators (the same as --u \
there); impedance and pressure actuators take their inputs (q_cmd, p_ref) via --u. --json keys: model, \
states, inputs, x, u, q, qd, parameters, M, C (row-major), Cqd, g, damping, spring, tau, actuator_rates, qdd, xdot.")]
    Eval(eval::EvalArgs),
    /// Export a quantity of a model (dynamics, mass, coriolis, gravity, regressor) as Rust, C,
    /// LaTeX, SymPy or JSON.
    Export(export::ExportArgs),
    /// Write a standalone controller crate for a model (and its problem): generated Rust
    /// kernels, the model wired to ocp-backends, an example and a test.
    Build(build::BuildArgs),
    /// One MPC solve of a problem from a state: by default linearize the model at x0, discretize,
    /// formulate the problem as a QP (dense, sparse or partially condensed) and solve it; with
    /// --solver empc|nempc|mppi|ddp (or a problem asking for one) one cold-started step of that
    /// nonlinear controller.
    #[command(after_help = "QP solvers need a cost quadratic in states and inputs; the nonlinear solvers take any \
cost (wrapped angles, if, abs). --goal is a state; it sets the problem's references named after state groups \
(q_goal, q_ref, q_des, q_cmd or goal_q for a state group q) and scales EMPC/NEMPC's mutation noise. \
JSON keys: model, problem, inputs, u0, plan (inputs per step), objective (for sampling solvers the best rollout's \
cost), status (solved, recovered, not_converged, infeasible, failed), message, solve_time_s, linearize_time_s, iterations, \
solver, horizon, knots; QP solves add assembly_time_s and formulation, nonlinear ones device (where the rollouts \
ran). Exit status: 0 solved or recovered (a fallback finished the step: the CPU for a GPU that failed); 2 not converged (an iteration cap, a regularization limit, reduced accuracy or most \
rollouts diverged: the plan is still the solver's); 3 infeasible; 4 failed (3 and 4 apply a safe input); 1 an \
error in the input, before any step. The JSON or table is printed in every case but 1.")]
    Plan(plan::PlanArgs),
    /// Simulate a problem's controller in closed loop against its scenario's plant (parameter
    /// mismatch, disturbances, noise): metrics table (rise time, overshoot, settling, steady-state
    /// error, ITAE, actual cost, solve times), trajectory CSV, JSON summary and plots.
    Simulate(simulate::SimulateArgs),
    /// Reproduce a study of the dissertation: knots (Fig. 5.2), horizon (Fig. 5.3), robustness
    /// (Tables 5.1, 5.2), scaling (Figs. 5.12-5.14), swingup (Table 6.1), qp-scaling (chapter 5's
    /// QP solve times on n-link planar robots for the four formulations).
    Experiment(experiment::ExperimentArgs),
    /// The built-in example: the 24-state orange arm follows Table 4.2's step commands with
    /// parameterized QP MPC and with NEMPC; Table 4.3's metrics for both, trajectories and plots.
    Demo(demo::DemoArgs),
}

/// A failure of a command that has not been reported yet: printed as `error: …`, exit code 1.
/// An empty message means the details (e.g. diagnostics) were already printed.
#[derive(Debug)]
pub struct Failure(pub String);

impl Failure {
    /// A failure with message `msg`.
    pub fn new(msg: impl Into<String>) -> Failure {
        Failure(msg.into())
    }
}

/// Stack size of the thread doing the work: parsing and elaboration recurse on expression
/// nesting, and a deeply nested (or malicious) file must not overflow the 8 MiB main stack.
const WORK_STACK: usize = 512 << 20;

fn main() -> ExitCode {
    // Mesa's Vulkan drivers print "error: XDG_RUNTIME_DIR is invalid or not set" when the GPU
    // engine probes for an adapter without one (CI, containers, ssh); give them a harmless value.
    // Set before any thread exists.
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir());
    }
    let cli = Cli::parse();
    match std::thread::Builder::new().name("ocp".into()).stack_size(WORK_STACK).spawn(move || execute(cli)) {
        Ok(handle) => match handle.join() {
            Ok(code) => code,
            // The panic message has been printed by the hook; exit as an unjoined panic would.
            Err(_) => ExitCode::from(101),
        },
        Err(_) => execute(Cli::parse()),
    }
}

fn execute(cli: Cli) -> ExitCode {
    source::set_symbolic_nodes(cli.symbolic_nodes);
    let result = match cli.command {
        Command::Check { files } => check::run(&files),
        Command::Eval(args) => eval::run(&args),
        Command::Export(args) => export::run(&args),
        Command::Build(args) => build::run(&args),
        Command::Plan(args) => match plan::run(&args) {
            Ok(code) => return code,
            Err(f) => Err(f),
        },
        Command::Simulate(args) => simulate::run(&args),
        Command::Experiment(args) => experiment::run(&args),
        Command::Demo(args) => demo::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure(msg)) => {
            if !msg.is_empty() {
                source::eprint(&format!("error: {msg}\n"));
            }
            ExitCode::FAILURE
        }
    }
}
