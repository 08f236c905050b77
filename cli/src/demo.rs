//! `ocp demo`: the built-in example. The 24-state orange arm (three pneumatic continuum joints
//! with rigid links, `models/orange_arm.ocp`) follows the step commands of Table 4.2 in closed
//! loop, once with parameterized QP MPC (re-linearized every step) and once with NEMPC (a GPU
//! if there is a hardware one, else all CPU cores), and the Table 4.3 metrics of both are
//! printed side by side; trajectories, summaries and plots go to the output folder.
//!
//! The model runs as Rust generated from the same file at build time (`ocp-models`), about five
//! times faster than the Tape interpreter of `ocp simulate`. The dissertation holds each command
//! 20 s; the demo holds it `--hold` seconds (4 by default) and integrates the plant at 200 Hz
//! (RK4; `--plant-rate`), so that it finishes in under a minute on two cores.

use crate::closed_loop::{self, Outcome, OutcomeFiles, RunOptions};
use crate::controllers::Overrides;
use crate::source;
use crate::Failure;
use ocp_plots::{self as plots, Panel, Series};
use std::fmt::Write as _;
use std::path::PathBuf;

/// The orange arm, its Table 4.2 scenario and the two problems.
const ORANGE_ARM: &str = include_str!("../../models/orange_arm.ocp");

/// Arguments of `ocp demo`.
#[derive(clap::Args, Clone)]
pub struct DemoArgs {
    /// Seconds each command of Table 4.2 is held (the dissertation: 20).
    #[arg(long, default_value_t = 4.0, value_name = "S")]
    hold: f64,
    /// Plant integration rate in Hz.
    #[arg(long, default_value_t = 200.0, value_name = "HZ")]
    plant_rate: f64,
    /// The controllers, comma-separated: qp, nempc.
    #[arg(long, default_value = "qp,nempc", value_name = "LIST")]
    controllers: String,
    /// Where NEMPC's rollouts run: auto (a hardware GPU if present, else the CPU), cpu or gpu.
    #[arg(long, default_value = "auto", value_name = "auto|cpu|gpu")]
    device: String,
    /// Output folder.
    #[arg(long, default_value = "ocp-out/demo", value_name = "DIR")]
    out: PathBuf,
    /// Read the problems and scenario (`table42`, `table42_nempc`) from this copy of
    /// `models/orange_arm.ocp` instead of the built-in one, to try other weights and settings;
    /// its model must be the built-in orange arm (it runs as the compiled model).
    #[arg(long, value_name = "FILE")]
    file: Option<PathBuf>,
}

