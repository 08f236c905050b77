//! The receding-horizon controller `LinearMpc` in closed loop on an interpreted damped pendulum
//! (models/pendulum.ocp) integrated by RK4: reaching and settling at a goal, the steady-state
//! offset of an unmodeled constant torque with and without integral action (eq. 4.22), the safe
//! fallback on infeasible state bounds and on bad data, and the three formulations giving the
//! same first input.
//!
//! The test passes its own parameters (m = 0.5 kg, l = 0.5 m, b = 0.1, g = 9.81, also the file's
//! defaults) so that holding q = 0.5 rad needs m g l sin 0.5 ≈ 1.18 N m, inside |τ| ≤ 2 (a 1 kg,
//! 1 m pendulum would need 4.7 N m: the goal would be statically unreachable).

#![allow(clippy::needless_range_loop)]

use ocp_backends::discretize::{Integrator, Scheme};
use ocp_backends::lmpc::controller::IntegralAction;
use ocp_backends::lmpc::cost::CostSource;
use ocp_backends::lmpc::linearize::Discretization;
use ocp_backends::lmpc::{
    diagonal, ControlStep, Formulation, LinearMpc, LinearMpcSettings, MpcError, MpcStatus, TrackingWeights,
};
use ocp_backends::parameterize::InputParameterization as Ip;
use ocp_backends::qp::RowLabel;
use ocp_backends::{interpret, Model};
use ocp_dsl::kernels::KernelOptions;

const INF: f64 = f64::INFINITY;
const DT: f64 = 0.02;
const UMAX: f64 = 2.0;
/// m, l, b, g in the model's parameter order.
const PARAMS: [f64; 4] = [0.5, 0.5, 0.1, 9.81];

fn pendulum() -> impl Model {
    let src = include_str!("../../models/pendulum.ocp");
    let mut program = ocp_dsl::check_source(src).program.expect("valid");
    let m = program.models[0].clone();
    let model = interpret(&mut program, &m, &KernelOptions::default()).expect("kernels");
    let names: Vec<&str> = model.info().params.iter().map(String::as_str).collect();
    assert_eq!(names, ["m", "l", "b", "g"], "parameter order");
    model
}

fn weights() -> TrackingWeights {
    TrackingWeights {
        q: diagonal(&[10.0, 0.1]),
        r: diagonal(&[1e-3]),
        r_delta: diagonal(&[0.01]),
        qt: diagonal(&[100.0, 1.0]),
    }
}

fn settings(formulation: Formulation, solver: &str) -> LinearMpcSettings {
    LinearMpcSettings {
        horizon: 40,
        dt: DT,
        parameterization: Ip::LinearKnots(4),
        formulation,
        solver: solver.into(),
        solver_options: Default::default(),
        discretization: Discretization::ZeroOrderHold,
        state_bounds: vec![(-INF, INF); 2],
        input_bounds: vec![(-UMAX, UMAX)],
        integral: None,
        relinearize_every: 1,
    }
}

fn controller(s: LinearMpcSettings) -> LinearMpc<impl Model> {
    LinearMpc::new(pendulum(), PARAMS.to_vec(), CostSource::Tracking(weights()), s).expect("controller")
}

/// The plant: the same nonlinear pendulum, one RK4 step of DT with 4 substeps, with an extra
/// constant torque `disturbance` added to the applied input (unknown to the controller).
struct Plant<M: Model> {
    model: M,
    ws: M::Workspace,
    int: Integrator,
    disturbance: f64,
}

impl<M: Model> Plant<M> {
    fn step(&mut self, x: &[f64], u: &[f64]) -> Vec<f64> {
        let mut a = x.to_vec();
        let mut b = x.to_vec();
        let ud = [u[0] + self.disturbance];
        for _ in 0..4 {
            self.int.step(&self.model, &a, &ud, &PARAMS, DT / 4.0, &mut b, &mut self.ws).unwrap();
            std::mem::swap(&mut a, &mut b);
        }
        a
    }
}

