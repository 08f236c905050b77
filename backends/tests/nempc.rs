//! NEMPC (Algorithm 2) and MPPI in closed loop, against the DP baseline and the DDP anchor:
//!
//! * the torque-limited pendulum of section 6.3.1 (`models/pendulum.ocp`, problem
//!   `swingup_limited`): NEMPC swings it up and holds it, and its total cost is within 10 % of
//!   DP's (the chapter: 1694 vs 1663);
//! * the 3-link swing-up of section 6.3.2 (`models/swingup3.ocp`, the set-up of
//!   `shared/refs/ANCHORS.md`): a study (`--ignored`, it takes minutes interpreted) asserting
//!   NEMPC's and MPPI's actual cost against the box-constrained DDP anchor 467.6 where it holds
//!   (see the study for why Table 6.1's ordering cannot be asserted);
//! * NEMPC with feedback rollouts (`EvolutionSettings::feedback`) balances the 3-link arm near
//!   upright where open-loop NEMPC lets it fall, and the plan it returns scores, replayed open
//!   loop, exactly the objective it reports;
//! * bad input: a NaN or wrong-length state gives a failed status with a finite clamped input.

use ocp_backends::control::{Controller, MpcStatus, NonlinearProblem};
use ocp_backends::discretize::Integrator;
use ocp_backends::dp::{DpController, DpSettings};
use ocp_backends::sampling::{CpuEngine, Evolution, EvolutionSettings, Mppi, MppiSettings};
use ocp_backends::{interpret, Model};
use ocp_dsl::cost::cost_kernels;
use ocp_dsl::ir::InputParameterization;
use ocp_dsl::kernels::KernelOptions;
use std::f64::consts::PI;
use std::sync::Arc;

fn wrap(a: f64) -> f64 {
    let r = (a + PI).rem_euclid(2.0 * PI) - PI;
    if r == -PI {
        PI
    } else {
        r
    }
}

fn load(src: &str, problem: &str) -> (Arc<impl Model + Clone>, NonlinearProblem, InputParameterization) {
    let mut program = ocp_dsl::check_source(src).program.expect("valid");
    let pi = program.problems.iter().position(|p| p.name == problem).expect("problem");
    let m = program.models[program.problems[pi].model].clone();
    let cost = Arc::new(cost_kernels(&mut program, pi).expect("cost"));
    let pb = &program.problems[pi];
    let (horizon, dt, bounds, sb, ip) =
        (pb.horizon, pb.step, pb.input_bounds.clone(), pb.state_bounds.clone(), pb.parameterization);
    let model = interpret(&mut program, &m, &KernelOptions::default()).expect("kernels");
    let params = model.info().param_defaults.clone();
    let mut problem = NonlinearProblem::new(cost, horizon, dt, params, bounds);
    problem.state_bounds = sb;
    (Arc::new(model), problem, ip)
}

/// What a closed-loop run gives.
struct Run {
    /// Σ_k [Σ_j w_j wrap(q_j − goal_j)² + 1e-4 |u|² (3-link only)], x_0 counted, x_N not.
    cost: f64,
    /// When the joints last came within 0.1 rad of the goal and stayed (None: not at the end).
    upright_from: Option<f64>,
    /// The largest wrapped error over the last `hold` seconds.
    hold_error: f64,
    /// Mean controller time per step.
    mean_step_s: f64,
}

/// Closed loop of `steps` steps on the same discrete model, from rest hanging down.
#[allow(clippy::too_many_arguments)]
fn swing_up<M: Model, C: Controller>(
    model: &M,
    pb: &NonlinearProblem,
    c: &mut C,
    weights: &[f64],
    goal: &[f64],
    input_weight: f64,
    steps: usize,
    hold: f64,
) -> Run {
    swing_up_from(model, pb, c, &vec![0.0; pb.nx()], weights, goal, input_weight, steps, hold)
}

