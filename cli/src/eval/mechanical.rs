//! `ocp eval` of a mechanical model: M(q), C(q, q̇), C q̇, g(q), D q̇, K q and the actuator's
//! generalized force τ at one point through one compiled Tape with inputs `[x, u, p]` (x = [q, q̇,
//! actuator states]), and q̈ = M⁻¹(τ − C q̇ − g − D q̇ − K q) by a dense LU factorization.
//! With `--regressor`, also the regressor `f = M q̈_ref + C q̇_ref + g + D q̇ + K q = Y a + f₀` of
//! [`ocp_dsl::mechanics::regressor`] at given q̇_ref, q̈_ref (extra Tape inputs after `p`).

use super::{assignments, dimension_error, matrix, names, names_of_params, parameter_values, parse_values, EvalArgs};
use crate::source::{self, count};
use crate::Failure;
use ocp_cas::{Context, ExprId, SymId, Tape};
use ocp_dsl::ir::{self, Actuation, Dynamics};
use ocp_dsl::mechanics::continuum::DiscIntegration;
use ocp_dsl::mechanics::model_dynamics;
use ocp_dsl::mechanics::regressor::{regressor_with, RegressorError, RegressorOptions};

/// The flags of `ocp eval --regressor` (flattened into [`EvalArgs`]).
#[derive(clap::Args, Clone, Default)]
#[command(next_help_heading = "Regressor (mechanical models with adaptive parameters)")]
pub struct RegressorArgs {
    /// Mechanical models with `adaptive` parameters: also evaluate the regressor of
    /// f = M q̈_ref + C(q, q̇) q̇_ref + g + D q̇ + K q = Y a + f₀, where the columns a are the
    /// monomials of the adaptive parameters in which f is exactly linear (e.g. m*h^2, m*r^2, m*h
    /// for a continuum joint). Prints Y (dof × columns) with its column names, the column values
    /// a, f and the parameter-free part f₀ (JSON keys Y, Y_columns, Y_a, f, Y_known). Needs
    /// --qd-ref and --qdd-ref.
    #[arg(long)]
    pub(crate) regressor: bool,
    /// With --regressor: the reference joint velocities q̇_ref, comma-separated (length dof).
    #[arg(long, value_name = "V1,V2,...", allow_hyphen_values = true)]
    pub(crate) qd_ref: Option<String>,
    /// With --regressor: the reference joint accelerations q̈_ref, comma-separated (length dof).
    #[arg(long, value_name = "V1,V2,...", allow_hyphen_values = true)]
    pub(crate) qdd_ref: Option<String>,
    /// With --regressor: adaptive parameters, comma-separated or repeated, treated as known
    /// constants where they enter the kinematics non-polynomially (Y then depends on their
    /// values from the defaults/--p).
    #[arg(long, value_name = "NAME,...")]
    pub(crate) frozen: Vec<String>,
    /// With --regressor: append an identity block, one column `offset[i]` per joint coordinate
    /// for an unknown constant offset torque (section 7.4.2); its column values print as 0.
    #[arg(long)]
    pub(crate) offset_torques: bool,
}

/// `--qd-ref` and `--qdd-ref` values.
type ReferenceVectors = (Vec<f64>, Vec<f64>);

/// The evaluated regressor `f = Y a + known`.
struct RegressorEvaluation {
    columns: Vec<String>,
    qd_ref: Vec<f64>,
    qdd_ref: Vec<f64>,
    /// Row-major `dof × columns`.
    y: Vec<Vec<f64>>,
    /// The monomial values a (at the parameters used).
    a: Vec<f64>,
    f: Vec<f64>,
    known: Vec<f64>,
    depends_on_frozen: Vec<String>,
}

/// The evaluated point and results.
struct MechEvaluation {
    file: String,
    model: String,
    actuator: &'static str,
    states: Vec<String>,
    inputs: Vec<String>,
    params: Vec<String>,
    dof: usize,
    x: Vec<f64>,
    u: Vec<f64>,
    p: Vec<f64>,
    m: Vec<Vec<f64>>,
    c: Vec<Vec<f64>>,
    cqd: Vec<f64>,
    g: Vec<f64>,
    damping: Vec<f64>,
    spring: Vec<f64>,
    tau: Vec<f64>,
    rates: Vec<f64>,
    qdd: Vec<f64>,
    regressor: Option<RegressorEvaluation>,
}

