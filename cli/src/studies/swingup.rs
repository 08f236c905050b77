//! `ocp experiment swingup`: the 3-link swing-up of dissertation section 6.3.2 (Table 6.1).
//!
//! Set-up (that of shared/refs/ANCHORS.md, "Swing-up anchors"): problem `swingup` of
//! `models/swingup3.ocp` (three 1 kg, 0.5 m rods, |τ| ≤ 10 N m, weights 3, 2, 1 on the wrapped
//! position errors, 30, 20, 10 terminal, 1e-4 on the inputs, horizon 25 steps of 0.02 s with one
//! RK4 step per step). The plant is the same discrete model: one RK4 step per 0.02 s control
//! period. The arm starts at rest hanging down (q = 0) and should reach upright, q = (π, 0, 0).
//! NEMPC, MPPI and DDP MPC (box-constrained) each run the closed loop; the actual cost is the sum
//! of the problem's stage cost over the control steps (x_0 counted, the final state not), which
//! with the problem's atan2-wrapped errors is exactly the anchors' J.
//!
//! Full size: 5 s (250 steps), 500 samples for NEMPC and MPPI (the chapter's). Quick size: 2 s,
//! 96 samples — the DDP anchor (467.6 over 5 s) is reached by about 0.7 s and costs almost nothing
//! afterwards, so its quick cost is comparable to the anchor too.
//!
//! Outputs in the output folder: `swingup.csv` (per-step trajectories of every controller),
//! `summary.json`, `swingup_angles.svg/png` (joint angles vs time) and
//! `swingup_solve_times_<controller>.svg/png` (solve-time histograms).

use super::StudyOptions;
use crate::controllers::{self, Overrides};
use crate::source;
use crate::Failure;
use ocp_backends::sim::metrics::solve_time_stats;
use ocp_backends::sim::{simulate, Plant, Scenario, ScheduleEntry, SimResult};
use ocp_backends::{interpret, Model};
use ocp_dsl::kernels::KernelOptions;
use ocp_plots::{self as plots, Panel, PlotOutcome, Series};
use serde_json::json;
use std::fmt::Write as _;

const SWINGUP3: &str = include_str!("../../../models/swingup3.ocp");

/// Control period and plant step (one RK4 step per period), seconds.
const DT: f64 = 0.02;
/// The independent anchor: box-constrained DDP MPC over 5 s (ANCHORS.md).
const ANCHOR_COST: f64 = 467.6;
/// "Upright": every joint within this of the goal, wrapped (rad).
const UPRIGHT_TOL: f64 = 0.1;

/// One controller's row of the table, with the dissertation's Table 6.1 numbers.
struct Row {
    label: &'static str,
    kind: &'static str,
    paper_cost: f64,
    paper_time: f64,
    result: SimResult,
    cost: f64,
    device: String,
}

fn wrap(a: f64) -> f64 {
    a.sin().atan2(a.cos())
}

/// Largest wrapped joint error at state row `k` of `r`.
fn joint_error(r: &SimResult, k: usize, goal: &[f64]) -> f64 {
    let row = &r.x[k * r.nx..(k + 1) * r.nx];
    goal.iter().enumerate().map(|(j, g)| wrap(row[j] - g).abs()).fold(0.0, f64::max)
}

/// First time the arm is upright, and the time from which it stays upright to the end (if it does).
fn upright_times(r: &SimResult, goal: &[f64]) -> (Option<f64>, Option<f64>) {
    let n = r.t.len();
    let up: Vec<bool> = (0..n).map(|k| joint_error(r, k, goal) <= UPRIGHT_TOL).collect();
    let first = up.iter().position(|&u| u).map(|k| r.t[k]);
    let stays = match up.iter().rposition(|&u| !u) {
        None => r.t.first().copied(),
        Some(k) if k + 1 < n => Some(r.t[k + 1]),
        Some(_) => None,
    };
    (first, stays)
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "never".into(), |x| format!("{x:.digits$}"))
}