/// [`swing_up`] from `x0`.
#[allow(clippy::too_many_arguments)]
fn swing_up_from<M: Model, C: Controller>(
    model: &M,
    pb: &NonlinearProblem,
    c: &mut C,
    x0: &[f64],
    weights: &[f64],
    goal: &[f64],
    input_weight: f64,
    steps: usize,
    hold: f64,
) -> Run {
    let nx = pb.nx();
    let dof = weights.len();
    let (mut x, mut xn) = (x0.to_vec(), vec![0.0; nx]);
    let mut integ = Integrator::new(pb.scheme, nx);
    let mut ws = model.workspace();
    let (mut cost, mut upright_from, mut time, mut hold_error) = (0.0, None, 0.0, 0.0f64);
    let hold_from = steps.saturating_sub((hold / pb.dt).round() as usize);
    for k in 0..steps {
        let s = c.control(&x);
        assert_eq!(s.status, MpcStatus::Solved, "step {k}");
        assert!(s.u.iter().zip(&pb.input_bounds).all(|(u, &(lo, hi))| (lo..=hi).contains(u)));
        time += s.solve_time_s;
        let e: Vec<f64> = (0..dof).map(|i| wrap(x[i] - goal[i])).collect();
        cost += (0..dof).map(|i| weights[i] * e[i] * e[i]).sum::<f64>()
            + input_weight * s.u.iter().map(|v| v * v).sum::<f64>();
        let up = e.iter().all(|v| v.abs() < 0.1);
        if !up {
            upright_from = None;
        } else if upright_from.is_none() {
            upright_from = Some(k as f64 * pb.dt);
        }
        if k >= hold_from {
            hold_error = e.iter().fold(hold_error, |m, v| m.max(v.abs()));
        }
        pb.step(model, &mut integ, &x, &s.u, &mut xn, &mut ws).expect("step");
        std::mem::swap(&mut x, &mut xn);
    }
    Run { cost, upright_from, hold_error, mean_step_s: time / steps as f64 }
}

fn pendulum_nempc<M: Model + 'static>(
    model: &Arc<M>,
    pb: &NonlinearProblem,
    ip: InputParameterization,
    seed: u64,
) -> Evolution<M> {
    // the settings of the file's `solver nempc { population = 500, parents = 20, sigma = 0.3 }`
    let settings = EvolutionSettings {
        population: 500,
        parents: 20,
        sigma: 0.3,
        seed,
        parameterization: ip,
        ..Default::default()
    };
    let engine = Box::new(CpuEngine::new(model.clone()));
    let mut c = Evolution::new(model.clone(), pb.clone(), settings, engine).expect("controller");
    c.set_goal_state(Some(vec![PI, 0.0])).unwrap();
    c.set_periodic_states(vec![true, false]).unwrap();
    c
}

#[test]
fn nempc_swings_the_torque_limited_pendulum_up_within_ten_percent_of_dp() {
    let (model, pb, ip) = load(include_str!("../../models/pendulum.ocp"), "swingup_limited");
    let steps = (10.0 / pb.dt).round() as usize;
    let mut nempc = pendulum_nempc(&model, &pb, ip, 1);
    let n = swing_up(&*model, &pb, &mut nempc, &[1.0], &[PI], 0.0, steps, 2.0);
    let mut dp = DpController::solve(model.clone(), pb.clone(), DpSettings::default()).expect("dp");
    let d = swing_up(&*model, &pb, &mut dp, &[1.0], &[PI], 0.0, steps, 2.0);
    println!(
        "pendulum swing-up over 10 s: NEMPC cost {:.1} (upright from {:?} s, {:.2} ms/step), DP cost {:.1} \
         (upright from {:?} s); NEMPC/DP = {:.3} (chapter: 1694/1663 = 1.019)",
        n.cost,
        n.upright_from,
        n.mean_step_s * 1e3,
        d.cost,
        d.upright_from,
        n.cost / d.cost
    );
    for (who, r) in [("NEMPC", &n), ("DP", &d)] {
        assert!(r.upright_from.is_some() && r.hold_error < 0.1, "{who} does not hold upright: {}", r.hold_error);
    }
    assert!(n.cost <= 1.10 * d.cost, "NEMPC {} vs DP {}", n.cost, d.cost);
}