/// Runs the demo.
pub fn run(args: &DemoArgs) -> Result<(), Failure> {
    if !(args.hold.is_finite() && args.hold > 0.0) {
        return Err(Failure::new(format!("--hold: expected a positive number of seconds, got {}", args.hold)));
    }
    let kinds: Vec<String> = args.controllers.split(',').map(|s| s.trim().to_string()).collect();
    if let Some(k) = kinds.iter().find(|k| !["qp", "nempc"].contains(&k.as_str())) {
        return Err(Failure::new(format!("--controllers: unknown `{k}` (use qp, nempc)")));
    }
    // Before minutes of simulation whose results could then not be saved.
    closed_loop::writable_dir(&args.out)?;
    let mut program = match &args.file {
        None => match crate::source::check(ORANGE_ARM, &[]).program {
            Some(p) => p,
            None => return Err(Failure::new("the built-in orange arm model does not check (a bug)")),
        },
        Some(f) => {
            let loaded = source::load(f)?;
            let Some(p) = loaded.checked.program else {
                return Err(Failure::new(format!("{} has errors; fix them first (see `ocp check`)", loaded.name)));
            };
            let builtin = ocp_models::orange_arm::info();
            let same = p.models.iter().any(|m| {
                m.name == "orange_arm"
                    && m.states.vars.len() == builtin.nx()
                    && m.inputs.vars.len() == builtin.nu()
                    && m.param_defaults() == builtin.param_defaults
            });
            if !same {
                return Err(Failure::new(format!(
                    "{}: --file must keep the built-in orange_arm model unchanged (it runs compiled); change only \
                     its problems and scenario",
                    loaded.name
                )));
            }
            p
        }
    };
    let find = |name: &str| program.problems.iter().position(|p| p.name == name);
    let (Some(qp), Some(nempc), Some(si)) =
        (find("table42"), find("table42_nempc"), program.scenarios.iter().position(|s| s.name == "table42"))
    else {
        return Err(Failure::new("the built-in orange arm model lacks its table42 problems (a bug)"));
    };
    let model = program.models[program.problems[qp].model].clone();
    let params = model.param_defaults();
    let scenario = program.scenarios[si].clone();
    let scale = args.hold / 20.0;
    println_flush(&format!(
        "ocp demo: the orange arm ({} states, {} inputs) follows Table 4.2's step commands, {} s each, {} s \
         simulated; plant RK4 at {} Hz, controllers at {} Hz\n",
        model.states.vars.len(),
        model.inputs.vars.len(),
        args.hold,
        scenario.duration * scale,
        args.plant_rate,
        scenario.control_rate
    ));
    let mut outcomes: Vec<Outcome> = Vec::new();
    let mut stopped: Vec<String> = Vec::new();
    for kind in &kinds {
        let pi = if kind == "qp" { qp } else { nempc };
        let o = RunOptions {
            controller: Some(kind.clone()),
            overrides: Overrides { device: Some(args.device.clone()), ..Overrides::default() },
            time_scale: scale,
            plant_rate: Some(args.plant_rate),
            ..RunOptions::default()
        };
        let model = std::sync::Arc::new(ocp_models::orange_arm::model());
        let outcome = closed_loop::run_with(&mut program, pi, Some(si), params.clone(), &o, model)?;
        println_flush(&format!(
            "  {:<6} {} on {}: {:.1} s wall\n",
            kind,
            if kind == "qp" {
                "parameterized QP MPC (3 knots, T = 20)"
            } else {
                "NEMPC (256 rollouts, 2 knots, T = 10)"
            },
            outcome.device,
            outcome.wall_s
        ));
        let r = &outcome.result;
        if r.failures() > 0 {
            let (t, m) = r.first_failure.clone().unwrap_or_default();
            source::eprint(&format!("  {kind}: {} steps not solved; the first at t = {t:.3} s: {m}\n", r.failures()));
        }
        for (t, m) in &r.recoveries {
            source::eprint(&format!("  {kind}: recovered at t = {t:.3} s: {m}\n"));
        }
        if let Some(a) = &r.aborted {
            stopped.push(format!("the {kind} run stopped early: {a}"));
        }
        outcomes.push(outcome);
    }
    let mut warnings = std::collections::BTreeSet::new();
    let mut files = 0;
    for o in &outcomes {
        let (f, w) = o.write(&args.out.join(&o.controller), "")?;
        files += f.len();
        warnings.extend(w);
    }
    // Both controllers' joint angles against the commands.
    if let Some(first) = outcomes.first() {
        let panels: Vec<Panel> = first
            .channels
            .iter()
            .map(|c| {
                let mut series: Vec<Series> = outcomes
                    .iter()
                    .map(|o| Series {
                        name: o.controller.clone(),
                        x: o.result.t.clone(),
                        y: o.result.state(c.state),
                        dashed: false,
                    })
                    .collect();
                series.push(Series {
                    name: "command".into(),
                    x: first.result.t[..first.result.steps()].to_vec(),
                    y: first.result.reference(c.reference),
                    dashed: true,
                });
                Panel { title: c.name.clone(), y_label: "rad".into(), series }
            })
            .collect();
        let out = plots::line_panels(
            &args.out.join("joint_angles"),
            "orange arm: Table 4.2 step commands",
            "time (s)",
            &panels,
        );
        files += out.written.len();
        warnings.extend(out.warnings);
    }
    for w in &warnings {
        source::eprint(&format!("warning: {w}\n"));
    }
    let mut text = String::new();
    text.push('\n');
    text.push_str(&comparison_table(&outcomes));
    let _ = writeln!(text, "\n  wrote {files} files to {}", args.out.display());
    source::print(&text);
    if !stopped.is_empty() {
        return Err(Failure::new(format!("{} (the files are written)", stopped.join("; "))));
    }
    Ok(())
}

fn println_flush(s: &str) {
    source::print(s);
}