/// Table 6.1: NEMPC, MPPI and DDP MPC swinging the 3-link arm up (see the module doc).
pub fn swingup(o: &StudyOptions) -> Result<(), Failure> {
    let duration = if o.full { 5.0 } else { 2.0 };
    let population = if o.full { 500 } else { 96 };
    let checked = crate::source::check(SWINGUP3, &[]);
    let mut program = checked.program.ok_or_else(|| Failure::new("models/swingup3.ocp does not check"))?;
    let pi = program
        .problems
        .iter()
        .position(|p| p.name == "swingup")
        .ok_or_else(|| Failure::new("models/swingup3.ocp has no problem `swingup`"))?;
    let pb = program.problems[pi].clone();
    let model_ir = program.models[pb.model].clone();
    let params = model_ir.param_defaults();
    let refs: Vec<f64> = pb.references.iter().map(|r| r.default).collect();
    let goal = refs.clone();
    let nq = goal.len();
    let mut goal_state = goal.clone();
    goal_state.extend(vec![0.0; nq]);
    let plant_model = interpret(&mut program, &model_ir, &KernelOptions { regressor: false, ..Default::default() })
        .map_err(|e| Failure::new(format!("model {}: {e}", model_ir.name)))?;
    let nx = plant_model.info().nx();
    if nx != 2 * nq {
        return Err(Failure::new(format!("swingup: expected {} states, the model has {nx}", 2 * nq)));
    }
    let scenario = Scenario {
        duration,
        control_period: DT,
        x0: vec![0.0; nx],
        schedule: vec![ScheduleEntry { time: 0.0, references: refs.clone(), goal_state: Some(goal_state) }],
        noise: vec![],
        seed: 0,
        u_initial: None,
    };
    let specs: [(&'static str, &'static str, f64, f64); 3] =
        [("NEMPC", "nempc", 889.0, 0.0295), ("MPPI", "mppi", 1285.0, 0.0276), ("DDP MPC", "ddp", 1345.0, 0.245)];
    let mut rows = Vec::new();
    let mut notices: Vec<String> = Vec::new();
    for (label, kind, paper_cost, paper_time) in specs {
        let over =
            Overrides { population: (kind != "ddp").then_some(population), seed: Some(1), ..Overrides::default() };
        let mut built = controllers::build(&mut program, pi, kind, params.clone(), refs.clone(), &over)?;
        if let Some(n) = built.notice.take() {
            if !notices.contains(&n) {
                notices.push(n);
            }
        }
        let plant_copy = interpret(&mut program, &model_ir, &KernelOptions { regressor: false, ..Default::default() })
            .map_err(|e| Failure::new(format!("model {}: {e}", model_ir.name)))?;
        let mut plant = Plant::new(plant_copy, params.clone(), DT).map_err(|e| Failure::new(e.to_string()))?;
        let result = simulate(&mut plant, built.controller.as_mut(), &scenario, refs.len(), &mut |_| {})
            .map_err(|e| Failure::new(format!("swingup, {label}: {e}")))?;
        let cost = result.actual_cost(&built.problem.cost, &params);
        rows.push(Row { label, kind, paper_cost, paper_time, result, cost, device: built.device });
    }
    for n in &notices {
        source::eprint(&format!("{n}\n"));
    }
    std::fs::create_dir_all(&o.out).map_err(|e| Failure::new(format!("cannot create {}: {e}", o.out.display())))?;
    write_csv(o, &rows, nq)?;
    let mut outcome = plots_of(o, &rows, &goal, nq);
    let summary = summary_json(o, &rows, &goal, duration, population);
    let path = o.out.join("summary.json");
    std::fs::write(&path, format!("{summary:#}\n"))
        .map_err(|e| Failure::new(format!("cannot write {}: {e}", path.display())))?;
    if o.json {
        source::print(&format!("{summary}\n"));
    } else {
        source::print(&table(&rows, &goal, duration, population, o));
        outcome.written.sort();
        source::print(&format!(
            "wrote {} plot files and swingup.csv, summary.json to {}\n",
            outcome.written.len(),
            o.out.display()
        ));
    }
    for w in &outcome.warnings {
        source::eprint(&format!("warning: {w}\n"));
    }
    Ok(())
}