fn plant(disturbance: f64) -> Plant<impl Model> {
    let model = pendulum();
    let ws = model.workspace();
    Plant { model, ws, int: Integrator::new(Scheme::Rk4, 2), disturbance }
}

fn assert_safe(step: &ControlStep) {
    assert_eq!(step.u.len(), 1);
    assert!(step.u[0].is_finite() && step.u[0].abs() <= UMAX, "unsafe input {:?} ({})", step.u, step.status);
}

/// Runs `steps` control steps from `x0` towards `goal`; returns the state trajectory.
fn closed_loop<M: Model>(
    mpc: &mut LinearMpc<M>,
    plant: &mut Plant<impl Model>,
    x0: &[f64],
    goal: &[f64],
    steps: usize,
) -> Vec<Vec<f64>> {
    let mut x = x0.to_vec();
    let mut xs = vec![x.clone()];
    for k in 0..steps {
        let st = mpc.step(&x, goal);
        assert_eq!(st.status, MpcStatus::Solved, "step {k} at x = {x:?}");
        assert_safe(&st);
        x = plant.step(&x, &st.u);
        xs.push(x.clone());
    }
    xs
}

#[test]
fn closed_loop_reaches_and_settles_at_the_goal() {
    let mut mpc = controller(settings(Formulation::Condensed, "auto"));
    let mut p = plant(0.0);
    let xs = closed_loop(&mut mpc, &mut p, &[0.0, 0.0], &[0.5, 0.0], 200); // 4 s
                                                                           // it moves: the input saturates at the start (1.18 N m just to hold the goal)
    let peak = xs.iter().map(|x| x[0]).fold(f64::NEG_INFINITY, f64::max);
    assert!(peak > 0.45, "peak angle {peak}");
    // settled over the last second
    for (k, x) in xs.iter().enumerate().skip(150) {
        assert!((x[0] - 0.5).abs() < 1e-3 && x[1].abs() < 1e-3, "step {k}: x = {x:?}");
    }
}

/// The steady-state offset |q − 0.5| after 10 s with a constant disturbance torque.
fn offset(integral: Option<IntegralAction>) -> f64 {
    let mut s = settings(Formulation::Condensed, "auto");
    s.integral = integral;
    let mut mpc = controller(s);
    let mut p = plant(0.3);
    let xs = closed_loop(&mut mpc, &mut p, &[0.0, 0.0], &[0.5, 0.0], 500);
    // settled: the last 50 steps vary little
    let tail: Vec<f64> = xs[450..].iter().map(|x| x[0]).collect();
    let spread = tail.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b)) - tail.iter().fold(INF, |a, &b| a.min(b));
    assert!(spread < 1e-4, "not settled: q varies by {spread:e} over the last second");
    (xs[500][0] - 0.5).abs()
}

#[test]
fn integral_action_removes_the_offset_of_an_unmodeled_torque() {
    let without = offset(None);
    // gain 0.1 per step (50 Hz): at 0.2 the integrator is faster than the closed loop and the
    // angle still swings by ±0.02 rad after 10 s (a slowly decaying oscillation)
    let with = offset(Some(IntegralAction { gain: 0.1, pairs: vec![(0, 0)], activation: Some(0.4) }));
    assert!(without > 1e-3, "a 0.3 N m disturbance should leave an offset without integral action: {without:e}");
    assert!(with * 10.0 <= without, "offset {without:e} without integral action, {with:e} with");
}

/// State bound q ≤ 1 at every step: from q = 0.9 moving at 10 rad/s it is crossed at step 1
/// whatever the input does (|τ| ≤ 2 changes q₁ by at most ½ dt² τ/(m l²) ≈ 3e-3).
fn bounded_settings() -> LinearMpcSettings {
    let mut s = settings(Formulation::Condensed, "auto");
    s.state_bounds[0] = (-INF, 1.0);
    s
}

