//! The CPU engine's SIMD-lane path (`Model::xdot_lanes` of generated models, four individuals a
//! call) against its one-by-one `f64` path and against `NonlinearProblem::rollout`, the reference
//! definition of a rollout's cost: the 3-link swing-up (RK4, wrapped-angle cost through atan2)
//! and the 7-DoF impedance arm (semi-implicit Euler with substeps, state bounds as penalties),
//! populations that do not fill the last group of lanes, knots far outside the bounds (clamped),
//! and a diverging individual (+∞ on both paths, its group redone one by one); and the problems'
//! generated costs (`cost_<problem>::Cost`) against their interpreted Tapes.

use ocp_backends::control::{CompiledCost, CostEvaluator, NonlinearProblem};
use ocp_backends::discretize::Scheme;
use ocp_backends::parameterize::{interpolation_matrix, InputParameterization};
use ocp_backends::sampling::{BatchDynamics, CpuEngine, RolloutBatch, RolloutEngine};
use ocp_backends::Model;
use ocp_runtime::lanes::Lanes;
use ocp_runtime::rt::Real;
use std::sync::Arc;

/// xorshift, values in [0, 1).
struct Rng(u64);
impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn problem(src: &str, name: &str, params: Vec<f64>) -> NonlinearProblem {
    let mut program = ocp_dsl::check_source(src).program.expect("valid");
    let pi = program.problems.iter().position(|p| p.name == name).expect("problem");
    let cost = Arc::new(ocp_dsl::cost::cost_kernels(&mut program, pi).expect("cost"));
    let pb = &program.problems[pi];
    let mut p = NonlinearProblem::new(cost, pb.horizon, pb.step, params, pb.input_bounds.clone());
    p.state_bounds = pb.state_bounds.clone();
    p
}

/// Costs of `pop` by the lane path, the one-by-one path and `NonlinearProblem::rollout`.
fn three_ways<M: Model + 'static>(
    model: Arc<M>,
    pb: &NonlinearProblem,
    knots: InputParameterization,
    x0: &[f64],
    pop: &[f64],
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let t = pb.horizon;
    let phi = interpolation_matrix(knots, t).unwrap();
    let p = phi.len() / t;
    let u_prev = vec![0.3; pb.nu()];
    let batch = RolloutBatch {
        problem: pb,
        phi: &phi,
        knots: p,
        dynamics: BatchDynamics::Model,
        x0,
        u_prev: &u_prev,
        population: pop,
        feedback: None,
    };
    let n = batch.size();
    let mut lanes = CpuEngine::new(model.clone());
    assert!(lanes.batched(), "{} has no lane ẋ", model.info().name);
    let mut one = CpuEngine::new(model.clone()).with_lanes(false);
    assert!(!one.batched());
    let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
    lanes.evaluate(&batch, &mut a).unwrap();
    one.evaluate(&batch, &mut b).unwrap();
    let mut eval = CostEvaluator::new(pb.cost.clone());
    let mut inputs = vec![0.0; t * pb.nu()];
    let reference = (0..n)
        .map(|i| {
            batch.inputs_of(i, &mut inputs);
            pb.rollout(&*model, x0, &u_prev, &inputs, &mut eval).map(|tr| tr.cost).unwrap_or(f64::INFINITY)
        })
        .collect();
    (a, b, reference)
}

fn assert_close(what: &str, got: &[f64], want: &[f64], tol: f64) {
    let mut worst = 0.0f64;
    for (i, (&g, &w)) in got.iter().zip(want).enumerate() {
        if w.is_infinite() || g.is_infinite() {
            assert_eq!(g, w, "{what}: individual {i}");
            continue;
        }
        let rel = (g - w).abs() / w.abs().max(1.0);
        worst = worst.max(rel);
        assert!(rel <= tol, "{what}: individual {i}: {g} vs {w} ({rel:.1e})");
    }
    eprintln!("{what}: worst relative difference {worst:.1e} over {} individuals", got.len());
}

