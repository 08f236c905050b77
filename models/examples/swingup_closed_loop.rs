//! The 3-link swing-up of section 6.3.2 in closed loop with the generated model (`swingup3.ocp`,
//! problem `swingup`): NEMPC, MPPI or DDP MPC controls the same discrete model it plans with
//! (one RK4 step per 0.02 s), from rest hanging down, for 5 s. Prints the actual cost (Σ of the
//! stage cost over the 250 control steps, angle errors wrapped, x₀ counted) against the
//! box-constrained DDP anchor 467.6 of `shared/refs/ANCHORS.md`, when the arm is upright for good,
//! and the controller's time per step.
//!
//! Run: `cargo run --release -p ocp-models --example swingup_closed_loop -- [nempc|mppi|ddp]
//! [key=value ...]`, with keys `population`, `parents`, `generations`, `sigma`, `sigma_min`,
//! `knots`, `seed`, `steps`, `mutation_rate`, `crossover=uniform|perdof`, `feedback=0|1`,
//! `ilqr_steps` and `cold_generations` (NEMPC; `feedback=1` rolls out under iLQR feedback around
//! the best parent: `nempc knots=25 feedback=1 ilqr_steps=4 cold_generations=20` balances the arm),
//! `samples`, `lambda`, `sigma`, `iterations`, `seed`, `steps` (MPPI), `iterations` (DDP); `trace=1` prints the state
//! every 0.1 s; `model_scheme=rk4|semi_implicit_euler|euler` and `substeps` set the controllers' own
//! discrete model (the plant stays one RK4 step per 0.02 s).

use ocp_backends::control::{Controller, NonlinearProblem};
use ocp_backends::ddp::{DdpMpc, DdpSettings};
use ocp_backends::discretize::{Integrator, Scheme};
use ocp_backends::parameterize::InputParameterization;
use ocp_backends::sampling::{CpuEngine, Crossover, Evolution, EvolutionSettings, Mppi, MppiSettings};
use ocp_backends::Model;
use std::f64::consts::PI;
use std::process::ExitCode;
use std::sync::Arc;

const ANCHOR: f64 = 467.6;
const WEIGHTS: [f64; 3] = [3.0, 2.0, 1.0];
const GOAL: [f64; 3] = [PI, 0.0, 0.0];

