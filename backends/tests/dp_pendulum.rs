//! The grid DP baseline (`ocp_backends::dp`) on the torque-limited pendulum swing-up of section
//! 6.3.1 (`swingup_limited` in models/pendulum.ocp, interpreted; cost compiled by
//! `ocp_dsl::cost::cost_kernels`): value iteration, then 10 s of closed loop from hanging at
//! rest, the plant being the same discrete step (RK4, one step per dt = 0.02 s). It must reach
//! the upright and stay there; the time to upright, the total cost Σ_{k=0}^{499} wrap(q_k − π)²
//! (x_0 counted) and the value-iteration time are printed (`--nocapture`). Also: bad states fail
//! safely, settings are validated, new references re-solve the value function.

use ocp_backends::control::{Controller, MpcError, MpcStatus, NonlinearProblem};
use ocp_backends::discretize::Integrator;
use ocp_backends::dp::{DpController, DpSettings};
use ocp_backends::{interpret, Model};
use ocp_dsl::kernels::KernelOptions;
use std::f64::consts::PI;
use std::sync::Arc;

/// The interpreted pendulum (the file's default parameters) and its `swingup_limited` problem.
fn pendulum() -> (impl Model + Clone, NonlinearProblem) {
    let src = include_str!("../../models/pendulum.ocp");
    let mut program = ocp_dsl::check_source(src).program.expect("valid");
    let m = program.models[0].clone();
    let model = interpret(&mut program, &m, &KernelOptions::default()).expect("kernels");
    let names: Vec<&str> = model.info().params.iter().map(String::as_str).collect();
    assert_eq!(names, ["m", "l", "b", "g"], "parameter order");
    let index = program.problems.iter().position(|p| p.name == "swingup_limited").expect("swingup_limited");
    let pb = program.problems[index].clone();
    let cost = ocp_dsl::cost::cost_kernels(&mut program, index).expect("cost");
    let params = model.info().param_defaults.clone();
    let problem = NonlinearProblem::new(Arc::new(cost), pb.horizon, pb.step, params, pb.input_bounds.clone());
    assert_eq!(problem.input_bounds, [(-1.0, 1.0)]);
    assert_eq!((problem.horizon, problem.dt), (50, 0.02));
    (model, problem)
}

/// The grid of the test (the defaults, spelled out): 200 angles × 201 velocities on
/// [−10, 10] rad/s (the pendulum passes the bottom at under 9 rad/s), 11 torque levels.
fn settings() -> DpSettings {
    DpSettings {
        angle_nodes: 200,
        velocity_nodes: 201,
        velocity_range: (-10.0, 10.0),
        action_levels: 11,
        ..DpSettings::default()
    }
}

fn wrap(e: f64) -> f64 {
    e.sin().atan2(e.cos())
}

#[test]
fn dp_swings_the_pendulum_up_and_holds_it() {
    let (model, problem) = pendulum();
    let (plant, plant_problem) = (model.clone(), problem.clone());
    let mut dp = DpController::solve(model, problem, settings()).expect("DP");
    let r = dp.report().clone();
    println!(
        "DP grid {} nodes × {} actions: {} sweeps, residual {:.2e}; transitions {:.3} s, costs {:.3} s, \
         value iteration {:.3} s (total {:.3} s)",
        r.nodes,
        r.actions,
        r.iterations,
        r.residual,
        r.transition_time_s,
        r.cost_time_s,
        r.iteration_time_s,
        r.total_time_s()
    );
    assert!(r.converged, "{r:?}");
    assert_eq!(dp.name(), "dp");

    let mut integrator = Integrator::new(plant_problem.scheme, 2);
    let mut ws = plant.workspace();
    let steps = 500;
    let mut x = vec![0.0, 0.0];
    let v0 = dp.value(&x);
    let (mut cost, mut upright, mut errors, mut turns) = (0.0, None, Vec::new(), Vec::new());
    let mut xn = vec![0.0; 2];
    let mut online = 0.0f64;
    for k in 0..steps {
        let e = wrap(x[0] - PI);
        cost += e * e;
        errors.push(e.abs());
        if upright.is_none() && e.abs() < 0.1 {
            upright = Some(k as f64 * plant_problem.dt);
        }
        let st = dp.control(&x);
        assert_eq!(st.status, MpcStatus::Solved, "step {k} at {x:?}");
        assert!(st.u[0].is_finite() && st.u[0].abs() <= 1.0, "step {k}: {:?}", st.u);
        assert_eq!(st.plan, st.u);
        assert!(st.objective.is_finite());
        online = online.max(st.solve_time_s);
        plant_problem.step(&plant, &mut integrator, &x, &st.u, &mut xn, &mut ws).expect("plant");
        if upright.is_none() && xn[1] * x[1] < 0.0 {
            turns.push((k + 1, xn[0]));
        }
        x.copy_from_slice(&xn);
    }
    let hold = errors[steps - 100..].iter().copied().fold(0.0, f64::max);
    let upright = upright.expect("never within 0.1 rad of upright");
    println!(
        "m = {} kg, l = {} m: upright (within 0.1 rad) after {upright:.2} s, total cost {cost:.1} \
         (V(x_0) = {v0:.1}), largest error in the last 2 s {hold:.4} rad, swing turns (step, q) {turns:.2?}, \
         slowest online step {:.1} µs",
        plant_problem.params[0],
        plant_problem.params[1],
        online * 1e6
    );
    assert!(hold < 0.1, "not held upright in the last 2 s: {hold} rad");
    // It has to swing (m g l > |τ|max): it turns back at least once before reaching the top.
    assert!(!turns.is_empty(), "no swing");
    assert!((1.5..6.0).contains(&upright), "swing-up time {upright} s");
    // The closed loop's cost matches the value function's estimate at x_0 to a few percent.
    assert!((cost - v0).abs() < 0.05 * v0, "cost {cost} vs V(x0) {v0}");
}

