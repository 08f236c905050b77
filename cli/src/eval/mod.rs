//! `ocp eval`: ẋ = f(x, u, p), A = ∂f/∂x and B = ∂f/∂u of a free-form model at one point, computed
//! by one compiled Tape with inputs ordered `[x, u, p]`. Mechanical models (chains) are evaluated by
//! [`mechanical`]: M, C, C q̇, g, D q̇, K q, τ and q̈.

mod mechanical;

use crate::source::{self, count};
use crate::Failure;
use ocp_cas::{ExprId, SymId, Tape};
use ocp_dsl::ir::{self, Dynamics};
use std::path::PathBuf;

/// Arguments of `ocp eval`. The state is required, as `--x` or (mechanical models) `--q`.
#[derive(clap::Args, Clone)]
#[command(group(clap::ArgGroup::new("state").required(true).multiple(true).args(["x", "q"])))]
pub struct EvalArgs {
    /// The .ocp file.
    #[arg(value_name = "FILE")]
    file: PathBuf,
    /// The model to evaluate (needed when the file defines several).
    #[arg(long, value_name = "NAME")]
    model: Option<String>,
    /// State values in model order, comma-separated (required for free-form models; for a
    /// mechanical model the full state [q, qd, actuator states], instead of --q/--qd).
    #[arg(long, value_name = "V1,V2,...", allow_hyphen_values = true)]
    pub(crate) x: Option<String>,
    /// Input values in model order, comma-separated (required when a free-form model has inputs;
    /// for a mechanical model its actuator's inputs, zeros if not given).
    #[arg(long, value_name = "V1,V2,...", allow_hyphen_values = true)]
    pub(crate) u: Option<String>,
    /// Mechanical models: joint coordinates q, comma-separated.
    #[arg(long, value_name = "V1,V2,...", allow_hyphen_values = true)]
    pub(crate) q: Option<String>,
    /// Mechanical models: joint velocities q̇, comma-separated (zeros if not given).
    #[arg(long, value_name = "V1,V2,...", allow_hyphen_values = true)]
    pub(crate) qd: Option<String>,
    /// Mechanical models with a torque actuator: the joint torques τ (zeros if not given; the same
    /// as --u for such models).
    #[arg(long, value_name = "V1,V2,...", allow_hyphen_values = true)]
    pub(crate) tau: Option<String>,
    /// Parameter overrides `name=value`, comma-separated or repeated (defaults from the file). A
    /// name that is a `const` of the file (a structural parameter such as a chain's `n`) changes
    /// the model itself.
    #[arg(long, value_name = "NAME=VALUE,...", allow_hyphen_values = true)]
    pub(crate) p: Vec<String>,
    /// Print one JSON object instead of a table (free-form: keys xdot, A, B, states, inputs, …;
    /// mechanical: M, C, Cqd, g, damping, spring, tau, qdd, q, qd, states, …).
    #[arg(long)]
    pub(crate) json: bool,
    /// Regressor flags (mechanical models with `adaptive` parameters).
    #[command(flatten)]
    pub(crate) regressor: Box<mechanical::RegressorArgs>,
}

/// The evaluated point and results.
struct Evaluation {
    file: String,
    model: String,
    states: Vec<String>,
    inputs: Vec<String>,
    params: Vec<String>,
    x: Vec<f64>,
    u: Vec<f64>,
    p: Vec<f64>,
    xdot: Vec<f64>,
    /// Row-major `n × n`.
    a: Vec<Vec<f64>>,
    /// Row-major `n × m`.
    b: Vec<Vec<f64>>,
}