fn summary_json(o: &StudyOptions, rows: &[Row], goal: &[f64], duration: f64, population: usize) -> serde_json::Value {
    let controllers: Vec<serde_json::Value> = rows
        .iter()
        .map(|r| {
            let st = solve_time_stats(&r.result.solve_time_s, DT);
            let (first, stays) = upright_times(&r.result, goal);
            let last = r.result.t.len().saturating_sub(1);
            json!({
                "name": r.label,
                "solver": r.kind,
                "device": r.device,
                "cost": finite(r.cost),
                "cost_over_anchor": finite(r.cost / ANCHOR_COST),
                "mean_solve_s": st.as_ref().map(|s| s.mean),
                "median_solve_s": st.as_ref().map(|s| s.median),
                "max_solve_s": st.as_ref().map(|s| s.max),
                "overruns": r.result.overruns(),
                "failures": r.result.failures(),
                "steps": r.result.steps(),
                "first_upright_s": first,
                "upright_from_s": stays,
                "final_error_rad": finite(joint_error(&r.result, last, goal)),
                "final_time_s": r.result.t.get(last).copied(),
                "aborted": r.result.aborted.clone(),
                "dissertation_cost": r.paper_cost,
                "dissertation_solve_s": r.paper_time,
            })
        })
        .collect();
    json!({
        "study": "swingup",
        "full": o.full,
        "duration_s": duration,
        "dt_s": DT,
        "steps": (duration / DT).round() as usize,
        "population": population,
        "anchor_cost": ANCHOR_COST,
        "anchor_duration_s": 5.0,
        "upright_tolerance_rad": UPRIGHT_TOL,
        "controllers": controllers,
    })
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

fn table(rows: &[Row], goal: &[f64], duration: f64, population: usize, o: &StudyOptions) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Table 6.1: 3-link swing-up, {duration} s closed loop ({} steps of {DT} s, one RK4 step each), \
         {population} samples for NEMPC/MPPI{}",
        (duration / DT).round(),
        if o.full { "" } else { " (quick size; --full: 5 s, 500 samples)" }
    );
    let _ = writeln!(
        s,
        "{:<9} {:>10} {:>9} {:>13} {:>11} {:>12} {:>11} {:>13} {:>11} {:>8}",
        "",
        "cost",
        "/anchor",
        "mean solve s",
        "first up s",
        "upright from",
        "final err",
        "paper cost",
        "paper s",
        "failed"
    );
    for r in rows {
        let st = solve_time_stats(&r.result.solve_time_s, DT);
        let (first, stays) = upright_times(&r.result, goal);
        let last = r.result.t.len().saturating_sub(1);
        let _ = writeln!(
            s,
            "{:<9} {:>10.1} {:>9.2} {:>13.4} {:>11} {:>12} {:>11.3} {:>13.0} {:>11.4} {:>8}",
            r.label,
            r.cost,
            r.cost / ANCHOR_COST,
            st.map_or(f64::NAN, |s| s.mean),
            opt(first, 2),
            opt(stays, 2),
            joint_error(&r.result, last, goal),
            r.paper_cost,
            r.paper_time,
            r.result.failures()
        );
    }
    let _ = writeln!(
        s,
        "anchor: box-constrained DDP MPC (independent implementation), 5 s: cost {ANCHOR_COST}, upright from 0.68 s.\n\
         Upright: every joint within {UPRIGHT_TOL} rad of (π, 0, 0), wrapped; `upright from` is the time after which it \
         stays so; final err: the largest wrapped joint error at the end.\n\
         The dissertation's numbers (paper cost, paper s) are for an unstated dt, duration and arm: compare orderings \
         and ratios, not absolute values."
    );
    s
}

fn write_csv(o: &StudyOptions, rows: &[Row], nq: usize) -> Result<(), Failure> {
    let mut s = String::from("controller,t");
    for j in 0..nq {
        let _ = write!(s, ",q{}", j + 1);
    }
    for j in 0..nq {
        let _ = write!(s, ",qd{}", j + 1);
    }
    for j in 0..nq {
        let _ = write!(s, ",tau{}", j + 1);
    }
    s.push_str(",solve_time_s\n");
    for r in rows {
        let res = &r.result;
        for (k, t) in res.t.iter().enumerate() {
            let _ = write!(s, "{},{t}", r.label);
            for v in &res.x[k * res.nx..(k + 1) * res.nx] {
                let _ = write!(s, ",{v}");
            }
            if k < res.steps() {
                for v in &res.u[k * res.nu..(k + 1) * res.nu] {
                    let _ = write!(s, ",{v}");
                }
                let _ = writeln!(s, ",{}", res.solve_time_s[k]);
            } else {
                s.push_str(&",".repeat(res.nu + 1));
                s.push('\n');
            }
        }
    }
    let path = o.out.join("swingup.csv");
    std::fs::write(&path, s).map_err(|e| Failure::new(format!("cannot write {}: {e}", path.display())))
}

fn plots_of(o: &StudyOptions, rows: &[Row], goal: &[f64], nq: usize) -> PlotOutcome {
    let mut outcome = PlotOutcome::default();
    let panels: Vec<Panel> = (0..nq)
        .map(|j| {
            let mut series: Vec<Series> = rows
                .iter()
                .map(|r| Series { name: r.label.into(), x: r.result.t.clone(), y: r.result.state(j), dashed: false })
                .collect();
            let t_end = rows.iter().filter_map(|r| r.result.t.last().copied()).fold(0.0, f64::max);
            series.push(Series { name: "goal".into(), x: vec![0.0, t_end], y: vec![goal[j]; 2], dashed: true });
            Panel { title: String::new(), y_label: format!("q{} (rad)", j + 1), series }
        })
        .collect();
    outcome.merge(plots::line_panels(&o.out.join("swingup_angles"), "3-link swing-up: joint angles", "t (s)", &panels));
    for r in rows {
        let ms: Vec<f64> = r.result.solve_time_s.iter().map(|s| s * 1e3).collect();
        let stem = o.out.join(format!("swingup_solve_times_{}", r.kind));
        outcome.merge(plots::histogram(
            &stem,
            &format!("{}: solve times", r.label),
            "solve time (ms)",
            &ms,
            30,
            Some((DT * 1e3, "control period")),
        ));
    }
    outcome
}