#[test]
fn bad_states_fail_with_a_safe_input_and_settings_are_validated() {
    let (model, problem) = pendulum();
    let coarse = DpSettings { angle_nodes: 40, velocity_nodes: 41, action_levels: 3, ..DpSettings::default() };
    let mut dp = DpController::solve(model.clone(), problem.clone(), coarse.clone()).expect("DP");
    assert_eq!(dp.actions(), [-1.0, 0.0, 1.0]);
    for x in [vec![f64::NAN, 0.0], vec![0.0, f64::INFINITY], vec![0.0], vec![0.0, 0.0, 0.0]] {
        let st = dp.control(&x);
        assert!(matches!(st.status, MpcStatus::Failed(_)), "{x:?}: {}", st.status);
        assert_eq!(st.u, [0.0]);
        assert!(st.plan.is_empty());
    }
    // A state far outside the velocity range is still controlled (the grid is clamped).
    let st = dp.control(&[1e6, -1e3]);
    assert_eq!(st.status, MpcStatus::Solved);
    assert!(st.u[0].abs() <= 1.0);

    // The greedy rollout as the plan: the problem's horizon of inputs within the bounds.
    let mut with_plan =
        DpController::solve(model.clone(), problem.clone(), DpSettings { plan_rollout: true, ..coarse.clone() })
            .expect("DP");
    let st = with_plan.control(&[0.0, 0.0]);
    assert_eq!(st.plan.len(), problem.horizon);
    assert!(st.plan.iter().all(|u| u.abs() <= 1.0));

    // References: wrong length or NaN is an error; a new goal re-solves the value function.
    let before = dp.values().to_vec();
    let hanging = dp.value(&[0.0, 0.0]);
    assert!(matches!(dp.set_references(&[1.0, 2.0]), Err(MpcError::Dimension { .. })));
    assert!(matches!(dp.set_references(&[f64::NAN]), Err(MpcError::NotFinite(_))));
    assert_eq!(dp.values(), before.as_slice());
    dp.set_references(&[0.0]).expect("new goal");
    assert!(dp.value(&[0.0, 0.0]) < 1e-9, "hanging at rest is the new goal");
    assert!(dp.report().converged);
    dp.reset();

    let bad = [
        DpSettings { angle_index: 2, ..coarse.clone() },
        DpSettings { angle_nodes: 3, ..coarse.clone() },
        DpSettings { velocity_nodes: 1, ..coarse.clone() },
        DpSettings { velocity_range: (1.0, 1.0), ..coarse.clone() },
        DpSettings { velocity_range: (f64::NEG_INFINITY, 1.0), ..coarse.clone() },
        DpSettings { action_levels: 1, ..coarse.clone() },
        DpSettings { discount: 0.0, ..coarse.clone() },
        DpSettings { discount: 1.5, ..coarse.clone() },
        DpSettings { discount: f64::NAN, ..coarse.clone() },
        DpSettings { max_iterations: 0, ..coarse.clone() },
        DpSettings { tolerance: 0.0, ..coarse.clone() },
        DpSettings { angle_nodes: 100_000, velocity_nodes: 100_000, ..coarse.clone() },
    ];
    for s in bad {
        let r = DpController::solve(model.clone(), problem.clone(), s.clone());
        assert!(matches!(r, Err(MpcError::Setting(_))), "{s:?} accepted");
    }
    let mut unbounded = problem.clone();
    unbounded.input_bounds = vec![(f64::NEG_INFINITY, 1.0)];
    assert!(matches!(DpController::solve(model.clone(), unbounded, coarse.clone()), Err(MpcError::Setting(_))));

    // A discount below 1 is allowed and gives smaller values.
    let discounted =
        DpController::solve(model, problem, DpSettings { discount: 0.99, ..coarse }).expect("discounted DP");
    assert!(discounted.report().converged);
    assert!(discounted.value(&[0.0, 0.0]) < hanging);
}
