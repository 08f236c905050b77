//! `ocp experiment NAME`: reproductions of the dissertation's studies.
//!
//! `qp-scaling` (chapter 5, section 5.4.6): QP assembly and solve times of the four formulations
//! — traditional (one input per step) and knot-parameterized, each large sparse and small dense —
//! plus partial condensing, on n-link planar robots, for random initial and goal states
//! ([`ocp_backends::lmpc::scaling`]). With Python, numpy, scipy and osqp installed, the same
//! problems are also assembled and solved the dissertation's way (`bench/reference/qp_osqp.py`:
//! numpy/scipy assembly, OSQP eps 1e-4, cold start) in the same run, and the table shows the ratio.

use crate::source;
use crate::Failure;
use ocp_backends::lmpc::scaling::{self, Case, Timing};
use ocp_backends::lmpc::Formulation;
use ocp_backends::parameterize::InputParameterization;
use std::collections::HashMap;
use std::path::Path;

/// The n-link planar robot of section 5.4.6 (built in, so the experiment runs from any folder).
const NLINK_PLANAR: &str = include_str!("../../models/nlink_planar.ocp");
/// The Python reference script (written to a temporary file when the checkout's copy is absent).
const PYTHON_REFERENCE: &str = include_str!("../../bench/reference/qp_osqp.py");

/// Arguments of `ocp experiment`.
#[derive(clap::Args, Clone)]
pub struct ExperimentArgs {
    /// The study: knots, horizon, robustness, scaling, swingup or qp-scaling.
    #[arg(value_name = "NAME")]
    name: String,
    /// The dissertation's size (default: a quick size that runs in seconds to a minute).
    #[arg(long)]
    full: bool,
    /// Folder for the plots, CSV and JSON of the closed-loop studies (default `experiments/NAME`).
    #[arg(long, value_name = "DIR")]
    out: Option<std::path::PathBuf>,
    /// Numbers of links, comma-separated (default 1,4,7,10,13; --full: 1..13).
    #[arg(long, value_name = "N1,N2,...")]
    links: Option<String>,
    /// Horizons, comma-separated (default 50,100).
    #[arg(long, value_name = "T1,T2,...")]
    horizons: Option<String>,
    /// Knots of the parameterized formulations.
    #[arg(long, default_value_t = 5)]
    knots: usize,
    /// Random problems per (n, T) (default 3; --full: 10; at most 1000).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..=1000))]
    trials: Option<u16>,
    /// Repeats per problem for the medians (default 5; at most 1000).
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u16).range(1..=1000))]
    repeats: u16,
    /// The Python + OSQP comparison: auto (run it when python3 has numpy, scipy and osqp), off,
    /// or the path of a python interpreter.
    #[arg(long, default_value = "auto")]
    python: String,
    /// Print JSON instead of tables.
    #[arg(long)]
    json: bool,
}

/// One row of the study: a formulation and solver on the problems of one (n, T).
struct Row {
    n: usize,
    t: usize,
    label: &'static str,
    timing: Timing,
    python: Option<PythonCell>,
}

#[derive(Clone, Debug, Default)]
struct PythonCell {
    assembly_s: f64,
    osqp_s: f64,
    clarabel_s: Option<f64>,
    objective: f64,
}

/// One formulation and solver of the table.
struct Variant {
    label: &'static str,
    /// Knots (else one input per step).
    parameterized: bool,
    formulation: Formulation,
    solver: &'static str,
    /// Only x₀ changes between solves (S and P reused, the solver warm).
    reuse: bool,
    /// The matching formulation of the Python reference.
    python: Option<&'static str>,
}

const fn variant(
    label: &'static str,
    parameterized: bool,
    formulation: Formulation,
    solver: &'static str,
    reuse: bool,
    python: Option<&'static str>,
) -> Variant {
    Variant { label, parameterized, formulation, solver, reuse, python }
}

const ROWS: &[Variant] = &[
    variant("traditional sparse", false, Formulation::Sparse, "clarabel", false, Some("traditional_sparse")),
    variant("traditional dense", false, Formulation::Condensed, "clarabel", false, Some("traditional_condensed")),
    variant("param. sparse", true, Formulation::Sparse, "clarabel", false, Some("parameterized_sparse")),
    variant("param. partial", true, Formulation::Partial(0), "clarabel", false, None),
    variant("param. dense", true, Formulation::Condensed, "clarabel", false, Some("parameterized_condensed")),
    variant("param. dense boxqp", true, Formulation::Condensed, "boxqp", false, Some("parameterized_condensed")),
    variant(
        "param. dense boxqp, x0 only",
        true,
        Formulation::Condensed,
        "boxqp",
        true,
        Some("parameterized_condensed"),
    ),
];