/// Runs `ocp eval` on the mechanical model `model` of `file`.
pub fn run(file: &str, ctx: Context, model: &ir::Model, args: &EvalArgs) -> Result<(), Failure> {
    let ev = evaluate(file, ctx, model, args)?;
    let non_finite =
        ev.c.iter()
            .flatten()
            .chain(&ev.cqd)
            .chain(&ev.g)
            .chain(&ev.damping)
            .chain(&ev.spring)
            .chain(&ev.tau)
            .chain(&ev.rates)
            .chain(&ev.qdd)
            .chain(ev.regressor.iter().flat_map(|r| r.y.iter().flatten().chain(&r.f).chain(&r.known)))
            .any(|v| !v.is_finite());
    if non_finite {
        source::eprint("warning: some results are not finite (NaN or ±∞) at this point\n");
    }
    source::print(&if args.json { json(&ev) } else { table(&ev) });
    Ok(())
}

fn actuator_kind(a: &Actuation) -> &'static str {
    match a {
        Actuation::Torque { .. } => "torque",
        Actuation::Impedance { .. } => "impedance",
        Actuation::Pressure { .. } => "pressure",
    }
}

/// Parses `--flag` if given, checking its length; `None` if the flag is absent.
fn values_of(
    flag: &str,
    text: Option<&String>,
    want: usize,
    what: &str,
    model: &str,
    vars: &[ir::Var],
) -> Result<Option<Vec<f64>>, Failure> {
    let Some(text) = text else { return Ok(None) };
    let v = parse_values(flag, text)?;
    if v.len() != want {
        return Err(dimension_error(flag, v.len(), what, model, vars));
    }
    Ok(Some(v))
}

/// The state vector [q, q̇, actuator states] from `--x` or `--q`/`--qd` (q̇ and actuator states
/// default to zeros).
fn state_vector(model: &ir::Model, dof: usize, args: &EvalArgs) -> Result<Vec<f64>, Failure> {
    let vars = &model.states.vars;
    let nx = vars.len();
    if let Some(text) = &args.x {
        if args.q.is_some() || args.qd.is_some() {
            return Err(Failure::new("give the state either as --x or as --q/--qd, not both"));
        }
        let x = parse_values("--x", text)?;
        if x.len() != nx {
            return Err(dimension_error("--x", x.len(), "state", &model.name, vars));
        }
        return Ok(x);
    }
    let Some(q) = values_of("--q", args.q.as_ref(), dof, "joint coordinate", &model.name, &vars[..dof])? else {
        return Err(Failure::new(format!(
            "--q is required: model {} is a mechanical chain with {} ({}); give --q (and --qd) or the full state --x",
            model.name,
            count(dof, "joint coordinate"),
            names(&vars[..dof]).join(", ")
        )));
    };
    let qd = values_of("--qd", args.qd.as_ref(), dof, "joint velocity", &model.name, &vars[dof..2 * dof])?
        .unwrap_or_else(|| vec![0.0; dof]);
    let mut x = q;
    x.extend(qd);
    x.resize(nx, 0.0);
    Ok(x)
}

/// The input vector from `--tau` (torque actuators only) or `--u`; zeros if neither is given.
fn input_vector(model: &ir::Model, actuator: &'static str, args: &EvalArgs) -> Result<Vec<f64>, Failure> {
    let vars = &model.inputs.vars;
    let m = vars.len();
    if args.tau.is_some() {
        if actuator != "torque" {
            return Err(Failure::new(format!(
                "--tau: model {} has a {actuator} actuator, whose inputs are not joint torques; give them with --u",
                model.name
            )));
        }
        if args.u.is_some() {
            return Err(Failure::new("give the torques either as --tau or as --u, not both"));
        }
        let tau = values_of("--tau", args.tau.as_ref(), m, "input", &model.name, vars)?;
        return Ok(tau.unwrap_or_default());
    }
    Ok(values_of("--u", args.u.as_ref(), m, "input", &model.name, vars)?.unwrap_or_else(|| vec![0.0; m]))
}