fn assert_infeasible_state_bound(st: &ControlStep) {
    match &st.status {
        MpcStatus::Infeasible { constraints } => {
            assert!(
                constraints.iter().any(|c| matches!(c, RowLabel::StateBound { index: 0, .. })),
                "the certificate should name the bound on q: {constraints:?}"
            );
            assert!(matches!(constraints[0], RowLabel::StateBound { .. }), "state bounds first: {constraints:?}");
        }
        other => panic!("expected infeasible, got {other}"),
    }
    assert!(st.plan.is_empty() && st.objective.is_nan());
    assert_safe(st);
}

#[test]
fn an_unmeetable_state_bound_falls_back_to_the_shifted_plan() {
    let mut mpc = controller(bounded_settings());
    let first = mpc.step(&[0.0, 0.0], &[0.5, 0.0]);
    assert_eq!(first.status, MpcStatus::Solved);
    assert_eq!(first.plan.len(), 40);
    let st = mpc.step(&[0.9, 10.0], &[0.5, 0.0]);
    assert_infeasible_state_bound(&st);
    let shifted = first.plan[1].clamp(-UMAX, UMAX);
    assert_eq!(st.u, vec![shifted], "the previous plan shifted by one step: {:?}", &first.plan[..3]);
    assert!(st.status.to_string().contains("bound on state 0"), "message: {}", st.status);
    // infeasible again: one more step along the old plan
    let again = mpc.step(&[0.95, 10.0], &[0.5, 0.0]);
    assert_infeasible_state_bound(&again);
    assert_eq!(again.u, vec![first.plan[2].clamp(-UMAX, UMAX)]);
}

#[test]
fn an_unmeetable_state_bound_without_a_plan_holds_the_last_input_clamped() {
    let mut mpc = controller(bounded_settings());
    mpc.set_last_input(&[5.0]); // clamped to the bound 2
    let st = mpc.step(&[0.9, 10.0], &[0.5, 0.0]);
    assert_infeasible_state_bound(&st);
    assert_eq!(st.u, vec![UMAX]);
}

fn assert_failed(st: &ControlStep, what: &str) {
    assert!(matches!(st.status, MpcStatus::Failed(_)), "{what}: expected failed, got {}", st.status);
    assert_safe(st);
}

#[test]
fn bad_measurements_and_goals_fail_safely() {
    let mut mpc = controller(settings(Formulation::Condensed, "auto"));
    // before any plan: the last input (0), clamped
    let st = mpc.step(&[f64::NAN, 0.0], &[0.5, 0.0]);
    assert_failed(&st, "NaN state");
    assert_eq!(st.u, vec![0.0]);
    let good = mpc.step(&[0.0, 0.0], &[0.5, 0.0]);
    assert_eq!(good.status, MpcStatus::Solved);
    let cases: [(&str, Vec<f64>, Vec<f64>); 6] = [
        ("NaN state", vec![f64::NAN, 0.0], vec![0.5, 0.0]),
        ("infinite state", vec![0.0, INF], vec![0.5, 0.0]),
        ("short state", vec![0.0], vec![0.5, 0.0]),
        ("short goal", vec![0.0, 0.0], vec![0.5]),
        ("long goal", vec![0.0, 0.0], vec![0.5, 0.0, 0.0, 0.0, 0.0]),
        ("NaN goal", vec![0.0, 0.0], vec![f64::NAN, 0.0]),
    ];
    for (k, (what, x, goal)) in cases.iter().enumerate() {
        let st = mpc.step(x, goal);
        assert_failed(&st, what);
        // each failure moves one step further along the last solved plan
        let expect = good.plan[(k + 1).min(39)].clamp(-UMAX, UMAX);
        assert_eq!(st.u, vec![expect], "{what}");
    }
    let long = mpc.step(&[0.0, 0.0, 0.0], &[0.5, 0.0]);
    assert_failed(&long, "long state");
    // and it recovers
    assert_eq!(mpc.step(&[0.0, 0.0], &[0.5, 0.0]).status, MpcStatus::Solved);
}

