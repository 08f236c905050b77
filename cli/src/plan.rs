//! `ocp plan`: one linear-MPC solve of a file's problem from a given state — linearize the model
//! at x₀ (and the previous input), discretize by zero-order hold, formulate the problem's cost,
//! bounds and input parameterization as a QP (condensed, sparse or partially condensed), solve
//! it, and print the first input and the plan.
//!
//! The problem's cost must be quadratic in states and inputs (checked symbolically); the goal is
//! given as a state (`--goal`, mapped onto the problem's references by name: a reference group
//! `q_goal`, `q_ref`, `q_des`, `q_cmd` or `goal_q` of a state group `q`'s length stands for that
//! group) or as reference assignments (`--r name=v1,v2`).

use crate::controllers::{self, qp_settings, QpOverrides, SamplingFlags, NONLINEAR_SOLVERS};
use crate::eval::{load_with_consts, parameter_values, parse_values};
use crate::source;
use crate::Failure;
use ocp_backends::lmpc::cost::{CompiledCost, CostSource};
use ocp_backends::lmpc::{LinearMpc, LinearMpcSettings, MpcStatus};
use ocp_backends::parameterize::InputParameterization;
use ocp_backends::setup::tracked_group;
use ocp_backends::{interpret, Model};
use ocp_dsl::ir;
use ocp_dsl::kernels::KernelOptions;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `ocp plan`.
#[derive(clap::Args, Clone)]
pub struct PlanArgs {
    /// The .ocp file.
    #[arg(value_name = "FILE")]
    file: PathBuf,
    /// The problem (needed when the file defines several).
    #[arg(long, value_name = "NAME")]
    problem: Option<String>,
    /// The initial state x₀ in the model's state order, comma-separated.
    #[arg(long, value_name = "V1,V2,...", allow_hyphen_values = true)]
    x0: String,
    /// The goal state in the model's state order (mapped onto the problem's references by name).
    #[arg(long, value_name = "V1,V2,...", allow_hyphen_values = true)]
    goal: Option<String>,
    /// Reference values `name=v1,v2,...` (a whole reference group), repeatable; overrides --goal.
    #[arg(long = "r", value_name = "NAME=V1,V2,...", allow_hyphen_values = true)]
    references: Vec<String>,
    /// The input applied before this step, u₋₁ (zeros if not given; the linearization input).
    #[arg(long, value_name = "V1,V2,...", allow_hyphen_values = true)]
    u_prev: Option<String>,
    /// Parameter overrides `name=value` (a `const` of the file, such as `n`, changes the model).
    #[arg(long, value_name = "NAME=VALUE,...", allow_hyphen_values = true)]
    p: Vec<String>,
    /// Horizon T (the problem's if not given).
    #[arg(long, value_name = "T")]
    horizon: Option<usize>,
    /// QP formulation: dense (condensed), sparse, partial (blocks of about the knot spacing) or
    /// partial:N (blocks of N stages). Default: the problem's `solver qp(...)` choice, else dense.
    #[arg(long, value_name = "KIND")]
    formulation: Option<String>,
    /// Number of knots (keeps the problem's interpolation kind; `full` problems get linear knots).
    #[arg(long, value_name = "P")]
    knots: Option<usize>,
    /// Solver: a QP solver (clarabel, boxqp — dense QPs with bounds on the knots only — or auto)
    /// for the linearized problem, or a nonlinear one: empc (evolutionary, linearized dynamics),
    /// nempc (evolutionary, the model's nonlinear step), mppi or ddp (iLQR with box constraints).
    /// Default: the problem's `solver` choice.
    #[arg(long, value_name = "NAME")]
    solver: Option<String>,
    /// Settings of the sampling and DDP solvers.
    #[command(flatten)]
    sampling: SamplingFlags,
    /// Discretization of the linearized model: zoh (exact, default) or euler.
    #[arg(long, value_name = "KIND", default_value = "zoh")]
    discretization: String,
    /// Print one JSON object (keys u0, plan, objective, status, solve_time_s, assembly_time_s,
    /// linearize_time_s, iterations, message, formulation, solver, horizon, knots, inputs).
    #[arg(long)]
    json: bool,
}

struct Setup {
    model_name: String,
    problem_name: String,
    inputs: Vec<String>,
    settings: LinearMpcSettings,
    refs: Vec<f64>,
}

/// The exit code of `ocp plan` for a step that ended with `status` (documented in `--help`): 0
/// solved (or recovered: a fallback, such as the CPU for a failed GPU, finished it), 2 not
/// converged (the plan is still applied), 3 infeasible, 4 failed; 1 is a usage or input error,
/// before any step.
pub fn exit_code(status: &MpcStatus) -> ExitCode {
    ExitCode::from(match status {
        MpcStatus::Solved | MpcStatus::Recovered(_) => 0,
        MpcStatus::NotConverged(_) => 2,
        MpcStatus::Infeasible { .. } => 3,
        MpcStatus::Failed(_) => 4,
    })
}