#[test]
fn lanes_agree_with_one_by_one_rollouts_on_the_three_link_swing_up() {
    let model = Arc::new(ocp_models::swingup3::model());
    let pb = problem(include_str!("../../models/swingup3.ocp"), "swingup", vec![]);
    assert_eq!(pb.scheme, Scheme::Rk4);
    let knots = InputParameterization::LinearKnots(3);
    let mut rng = Rng(0x5eed);
    let n = 37; // nine groups of four and one lane
                // Moderate torques: with |τ| near 10 N m throughout, RK4 at dt = 0.02 s spins the arm up to
                // thousands of rad/s within the horizon, where the last steps amplify rounding differences
                // of 1e-16 to percent (a property of the set-up, seen on both paths alike).
    let mut pop: Vec<f64> = (0..n * 3 * 3).map(|_| 8.0 * rng.uniform() - 4.0).collect();
    // individual 5 (group 1, lane 1): one knot of 1e30 and one of −1e30, clamped to ±10
    pop[5 * 9] = 1e30;
    pop[5 * 9 + 4] = -1e30;
    let x0 = [0.4, -0.3, 0.2, 1.0, -2.0, 0.5];
    let (lanes, one, reference) = three_ways(model, &pb, knots, &x0, &pop);
    assert_close("swingup3 lanes vs one by one", &lanes, &one, 1e-12);
    assert_close("swingup3 lanes vs NonlinearProblem::rollout", &lanes, &reference, 1e-12);
    assert!(
        one.iter().zip(&reference).all(|(a, b)| a.to_bits() == b.to_bits()),
        "the one-by-one path is the reference"
    );
}

#[test]
fn lanes_agree_on_the_impedance_arm_with_substeps_and_state_penalties() {
    let model = Arc::new(ocp_models::arm7_impedance::model());
    let params = model.info().param_defaults.clone();
    let mut pb = problem(include_str!("../../models/arm7_impedance.ocp"), "step_response", params);
    pb.scheme = Scheme::SemiImplicitEuler;
    pb.substeps = 3;
    pb.horizon = 40;
    // tight bounds on two joint angles, so the penalty is active for most individuals
    pb.state_bounds[0] = (-0.05, 0.05);
    pb.state_bounds[8] = (-0.2, 0.2);
    let nu = pb.nu();
    let knots = InputParameterization::CubicKnots(4);
    let mut rng = Rng(0xa11);
    let n = 14;
    let (lo, hi): (Vec<f64>, Vec<f64>) = pb.input_bounds.iter().copied().unzip();
    let mut pop = Vec::with_capacity(n * 4 * nu);
    for _ in 0..n * 4 {
        for l in 0..nu {
            let (a, b) = (lo[l].max(-3.0), hi[l].min(3.0));
            pop.push(a + (b - a) * (1.4 * rng.uniform() - 0.2));
        }
    }
    let x0 = [0.1, 0.2, 0.0, -0.5, 0.1, 1.0, 0.2, 0.0, 0.3, 0.0, -0.4, 0.0, 0.0, 0.1];
    let (lanes, one, reference) = three_ways(model, &pb, knots, &x0, &pop);
    assert_close("arm7 lanes vs one by one", &lanes, &one, 1e-11);
    assert_close("arm7 lanes vs NonlinearProblem::rollout", &lanes, &reference, 1e-11);
}

#[test]
fn a_diverging_lane_costs_infinity_and_its_group_is_redone_one_by_one() {
    let model = Arc::new(ocp_models::swingup3::model());
    let mut pb = problem(include_str!("../../models/swingup3.ocp"), "swingup", vec![]);
    pb.input_bounds = vec![(-1e12, 1e12); 3];
    pb.horizon = 60;
    let knots = InputParameterization::LinearKnots(2);
    let n = 8;
    let mut pop = vec![0.5; n * 2 * 3];
    // individual 2: torques of 1e12 N m blow the arm up within the horizon
    pop[2 * 6..3 * 6].copy_from_slice(&[1e12, -1e12, 1e12, -1e12, 1e12, -1e12]);
    let x0 = [0.0; 6];
    let (lanes, one, reference) = three_ways(model.clone(), &pb, knots, &x0, &pop);
    assert_eq!(one[2], f64::INFINITY, "the diverging individual is +inf on the reference path");
    assert_close("divergent lanes vs one by one", &lanes, &one, 1e-12);
    assert_close("divergent lanes vs rollout", &lanes, &reference, 1e-12);
    // the lane ẋ itself reports a NaN state as an error, not a wrong value
    let x = [Lanes([0.0, f64::NAN, 0.0, 0.0]); 6];
    let u = [Lanes::ZERO; 3];
    let mut dx = [Lanes::ZERO; 6];
    let r = model.xdot_lanes(&x, &u, &[], &mut dx, &mut Vec::new()).expect("a lane ẋ");
    assert!(r.is_err(), "NaN in one lane fails the group: {r:?}");
}

