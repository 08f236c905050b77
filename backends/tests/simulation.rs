//! The closed-loop harness (`ocp_backends::sim`) against closed forms: a scalar linear plant
//! ẋ = a x + b (u + d) under a proportional controller has the exact sampled-data recursion
//! x_{k+1} = e^{aT} x_k + (e^{aT} − 1)/a · b (u_k + d), which RK4 at a 1 ms step reproduces to
//! ~1e-12; the actual cost (eq. 5.4) is summed by hand; the noise has the asked deviation;
//! bad set-ups are errors and a diverging plant ends the run with a message.

use ocp_backends::control::{ControlStep, Controller, MpcError, MpcStatus};
use ocp_backends::sim::{simulate, Plant, Scenario, ScheduleEntry, SimError};
use ocp_backends::{interpret, Model};
use ocp_dsl::cost::cost_kernels;
use ocp_dsl::kernels::KernelOptions;
use std::sync::Arc;

const SRC: &str = "
model lin {
  param a = -0.5, b = 2
  state x
  input u in [-100, 100]
  der x = a*x + b*u
}
problem track for lin {
  horizon 10
  step 0.05
  reference r = 1
  minimize (x - r)^2 + 0.1*u^2
  solver nempc
}
";

/// u = k (r − y), no saturation.
struct Proportional {
    k: f64,
    r: f64,
}

impl Controller for Proportional {
    fn name(&self) -> &str {
        "p"
    }
    fn control(&mut self, x: &[f64]) -> ControlStep {
        let u = self.k * (self.r - x[0]);
        ControlStep { status: MpcStatus::Solved, ..ControlStep::failed(vec![u], String::new(), 0.0) }
    }
    fn set_references(&mut self, r: &[f64]) -> Result<(), MpcError> {
        self.r = r[0];
        Ok(())
    }
    fn reset(&mut self) {}
}

fn model_and_cost() -> (impl Model, Arc<ocp_dsl::cost::CostKernels>) {
    let mut program = ocp_dsl::check_source(SRC).program.expect("valid");
    let cost = Arc::new(cost_kernels(&mut program, 0).expect("cost"));
    let m = program.models[0].clone();
    (interpret(&mut program, &m, &KernelOptions::default()).expect("kernels"), cost)
}

fn scenario(duration: f64, period: f64, schedule: &[(f64, f64)]) -> Scenario {
    Scenario {
        duration,
        control_period: period,
        x0: vec![0.2],
        schedule: schedule
            .iter()
            .map(|&(t, r)| ScheduleEntry { time: t, references: vec![r], goal_state: None })
            .collect(),
        noise: Vec::new(),
        seed: 0,
        u_initial: None,
    }
}

/// The exact sampled-data recursion of ẋ = a x + b (u + d) with u held over T.
#[allow(clippy::too_many_arguments)]
fn exact(x0: f64, a: f64, b: f64, t: f64, k: f64, d: f64, refs: impl Fn(f64) -> f64, n: usize) -> Vec<f64> {
    let (phi, gam) = ((a * t).exp(), ((a * t).exp() - 1.0) / a * b);
    let mut xs = vec![x0];
    for i in 0..n {
        let x = xs[i];
        let u = k * (refs(i as f64 * t) - x);
        xs.push(phi * x + gam * (u + d));
    }
    xs
}

#[test]
fn sampled_data_loop_matches_the_exact_recursion() {
    let (model, _) = model_and_cost();
    let (a, b, k) = (-0.5, 2.0, 1.5);
    let mut plant = Plant::new(model, vec![a, b], 1e-3).unwrap();
    let mut c = Proportional { k, r: 0.0 };
    // The reference steps from 1 to −0.5 at t = 1 s; 2 s at 20 Hz.
    let sc = scenario(2.0, 0.05, &[(0.0, 1.0), (1.0, -0.5)]);
    let mut calls = 0;
    let res = simulate(&mut plant, &mut c, &sc, 1, &mut |_| calls += 1).unwrap();
    assert_eq!(res.steps(), 40);
    assert_eq!(calls, 40);
    let want = exact(0.2, a, b, 0.05, k, 0.0, |t| if t < 1.0 - 1e-9 { 1.0 } else { -0.5 }, 40);
    let got = res.state(0);
    assert_eq!(got.len(), 41);
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        assert!((g - w).abs() < 1e-10, "step {i}: {g} vs {w}");
    }
    assert_eq!(res.reference(0)[19], 1.0);
    assert_eq!(res.reference(0)[20], -0.5);
    assert!((res.t[40] - 2.0).abs() < 1e-12);
    assert_eq!(res.failures(), 0);
}

#[test]
fn plant_steps_that_do_not_divide_the_period_and_a_disturbance() {
    let (model, _) = model_and_cost();
    let (a, b, k, d) = (-0.5, 2.0, 0.8, 0.3);
    // 0.01 s period, 0.003 s plant step: four steps of 2.5 ms per period; a constant input offset.
    let mut plant = Plant::new(model, vec![a, b], 0.003)
        .unwrap()
        .with_disturbance(Box::new(move |_t, _x, u: &mut [f64]| u[0] += d));
    let mut c = Proportional { k, r: 0.0 };
    let sc = scenario(0.5, 0.01, &[(0.0, 0.7)]);
    let res = simulate(&mut plant, &mut c, &sc, 1, &mut |_| {}).unwrap();
    let want = exact(0.2, a, b, 0.01, k, d, |_| 0.7, 50);
    for (g, w) in res.state(0).iter().zip(&want) {
        assert!((g - w).abs() < 1e-9, "{g} vs {w}");
    }
    // The applied input is recorded without the disturbance.
    let u = res.input(0);
    assert!((u[0] - k * (0.7 - 0.2)).abs() < 1e-15);
}