fn evaluate(file: &str, mut ctx: Context, model: &ir::Model, args: &EvalArgs) -> Result<MechEvaluation, Failure> {
    let Dynamics::Mechanical(mech) = &model.dynamics else {
        return Err(Failure::new(format!("internal error: model {} is not mechanical", model.name)));
    };
    let actuator = actuator_kind(&mech.actuation);
    let n = mech.dof;
    if model.states.len() < 2 * n {
        return Err(Failure::new(format!(
            "internal error: model {} has {} for {}",
            model.name,
            count(model.states.len(), "state"),
            count(n, "joint coordinate")
        )));
    }
    let x = state_vector(model, n, args)?;
    let u = input_vector(model, actuator, args)?;
    let p = parameter_values(model, &args.p)?;
    let refs = reference_vectors(model, n, args)?;

    let d = model_dynamics(&mut ctx, model, DiscIntegration::default())
        .map_err(|e| Failure::new(format!("cannot build the equations of motion of model {}: {e}", model.name)))?;
    let vectors: [(&str, &[ExprId]); 5] = [
        ("C q̇", &d.coriolis),
        ("g", &d.gravity),
        ("damping", &d.damping),
        ("spring", &d.spring),
        ("actuation", &d.actuation),
    ];
    let square = |rows: &[Vec<ExprId>]| rows.len() == n && rows.iter().all(|r| r.len() == n);
    let extra = model.states.len() - 2 * n;
    if !square(&d.mass_matrix)
        || !square(&d.coriolis_matrix)
        || vectors.iter().any(|(_, v)| v.len() != n)
        || d.actuator_rates.len() != extra
    {
        return Err(Failure::new(format!(
            "internal error: the equations of motion of model {} have wrong sizes",
            model.name
        )));
    }
    let mut outputs: Vec<ExprId> = d.mass_matrix.iter().flatten().copied().collect();
    outputs.extend(d.coriolis_matrix.iter().flatten());
    for (_, v) in &vectors {
        outputs.extend(v.iter());
    }
    outputs.extend(&d.actuator_rates);
    let mut inputs: Vec<SymId> =
        model.states.syms().iter().chain(&model.inputs.syms()).chain(&model.param_syms()).copied().collect();
    let mut values: Vec<f64> = x.iter().chain(&u).chain(&p).copied().collect();
    // The regressor's expressions: Y row-major, a, f, known; q̇_ref, q̈_ref are extra inputs.
    let mut reg_shape = None;
    if let Some((qd_ref, qdd_ref)) = &refs {
        let qd_syms = ctx.fresh_symbols("qd_ref", n);
        let qdd_syms = ctx.fresh_symbols("qdd_ref", n);
        let qd_e: Vec<ExprId> = qd_syms.iter().map(|&s| ctx.sym(s)).collect();
        let qdd_e: Vec<ExprId> = qdd_syms.iter().map(|&s| ctx.sym(s)).collect();
        let options = RegressorOptions {
            frozen: frozen_names(&args.regressor.frozen),
            offset_torques: args.regressor.offset_torques,
        };
        let r = regressor_with(&mut ctx, model, &d, &qd_e, &qdd_e, &options).map_err(|e| {
            let hint = match &e {
                RegressorError::NotPolynomial { param, .. } => {
                    format!(" (on the command line: --frozen {param}, or make `{param}` not adaptive)")
                }
                _ => String::new(),
            };
            Failure::new(format!("--regressor: {e}{hint}"))
        })?;
        let k = r.columns.len();
        if r.y.len() != n || r.y.iter().any(|row| row.len() != k) || r.f.len() != n || r.known.len() != n {
            return Err(Failure::new(format!("internal error: the regressor of model {} has wrong sizes", model.name)));
        }
        outputs.extend(r.y.iter().flatten());
        // Offset torques (`--offset-torques`) are unknowns with no value: their columns read 0.
        let zero = ctx.zero();
        let offsets: Vec<_> = r.columns.iter().map(|c| c.starts_with("offset[")).collect();
        outputs.extend(r.monomials.iter().zip(&offsets).map(|(&m, &o)| if o { zero } else { m }));
        outputs.extend(&r.f);
        outputs.extend(&r.known);
        inputs.extend(qd_syms.iter().chain(&qdd_syms));
        values.extend(qd_ref.iter().chain(qdd_ref));
        reg_shape = Some((r.columns, r.depends_on_frozen, qd_ref.clone(), qdd_ref.clone()));
    }
    let tape = Tape::compile(&ctx, &outputs, &inputs)
        .map_err(|e| Failure::new(format!("cannot compile the dynamics of model {}: {e}", model.name)))?;
    let out = tape
        .eval_vec(&values)
        .map_err(|e| Failure::new(format!("cannot evaluate the dynamics of model {}: {e}", model.name)))?;

    let mut rest = out.as_slice();
    let mut take = |k: usize| {
        let (a, b) = rest.split_at(k.min(rest.len()));
        rest = b;
        a.to_vec()
    };
    let rows = |v: Vec<f64>| -> Vec<Vec<f64>> { v.chunks(n.max(1)).map(<[f64]>::to_vec).collect() };
    let m = rows(take(n * n));
    let c = rows(take(n * n));
    let cqd = take(n);
    let g = take(n);
    let damping = take(n);
    let spring = take(n);
    let tau = take(n);
    let rates = take(extra);
    let regressor = reg_shape.map(|(columns, depends_on_frozen, qd_ref, qdd_ref)| {
        let k = columns.len();
        let y = (0..n).map(|_| take(k)).collect();
        let a = take(k);
        let f = take(n);
        let known = take(n);
        RegressorEvaluation { columns, qd_ref, qdd_ref, y, a, f, known, depends_on_frozen }
    });

    if m.iter().flatten().any(|v| !v.is_finite()) {
        return Err(Failure::new(format!(
            "the mass matrix of model {} is not finite (NaN or ±∞) at this point, so q̈ cannot be computed",
            model.name
        )));
    }
    let rhs: Vec<f64> = (0..n).map(|i| tau[i] - cqd[i] - g[i] - damping[i] - spring[i]).collect();
    let qdd = solve(&m, &rhs).ok_or_else(|| {
        Failure::new(format!(
            "the mass matrix of model {} is singular at this point, so q̈ cannot be computed",
            model.name
        ))
    })?;

    let (m_rows, c_rows) = if n == 0 { (Vec::new(), Vec::new()) } else { (m, c) };
    Ok(MechEvaluation {
        file: file.to_string(),
        model: model.name.clone(),
        actuator,
        states: names(&model.states.vars),
        inputs: names(&model.inputs.vars),
        params: names_of_params(model),
        dof: n,
        x,
        u,
        p,
        m: m_rows,
        c: c_rows,
        cqd,
        g,
        damping,
        spring,
        tau,
        rates,
        qdd,
        regressor,
    })
}