#[test]
fn bad_states_give_a_failed_status_and_a_safe_input() {
    let (model, pb, ip) = load(include_str!("../../models/pendulum.ocp"), "swingup_limited");
    let mut nempc = pendulum_nempc(&model, &pb, ip, 2);
    let mut mppi =
        Mppi::new(model.clone(), pb.clone(), MppiSettings::default(), Box::new(CpuEngine::new(model.clone())))
            .expect("mppi");
    let ok = nempc.control(&[0.1, 0.0]);
    assert_eq!(ok.status, MpcStatus::Solved);
    let controllers: [&mut dyn Controller; 2] = [&mut nempc, &mut mppi];
    for c in controllers {
        for x in [vec![f64::NAN, 0.0], vec![0.0], vec![0.0, f64::INFINITY, 1.0]] {
            let s = c.control(&x);
            assert!(matches!(s.status, MpcStatus::Failed(_)), "{}: {x:?} gave {:?}", c.name(), s.status);
            assert!(s.u.len() == 1 && s.u[0].is_finite() && s.u[0].abs() <= 1.0, "{:?}", s.u);
        }
        assert!(c.set_references(&[f64::NAN]).is_err() && c.set_references(&[1.0, 2.0]).is_err());
    }
}

/// NEMPC on the 3-link arm with one knot per step and, optionally, feedback rollouts with
/// four iLQR-step individuals.
fn three_link_nempc<M: Model + 'static>(
    model: &Arc<M>,
    pb: &NonlinearProblem,
    population: usize,
    feedback: bool,
    seed: u64,
) -> Evolution<M> {
    let settings = EvolutionSettings {
        population,
        parents: (population / 25).max(4),
        seed,
        parameterization: InputParameterization::LinearKnots(pb.horizon),
        feedback,
        ilqr_steps: if feedback { 4 } else { 0 },
        cold_generations: 20,
        ..Default::default()
    };
    let mut c = Evolution::new(model.clone(), pb.clone(), settings, Box::new(CpuEngine::new(model.clone()))).unwrap();
    c.set_goal_state(Some(vec![PI, 0.0, 0.0, 0.0, 0.0, 0.0])).unwrap();
    c.set_periodic_states(vec![true, true, true, false, false, false]).unwrap();
    c
}

#[test]
fn feedback_rollouts_let_nempc_balance_the_three_link_arm() {
    let (model, pb, _) = load(include_str!("../../models/swingup3.ocp"), "swingup");
    let (goal, w) = ([PI, 0.0, 0.0], [3.0, 2.0, 1.0]);
    let x0 = [PI + 0.05, -0.05, 0.05, 0.0, 0.0, 0.0];
    // the plan returned is the closed-loop inputs that were scored: replayed open loop it gives
    // the reported objective (one knot per step, so the knots hold them exactly)
    let mut c = three_link_nempc(&model, &pb, 64, true, 3);
    let mut eval = ocp_backends::control::CostEvaluator::new(pb.cost.clone());
    let (mut x, mut u_prev) = (x0.to_vec(), vec![0.0; 3]);
    let mut integ = Integrator::new(pb.scheme, 6);
    let mut ws = model.workspace();
    for k in 0..10 {
        let s = c.control(&x);
        assert_eq!(s.status, MpcStatus::Solved);
        let replay = pb.rollout(&*model, &x, &u_prev, &s.plan, &mut eval).expect("rollout").cost;
        assert!((replay - s.objective).abs() <= 1e-9 * s.objective.max(1.0), "step {k}: {replay} vs {}", s.objective);
        let mut xn = vec![0.0; 6];
        pb.step(&*model, &mut integ, &x, &s.u, &mut xn, &mut ws).unwrap();
        x = xn;
        u_prev = s.u;
    }
    let steps = 50;
    let mut with = three_link_nempc(&model, &pb, 64, true, 1);
    let f = swing_up_from(&*model, &pb, &mut with, &x0, &w, &goal, 1e-4, steps, 0.5);
    let mut without = three_link_nempc(&model, &pb, 64, false, 1);
    let o = swing_up_from(&*model, &pb, &mut without, &x0, &w, &goal, 1e-4, steps, 0.5);
    println!(
        "3-link arm from 0.05 rad off upright, 1 s, 64 individuals: with feedback cost {:.2}, largest error in \
         the last 0.5 s {:.3} rad; open loop cost {:.2}, {:.3} rad",
        f.cost, f.hold_error, o.cost, o.hold_error
    );
    assert!(f.hold_error < 0.05, "feedback NEMPC does not balance: {:.3} rad", f.hold_error);
    assert!(o.hold_error > 0.1 && o.cost > 10.0 * f.cost, "open-loop NEMPC balanced too: {:.3} rad", o.hold_error);
}