/// Runs `ocp eval`.
pub fn run(args: &EvalArgs) -> Result<(), Failure> {
    let (loaded, args) = load_with_structural_overrides(args)?;
    let args = &args;
    let Some(program) = loaded.checked.program else {
        return Err(Failure::new(format!("{} has errors; fix them first (see `ocp check`)", loaded.name)));
    };
    let ir::Program { ctx, models, .. } = program;
    let model = pick_model(&loaded.name, models, args.model.as_deref())?;
    if matches!(model.dynamics, Dynamics::Mechanical(_)) {
        return mechanical::run(&loaded.name, ctx, &model, args);
    }
    let ev = evaluate(&loaded.name, ctx, model, args)?;
    let non_finite = ev.xdot.iter().chain(ev.a.iter().flatten()).chain(ev.b.iter().flatten()).any(|v| !v.is_finite());
    if non_finite {
        source::eprint("warning: some results are not finite (NaN or ±∞) at this point\n");
    }
    source::print(&if args.json { json(&ev) } else { table(&ev) });
    Ok(())
}

pub(crate) fn names(vars: &[ir::Var]) -> Vec<String> {
    vars.iter().map(|v| v.name.clone()).collect()
}

pub(crate) fn pick_model(file: &str, models: Vec<ir::Model>, wanted: Option<&str>) -> Result<ir::Model, Failure> {
    let list = |models: &[ir::Model]| models.iter().map(|m| m.name.as_str()).collect::<Vec<_>>().join(", ");
    match wanted {
        Some(name) => {
            let listed = list(&models);
            match models.into_iter().find(|m| m.name == name) {
                Some(m) => Ok(m),
                None if listed.is_empty() => {
                    Err(Failure::new(format!("no model named `{name}`: {file} defines no model")))
                }
                None => Err(Failure::new(format!("no model named `{name}` in {file}; its models: {listed}"))),
            }
        }
        None => match models.len() {
            0 => Err(Failure::new(format!("{file} defines no model"))),
            1 => Ok(models.into_iter().next().expect("one model")),
            n => Err(Failure::new(format!(
                "{file} defines {n} models ({}); choose one with --model NAME",
                list(&models)
            ))),
        },
    }
}

/// Parses a comma-separated list of finite numbers; an empty string is the empty list.
pub(crate) fn parse_values(flag: &str, text: &str) -> Result<Vec<f64>, Failure> {
    if text.trim().is_empty() {
        return Ok(Vec::new());
    }
    text.split(',')
        .enumerate()
        .map(|(i, s)| {
            let s = s.trim();
            parse_number(s).map_err(|why| Failure::new(format!("{flag}: value {} `{s}` {why}", i + 1)))
        })
        .collect()
}

fn parse_number(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err("is not finite; values must be finite numbers".to_string()),
        Err(_) => Err("is not a number".to_string()),
    }
}