/// Table 4.3's layout: steady-state error, 10–90 % rise time and percent overshoot per joint
/// angle, one column per controller, plus the average row, then cost and solve times.
fn comparison_table(outcomes: &[Outcome]) -> String {
    let mut s = String::new();
    let names: Vec<&str> = outcomes.iter().map(|o| o.controller.as_str()).collect();
    let Some(first) = outcomes.first() else { return s };
    let w = 9;
    let header = |s: &mut String, title: &str| {
        let _ = write!(s, "  {title:<24}");
        for n in &names {
            let _ = write!(s, "{n:>w$}");
        }
        s.push('\n');
    };
    type Pick = fn(&ocp_backends::sim::metrics::ChannelSummary) -> f64;
    let metrics: [(&str, Pick, usize); 4] = [
        ("steady-state error (rad)", |c| c.steady_state_error, 3),
        ("10-90 % rise time (s)", |c| c.rise_time, 2),
        ("% overshoot", |c| c.overshoot_percent, 1),
        ("2 % settling time (s)", |c| c.settling_time, 2),
    ];
    let _ = writeln!(
        s,
        "  Table 4.3's metrics (medians over the {} commands; an unreached 90 % counts the whole hold, no overshoot \
         counts 0):",
        first.windows.len()
    );
    for (title, pick, prec) in metrics {
        header(&mut s, title);
        for (ci, c) in first.channels.iter().enumerate() {
            let _ = write!(s, "    {:<22}", c.name);
            for o in outcomes {
                match o.channels.get(ci).and_then(|c| c.summary.as_ref()) {
                    Some(sum) => {
                        let _ = write!(s, "{:>w$.prec$}", pick(sum));
                    }
                    None => {
                        let _ = write!(s, "{:>w$}", "-");
                    }
                }
            }
            s.push('\n');
        }
        let _ = write!(s, "    {:<22}", "average");
        for o in outcomes {
            match &o.average {
                Some(a) => {
                    let _ = write!(s, "{:>w$.prec$}", pick(a));
                }
                None => {
                    let _ = write!(s, "{:>w$}", "-");
                }
            }
        }
        s.push('\n');
    }
    // A command whose 90 % is never reached counts the whole hold in the rise time but can leave
    // the medians untouched: say how many there were, and which.
    let _ = write!(s, "    {:<22}", "commands not reached");
    for o in outcomes {
        let steps: usize = o.channels.iter().map(|c| c.steps.iter().filter(|m| m.is_significant()).count()).sum();
        let missed = o.average.as_ref().map_or(0, |a| a.unreached);
        let _ = write!(s, "{:>w$}", format!("{missed}/{steps}"));
    }
    s.push('\n');
    header(&mut s, "");
    let _ = write!(s, "    {:<22}", "actual cost (eq. 5.4)");
    for o in outcomes {
        let _ = write!(s, "{:>w$.2}", o.actual_cost);
    }
    s.push('\n');
    for (label, pick) in [
        ("median solve (ms)", (|t: &ocp_backends::sim::metrics::SolveTimeStats| t.median) as fn(&_) -> f64),
        ("max solve (ms)", |t| t.max),
    ] {
        let _ = write!(s, "    {label:<22}");
        for o in outcomes {
            match &o.solve {
                Some(t) => {
                    let _ = write!(s, "{:>w$.2}", pick(t) * 1e3);
                }
                None => {
                    let _ = write!(s, "{:>w$}", "-");
                }
            }
        }
        s.push('\n');
    }
    let _ = write!(s, "    {:<22}", "steps over the period");
    for o in outcomes {
        let _ = write!(s, "{:>w$}", o.solve.as_ref().map_or(0, |t| t.overruns));
    }
    s.push('\n');
    let _ = write!(s, "    {:<22}", "steps not solved");
    for o in outcomes {
        let _ = write!(s, "{:>w$}", o.result.failures());
    }
    s.push('\n');
    for o in outcomes {
        let missed: Vec<String> = o
            .channels
            .iter()
            .flat_map(|c| {
                c.steps.iter().enumerate().filter(|(_, m)| m.is_significant() && m.rise_time.is_none()).map(|(k, m)| {
                    let reached = if m.target != m.initial {
                        let last = m.target - (m.target - m.initial).signum() * m.steady_state_error;
                        (last - m.initial) / (m.target - m.initial)
                    } else {
                        1.0
                    };
                    format!(
                        "{} command {} ({:.3} rad, settled near {:.0} % of the step)",
                        c.name,
                        k + 1,
                        m.target,
                        100.0 * reached
                    )
                })
            })
            .collect();
        if !missed.is_empty() {
            let _ = writeln!(s, "  {}: 90 % never reached for {}", o.controller, missed.join("; "));
        }
    }
    s
}