/// Runs `ocp plan`; the exit code says how the step ended ([`exit_code`]).
pub fn run(args: &PlanArgs) -> Result<ExitCode, Failure> {
    let (loaded, rest) = load_with_consts(&args.file, &args.p)?;
    let Some(mut program) = loaded.checked.program else {
        return Err(Failure::new(format!("{} has errors; fix them first (see `ocp check`)", loaded.name)));
    };
    let pi = pick_problem(&loaded.name, &program, args.problem.as_deref())?;
    let problem = program.problems[pi].clone();
    let model = program.models[problem.model].clone();
    let nonlinear = match args.solver.as_deref() {
        Some(k) if NONLINEAR_SOLVERS.contains(&k) => Some(k.to_string()),
        Some(_) => None,
        None => NONLINEAR_SOLVERS.contains(&problem.solver.kind.as_str()).then(|| problem.solver.kind.clone()),
    };
    if !problem.constraints.is_empty() {
        return Err(Failure::new(format!(
            "problem {} has general constraints; the solvers take state and input bounds only so far \
             (write them as `x in [lo, hi]` bounds)",
            problem.name
        )));
    }
    if nonlinear.is_none() {
        for (flag, given) in [
            ("--population", args.sampling.population.is_some()),
            ("--generations", args.sampling.generations.is_some()),
            ("--iterations", args.sampling.iterations.is_some()),
            ("--seed", args.sampling.seed.is_some()),
            ("--device", args.sampling.device.is_some()),
        ] {
            if given {
                return Err(Failure::new(format!(
                    "{flag} applies to the nonlinear solvers ({}); this plan uses a QP",
                    NONLINEAR_SOLVERS.join(", ")
                )));
            }
        }
    }
    let params = parameter_values(&model, &rest)?;
    let nx = model.states.vars.len();
    let x0 = parse_values("--x0", &args.x0)?;
    if x0.len() != nx {
        return Err(crate::eval::dimension_error("--x0", x0.len(), "state", &model.name, &model.states.vars));
    }
    let u_prev = match &args.u_prev {
        Some(t) => {
            let u = parse_values("--u-prev", t)?;
            if u.len() != model.inputs.vars.len() {
                return Err(crate::eval::dimension_error(
                    "--u-prev",
                    u.len(),
                    "input",
                    &model.name,
                    &model.inputs.vars,
                ));
            }
            u
        }
        None => vec![0.0; model.inputs.vars.len()],
    };
    let refs = reference_values(&model, &problem, args)?;
    if let Some(kind) = nonlinear {
        return run_nonlinear(args, &mut program, pi, &kind, params, refs, x0, u_prev);
    }
    let quad = ocp_dsl::quadratic::quadratic_cost(&mut program, pi)
        .map_err(|e| Failure::new(format!("problem {}: {e}", problem.name)))?;
    let compiled = interpret(&mut program, &model, &KernelOptions { regressor: false, ..KernelOptions::default() })
        .map_err(|e| Failure::new(format!("model {}: {e}", model.name)))?;
    let setup = settings(&problem, &model, args, refs)?;
    let cost = CostSource::Compiled(CompiledCost {
        stage: quad.stage,
        terminal: quad.terminal,
        params: params.clone(),
        nr: quad.nr,
    });
    let mut mpc =
        LinearMpc::new(compiled, params, cost, setup.settings.clone()).map_err(|e| Failure::new(e.to_string()))?;
    mpc.set_last_input(&u_prev);
    let step = mpc.step(&x0, &setup.refs);
    let nu = mpc.model().info().nu();
    let report = Report { setup: &setup, step: &step, nu };
    source::print(&if args.json { report.json() } else { report.table() });
    Ok(exit_code(&step.status))
}

pub(crate) fn pick_problem(file: &str, program: &ir::Program, wanted: Option<&str>) -> Result<usize, Failure> {
    let names: Vec<&str> = program.problems.iter().map(|p| p.name.as_str()).collect();
    match wanted {
        Some(w) => names.iter().position(|n| *n == w).ok_or_else(|| {
            Failure::new(format!(
                "{file} has no problem `{w}`; problems: {}",
                if names.is_empty() { "none".into() } else { names.join(", ") }
            ))
        }),
        None => match names.len() {
            0 => Err(Failure::new(format!(
                "{file} has no problem block; `ocp plan` needs one (see models/nlink_planar.ocp)"
            ))),
            1 => Ok(0),
            _ => Err(Failure::new(format!(
                "{file} has several problems ({}); choose one with --problem",
                names.join(", ")
            ))),
        },
    }
}