/// The generated cost is the Tape's to rounding: bit for bit but for the wrapped angle errors,
/// which the generated Rust reduces by 2π (`rt::wrap_angle`) where the Tape evaluates
/// atan2(sin, cos) — the two agree to a couple of ulp of π.
#[test]
fn generated_costs_agree_with_the_interpreted_tapes_and_drive_the_same_rollouts() {
    let model = Arc::new(ocp_models::swingup3::model());
    let mut pb = problem(include_str!("../../models/swingup3.ocp"), "swingup", vec![]);
    let compiled = ocp_models::swingup3::cost_swingup::Cost;
    assert_eq!(compiled.problem(), "swingup");
    assert_eq!(compiled.input_lengths(), (pb.cost.stage_inputs(), pb.cost.terminal_inputs()));
    let mut rng = Rng(0xc057);
    let (mut ws, mut wt) = (pb.cost.stage.workspace(), pb.cost.terminal.workspace());
    for _ in 0..500 {
        let z: Vec<f64> = (0..pb.cost.stage_inputs()).map(|_| 40.0 * rng.uniform() - 20.0).collect();
        let mut want = [0.0];
        pb.cost.stage.eval(&z, &mut want, &mut ws).unwrap();
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-14 * b.abs().max(1.0);
        assert!(close(compiled.stage(&z), want[0]), "stage at {z:?}: {} vs {}", compiled.stage(&z), want[0]);
        let zt = &z[..pb.cost.terminal_inputs()];
        pb.cost.terminal.eval(zt, &mut want, &mut wt).unwrap();
        assert!(close(compiled.terminal(zt), want[0]), "terminal at {zt:?}");
        let lanes: Vec<Lanes> = z.iter().map(|&v| Lanes([v, -v, 0.5 * v, v + 1.0])).collect();
        let got = compiled.stage_lanes(&lanes);
        for l in 0..4 {
            let zl: Vec<f64> = lanes.iter().map(|v| v.0[l]).collect();
            pb.cost.stage.eval(&zl, &mut want, &mut ws).unwrap();
            assert!((got.0[l] - want[0]).abs() <= 1e-14 * want[0].abs().max(1.0), "lane {l}");
        }
    }
    assert!(compiled.stage(&[1.0, 2.0]).is_nan(), "a wrong length is NaN, not a panic");
    // attached to the problem: the same rollouts (bit for bit between the one-by-one path and
    // the f64 reference, which both use it)
    let knots = InputParameterization::LinearKnots(3);
    let pop: Vec<f64> = (0..21 * 9).map(|_| 8.0 * rng.uniform() - 4.0).collect();
    let x0 = [0.4, -0.3, 0.2, 1.0, -2.0, 0.5];
    let (lanes_tape, one_tape, _) = three_ways(model.clone(), &pb, knots, &x0, &pop);
    pb.compiled_cost = Some(Arc::new(compiled));
    pb.validate(&*model).unwrap();
    let (lanes_gen, one_gen, reference) = three_ways(model, &pb, knots, &x0, &pop);
    assert_close("generated cost vs Tapes one by one", &one_gen, &one_tape, 1e-13);
    assert!(one_gen.iter().zip(&reference).all(|(a, b)| a.to_bits() == b.to_bits()));
    assert_close("generated cost on lanes vs Tapes on lanes", &lanes_gen, &lanes_tape, 1e-13);
    assert_close("generated cost on lanes vs one by one", &lanes_gen, &one_gen, 1e-13);
}

#[test]
fn a_compiled_cost_of_another_size_is_refused() {
    let model = ocp_models::swingup3::model();
    let mut pb = problem(include_str!("../../models/swingup3.ocp"), "swingup", vec![]);
    pb.validate(&model).unwrap();
    pb.compiled_cost = Some(Arc::new(ocp_models::pendulum::cost_swingup_limited::Cost));
    let e = pb.validate(&model).unwrap_err().to_string();
    assert!(e.contains("compiled cost of problem `swingup_limited`"), "{e}");
}