/// Splits at commas that are not inside brackets (`K[0, 1]=2,m=1` → `K[0, 1]=2`, `m=1`).
fn split_top_level(text: &str) -> Vec<&str> {
    let mut parts = Vec::new();
    let (mut depth, mut start) = (0i32, 0usize);
    for (i, c) in text.char_indices() {
        match c {
            '[' | '(' => depth += 1,
            ']' | ')' => depth -= 1,
            ',' if depth <= 0 => {
                parts.push(&text[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    parts.push(&text[start..]);
    parts
}

fn squash(s: &str) -> String {
    s.chars().filter(|c| !c.is_whitespace()).collect()
}

/// Loads the file; `--p` entries that name no parameter of any model are taken as `const`
/// overrides and the file is elaborated again with them. Returns the arguments without those.
fn load_with_structural_overrides(args: &EvalArgs) -> Result<(source::Loaded, EvalArgs), Failure> {
    let (loaded, rest) = load_with_consts(&args.file, &args.p)?;
    let mut args = args.clone();
    args.p = rest;
    Ok((loaded, args))
}

/// [`load_with_structural_overrides`] for any command: loads `file` with the `const` overrides
/// among `p` applied and returns the remaining (parameter) overrides.
pub(crate) fn load_with_consts(file: &std::path::Path, p: &[String]) -> Result<(source::Loaded, Vec<String>), Failure> {
    let text = source::read(file)?;
    let first = source::check(&text, &[]);
    let params: Vec<String> = first
        .program
        .as_ref()
        .map(|p| p.models.iter().flat_map(|m| m.params.iter().map(|q| squash(&q.var.name))).collect())
        .unwrap_or_default();
    let mut consts: Vec<(String, f64)> = Vec::new();
    let mut rest: Vec<String> = Vec::new();
    for item in p.iter().flat_map(|o| split_top_level(o)) {
        let item = item.trim();
        match item.split_once('=') {
            Some((name, value)) if first.program.is_some() && !params.contains(&squash(name)) => {
                let v = parse_number(value.trim())
                    .map_err(|why| Failure::new(format!("--p: value `{}` of {} {why}", value.trim(), name.trim())))?;
                consts.push((name.trim().to_string(), v));
            }
            _ => rest.push(item.to_string()),
        }
    }
    if consts.is_empty() {
        return Ok((source::load(file)?, rest));
    }
    let name = file.display().to_string();
    let checked = source::check(&text, &consts);
    if let Some(d) = checked.diagnostics.iter().find(|d| d.message.starts_with("no constant")) {
        let known = first.program.as_ref().and_then(|p| p.models.first()).map(names_of_params).unwrap_or_default();
        let what = d.message.trim_start_matches("no constant ").trim_end_matches(" to override");
        return Err(Failure::new(format!(
            "--p: unknown parameter {what} (nor a constant of the file); parameters: {}",
            if known.is_empty() { "none".to_string() } else { known.join(", ") }
        )));
    }
    if !checked.diagnostics.is_empty() {
        source::eprint(&ocp_dsl::diag::render(&name, &text, &checked.diagnostics));
    }
    Ok((source::Loaded { name, checked }, rest))
}

/// Default parameter values overridden by `--p`.
pub(crate) fn parameter_values(model: &ir::Model, overrides: &[String]) -> Result<Vec<f64>, Failure> {
    let mut values = model.param_defaults();
    let mut given: Vec<Option<String>> = vec![None; values.len()];
    let valid = || {
        if model.params.is_empty() {
            format!("model {} has no parameters", model.name)
        } else {
            format!("parameters of model {}: {}", model.name, names_of_params(model).join(", "))
        }
    };
    for item in overrides.iter().flat_map(|o| split_top_level(o)) {
        let item = item.trim();
        if item.is_empty() {
            continue;
        }
        let Some((name, value)) = item.split_once('=') else {
            return Err(Failure::new(format!("--p: expected NAME=VALUE, got `{item}`")));
        };
        let (name, value) = (name.trim(), value.trim());
        let key = squash(name);
        let Some(index) = model.params.iter().position(|p| squash(&p.var.name) == key) else {
            return Err(Failure::new(format!("--p: unknown parameter `{name}`; {}", valid())));
        };
        let v = parse_number(value).map_err(|why| Failure::new(format!("--p: value `{value}` of {name} {why}")))?;
        if let Some(prev) = &given[index] {
            return Err(Failure::new(format!(
                "--p: parameter {} is given twice (`{prev}` and `{item}`)",
                model.params[index].var.name
            )));
        }
        given[index] = Some(item.to_string());
        values[index] = v;
    }
    Ok(values)
}

pub(crate) fn names_of_params(model: &ir::Model) -> Vec<String> {
    model.params.iter().map(|p| p.var.name.clone()).collect()
}

pub(crate) fn dimension_error(flag: &str, got: usize, what: &str, model: &str, vars: &[ir::Var]) -> Failure {
    let listed = if vars.is_empty() { String::new() } else { format!(" ({})", names(vars).join(", ")) };
    Failure::new(format!(
        "{flag}: got {}, but model {model} has {}{listed}",
        count(got, "value"),
        count(vars.len(), what)
    ))
}

fn evaluate(file: &str, mut ctx: ocp_cas::Context, model: ir::Model, args: &EvalArgs) -> Result<Evaluation, Failure> {
    if args.regressor.regressor {
        return Err(Failure::new(format!(
            "--regressor is for mechanical models; model {} is given by `der` equations",
            model.name
        )));
    }
    for (flag, given) in [("--q", &args.q), ("--qd", &args.qd), ("--tau", &args.tau)] {
        if given.is_some() {
            return Err(Failure::new(format!(
                "{flag} is for mechanical models; model {} is given by `der` equations: use --x and --u",
                model.name
            )));
        }
    }
    let rhs: Vec<ExprId> = match &model.dynamics {
        Dynamics::FreeForm { rhs } => rhs.clone(),
        Dynamics::Mechanical(_) => {
            return Err(Failure::new(format!("internal error: model {} is a mechanical chain", model.name)))
        }
    };
    if rhs.len() != model.states.len() {
        return Err(Failure::new(format!(
            "internal error: model {} has {} but {} right-hand sides",
            model.name,
            count(model.states.len(), "state"),
            rhs.len()
        )));
    }

    let x_text = match &args.x {
        Some(t) => t.as_str(),
        None if model.states.is_empty() => "",
        None => {
            return Err(Failure::new(format!(
                "--x is required: model {} has {} ({})",
                model.name,
                count(model.states.len(), "state"),
                names(&model.states.vars).join(", ")
            )))
        }
    };
    let x = parse_values("--x", x_text)?;
    if x.len() != model.states.len() {
        return Err(dimension_error("--x", x.len(), "state", &model.name, &model.states.vars));
    }
    let u = match &args.u {
        Some(text) => parse_values("--u", text)?,
        None if model.inputs.is_empty() => Vec::new(),
        None => {
            return Err(Failure::new(format!(
                "--u is required: model {} has {} ({})",
                model.name,
                count(model.inputs.len(), "input"),
                names(&model.inputs.vars).join(", ")
            )))
        }
    };
    if u.len() != model.inputs.len() {
        return Err(dimension_error("--u", u.len(), "input", &model.name, &model.inputs.vars));
    }
    let p = parameter_values(&model, &args.p)?;
    for ((var, &v), &(lo, hi)) in model.inputs.vars.iter().zip(&u).zip(&model.input_bounds) {
        if v < lo || v > hi {
            source::eprint(&format!("warning: input {} = {v} is outside its bounds [{lo}, {hi}]\n", var.name));
        }
    }

    let xs = model.states.syms();
    let us = model.inputs.syms();
    let ps = model.param_syms();
    let a = ctx.jacobian(&rhs, &xs);
    let b = ctx.jacobian(&rhs, &us);
    let mut outputs = rhs.clone();
    outputs.extend(a.iter().flatten().copied());
    outputs.extend(b.iter().flatten().copied());
    let inputs: Vec<SymId> = xs.iter().chain(&us).chain(&ps).copied().collect();
    let tape = Tape::compile(&ctx, &outputs, &inputs)
        .map_err(|e| Failure::new(format!("cannot compile the dynamics of model {}: {e}", model.name)))?;
    let values: Vec<f64> = x.iter().chain(&u).chain(&p).copied().collect();
    let out = tape
        .eval_vec(&values)
        .map_err(|e| Failure::new(format!("cannot evaluate the dynamics of model {}: {e}", model.name)))?;

    let (n, m) = (xs.len(), us.len());
    let xdot = out[..n].to_vec();
    let a_vals = out[n..n + n * n].chunks(n.max(1)).map(<[f64]>::to_vec).collect::<Vec<_>>();
    let b_vals = if m == 0 { vec![Vec::new(); n] } else { out[n + n * n..].chunks(m).map(<[f64]>::to_vec).collect() };
    Ok(Evaluation {
        file: file.to_string(),
        model: model.name.clone(),
        states: names(&model.states.vars),
        inputs: names(&model.inputs.vars),
        params: names_of_params(&model),
        x,
        u,
        p,
        xdot,
        a: if n == 0 { Vec::new() } else { a_vals },
        b: b_vals,
    })
}

fn json(ev: &Evaluation) -> String {
    let parameters: serde_json::Map<String, serde_json::Value> =
        ev.params.iter().zip(&ev.p).map(|(k, v)| (k.clone(), serde_json::json!(v))).collect();
    let value = serde_json::json!({
        "model": ev.model,
        "states": ev.states,
        "inputs": ev.inputs,
        "x": ev.x,
        "u": ev.u,
        "parameters": parameters,
        "xdot": ev.xdot,
        "A": ev.a,
        "B": ev.b,
    });
    format!("{value}\n")
}

/// A number for the table: shortest round-trip form, with −0 shown as 0, in exponent form when
/// very small or very large (`-6.245004513516506e-17`, not 33 digits of zeros).
pub(crate) fn num(v: f64) -> String {
    let v = v + 0.0;
    if v != 0.0 && v.is_finite() && (v.abs() < 1e-4 || v.abs() >= 1e16) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// A labelled matrix with right-aligned columns.
pub(crate) fn matrix(rows: &[String], cols: &[String], values: &[Vec<f64>]) -> String {
    let cells: Vec<Vec<String>> = values.iter().map(|r| r.iter().map(|&v| num(v)).collect()).collect();
    let label_w = rows.iter().map(|r| r.chars().count()).max().unwrap_or(0);
    let widths: Vec<usize> = (0..cols.len())
        .map(|j| cells.iter().map(|r| r[j].chars().count()).chain([cols[j].chars().count()]).max().unwrap_or(0))
        .collect();
    let mut lines = Vec::new();
    if cols.iter().any(|c| !c.is_empty()) {
        let mut line = format!("  {:label_w$}", "");
        for (c, w) in cols.iter().zip(&widths) {
            line.push_str(&format!("  {c:>w$}"));
        }
        lines.push(line);
    }
    for (r, row) in rows.iter().zip(&cells) {
        let mut line = format!("  {r:label_w$}");
        for (c, w) in row.iter().zip(&widths) {
            line.push_str(&format!("  {c:>w$}"));
        }
        lines.push(line);
    }
    lines.iter().map(|l| format!("{}\n", l.trim_end())).collect()
}

pub(crate) fn assignments(names: &[String], values: &[f64]) -> String {
    if names.is_empty() {
        return "(none)".to_string();
    }
    names.iter().zip(values).map(|(n, v)| format!("{n} = {}", num(*v))).collect::<Vec<_>>().join(", ")
}

fn table(ev: &Evaluation) -> String {
    let der: Vec<String> = ev.states.iter().map(|s| format!("der {s}")).collect();
    let mut out = format!("model {} ({})\n", ev.model, ev.file);
    out.push_str(&format!("  states      {}\n", assignments(&ev.states, &ev.x)));
    out.push_str(&format!("  inputs      {}\n", assignments(&ev.inputs, &ev.u)));
    out.push_str(&format!("  parameters  {}\n", assignments(&ev.params, &ev.p)));
    out.push_str("\nxdot = f(x, u, p)\n");
    let xdot: Vec<Vec<f64>> = ev.xdot.iter().map(|&v| vec![v]).collect();
    out.push_str(&matrix(&der, &[String::new()], &xdot));
    out.push_str("\nA = df/dx\n");
    out.push_str(&matrix(&der, &ev.states, &ev.a));
    out.push_str("\nB = df/du\n");
    if ev.inputs.is_empty() {
        out.push_str("  (the model has no inputs)\n");
    } else {
        out.push_str(&matrix(&der, &ev.inputs, &ev.b));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_parse_and_reject_non_finite() {
        assert_eq!(parse_values("--x", "0.3, -1e-3,2").unwrap(), vec![0.3, -1e-3, 2.0]);
        assert!(parse_values("--x", "").unwrap().is_empty());
        for bad in ["nan", "1,inf", "1,,2", "abc", "1;2"] {
            assert!(parse_values("--x", bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn overrides_split_outside_brackets() {
        assert_eq!(split_top_level("K[0, 1]=2,m=1"), vec!["K[0, 1]=2", "m=1"]);
        assert_eq!(split_top_level("m=1"), vec!["m=1"]);
    }

    #[test]
    fn matrix_aligns_columns() {
        let s =
            matrix(&["der q".into(), "der qd".into()], &["q".into(), "qd".into()], &[vec![0.0, 1.0], vec![-9.5, -0.1]]);
        assert_eq!(s, "             q    qd\n  der q      0     1\n  der qd  -9.5  -0.1\n");
    }
}
