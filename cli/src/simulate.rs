//! `ocp simulate FILE`: a closed-loop run of a problem's controller against its scenario's
//! simulated plant (see [`crate::closed_loop`]), with the metrics table, the trajectory CSV, a
//! JSON summary and plots.

use crate::closed_loop::{self, OutcomeFiles, RunOptions};
use crate::controllers::{QpOverrides, SamplingFlags};
use crate::eval::{load_with_consts, parameter_values};
use crate::source;
use crate::Failure;
use ocp_dsl::ir;
use std::path::PathBuf;

/// Arguments of `ocp simulate`.
#[derive(clap::Args, Clone)]
pub struct SimulateArgs {
    /// The .ocp file.
    #[arg(value_name = "FILE")]
    file: PathBuf,
    /// The problem (default: the file's only or first problem with a scenario).
    #[arg(long, value_name = "NAME")]
    problem: Option<String>,
    /// The scenario (default: the problem's first; without one, 5 s from rest towards the
    /// problem's references).
    #[arg(long, value_name = "NAME")]
    scenario: Option<String>,
    /// qp, empc, nempc, mppi or ddp (default: the problem's solver).
    #[arg(long, value_name = "KIND")]
    controller: Option<String>,
    /// Output folder for trajectory.csv, summary.json and the plots (default
    /// `ocp-out/<scenario>-<controller>`).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print the JSON summary instead of the table.
    #[arg(long)]
    json: bool,
    /// Parameter (or constant) overrides of the controller's model, e.g. `--p m=1.2`.
    #[arg(long, value_name = "NAME=VALUE,...", allow_hyphen_values = true)]
    p: Vec<String>,
    /// Simulated seconds (default: the scenario's duration).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Plant integration rate in Hz (default: the scenario's, else 1000).
    #[arg(long, value_name = "HZ")]
    plant_rate: Option<f64>,
    /// Horizon.
    #[arg(long, value_name = "T")]
    horizon: Option<usize>,
    /// Knots.
    #[arg(long, value_name = "N")]
    knots: Option<usize>,
    /// QP formulation (sparse, dense, partial[:N]).
    #[arg(long, value_name = "KIND")]
    formulation: Option<String>,
    /// Settings of the sampling and DDP controllers.
    #[command(flatten)]
    sampling: SamplingFlags,
}

/// Runs `ocp simulate`.
pub fn run(args: &SimulateArgs) -> Result<(), Failure> {
    let (loaded, rest) = load_with_consts(&args.file, &args.p)?;
    let Some(mut program) = loaded.checked.program else {
        return Err(Failure::new(format!("{} has errors; fix them first (see `ocp check`)", loaded.name)));
    };
    let pi = match (&args.problem, &args.scenario) {
        (None, Some(sname)) => match program.scenarios.iter().find(|s| &s.name == sname) {
            Some(s) => s.problem,
            None => crate::plan::pick_problem(&loaded.name, &program, None)?,
        },
        (None, None) if !program.scenarios.is_empty() && program.problems.len() > 1 => program.scenarios[0].problem,
        (p, _) => crate::plan::pick_problem(&loaded.name, &program, p.as_deref())?,
    };
    let si = closed_loop::pick_scenario(&program, pi, args.scenario.as_deref())?;
    let model: ir::Model = program.models[program.problems[pi].model].clone();
    let params = parameter_values(&model, &rest)?;
    if let Some(d) = args.duration {
        if !(d.is_finite() && d > 0.0) {
            return Err(Failure::new(format!("--duration: expected a positive number of seconds, got {d}")));
        }
    }
    let o = RunOptions {
        controller: args.controller.clone(),
        overrides: args.sampling.overrides(args.horizon, args.knots),
        qp: QpOverrides {
            horizon: args.horizon,
            knots: args.knots,
            formulation: args.formulation.clone(),
            solver: None,
            discretization: None,
        },
        time_scale: 1.0,
        plant_rate: args.plant_rate,
        duration: args.duration,
    };
    if let Some(out) = &args.out {
        closed_loop::writable_dir(out)?;
    }
    let outcome = closed_loop::run(&mut program, pi, si, params, &o)?;
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("ocp-out").join(format!("{}-{}", outcome.scenario, outcome.controller)));
    let (files, warnings) = outcome.write(&dir, "")?;
    for w in warnings.iter().collect::<std::collections::BTreeSet<_>>() {
        source::eprint(&format!("warning: {w}\n"));
    }
    if args.json {
        source::print(&(serde_json::to_string_pretty(&outcome.json(&files)).unwrap_or_default() + "\n"));
    } else {
        let mut text = outcome.table();
        text.push_str(&format!("  wrote {} files to {}\n", files.len(), dir.display()));
        source::print(&text);
    }
    Ok(())
}