#[test]
fn the_three_formulations_give_the_same_first_input() {
    // Clarabel's default tolerance (1e-8) is enough for 1e-6 agreement on the inputs.
    let x0 = [0.3, 0.2];
    let goal = [0.5, 0.0];
    for bound in [INF, 0.42] {
        let mut steps = Vec::new();
        for f in [Formulation::Condensed, Formulation::Sparse, Formulation::Partial(3)] {
            let mut s = settings(f, "clarabel");
            s.state_bounds[0] = (-INF, bound);
            let mut mpc = controller(s);
            let st = mpc.step(&x0, &goal);
            assert_eq!(st.status, MpcStatus::Solved, "{f}, bound {bound}");
            steps.push((f, st));
        }
        let (_, reference) = &steps[0];
        assert!(
            reference.u[0].abs() < UMAX - 1e-3,
            "bound {bound}: the first input is saturated ({:?}), a weak comparison",
            reference.u
        );
        for (f, st) in &steps[1..] {
            let du = (st.u[0] - reference.u[0]).abs();
            assert!(du < 1e-6, "{f}, bound {bound}: u0 {} vs dense {} ({du:e})", st.u[0], reference.u[0]);
            let dp = st.plan.iter().zip(&reference.plan).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            assert!(dp < 1e-6, "{f}, bound {bound}: plans differ by {dp:e}");
            let dj = (st.objective - reference.objective).abs() / reference.objective.abs();
            assert!(dj < 1e-7, "{f}, bound {bound}: objectives {} vs {}", st.objective, reference.objective);
        }
        if bound.is_finite() {
            let sol = reference.solution.as_ref().unwrap();
            let peak = sol.states.chunks(2).skip(1).map(|x| x[0]).fold(f64::NEG_INFINITY, f64::max);
            assert!(peak <= bound + 1e-6 && peak > bound - 1e-3, "the bound is active: peak {peak}");
        }
    }
}

#[test]
fn settings_are_checked_when_the_controller_is_made() {
    let mk =
        |s: LinearMpcSettings| LinearMpc::new(pendulum(), PARAMS.to_vec(), CostSource::Tracking(weights()), s).err();
    let mut s = settings(Formulation::Condensed, "auto");
    s.solver = "nempc".into();
    assert!(mk(s).is_some(), "unknown solver");
    let mut s = settings(Formulation::Condensed, "auto");
    s.state_bounds.pop();
    assert!(mk(s).is_some(), "short state bounds");
    let mut s = settings(Formulation::Condensed, "auto");
    s.integral = Some(IntegralAction { gain: 0.1, pairs: vec![(0, 5)], activation: None });
    assert!(mk(s).is_some(), "integral pair out of range");
    assert!(LinearMpc::new(
        pendulum(),
        vec![1.0],
        CostSource::Tracking(weights()),
        settings(Formulation::Sparse, "auto")
    )
    .is_err());
}

/// A NaN or empty bound is refused when the controller is built (it would reach `f64::clamp`,
/// which panics on it), with the bound named.
#[test]
fn nan_or_empty_bounds_are_refused_up_front() {
    for (inputs, states, what) in [
        (vec![(f64::NAN, f64::NAN)], vec![(-INF, INF); 2], "input"),
        (vec![(-UMAX, f64::NAN)], vec![(-INF, INF); 2], "input"),
        (vec![(UMAX, -UMAX)], vec![(-INF, INF); 2], "input"),
        (vec![(-UMAX, UMAX)], vec![(-INF, INF), (f64::NAN, 1.0)], "state"),
    ] {
        let s =
            LinearMpcSettings { input_bounds: inputs, state_bounds: states, ..settings(Formulation::Sparse, "auto") };
        match LinearMpc::new(pendulum(), PARAMS.to_vec(), CostSource::Tracking(weights()), s) {
            Err(e @ MpcError::EmptyBound { .. }) => assert!(e.to_string().contains(what), "{e}"),
            Err(e) => panic!("wrong error: {e}"),
            Ok(_) => panic!("{what} bounds with NaN or lo > hi were accepted"),
        }
    }
}