/// Feedback rollouts (`RolloutBatch::feedback`): `u_k = clamp(ū_k + K_k (x_k − x̄_k))` on the
/// lane path and one by one, against a loop written out here from `NonlinearProblem::step` and
/// the cost Tapes; the individual whose inputs made x̄ rolls out exactly as without feedback.
#[test]
fn feedback_rollouts_agree_on_both_paths_and_with_a_written_out_loop() {
    use ocp_backends::discretize::Integrator;
    use ocp_backends::sampling::RolloutFeedback;
    let model = Arc::new(ocp_models::swingup3::model());
    let pb = problem(include_str!("../../models/swingup3.ocp"), "swingup", vec![]);
    let (nx, nu, t) = (pb.nx(), pb.nu(), pb.horizon);
    let phi = interpolation_matrix(InputParameterization::LinearKnots(3), t).unwrap();
    let mut rng = Rng(0xfeed);
    let n = 23;
    let pop: Vec<f64> = (0..n * 3 * nu).map(|_| 6.0 * rng.uniform() - 3.0).collect();
    let x0 = [0.4, -0.3, 0.2, 1.0, -2.0, 0.5];
    let u_prev = vec![0.3; nu];
    let open = RolloutBatch {
        problem: &pb,
        phi: &phi,
        knots: 3,
        dynamics: BatchDynamics::Model,
        x0: &x0,
        u_prev: &u_prev,
        population: &pop,
        feedback: None,
    };
    // x̄: the trajectory of individual 0; K: moderate gains of both signs
    let mut inputs = vec![0.0; t * nu];
    open.inputs_of(0, &mut inputs);
    let mut eval = CostEvaluator::new(pb.cost.clone());
    let nominal = pb.rollout(&*model, &x0, &u_prev, &inputs, &mut eval).unwrap();
    let states = nominal.states[..t * nx].to_vec();
    let gains: Vec<f64> = (0..t * nu * nx).map(|_| 2.0 * rng.uniform() - 1.0).collect();
    let batch = RolloutBatch { feedback: Some(RolloutFeedback { states: &states, gains: &gains }), ..open };
    let (mut lanes, mut one) = (vec![0.0; n], vec![0.0; n]);
    CpuEngine::new(model.clone()).evaluate(&batch, &mut lanes).unwrap();
    CpuEngine::new(model.clone()).with_lanes(false).evaluate(&batch, &mut one).unwrap();
    let mut ws = model.workspace();
    let mut integ = Integrator::new(pb.scheme, nx);
    let written: Vec<f64> = (0..n)
        .map(|i| {
            batch.inputs_of(i, &mut inputs);
            let (mut x, mut xn) = (x0.to_vec(), vec![0.0; nx]);
            let (mut j, mut up) = (0.0, u_prev.clone());
            for k in 0..t {
                let mut u = inputs[k * nu..(k + 1) * nu].to_vec();
                for a in 0..nu {
                    for b in 0..nx {
                        u[a] += gains[(k * nu + a) * nx + b] * (x[b] - states[k * nx + b]);
                    }
                    u[a] = u[a].clamp(-10.0, 10.0);
                }
                j += eval.stage(&x, &u, &up, &pb);
                pb.step(&*model, &mut integ, &x, &u, &mut xn, &mut ws).unwrap();
                std::mem::swap(&mut x, &mut xn);
                up = u;
            }
            j + eval.terminal(&x, &pb)
        })
        .collect();
    assert_close("feedback: lanes vs one by one", &lanes, &one, 1e-12);
    assert_close("feedback: one by one vs the written-out loop", &one, &written, 1e-12);
    assert_eq!(one[0].to_bits(), nominal.cost.to_bits(), "the nominal individual is unchanged by its own feedback");
    let mut open_costs = vec![0.0; n];
    CpuEngine::new(model.clone()).with_lanes(false).evaluate(&open, &mut open_costs).unwrap();
    assert!((1..n).any(|i| (open_costs[i] - one[i]).abs() > 1e-6 * open_costs[i]), "the feedback changed nothing");
    // wrong lengths and non-finite gains are errors, and affine batches refuse feedback
    let short = RolloutBatch { feedback: Some(RolloutFeedback { states: &states[1..], gains: &gains }), ..open };
    assert!(CpuEngine::new(model.clone()).evaluate(&short, &mut one).is_err());
    let mut bad = gains.clone();
    bad[7] = f64::NAN;
    let nan = RolloutBatch { feedback: Some(RolloutFeedback { states: &states, gains: &bad }), ..open };
    assert!(CpuEngine::new(model.clone()).evaluate(&nan, &mut one).is_err());
}