fn reference_values(model: &ir::Model, problem: &ir::Problem, args: &PlanArgs) -> Result<Vec<f64>, Failure> {
    let mut refs: Vec<f64> = problem.references.iter().map(|r| r.default).collect();
    let group_names: Vec<&str> = problem.reference_groups.iter().map(|g| g.name.as_str()).collect();
    if let Some(goal) = &args.goal {
        let g = parse_values("--goal", goal)?;
        if g.len() != model.states.vars.len() {
            return Err(crate::eval::dimension_error("--goal", g.len(), "state", &model.name, &model.states.vars));
        }
        let mut mapped = 0;
        for rg in &problem.reference_groups {
            if let Some(sg) = tracked_group(rg, &model.states) {
                for i in 0..rg.size() {
                    refs[rg.start + i] = g[sg.start + i];
                }
                mapped += 1;
            }
        }
        if mapped == 0 && !problem.reference_groups.is_empty() {
            return Err(Failure::new(format!(
                "--goal: no reference of problem {} is named after a state (like q_goal for q); set them with --r NAME=VALUES \
                 (references: {})",
                problem.name,
                group_names.join(", ")
            )));
        }
    }
    for item in &args.references {
        let Some((name, values)) = item.split_once('=') else {
            return Err(Failure::new(format!("--r: expected NAME=V1,V2,..., got `{item}`")));
        };
        let Some(rg) = problem.reference_groups.iter().find(|g| g.name == name.trim()) else {
            return Err(Failure::new(format!(
                "--r: problem {} has no reference `{}`; references: {}",
                problem.name,
                name.trim(),
                if group_names.is_empty() { "none".into() } else { group_names.join(", ") }
            )));
        };
        let v = parse_values("--r", values)?;
        if v.len() != rg.size() {
            return Err(Failure::new(format!(
                "--r: reference {} has {} entries, {} given",
                rg.name,
                rg.size(),
                v.len()
            )));
        }
        refs[rg.start..rg.start + rg.size()].copy_from_slice(&v);
    }
    Ok(refs)
}

fn settings(problem: &ir::Problem, model: &ir::Model, args: &PlanArgs, refs: Vec<f64>) -> Result<Setup, Failure> {
    let o = QpOverrides {
        horizon: args.horizon,
        knots: args.knots,
        formulation: args.formulation.clone(),
        solver: args.solver.clone(),
        discretization: Some(args.discretization.clone()),
    };
    Ok(Setup {
        model_name: model.name.clone(),
        problem_name: problem.name.clone(),
        inputs: model.inputs.vars.iter().map(|v| v.name.clone()).collect(),
        settings: qp_settings(problem, &o)?,
        refs,
    })
}

struct Report<'a> {
    setup: &'a Setup,
    step: &'a ocp_backends::lmpc::ControlStep,
    nu: usize,
}

fn num(v: f64) -> String {
    crate::eval::num(v)
}

fn array(v: &[f64]) -> String {
    format!("[{}]", v.iter().map(|x| num(*x)).collect::<Vec<_>>().join(", "))
}

fn param_name(p: InputParameterization) -> String {
    match p {
        InputParameterization::Full => "full".into(),
        InputParameterization::LinearKnots(k) => format!("knots({k}, linear)"),
        InputParameterization::CubicKnots(k) => format!("knots({k}, cubic)"),
        InputParameterization::Hold(k) => format!("hold({k})"),
    }
}

impl Report<'_> {
    fn solver_name(&self) -> String {
        self.setup.settings.solver.clone()
    }

    fn json(&self) -> String {
        let st = self.step;
        let plan: Vec<String> = st.plan.chunks(self.nu.max(1)).map(array).collect();
        let obj = if st.objective.is_finite() { num(st.objective) } else { "null".into() };
        let s = &self.setup.settings;
        format!(
            "{{\"model\": {}, \"problem\": {}, \"inputs\": [{}], \"u0\": {}, \"plan\": [{}], \"objective\": {obj}, \"status\": \"{}\", \
             \"message\": {}, \"solve_time_s\": {}, \"assembly_time_s\": {}, \"linearize_time_s\": {}, \"iterations\": {}, \
             \"formulation\": \"{}\", \"solver\": \"{}\", \"horizon\": {}, \"knots\": \"{}\"}}\n",
            serde_json::Value::from(self.setup.model_name.clone()),
            serde_json::Value::from(self.setup.problem_name.clone()),
            self.setup.inputs.iter().map(|n| serde_json::Value::from(n.clone()).to_string()).collect::<Vec<_>>().join(", "),
            array(&st.u),
            plan.join(", "),
            st.status.word(),
            serde_json::Value::from(st.status.to_string()),
            num(st.solve_time_s),
            num(st.assembly_time_s),
            num(st.linearize_time_s),
            st.iterations,
            s.formulation,
            self.solver_name(),
            s.horizon,
            param_name(s.parameterization),
        )
    }

    fn table(&self) -> String {
        let st = self.step;
        let s = &self.setup.settings;
        let mut out = format!(
            "problem {} for {}: horizon {} × {} s, {}, {} formulation, {} solver\n",
            self.setup.problem_name,
            self.setup.model_name,
            s.horizon,
            s.dt,
            param_name(s.parameterization),
            s.formulation,
            self.solver_name()
        );
        out.push_str(&format!("status     {}\n", st.status));
        if st.objective.is_finite() {
            out.push_str(&format!("objective  {}\n", num(st.objective)));
        }
        out.push_str(&format!(
            "time       linearize {:.3} ms, assembly {:.3} ms, solve {:.3} ms ({} iterations)\n",
            st.linearize_time_s * 1e3,
            st.assembly_time_s * 1e3,
            st.solve_time_s * 1e3,
            st.iterations
        ));
        out.push_str("u0        ");
        for (name, v) in self.setup.inputs.iter().zip(&st.u) {
            out.push_str(&format!(" {name} = {}", num(*v)));
        }
        out.push('\n');
        if !st.status.plan_applied() {
            out.push_str("(a safe input: the last plan shifted, or the last input, clamped to the bounds)\n");
        }
        out
    }
}