/// Fault injection (issue #21): Clarabel held to one iteration stops at its iteration limit; the
/// step says so (`failed`, naming the solver and the cause) and applies a safe input (no plan
/// yet: the last input, clamped). The same step without the limit solves, so the limit is the
/// cause. (The shifted-plan fallback is tested with an unmeetable bound above.)
#[test]
fn an_iteration_limit_fails_safely_with_its_cause() {
    let mut s = settings(Formulation::Sparse, "clarabel");
    s.solver_options.max_iter = Some(1);
    let mut mpc = controller(s);
    let st = mpc.step(&[0.3, 0.0], &[0.5, 0.0]);
    assert!(
        matches!(&st.status, MpcStatus::Failed(m) if m.contains("clarabel") && m.contains("max_iterations")),
        "{}",
        st.status
    );
    assert_safe(&st);
    assert_eq!(st.u, vec![0.0], "no plan yet: the last input");
    let mut good = controller(settings(Formulation::Sparse, "clarabel"));
    let first = good.step(&[0.3, 0.0], &[0.5, 0.0]);
    assert_eq!(first.status, MpcStatus::Solved);
    assert!(first.u[0].abs() > 1e-6, "a plan that moves: {:?}", first.u);
}

/// A cost without curvature in an unbounded input (`minimize -u`, no bounds): the QP is
/// unbounded below. The step says so (`failed`, naming the solver and `unbounded`) and applies a
/// safe input; at a state where the model is not finite the linearization fails and says so.
#[test]
fn an_unbounded_qp_and_a_failed_linearization_fail_safely_with_their_cause() {
    use ocp_backends::lmpc::cost::CompiledCost;
    let src = "
model free {
  state x
  input u
  der x = u - sqrt(x)
}
problem run for free {
  horizon 5
  step 0.1
  minimize -u
}
";
    let mut program = ocp_dsl::check_source(src).program.expect("valid");
    let quad = ocp_dsl::quadratic::quadratic_cost(&mut program, 0).expect("linear is quadratic");
    let m = program.models[0].clone();
    let model = interpret(&mut program, &m, &KernelOptions::default()).expect("kernels");
    for solver in ["clarabel", "auto"] {
        let s = LinearMpcSettings {
            horizon: 5,
            dt: 0.1,
            parameterization: Ip::Full,
            formulation: Formulation::Sparse,
            solver: solver.into(),
            solver_options: Default::default(),
            discretization: Discretization::ZeroOrderHold,
            state_bounds: vec![(-INF, INF)],
            input_bounds: vec![(-INF, INF)],
            integral: None,
            relinearize_every: 1,
        };
        let cost = CostSource::Compiled(CompiledCost {
            stage: quad.stage.clone(),
            terminal: quad.terminal.clone(),
            params: vec![],
            nr: quad.nr,
        });
        let mut mpc = LinearMpc::new(model.clone(), vec![], cost, s).expect("controller");
        let st = mpc.step(&[1.0], &[]);
        assert!(matches!(&st.status, MpcStatus::Failed(m) if m.contains("unbounded")), "{solver}: {}", st.status);
        assert!(st.u.len() == 1 && st.u[0].is_finite(), "{solver}: {:?}", st.u);
        let st = mpc.step(&[-1.0], &[]);
        assert!(matches!(&st.status, MpcStatus::Failed(m) if m.contains("not finite")), "{solver}: {}", st.status);
        assert!(st.u.len() == 1 && st.u[0].is_finite(), "{solver}: {:?}", st.u);
    }
}
