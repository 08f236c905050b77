//! `ocp check FILE...`: diagnostics, and one summary line per model, problem and scenario.

use crate::source::{self, count};
use crate::Failure;
use ocp_dsl::ir::{self, Dynamics, InputParameterization, SettingValue};
use std::path::PathBuf;

/// Checks every file (all of them, even after a failure). Fails when any file is unreadable or
/// has an error.
pub fn run(files: &[PathBuf]) -> Result<(), Failure> {
    let mut failed = 0usize;
    for path in files {
        match source::load(path) {
            Err(Failure(msg)) => {
                source::eprint(&format!("error: {msg}\n"));
                failed += 1;
            }
            Ok(loaded) => match &loaded.checked.program {
                Some(program) => source::print(&summary(&loaded.name, program)),
                None => {
                    let errors = loaded.checked.diagnostics.iter().filter(|d| d.is_error()).count();
                    source::eprint(&format!(
                        "error: {} is not valid ({})\n",
                        loaded.name,
                        count(errors.max(1), "error")
                    ));
                    failed += 1;
                }
            },
        }
    }
    match failed {
        0 => Ok(()),
        _ if files.len() == 1 => Err(Failure::new("")),
        n => Err(Failure::new(format!("{n} of {} files failed the check", files.len()))),
    }
}

/// One line per item, each prefixed with the file name.
pub fn summary(file: &str, program: &ir::Program) -> String {
    let mut out = String::new();
    for m in &program.models {
        out.push_str(&format!("{file}: {}\n", model_line(m)));
    }
    for p in &program.problems {
        out.push_str(&format!("{file}: {}\n", problem_line(program, p)));
    }
    for s in &program.scenarios {
        out.push_str(&format!("{file}: {}\n", scenario_line(program, s)));
    }
    if out.is_empty() {
        out = format!("{file}: ok, no models, problems or scenarios\n");
    }
    out
}

/// `2 states (q, qd)`: the scalar count, and the names by declared group (`q[3]` for a vector).
fn var_summary(n: usize, word: &str, vars: &[ir::Var], groups: &[ir::Group]) -> String {
    let head = count(n, word);
    if n == 0 {
        return head;
    }
    let names: Vec<String> = if !groups.is_empty() && groups.iter().map(ir::Group::size).sum::<usize>() == n {
        groups.iter().map(|g| group_name(g, vars)).collect()
    } else {
        vars.iter().map(|v| v.name.clone()).collect()
    };
    format!("{head} ({})", names.join(", "))
}

/// `q` for a scalar, `q[3]` for a vector, `K[2×3]` for a matrix (whose last element is `K[1,2]`).
fn group_name(g: &ir::Group, vars: &[ir::Var]) -> String {
    let Some(len) = g.len else { return g.name.clone() };
    let last = vars.get(g.start + len.saturating_sub(1)).map(|v| v.name.as_str()).unwrap_or("");
    let shape = last
        .strip_prefix(g.name.as_str())
        .and_then(|rest| rest.strip_prefix('['))
        .and_then(|rest| rest.strip_suffix(']'))
        .and_then(|idx| idx.split_once(','))
        .and_then(|(i, j)| Some((i.trim().parse::<usize>().ok()? + 1, j.trim().parse::<usize>().ok()? + 1)));
    match shape {
        Some((rows, cols)) if rows * cols == len => format!("{}[{rows}×{cols}]", g.name),
        _ => format!("{}[{len}]", g.name),
    }
}

fn model_line(m: &ir::Model) -> String {
    let param_vars: Vec<ir::Var> = m.params.iter().map(|p| p.var.clone()).collect();
    let mut line = format!(
        "model {}: {}, {}, {}",
        m.name,
        var_summary(m.states.len(), "state", &m.states.vars, &m.states.groups),
        var_summary(m.inputs.len(), "input", &m.inputs.vars, &m.inputs.groups),
        var_summary(m.params.len(), "parameter", &param_vars, &m.param_groups),
    );
    if let Dynamics::Mechanical(mech) = &m.dynamics {
        let actuation = match mech.actuation {
            ir::Actuation::Torque { .. } => "torque",
            ir::Actuation::Impedance { .. } => "impedance",
            ir::Actuation::Pressure { .. } => "pressure",
        };
        line.push_str(&format!(
            ", mechanical chain ({}, {} dof, {actuation} actuation)",
            count(mech.elements.len(), "element"),
            mech.dof
        ));
    }
    line
}

fn parameterization(p: InputParameterization) -> String {
    match p {
        InputParameterization::Full => "full".to_string(),
        InputParameterization::LinearKnots(n) => format!("knots({n}, linear)"),
        InputParameterization::CubicKnots(n) => format!("knots({n}, cubic)"),
        InputParameterization::Hold(n) => format!("hold({n})"),
    }
}

fn solver(s: &ir::SolverSpec) -> String {
    let mut out = s.kind.clone();
    if !s.args.is_empty() {
        out.push_str(&format!("({})", s.args.join(", ")));
    }
    if !s.settings.is_empty() {
        let settings: Vec<String> = s
            .settings
            .iter()
            .map(|(k, v)| match v {
                SettingValue::Number(x) => format!("{k} = {x}"),
                SettingValue::Word(w) => format!("{k} = {w}"),
            })
            .collect();
        out.push_str(&format!(" {{ {} }}", settings.join(", ")));
    }
    out
}

fn problem_line(program: &ir::Program, p: &ir::Problem) -> String {
    let model = program.models.get(p.model).map_or("?", |m| m.name.as_str());
    format!(
        "problem {} for {model}: horizon {}, step {} s, inputs {}, solver {}",
        p.name,
        p.horizon,
        p.step,
        parameterization(p.parameterization),
        solver(&p.solver)
    )
}

fn scenario_line(program: &ir::Program, s: &ir::Scenario) -> String {
    let problem = program.problems.get(s.problem).map_or("?", |p| p.name.as_str());
    let mut line = format!(
        "scenario {} for {problem}: duration {} s, control rate {} Hz, plant rate {} Hz, seed {}",
        s.name, s.duration, s.control_rate, s.plant_rate, s.seed
    );
    let extras = [
        (s.schedule.len(), "goal change"),
        (s.mismatch.len(), "mismatched parameter"),
        (s.disturbances.len(), "input disturbance"),
        (s.joint_torques.len(), "joint-torque disturbance"),
        (s.noise.len(), "noisy state"),
    ];
    for (n, what) in extras {
        if n > 0 {
            line.push_str(&format!(", {}", count(n, what)));
        }
    }
    line
}