/// One step of a nonlinear controller (EMPC, NEMPC, MPPI, DDP) from x₀, cold-started.
#[allow(clippy::too_many_arguments)]
fn run_nonlinear(
    args: &PlanArgs,
    program: &mut ir::Program,
    pi: usize,
    kind: &str,
    params: Vec<f64>,
    refs: Vec<f64>,
    x0: Vec<f64>,
    u_prev: Vec<f64>,
) -> Result<ExitCode, Failure> {
    let overrides = args.sampling.overrides(args.horizon, args.knots);
    let problem = program.problems[pi].clone();
    let model = program.models[problem.model].clone();
    let mut built = controllers::build(program, pi, kind, params, refs, &overrides)?;
    if let Some(n) = &built.notice {
        eprintln!("{n}");
    }
    built.controller.set_last_input(&u_prev);
    if let Some(g) = &args.goal {
        built.controller.set_goal_state(&parse_values("--goal", g)?);
    }
    let step = built.controller.control(&x0);
    let inputs: Vec<String> = model.inputs.vars.iter().map(|v| v.name.clone()).collect();
    let nu = inputs.len();
    let pb = &built.problem;
    if args.json {
        let plan: Vec<String> = step.plan.chunks(nu.max(1)).map(array).collect();
        let obj = if step.objective.is_finite() { num(step.objective) } else { "null".into() };
        source::print(&format!(
            "{{\"model\": {}, \"problem\": {}, \"inputs\": [{}], \"u0\": {}, \"plan\": [{}], \"objective\": {obj}, \
             \"status\": \"{}\", \"message\": {}, \"solve_time_s\": {}, \"linearize_time_s\": {}, \"iterations\": {}, \
             \"solver\": \"{kind}\", \"device\": {}, \"horizon\": {}, \"knots\": \"{}\"}}\n",
            serde_json::Value::from(model.name.clone()),
            serde_json::Value::from(problem.name.clone()),
            inputs.iter().map(|n| serde_json::Value::from(n.clone()).to_string()).collect::<Vec<_>>().join(", "),
            array(&step.u),
            plan.join(", "),
            step.status.word(),
            serde_json::Value::from(step.status.to_string()),
            num(step.solve_time_s),
            num(step.linearize_time_s),
            step.iterations,
            serde_json::Value::from(built.device.clone()),
            pb.horizon,
            param_name(built.parameterization),
        ));
    } else {
        let mut out = format!(
            "problem {} for {}: horizon {} × {} s, {}, {kind} solver on {}\n",
            problem.name,
            model.name,
            pb.horizon,
            pb.dt,
            param_name(built.parameterization),
            built.device
        );
        out.push_str(&format!("status     {}\n", step.status));
        if step.objective.is_finite() {
            out.push_str(&format!("objective  {} (the best rollout's cost)\n", num(step.objective)));
        }
        out.push_str(&format!(
            "time       {:.3} ms ({} {})\n",
            (step.solve_time_s + step.linearize_time_s) * 1e3,
            step.iterations,
            if kind == "empc" || kind == "nempc" { "generations" } else { "iterations" }
        ));
        out.push_str("u0        ");
        for (name, v) in inputs.iter().zip(&step.u) {
            out.push_str(&format!(" {name} = {}", num(*v)));
        }
        out.push('\n');
        if !step.status.plan_applied() {
            out.push_str("(a safe input: the last plan shifted, or the last input, clamped to the bounds)\n");
        }
        source::print(&out);
    }
    Ok(exit_code(&step.status))
}
