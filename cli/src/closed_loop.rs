//! One closed-loop run of a file's problem for `ocp simulate` and `ocp demo`: the run itself is
//! `ocp_backends::setup::run_with`'s (plant, schedule, controller, metrics); here are the
//! progress bar, the GPU engine and the files (trajectory CSV, JSON summary, plots).

use crate::{controllers, source, Failure};
use ocp_backends::setup::{self, Observer};
pub use ocp_backends::setup::{Outcome, RunOptions};
use ocp_backends::sim::metrics::ChannelSummary;
use ocp_backends::sim::Progress;
use ocp_backends::Model;
use ocp_dsl::ir;
use ocp_plots::{self as plots, Panel, PlotOutcome, Series};
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The scenario `name` of problem `pi` (or the problem's only/first scenario; `None` if it has none).
pub fn pick_scenario(program: &ir::Program, pi: usize, name: Option<&str>) -> Result<Option<usize>, Failure> {
    Ok(setup::pick_scenario(program, pi, name)?)
}

/// The notices up front (a notice may say what the run will cost), then a progress bar on a
/// terminal.
#[derive(Default)]
struct Bar(Option<indicatif::ProgressBar>);

impl Observer for Bar {
    fn start(&mut self, notices: &[String], steps: u64, kind: &str) {
        for n in notices {
            source::eprint(&format!("{n}\n"));
        }
        if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
            let b = indicatif::ProgressBar::new(steps);
            if let Ok(style) = indicatif::ProgressStyle::with_template(&format!(
                "{kind:>6} {{bar:40}} {{pos}}/{{len}} steps, {{elapsed}} (eta {{eta}})"
            )) {
                b.set_style(style);
            }
            self.0 = Some(b);
        }
    }

    fn step(&mut self, p: Progress) {
        if let Some(b) = &self.0 {
            b.set_position(p.step as u64);
        }
    }

    fn finish(&mut self) {
        if let Some(b) = self.0.take() {
            b.finish_and_clear();
        }
    }
}

/// Runs problem `pi` of `program` (parameters `params`) under scenario `si` (or a 5 s default
/// from rest with the problem's references when `None`), the model through the Tape interpreter.
pub fn run(
    program: &mut ir::Program,
    pi: usize,
    si: Option<usize>,
    params: Vec<f64>,
    o: &RunOptions,
) -> Result<Outcome, Failure> {
    let wall = std::time::Instant::now();
    let model = controllers::interpreted(program, pi)?;
    let mut out = run_with(program, pi, si, params, o, model)?;
    out.wall_s = wall.elapsed().as_secs_f64();
    Ok(out)
}

/// [`run`] with a given implementation of the problem's model (generated Rust, say) for both the
/// plant and the controller. The scenario `si` may belong to another problem with the same
/// references.
pub fn run_with<M: Model + 'static>(
    program: &mut ir::Program,
    pi: usize,
    si: Option<usize>,
    params: Vec<f64>,
    o: &RunOptions,
    model: Arc<M>,
) -> Result<Outcome, Failure> {
    Ok(setup::run_with(program, pi, si, params, o, model, controllers::engine, &mut Bar::default())?)
}