/// The 3-link swing-up study: run with `cargo test --release -p ocp-backends --test nempc -- --ignored
/// --nocapture`. Open-loop NEMPC and MPPI do not reach upright on this set-up (the ANCHORS note
/// the same of pytorch_mppi); NEMPC with feedback rollouts does, as the DDP baseline (tests/ddp.rs).
/// The 3-link swing-up of Table 6.1 against the box-constrained DDP anchor 467.6
/// (`shared/refs/ANCHORS.md`), interpreted (minutes: `--ignored`; the CLI's `ocp experiment
/// swingup` runs the same study on generated code, and `tests/tests/studies_nonlinear.rs` asserts
/// its quick size in CI).
///
/// What it asserts is what holds on this set-up: NEMPC with feedback rollouts swings up, balances
/// and costs within 10 % of the anchor for every seed; open-loop NEMPC and MPPI make progress
/// (less than half of what hanging still costs) but cost more than the anchor. Table 6.1's own
/// claim, the ordering NEMPC (889) < MPPI (1285) < DDP MPC (1345), cannot be asserted: its dt,
/// duration and link parameters are unstated, its DDP MPC only clamped its inputs (505–1898 here
/// depending on angle wrapping, against 467.6 for the box-constrained DDP MPC we run), and
/// open-loop NEMPC and MPPI do not balance the arm on the anchors' set-up (measured 2.4–4.7× the
/// anchor; pytorch_mppi does not swing it up at all in 5 s).
#[test]
#[ignore = "a study of minutes (interpreted models): NEMPC and MPPI against the DDP anchor"]
fn three_link_swing_up_study() {
    let (model, pb, ip) = load(include_str!("../../models/swingup3.ocp"), "swingup");
    let goal = [PI, 0.0, 0.0];
    const ANCHOR: f64 = 467.6;
    let steps = 250;
    // hanging still at q = 0 costs 3π² a step
    let hanging = 3.0 * PI * PI * steps as f64;
    let report = |who: &str, r: &Run| {
        println!(
            "{who} 3-link swing-up: actual cost {:.1} ({:.3} × the DDP anchor {ANCHOR}), upright from {:?} s, \
             largest error in the last second {:.2} rad, {:.2} ms/step",
            r.cost,
            r.cost / ANCHOR,
            r.upright_from,
            r.hold_error,
            r.mean_step_s * 1e3
        )
    };
    for seed in 1..=3 {
        let mut c = three_link_nempc(&model, &pb, 500, true, seed);
        let r = swing_up(&*model, &pb, &mut c, &[3.0, 2.0, 1.0], &goal, 1e-4, steps, 1.0);
        report(&format!("NEMPC with feedback, seed {seed},"), &r);
        assert!(r.upright_from.is_some() && r.hold_error < 0.1, "seed {seed}: does not balance ({})", r.hold_error);
        assert!(r.cost <= 1.10 * ANCHOR, "seed {seed}: cost {} vs the anchor {ANCHOR}", r.cost);
    }
    let settings =
        EvolutionSettings { population: 500, parents: 20, seed: 1, parameterization: ip, ..Default::default() };
    let mut nempc =
        Evolution::new(model.clone(), pb.clone(), settings, Box::new(CpuEngine::new(model.clone()))).unwrap();
    nempc.set_goal_state(Some(vec![PI, 0.0, 0.0, 0.0, 0.0, 0.0])).unwrap();
    nempc.set_periodic_states(vec![true, true, true, false, false, false]).unwrap();
    let open_loop = swing_up(&*model, &pb, &mut nempc, &[3.0, 2.0, 1.0], &goal, 1e-4, steps, 1.0);
    report("NEMPC", &open_loop);
    let settings = MppiSettings { samples: 500, seed: 1, ..Default::default() };
    let mut mppi = Mppi::new(model.clone(), pb.clone(), settings, Box::new(CpuEngine::new(model.clone()))).unwrap();
    let sampled = swing_up(&*model, &pb, &mut mppi, &[3.0, 2.0, 1.0], &goal, 1e-4, steps, 1.0);
    report("MPPI", &sampled);
    for (who, r) in [("NEMPC", &open_loop), ("MPPI", &sampled)] {
        assert!(r.cost.is_finite() && r.cost > ANCHOR, "{who}: cost {} vs the anchor {ANCHOR}", r.cost);
        assert!(r.cost < 0.5 * hanging, "{who}: cost {} vs hanging still {hanging}", r.cost);
    }
}