/// `--qd-ref` and `--qdd-ref` (both required, length dof) when `--regressor` is given; an error
/// when they (or `--frozen`) are given without it.
fn reference_vectors(model: &ir::Model, dof: usize, args: &EvalArgs) -> Result<Option<ReferenceVectors>, Failure> {
    if !args.regressor.regressor {
        for (flag, given) in [
            ("--qd-ref", args.regressor.qd_ref.is_some()),
            ("--qdd-ref", args.regressor.qdd_ref.is_some()),
            ("--frozen", !args.regressor.frozen.is_empty()),
        ] {
            if given {
                return Err(Failure::new(format!("{flag} is only used with --regressor")));
            }
        }
        return Ok(None);
    }
    let mut out = Vec::new();
    for (flag, text) in [("--qd-ref", &args.regressor.qd_ref), ("--qdd-ref", &args.regressor.qdd_ref)] {
        let Some(text) = text else {
            return Err(Failure::new(format!(
                "{flag} is required with --regressor: model {} has {}",
                model.name,
                count(dof, "joint coordinate")
            )));
        };
        let v = parse_values(flag, text)?;
        if v.len() != dof {
            return Err(Failure::new(format!(
                "{flag}: got {}, but model {} has {} (one value per joint coordinate)",
                count(v.len(), "value"),
                model.name,
                count(dof, "joint coordinate")
            )));
        }
        out.push(v);
    }
    let qdd = out.pop().unwrap_or_default();
    let qd = out.pop().unwrap_or_default();
    Ok(Some((qd, qdd)))
}