#[test]
fn actual_cost_is_the_stage_cost_summed_over_the_run() {
    let (model, cost) = model_and_cost();
    let mut plant = Plant::new(model, vec![-0.5, 2.0], 1e-3).unwrap();
    let mut c = Proportional { k: 1.0, r: 0.0 };
    let sc = scenario(1.0, 0.1, &[(0.0, 1.0), (0.5, 0.0)]);
    let res = simulate(&mut plant, &mut c, &sc, 1, &mut |_| {}).unwrap();
    let (x, u, r) = (res.state(0), res.input(0), res.reference(0));
    let by_hand: f64 = (0..10).map(|k| (x[k] - r[k]).powi(2) + 0.1 * u[k] * u[k]).sum();
    let got = res.actual_cost(&cost, &[-0.5, 2.0]);
    assert!((got - by_hand).abs() < 1e-12 * by_hand, "{got} vs {by_hand}");
    // Wrong parameter count: NaN, not a panic.
    assert!(res.actual_cost(&cost, &[1.0]).is_nan());
}

#[test]
fn measurement_noise_has_the_asked_deviation_and_is_seeded() {
    let (model, _) = model_and_cost();
    let run = |seed| {
        let mut plant = Plant::new(model_and_cost().0, vec![-0.5, 2.0], 1e-3).unwrap();
        let mut c = Proportional { k: 0.0, r: 0.0 };
        let mut sc = scenario(20.0, 0.01, &[(0.0, 0.0)]);
        sc.noise = vec![(0, 0.05)];
        sc.seed = seed;
        let res = simulate(&mut plant, &mut c, &sc, 1, &mut |_| {}).unwrap();
        let e: Vec<f64> = res.y.iter().zip(res.x.iter()).map(|(y, x)| y - x).collect();
        e
    };
    drop(model);
    let e = run(7);
    let n = e.len() as f64;
    let mean = e.iter().sum::<f64>() / n;
    let sd = (e.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    // 2000 samples: the sample deviation is within ~3 % of σ with overwhelming probability.
    assert!((sd - 0.05).abs() < 0.005, "sd {sd}");
    assert!(mean.abs() < 0.005, "mean {mean}");
    assert_eq!(e, run(7));
    assert_ne!(e, run(8));
}

#[test]
fn bad_setups_are_errors_and_a_diverging_plant_ends_the_run() {
    let (model, _) = model_and_cost();
    assert!(matches!(Plant::new(model_and_cost().0, vec![1.0], 1e-3), Err(SimError::Setup(_))));
    assert!(Plant::new(model_and_cost().0, vec![1.0, 1.0], 0.0).is_err());
    // Joint torques need a chain.
    let free = Plant::new(model_and_cost().0, vec![1.0, 1.0], 1e-3).unwrap();
    assert!(matches!(free.with_joint_torque(Box::new(|_, _, _| {})), Err(SimError::Setup(_))));
    let mut plant = Plant::new(model, vec![-0.5, 2.0], 1e-3).unwrap();
    let mut c = Proportional { k: 1.0, r: 0.0 };
    for (sc, what) in [
        (Scenario { x0: vec![0.0, 1.0], ..scenario(1.0, 0.1, &[(0.0, 0.0)]) }, "initial state"),
        (Scenario { x0: vec![f64::NAN], ..scenario(1.0, 0.1, &[(0.0, 0.0)]) }, "not finite"),
        (scenario(1.0, 0.1, &[(0.2, 0.0)]), "t = 0"),
        (scenario(1.0, 0.1, &[(0.0, 0.0), (0.5, 1.0), (0.4, 1.0)]), "increase"),
        (scenario(-1.0, 0.1, &[(0.0, 0.0)]), "duration"),
        (scenario(1.0, f64::NAN, &[(0.0, 0.0)]), "period"),
        (Scenario { noise: vec![(3, 0.1)], ..scenario(1.0, 0.1, &[(0.0, 0.0)]) }, "noise"),
    ] {
        match simulate(&mut plant, &mut c, &sc, 1, &mut |_| {}) {
            Err(SimError::Setup(m)) => assert!(m.contains(what), "{m} should mention {what}"),
            other => panic!("{what}: {other:?}"),
        }
    }
    // a = 400: x grows like e^{400 t} and overflows within the second.
    let mut plant = Plant::new(model_and_cost().0, vec![400.0, 2.0], 1e-3).unwrap();
    let mut c = Proportional { k: 0.0, r: 0.0 };
    let res = simulate(&mut plant, &mut c, &scenario(5.0, 0.1, &[(0.0, 0.0)]), 1, &mut |_| {}).unwrap();
    let why = res.aborted.clone().expect("aborted");
    assert!(why.contains("non-finite"), "{why}");
    assert!(res.steps() < 50);
}

/// A controller that breaks its contract (a NaN input) is counted as failed, with zeros applied
/// and the input named in the first failure; the run goes on.
#[test]
fn a_non_finite_input_from_a_controller_is_a_recorded_failure() {
    let mut plant = Plant::new(model_and_cost().0, vec![-0.5, 2.0], 1e-3).unwrap();
    let mut c = Proportional { k: f64::NAN, r: 0.0 };
    let res = simulate(&mut plant, &mut c, &scenario(1.0, 0.1, &[(0.0, 0.0)]), 1, &mut |_| {}).unwrap();
    assert_eq!(res.failures(), res.steps());
    assert!(res.u.iter().all(|&u| u == 0.0));
    let (t, why) = res.first_failure.clone().expect("a failure");
    assert!(t == 0.0 && why.contains("NaN") && why.contains("zeros applied"), "{t}: {why}");
    assert!(res.aborted.is_none());
}