fn num(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

fn summary_json(s: &ChannelSummary) -> Value {
    json!({
        "steady_state_error": num(s.steady_state_error),
        "rise_time_s": num(s.rise_time),
        "overshoot_percent": num(s.overshoot_percent),
        "settling_time_s": num(s.settling_time),
        "itae": num(s.itae),
        "steps": s.steps,
        "unreached": s.unreached,
    })
}

/// The files of a run: its JSON summary, `trajectory.csv` and plots.
pub trait OutcomeFiles {
    /// The JSON summary.
    fn json(&self, files: &[PathBuf]) -> Value;
    /// Writes `trajectory.csv`, `summary.json` and the plots into `dir` (`prefix` before each
    /// name); returns the files and plot warnings.
    fn write(&self, dir: &Path, prefix: &str) -> Result<(Vec<PathBuf>, Vec<String>), Failure>;
}

impl OutcomeFiles for Outcome {
    /// The JSON summary.
    fn json(&self, files: &[PathBuf]) -> Value {
        let r = &self.result;
        json!({
            "model": self.model,
            "problem": self.problem,
            "scenario": self.scenario,
            "controller": self.controller,
            "device": self.device,
            "duration_s": num(r.t.last().copied().unwrap_or(0.0)),
            "control_period_s": num(r.period),
            "steps": r.steps(),
            "actual_cost": num(self.actual_cost),
            "channels": self.channels.iter().map(|c| json!({
                "name": c.name,
                "summary": c.summary.as_ref().map(summary_json),
                "iae": num(c.iae),
                "steps": c.steps.iter().map(|s| json!({
                    "initial": num(s.initial), "target": num(s.target),
                    "rise_time_s": s.rise_time.map(num), "overshoot_percent": s.overshoot_percent.map(num),
                    "settling_time_s": s.settling_time.map(num), "steady_state_error": num(s.steady_state_error),
                    "itae": num(s.itae), "iae": num(s.iae),
                })).collect::<Vec<_>>(),
            })).collect::<Vec<_>>(),
            "average": self.average.as_ref().map(summary_json),
            "solve_time_s": self.solve.as_ref().map(|s| json!({
                "median": num(s.median), "p99": num(s.p99), "max": num(s.max), "mean": num(s.mean),
                "overruns": s.overruns, "period": num(s.period),
            })),
            "failures": r.failures(),
            "first_failure": r.first_failure.as_ref().map(|(t, m)| json!({"t": num(*t), "message": m})),
            "recoveries": r.recoveries.iter().map(|(t, m)| json!({"t": num(*t), "message": m})).collect::<Vec<_>>(),
            "aborted": r.aborted,
            "notices": self.notices,
            "wall_s": num(self.wall_s),
            "files": files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
        })
    }

    /// Writes `trajectory.csv`, `summary.json` and the plots into `dir` (`prefix` before each
    /// name); returns the files and plot warnings.
    fn write(&self, dir: &Path, prefix: &str) -> Result<(Vec<PathBuf>, Vec<String>), Failure> {
        std::fs::create_dir_all(dir).map_err(|e| Failure::new(format!("{}: {e}", dir.display())))?;
        let mut files = Vec::new();
        let csv = dir.join(format!("{prefix}trajectory.csv"));
        std::fs::write(&csv, trajectory_csv(self)).map_err(|e| Failure::new(format!("{}: {e}", csv.display())))?;
        files.push(csv);
        let mut plots = plots(self, dir, prefix);
        files.append(&mut plots.written);
        let json_path = dir.join(format!("{prefix}summary.json"));
        files.push(json_path.clone());
        let text = serde_json::to_string_pretty(&self.json(&files)).unwrap_or_default();
        std::fs::write(&json_path, text + "\n").map_err(|e| Failure::new(format!("{}: {e}", json_path.display())))?;
        Ok((files, plots.warnings))
    }
}

/// Creates `dir` if needed and checks that files can be written there, so that a run whose
/// results could not be saved fails before it starts, not after.
pub fn writable_dir(dir: &Path) -> Result<(), Failure> {
    let bad = |e: std::io::Error| Failure::new(format!("{}: not a writable directory ({e})", dir.display()));
    std::fs::create_dir_all(dir).map_err(bad)?;
    let probe = dir.join(format!(".ocp-write-test-{}", std::process::id()));
    std::fs::write(&probe, b"").map_err(bad)?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

fn trajectory_csv(o: &Outcome) -> String {
    let r = &o.result;
    let mut s = String::from("t");
    for n in o.states.iter().chain(&o.inputs).chain(&o.references) {
        let _ = write!(s, ",{n}");
    }
    s.push_str(",solve_time_s,status\n");
    for k in 0..r.t.len() {
        let _ = write!(s, "{}", r.t[k]);
        for i in 0..r.nx {
            let _ = write!(s, ",{}", r.x.get(k * r.nx + i).copied().unwrap_or(f64::NAN));
        }
        let stepped = k < r.steps();
        for j in 0..r.nu {
            if stepped {
                let _ = write!(s, ",{}", r.u[k * r.nu + j]);
            } else {
                s.push(',');
            }
        }
        for j in 0..r.nr {
            if stepped {
                let _ = write!(s, ",{}", r.r[k * r.nr + j]);
            } else {
                s.push(',');
            }
        }
        if stepped {
            let _ = writeln!(s, ",{},{}", r.solve_time_s[k], r.status[k]);
        } else {
            s.push_str(",,\n");
        }
    }
    s
}

fn plots(o: &Outcome, dir: &Path, prefix: &str) -> PlotOutcome {
    let r = &o.result;
    let mut out = PlotOutcome::default();
    let title = format!("{} / {} — {}", o.model, o.scenario, o.controller);
    // Tracked states against their commands (one panel each, at most 8), else the first states.
    let t_steps: Vec<f64> = r.t[..r.steps()].to_vec();
    let panels: Vec<Panel> = if o.channels.is_empty() {
        (0..r.nx.min(8))
            .map(|i| Panel {
                title: o.states[i].clone(),
                y_label: o.states[i].clone(),
                series: vec![Series { name: o.states[i].clone(), x: r.t.clone(), y: r.state(i), dashed: false }],
            })
            .collect()
    } else {
        o.channels
            .iter()
            .take(8)
            .map(|c| Panel {
                title: c.name.clone(),
                y_label: c.name.clone(),
                series: vec![
                    Series { name: c.name.clone(), x: r.t.clone(), y: r.state(c.state), dashed: false },
                    Series {
                        name: format!("{} command", c.name),
                        x: t_steps.clone(),
                        y: r.reference(c.reference),
                        dashed: true,
                    },
                ],
            })
            .collect()
    };
    out.merge(plots::line_panels(&dir.join(format!("{prefix}states")), &title, "time (s)", &panels));
    let inputs = Panel {
        title: "inputs".into(),
        y_label: "u".into(),
        series: (0..r.nu)
            .map(|j| Series { name: o.inputs[j].clone(), x: t_steps.clone(), y: r.input(j), dashed: false })
            .collect(),
    };
    out.merge(plots::line_panels(&dir.join(format!("{prefix}inputs")), &title, "time (s)", &[inputs]));
    let ms: Vec<f64> = r.solve_time_s.iter().map(|s| s * 1e3).collect();
    out.merge(plots::histogram(
        &dir.join(format!("{prefix}solve_times")),
        &format!("{title}: solve times"),
        "solve time (ms)",
        &ms,
        40,
        Some((r.period * 1e3, "control period")),
    ));
    out
}