/// NEMPC with feedback rollouts on the generated model replays its parents' closed loops on
/// lanes (four at a time, a partial group too): the plan it returns, rolled out open loop by the
/// reference `NonlinearProblem::rollout`, gives the objective it reported, and every parent's
/// knots give that parent's cost (one knot per step, so
/// the knots hold the closed-loop inputs exactly; lanes round sin/cos within a few ulp).
#[test]
fn nempc_feedback_plans_replayed_on_lanes_give_their_objectives() {
    use ocp_backends::control::{Controller, MpcStatus};
    use ocp_backends::sampling::{Evolution, EvolutionSettings};
    let model = Arc::new(ocp_models::swingup3::model());
    let mut pb = problem(include_str!("../../models/swingup3.ocp"), "swingup", vec![]);
    pb.compiled_cost = Some(Arc::new(ocp_models::swingup3::cost_swingup::Cost));
    let settings = EvolutionSettings {
        population: 64,
        parents: 6,
        seed: 5,
        parameterization: InputParameterization::LinearKnots(pb.horizon),
        feedback: true,
        ilqr_steps: 4,
        cold_generations: 5,
        ..Default::default()
    };
    let engine = Box::new(CpuEngine::new(model.clone()));
    let mut c = Evolution::new(model.clone(), pb.clone(), settings, engine).unwrap();
    c.set_goal_state(Some(vec![std::f64::consts::PI, 0.0, 0.0, 0.0, 0.0, 0.0])).unwrap();
    let mut eval = CostEvaluator::new(pb.cost.clone());
    let (mut x, mut u_prev) = (vec![2.8, -0.3, 0.2, 1.0, -0.5, 0.3], vec![0.0; 3]);
    let mut integ = ocp_backends::discretize::Integrator::new(pb.scheme, 6);
    let mut ws = model.workspace();
    for k in 0..8 {
        let s = c.control(&x);
        assert_eq!(s.status, MpcStatus::Solved, "step {k}");
        let replay = pb.rollout(&*model, &x, &u_prev, &s.plan, &mut eval).expect("rollout").cost;
        assert!((replay - s.objective).abs() <= 1e-9 * s.objective.max(1.0), "step {k}: {replay} vs {}", s.objective);
        // every parent, not only the best (lane 0): its knots are the inputs it was scored with
        let (knots, costs) = c.parents();
        assert_eq!(costs.len(), 6);
        for (r, (plan, &cost)) in knots.chunks(pb.horizon * 3).zip(costs).enumerate() {
            let replay = pb.rollout(&*model, &x, &u_prev, plan, &mut eval).expect("rollout").cost;
            assert!((replay - cost).abs() <= 1e-9 * cost.max(1.0), "step {k}, parent {r}: {replay} vs {cost}");
        }
        let mut xn = vec![0.0; 6];
        pb.step(&*model, &mut integ, &x, &s.u, &mut xn, &mut ws).unwrap();
        x = xn;
        u_prev = s.u;
    }
}

/// The orange arm's lane ẋ (its 10k-instruction recursive closed forms, on SIMD lanes) is its
/// scalar ẋ, lane by lane and bit for bit, at four different bent states.
#[test]
fn orange_arm_lanes_give_the_scalar_xdot() {
    let model = ocp_models::orange_arm::model();
    let p: Vec<f64> = ocp_models::orange_arm::PARAM_DEFAULTS.to_vec();
    let nx = ocp_models::orange_arm::NX;
    let nu = ocp_models::orange_arm::NU;
    let state = |l: usize, i: usize| -> f64 {
        let t = (i as f64 + 1.0) * (l as f64 + 0.5);
        match i {
            0..6 => 0.9 * t.sin(),
            6..12 => 2.0 * t.cos(),
            _ => 3e5 * (1.0 + t.sin()),
        }
    };
    let x: Vec<Lanes> = (0..nx).map(|i| Lanes([state(0, i), state(1, i), state(2, i), state(3, i)])).collect();
    let u: Vec<Lanes> = (0..nu).map(|i| Lanes([1e5 * i as f64, 2e5, 3e5, 5.8e5 - 1e4 * i as f64])).collect();
    let pl: Vec<Lanes> = p.iter().map(|&v| Lanes([v; 4])).collect();
    let mut dx = vec![Lanes::ZERO; nx];
    model.xdot_lanes(&x, &u, &pl, &mut dx, &mut Vec::new()).expect("a lane ẋ").expect("finite");
    let mut ws = model.workspace();
    for l in 0..4 {
        let xl: Vec<f64> = x.iter().map(|v| v.0[l]).collect();
        let ul: Vec<f64> = u.iter().map(|v| v.0[l]).collect();
        let mut want = vec![0.0; nx];
        model.xdot(&xl, &ul, &p, &mut want, &mut ws).expect("scalar ẋ");
        for i in 0..nx {
            assert_eq!(dx[i].0[l].to_bits(), want[i].to_bits(), "lane {l}, ẋ[{i}]: {} vs {}", dx[i].0[l], want[i]);
        }
    }
}