/// `--frozen` names, comma-separated or repeated.
fn frozen_names(items: &[String]) -> Vec<String> {
    items.iter().flat_map(|s| s.split(',')).map(str::trim).filter(|s| !s.is_empty()).map(str::to_string).collect()
}

/// Solves `a x = b` by LU factorization with partial pivoting; `None` when `a` is singular (a
/// pivot below `n ε max|a|`) or the result is not finite.
fn solve(a: &[Vec<f64>], b: &[f64]) -> Option<Vec<f64>> {
    let n = b.len();
    let mut lu: Vec<Vec<f64>> = a.to_vec();
    let mut x = b.to_vec();
    let scale = lu.iter().flatten().fold(0.0f64, |s, v| s.max(v.abs()));
    let tiny = (n as f64) * f64::EPSILON * scale;
    if n > 0 && scale == 0.0 {
        return None;
    }
    for k in 0..n {
        let pivot = (k..n).max_by(|&i, &j| lu[i][k].abs().total_cmp(&lu[j][k].abs()))?;
        if lu[pivot][k].abs() <= tiny {
            return None;
        }
        lu.swap(k, pivot);
        x.swap(k, pivot);
        let (top, below) = lu.split_at_mut(k + 1);
        let pivot_row = &top[k];
        for (offset, row) in below.iter_mut().enumerate() {
            let f = row[k] / pivot_row[k];
            if f == 0.0 {
                continue;
            }
            for (r, p) in row[k..].iter_mut().zip(&pivot_row[k..]) {
                *r -= f * p;
            }
            x[k + 1 + offset] -= f * x[k];
        }
    }
    for k in (0..n).rev() {
        let s: f64 = (k + 1..n).map(|j| lu[k][j] * x[j]).sum();
        x[k] = (x[k] - s) / lu[k][k];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

fn json(ev: &MechEvaluation) -> String {
    let parameters: serde_json::Map<String, serde_json::Value> =
        ev.params.iter().zip(&ev.p).map(|(k, v)| (k.clone(), serde_json::json!(v))).collect();
    let n = ev.dof;
    let mut xdot = ev.x[n..2 * n].to_vec();
    xdot.extend(&ev.qdd);
    xdot.extend(&ev.rates);
    let value = serde_json::json!({
        "model": ev.model,
        "actuator": ev.actuator,
        "states": ev.states,
        "inputs": ev.inputs,
        "x": ev.x,
        "u": ev.u,
        "q": ev.x[..n],
        "qd": ev.x[n..2 * n],
        "parameters": parameters,
        "M": ev.m,
        "C": ev.c,
        "Cqd": ev.cqd,
        "g": ev.g,
        "damping": ev.damping,
        "spring": ev.spring,
        "tau": ev.tau,
        "actuator_rates": ev.rates,
        "qdd": ev.qdd,
        "xdot": xdot,
    });
    let mut value = value;
    if let (Some(r), Some(obj)) = (&ev.regressor, value.as_object_mut()) {
        obj.insert("qd_ref".into(), serde_json::json!(r.qd_ref));
        obj.insert("qdd_ref".into(), serde_json::json!(r.qdd_ref));
        obj.insert("Y".into(), serde_json::json!(r.y));
        obj.insert("Y_columns".into(), serde_json::json!(r.columns));
        obj.insert("Y_a".into(), serde_json::json!(r.a));
        obj.insert("f".into(), serde_json::json!(r.f));
        obj.insert("Y_known".into(), serde_json::json!(r.known));
        obj.insert("Y_depends_on_frozen".into(), serde_json::json!(r.depends_on_frozen));
    }
    format!("{value}\n")
}

fn column(values: &[f64]) -> Vec<Vec<f64>> {
    values.iter().map(|&v| vec![v]).collect()
}

fn table(ev: &MechEvaluation) -> String {
    let n = ev.dof;
    let q = &ev.states[..n];
    let mut out = format!("model {} ({}), mechanical chain, {} actuator\n", ev.model, ev.file, ev.actuator);
    out.push_str(&format!("  states      {}\n", assignments(&ev.states, &ev.x)));
    out.push_str(&format!("  inputs      {}\n", assignments(&ev.inputs, &ev.u)));
    out.push_str(&format!("  parameters  {}\n", assignments(&ev.params, &ev.p)));
    out.push_str("\nM(q) q̈ + C(q, q̇) q̇ + g(q) + D q̇ + K q = τ\n");
    out.push_str("\nM = mass matrix\n");
    out.push_str(&matrix(q, q, &ev.m));
    out.push_str("\nC = Coriolis matrix (Christoffel)\n");
    out.push_str(&matrix(q, q, &ev.c));
    let names = ["Cqd", "g", "damping", "spring", "tau", "qdd"];
    let cols: Vec<String> = names.iter().map(|s| s.to_string()).collect();
    let body: Vec<Vec<f64>> =
        (0..n).map(|i| vec![ev.cqd[i], ev.g[i], ev.damping[i], ev.spring[i], ev.tau[i], ev.qdd[i]]).collect();
    out.push_str("\ngeneralized forces (Cqd = C q̇, damping = D q̇, spring = K q, tau = τ) and qdd = M⁻¹(τ − C q̇ − g − D q̇ − K q)\n");
    out.push_str(&matrix(q, &cols, &body));
    if !ev.rates.is_empty() {
        let der: Vec<String> = ev.states[2 * n..].iter().map(|s| format!("der {s}")).collect();
        out.push_str("\nactuator state rates\n");
        out.push_str(&matrix(&der, &[String::new()], &column(&ev.rates)));
    }
    if let Some(r) = &ev.regressor {
        out.push_str(&format!(
            "\nregressor: f = M q̈_ref + C q̇_ref + g + D q̇ + K q = Y a + known, at qd_ref = [{}], qdd_ref = [{}]\n",
            r.qd_ref.iter().map(|&v| super::num(v)).collect::<Vec<_>>().join(", "),
            r.qdd_ref.iter().map(|&v| super::num(v)).collect::<Vec<_>>().join(", ")
        ));
        out.push_str("\nY (columns: the monomials a of the adaptive parameters)\n");
        out.push_str(&matrix(q, &r.columns, &r.y));
        out.push_str("\na (column values at these parameters)\n");
        out.push_str(&matrix(&[String::from("a")], &r.columns, std::slice::from_ref(&r.a)));
        let body: Vec<Vec<f64>> = (0..n).map(|i| vec![r.f[i], r.known[i]]).collect();
        out.push_str("\nf and its parameter-free part\n");
        out.push_str(&matrix(q, &["f".to_string(), "known".to_string()], &body));
        if !r.depends_on_frozen.is_empty() {
            out.push_str(&format!("\nY depends on the frozen parameter(s) {}\n", r.depends_on_frozen.join(", ")));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::solve;

    #[test]
    fn lu_solves_and_detects_singular() {
        let a = vec![vec![0.0, 2.0], vec![3.0, 1.0]];
        let x = solve(&a, &[4.0, 5.0]).expect("regular");
        assert!((x[0] - 1.0).abs() < 1e-15 && (x[1] - 2.0).abs() < 1e-15, "{x:?}");
        assert!(solve(&[vec![1.0, 2.0], vec![2.0, 4.0]], &[1.0, 1.0]).is_none());
        assert!(solve(&[vec![0.0]], &[1.0]).is_none());
        assert_eq!(solve(&[], &[]), Some(Vec::new()));
    }
}