fn wrap(a: f64) -> f64 {
    a.sin().atan2(a.cos())
}

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let kind = args.next().unwrap_or_else(|| "nempc".into());
    let mut kv = std::collections::BTreeMap::new();
    for a in args {
        match a.split_once('=') {
            Some((k, v)) => {
                kv.insert(k.to_string(), v.to_string());
            }
            None => {
                eprintln!("expected key=value, got `{a}`");
                return ExitCode::FAILURE;
            }
        }
    }
    const KEYS: [&str; 19] = [
        "population",
        "parents",
        "generations",
        "sigma",
        "sigma_min",
        "knots",
        "seed",
        "steps",
        "mutation_rate",
        "crossover",
        "samples",
        "lambda",
        "iterations",
        "trace",
        "feedback",
        "ilqr_steps",
        "cold_generations",
        "model_scheme",
        "substeps",
    ];
    if let Some(k) = kv.keys().find(|k| !KEYS.contains(&k.as_str())) {
        eprintln!("unknown key `{k}` (known: {})", KEYS.join(", "));
        return ExitCode::FAILURE;
    }
    let text_keys = ["crossover", "model_scheme"];
    if let Some((k, v)) = kv.iter().find(|(k, v)| !text_keys.contains(&k.as_str()) && v.parse::<f64>().is_err()) {
        eprintln!("`{k}={v}`: not a number");
        return ExitCode::FAILURE;
    }
    let num = |k: &str, d: f64| -> f64 { kv.get(k).map_or(d, |v| v.parse().unwrap_or(d)) };
    let model = Arc::new(ocp_models::swingup3::model());
    let mut program = ocp_dsl::check_source(include_str!("../swingup3.ocp")).program.expect("swingup3.ocp checks");
    let cost = Arc::new(ocp_dsl::cost::cost_kernels(&mut program, 0).expect("cost"));
    let pb = NonlinearProblem {
        compiled_cost: Some(Arc::new(ocp_models::swingup3::cost_swingup::Cost)),
        ..NonlinearProblem::new(cost, 25, 0.02, vec![], vec![(-10.0, 10.0); 3])
    };
    let goal_state = vec![PI, 0.0, 0.0, 0.0, 0.0, 0.0];
    // The controllers' own discrete model (the plant stays one RK4 step per 0.02 s).
    let model_scheme = match kv.get("model_scheme").map(String::as_str) {
        None | Some("rk4") => Scheme::Rk4,
        Some("semi_implicit_euler") => Scheme::SemiImplicitEuler,
        Some("euler") => Scheme::Euler,
        Some(other) => {
            eprintln!("model_scheme `{other}`: expected rk4, semi_implicit_euler or euler");
            return ExitCode::FAILURE;
        }
    };
    let plant = pb.clone();
    let pb = NonlinearProblem { scheme: model_scheme, substeps: num("substeps", 1.0).max(1.0) as usize, ..pb };
    let mut controller: Box<dyn Controller> = match kind.as_str() {
        "nempc" => {
            let d = EvolutionSettings::default();
            let settings = EvolutionSettings {
                population: num("population", 500.0) as usize,
                parents: num("parents", 20.0) as usize,
                generations: num("generations", 1.0) as usize,
                sigma: num("sigma", d.sigma),
                sigma_min: num("sigma_min", d.sigma_min),
                mutation_rate: num("mutation_rate", d.mutation_rate),
                crossover: match kv.get("crossover").map(String::as_str) {
                    Some("perdof") => Crossover::PerDof,
                    _ => Crossover::Uniform,
                },
                seed: num("seed", 1.0) as u64,
                parameterization: InputParameterization::LinearKnots(num("knots", 3.0) as usize),
                feedback: num("feedback", 0.0) != 0.0,
                ilqr_steps: num("ilqr_steps", 0.0) as usize,
                cold_generations: num("cold_generations", 1.0) as usize,
                ..d
            };
            let engine = Box::new(CpuEngine::new(model.clone()));
            let mut c = Evolution::new(model.clone(), pb.clone(), settings, engine).expect("settings");
            c.set_goal_state(Some(goal_state.clone())).expect("goal");
            c.set_periodic_states(vec![true, true, true, false, false, false]).expect("periodic");
            Box::new(c)
        }
        "mppi" => {
            let d = MppiSettings::default();
            let settings = MppiSettings {
                samples: num("samples", 500.0) as usize,
                lambda: num("lambda", d.lambda),
                sigma: num("sigma", d.sigma),
                iterations: num("iterations", 1.0) as usize,
                seed: num("seed", 1.0) as u64,
            };
            Box::new(Mppi::new(model.clone(), pb.clone(), settings, Box::new(CpuEngine::new(model.clone()))).unwrap())
        }
        "ddp" => {
            let settings = DdpSettings { iterations: num("iterations", 10.0) as usize, ..DdpSettings::default() };
            Box::new(DdpMpc::new(model.clone(), pb.clone(), settings).unwrap())
        }
        other => {
            eprintln!("unknown controller `{other}` (nempc, mppi or ddp)");
            return ExitCode::FAILURE;
        }
    };
    let steps = num("steps", 250.0) as usize;
    let nx = pb.nx();
    let (mut x, mut xn) = (vec![0.0; nx], vec![0.0; nx]);
    let mut integ = Integrator::new(plant.scheme, nx);
    let mut ws = model.workspace();
    let (mut cost, mut upright_from, mut times) = (0.0, None, Vec::with_capacity(steps));
    let mut closest = (f64::INFINITY, 0.0);
    let trace = kv.contains_key("trace");
    for k in 0..steps {
        let s = controller.control(&x);
        times.push(s.solve_time_s);
        let e: Vec<f64> = (0..3).map(|i| wrap(x[i] - GOAL[i])).collect();
        cost += (0..3).map(|i| WEIGHTS[i] * e[i] * e[i]).sum::<f64>() + 1e-4 * s.u.iter().map(|v| v * v).sum::<f64>();
        let worst = e.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if worst < closest.0 {
            closest = (worst, k as f64 * pb.dt);
        }
        if trace && k % 5 == 0 {
            println!(
                "t {:.2} e {:+.2} {:+.2} {:+.2} qd {:+.1} {:+.1} {:+.1} u {:+.1} {:+.1} {:+.1} J {:.1}",
                k as f64 * pb.dt,
                e[0],
                e[1],
                e[2],
                x[3],
                x[4],
                x[5],
                s.u[0],
                s.u[1],
                s.u[2],
                s.objective
            );
        }
        if e.iter().all(|v| v.abs() < 0.1) {
            upright_from.get_or_insert(k as f64 * pb.dt);
        } else {
            upright_from = None;
        }
        if let Err(err) = plant.step(&*model, &mut integ, &x, &s.u, &mut xn, &mut ws) {
            eprintln!("plant step {k}: {err}");
            return ExitCode::FAILURE;
        }
        std::mem::swap(&mut x, &mut xn);
    }
    times.sort_by(f64::total_cmp);
    println!(
        "{kind} {kv:?}: cost {cost:.1} ({:.3} × anchor {ANCHOR}), upright from {}, closest {:.2} rad at {:.2} s, \
         median step {:.2} ms",
        cost / ANCHOR,
        upright_from.map_or("never".into(), |t: f64| format!("{t:.2} s")),
        closest.0,
        closest.1,
        times[times.len() / 2] * 1e3
    );
    ExitCode::SUCCESS
}