fn parse_list(flag: &str, text: &str) -> Result<Vec<usize>, Failure> {
    text.split(',')
        .map(|s| {
            s.trim().parse::<usize>().map_err(|_| Failure::new(format!("{flag}: `{}` is not a whole number", s.trim())))
        })
        .collect()
}

/// Runs `ocp experiment`.
pub fn run(args: &ExperimentArgs) -> Result<(), Failure> {
    match args.name.as_str() {
        "qp-scaling" => qp_scaling(args),
        name @ ("knots" | "horizon" | "robustness" | "scaling" | "swingup") => {
            let o = crate::studies::StudyOptions {
                full: args.full,
                out: args.out.clone().unwrap_or_else(|| Path::new("experiments").join(name)),
                json: args.json,
            };
            match name {
                "knots" => crate::studies::linear::knots(&o),
                "horizon" => crate::studies::linear::horizon(&o),
                "robustness" => crate::studies::linear::robustness(&o),
                "scaling" => crate::studies::scaling::scaling(&o),
                _ => crate::studies::swingup::swingup(&o),
            }
        }
        other => Err(Failure::new(format!(
            "unknown experiment `{other}`; experiments: knots, horizon, robustness, scaling, swingup, qp-scaling"
        ))),
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

fn qp_scaling(args: &ExperimentArgs) -> Result<(), Failure> {
    let links = match &args.links {
        Some(l) => parse_list("--links", l)?,
        None if args.full => (1..=13).collect(),
        None => vec![1, 4, 7, 10, 13],
    };
    let horizons = match &args.horizons {
        Some(h) => parse_list("--horizons", h)?,
        None => vec![50, 100],
    };
    if links.iter().any(|&n| n == 0 || n > 30) {
        return Err(Failure::new("--links: numbers of links from 1 to 30"));
    }
    if horizons.iter().any(|&t| t < args.knots.max(2)) {
        return Err(Failure::new(format!(
            "--horizons: every horizon must be at least the number of knots ({})",
            args.knots
        )));
    }
    let trials = args.trials.map_or(if args.full { 10 } else { 3 }, usize::from);
    let python = python_interpreter(&args.python);
    let mut all_cases: Vec<(usize, usize, Vec<Case>)> = Vec::new();
    for &n in &links {
        for &t in &horizons {
            let cases = scaling::planar_cases(NLINK_PLANAR, n, t, args.knots, trials, 2024).map_err(Failure::new)?;
            all_cases.push((n, t, cases));
        }
    }
    let py = match &python {
        Some(py) => {
            source::eprint(&format!("running the Python + OSQP reference with {py} …\n"));
            match run_python(py, &all_cases, args.repeats.into()) {
                Ok(r) => Some(r),
                Err(e) => {
                    source::eprint(&format!("note: the Python reference did not run ({e}); our numbers only\n"));
                    None
                }
            }
        }
        None => None,
    };
    let mut rows = Vec::new();
    for (n, t, cases) in &all_cases {
        for &Variant { label, parameterized, formulation, solver, reuse, python: py_key } in ROWS {
            let mut asm = Vec::new();
            let mut sol = Vec::new();
            let mut obj = Vec::new();
            let mut last = None;
            for case in cases {
                let mut pr = case.problem.clone();
                if !parameterized {
                    pr.parameterization = InputParameterization::Full;
                }
                // the dense traditional QP is large: fewer repeats
                let repeats =
                    if !parameterized && formulation == Formulation::Condensed { 1 } else { args.repeats.into() };
                let tm = if reuse {
                    scaling::time_warm(&pr, formulation, solver, repeats)
                } else {
                    scaling::time_cold(&pr, formulation, solver, repeats)
                }
                .map_err(|e| Failure::new(format!("n = {n}, T = {t}, {label}: {e}")))?;
                asm.push(tm.assembly_s);
                sol.push(tm.solve_s);
                obj.push(tm.objective);
                last = Some(tm);
            }
            let Some(mut timing) = last else { continue };
            timing.assembly_s = median(asm);
            timing.solve_s = median(sol);
            timing.objective = median(obj);
            let python = py_key.and_then(|k| py.as_ref().and_then(|p| p.get(&(*n, *t, k.to_string())).cloned()));
            rows.push(Row { n: *n, t: *t, label, timing, python });
        }
    }
    if args.json {
        source::print(&json(&rows, trials, args));
    } else {
        source::print(&table(&rows, trials, args, py.is_some()));
    }
    Ok(())
}

fn python_interpreter(choice: &str) -> Option<String> {
    let candidate = match choice {
        "off" | "none" | "no" => return None,
        "auto" => "python3".to_string(),
        path => path.to_string(),
    };
    let ok = std::process::Command::new(&candidate)
        .args(["-c", "import numpy, scipy, osqp"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if ok {
        Some(candidate)
    } else {
        if choice != "auto" {
            source::eprint(&format!(
                "note: {candidate} cannot import numpy, scipy and osqp; skipping the Python reference\n"
            ));
        } else {
            source::eprint(
                "note: python3 with numpy, scipy and osqp not found (python3 -m pip install numpy scipy osqp clarabel); \
                 skipping the Python + OSQP reference\n",
            );
        }
        None
    }
}

fn vec_json(v: &[f64]) -> String {
    format!("[{}]", v.iter().map(|x| format!("{x:e}")).collect::<Vec<_>>().join(","))
}

type PythonResults = HashMap<(usize, usize, String), PythonCell>;

fn run_python(py: &str, cases: &[(usize, usize, Vec<Case>)], repeats: usize) -> Result<PythonResults, String> {
    // A private directory: the script and its input are not where another user could plant them.
    let private = crate::private_dir::PrivateDir::new("ocp-qp-scaling").map_err(|e| e.to_string())?;
    let dir = private.path();
    let script = {
        let local = Path::new(env!("CARGO_MANIFEST_DIR")).join("../bench/reference/qp_osqp.py");
        if local.exists() {
            local
        } else {
            let p = dir.join("qp_osqp.py");
            std::fs::write(&p, PYTHON_REFERENCE).map_err(|e| e.to_string())?;
            p
        }
    };
    let mut problems = Vec::new();
    for (n, t, cs) in cases {
        for (i, c) in cs.iter().enumerate() {
            let pr = &c.problem;
            let (nx, nu) = (pr.dynamics.nx, pr.dynamics.nu);
            let diag = |m: &[f64], k: usize| (0..k).map(|i| m[i * k + i]).collect::<Vec<f64>>();
            let umax = pr.input_bounds[0].1;
            // the dense traditional QP of Python takes seconds at n = 13, T = 100: one trial only
            let formulations = if i == 0 {
                "[\"traditional_sparse\",\"traditional_condensed\",\"parameterized_sparse\",\"parameterized_condensed\"]"
            } else {
                "[\"traditional_sparse\",\"parameterized_sparse\",\"parameterized_condensed\"]"
            };
            problems.push(format!(
                "{{\"id\":\"{n}-{t}-{i}\",\"n\":{n},\"T\":{t},\"knots\":{},\"nx\":{nx},\"nu\":{nu},\"A\":{},\"B\":{},\"w\":{},\"x0\":{},\
                 \"xgoal\":{},\"q_diag\":{},\"r_diag\":{},\"qt_diag\":{},\"umax\":{umax:e},\"formulations\":{formulations}}}",
                c.knots,
                vec_json(&pr.dynamics.a),
                vec_json(&pr.dynamics.b),
                vec_json(&pr.dynamics.w),
                vec_json(&pr.x0),
                vec_json(&c.goal),
                vec_json(&diag(&c.weights.q, nx)),
                vec_json(&diag(&c.weights.r, nu)),
                vec_json(&diag(&c.weights.qt, nx)),
            ));
        }
    }
    let input = dir.join("problems.json");
    std::fs::write(&input, format!("{{\"repeats\":{repeats},\"problems\":[{}]}}", problems.join(",")))
        .map_err(|e| e.to_string())?;
    let out = std::process::Command::new(py)
        .arg(&script)
        .arg(&input)
        .env("OMP_NUM_THREADS", "1")
        .env("OPENBLAS_NUM_THREADS", "1")
        .env("MKL_NUM_THREADS", "1")
        .output()
        .map_err(|e| e.to_string())?;
    drop(private);
    if !out.status.success() {
        return Err(format!(
            "exit status {}: {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).lines().last().unwrap_or("")
        ));
    }
    let v: serde_json::Value =
        serde_json::from_slice(&out.stdout).map_err(|e| format!("bad JSON from the script: {e}"))?;
    let mut acc: HashMap<(usize, usize, String), Vec<PythonCell>> = HashMap::new();
    for r in v["results"].as_array().ok_or("no results")? {
        let (Some(n), Some(t), Some(f)) = (r["n"].as_u64(), r["T"].as_u64(), r["formulation"].as_str()) else {
            continue;
        };
        let cell = PythonCell {
            assembly_s: r["assembly_s"].as_f64().unwrap_or(f64::NAN),
            osqp_s: r["osqp_run_time_s"].as_f64().unwrap_or(f64::NAN),
            clarabel_s: r["clarabel_solve_s"].as_f64(),
            objective: r["objective"].as_f64().unwrap_or(f64::NAN),
        };
        acc.entry((n as usize, t as usize, f.to_string())).or_default().push(cell);
    }
    Ok(acc
        .into_iter()
        .map(|(k, cells)| {
            let cl: Vec<f64> = cells.iter().filter_map(|c| c.clarabel_s).collect();
            let cell = PythonCell {
                assembly_s: median(cells.iter().map(|c| c.assembly_s).collect()),
                osqp_s: median(cells.iter().map(|c| c.osqp_s).collect()),
                clarabel_s: if cl.is_empty() { None } else { Some(median(cl)) },
                objective: median(cells.iter().map(|c| c.objective).collect()),
            };
            (k, cell)
        })
        .collect())
}

fn ms(s: f64) -> String {
    if !s.is_finite() {
        "—".into()
    } else if s < 1e-3 {
        format!("{:.3}", s * 1e3)
    } else {
        format!("{:.2}", s * 1e3)
    }
}

fn table(rows: &[Row], trials: usize, args: &ExperimentArgs, with_python: bool) -> String {
    let mut out = format!(
        "QP MPC solve times, n-link planar robots (section 5.4.6): dt 0.01, |τ| ≤ 2 N m, Q = 1 / 0.01, R = 1e-3, {} knots; \
         medians over {trials} random problems × {} repeats, ms\n",
        args.knots, args.repeats
    );
    out.push_str(if with_python {
        "python: the same problems assembled with numpy/scipy and solved by OSQP (eps 1e-4), one thread; ratio = python \
         (assembly + OSQP) / ours (assembly + solve)\n\n"
    } else {
        "\n"
    });
    let header = format!(
        "{:>3} {:>4}  {:<28} {:>9} {:>9} {:>9} {:>12}{}\n",
        "n",
        "T",
        "formulation",
        "assembly",
        "solve",
        "total",
        "J",
        if with_python {
            format!(" {:>9} {:>9} {:>9} {:>7}", "py asm", "OSQP", "py total", "ratio")
        } else {
            String::new()
        }
    );
    out.push_str(&header);
    out.push_str(&"-".repeat(header.chars().count().saturating_sub(1)));
    out.push('\n');
    for r in rows {
        let total = r.timing.assembly_s + r.timing.solve_s;
        out.push_str(&format!(
            "{:>3} {:>4}  {:<28} {:>9} {:>9} {:>9} {:>12.4}",
            r.n,
            r.t,
            r.label,
            ms(r.timing.assembly_s),
            ms(r.timing.solve_s),
            ms(total),
            r.timing.objective
        ));
        if with_python {
            match &r.python {
                Some(p) => {
                    let pt = p.assembly_s + p.osqp_s;
                    out.push_str(&format!(
                        " {:>9} {:>9} {:>9} {:>6.1}×",
                        ms(p.assembly_s),
                        ms(p.osqp_s),
                        ms(pt),
                        pt / total
                    ));
                }
                None => out.push_str(&format!(" {:>9} {:>9} {:>9} {:>7}", "", "", "", "")),
            }
        }
        if r.timing.status != "solved" {
            out.push_str(&format!("  ({})", r.timing.status));
        }
        out.push('\n');
    }
    out
}

fn json(rows: &[Row], trials: usize, args: &ExperimentArgs) -> String {
    let items: Vec<String> = rows
        .iter()
        .map(|r| {
            let py = match &r.python {
                Some(p) => format!(
                    "{{\"assembly_s\":{:e},\"osqp_solve_s\":{:e},\"clarabel_solve_s\":{},\"objective\":{:e}}}",
                    p.assembly_s,
                    p.osqp_s,
                    p.clarabel_s.map_or("null".to_string(), |v| format!("{v:e}")),
                    p.objective
                ),
                None => "null".into(),
            };
            format!(
                "{{\"n\":{},\"T\":{},\"formulation\":\"{}\",\"assembly_s\":{:e},\"solve_s\":{:e},\"objective\":{:e},\"iterations\":{},\
                 \"status\":\"{}\",\"python\":{py}}}",
                r.n, r.t, r.label, r.timing.assembly_s, r.timing.solve_s, r.timing.objective, r.timing.iterations, r.timing.status
            )
        })
        .collect();
    format!(
        "{{\"experiment\":\"qp-scaling\",\"knots\":{},\"trials\":{trials},\"repeats\":{},\"rows\":[{}]}}\n",
        args.knots,
        args.repeats,
        items.join(",")
    )
}
