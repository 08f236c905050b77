//! EMPC (Algorithm 1): the affine rollout path of `CpuEngine` (the population as matrix products,
//! the cost as batched quadratic forms) against a plain per-individual loop over
//! `AffineDynamics::step` and the interpreted cost Tape, and EMPC in closed loop on the
//! 7-link arm of section 5.4.6 (`models/nlink_planar.ocp`, problem `reach`) against the QP MPC of
//! the same problem.

use ocp_backends::control::{Controller, CostEvaluator, MpcStatus, NonlinearProblem};
use ocp_backends::discretize::Integrator;
use ocp_backends::lmpc::linearize::{linearize, Discretization};
use ocp_backends::sampling::rng::Stream;
use ocp_backends::sampling::{
    BatchDynamics, CpuEngine, Evolution, EvolutionDynamics, EvolutionSettings, RolloutBatch, RolloutEngine,
};
use ocp_backends::{interpret, parameterize, Model};
use ocp_dsl::cost::cost_kernels;
use ocp_dsl::kernels::KernelOptions;
use ocp_dsl::quadratic::quadratic_cost;
use std::sync::Arc;

fn load(src: &str, problem: &str) -> (Arc<impl Model>, NonlinearProblem, ocp_dsl::quadratic::QuadraticCostKernels) {
    let mut program = ocp_dsl::check_source(src).program.expect("valid");
    let pi = program.problems.iter().position(|p| p.name == problem).expect("problem");
    let m = program.models[program.problems[pi].model].clone();
    let cost = Arc::new(cost_kernels(&mut program, pi).expect("cost"));
    let quad = quadratic_cost(&mut program, pi).expect("quadratic");
    let pb = &program.problems[pi];
    let (horizon, dt, bounds) = (pb.horizon, pb.step, pb.input_bounds.clone());
    let model = interpret(&mut program, &m, &KernelOptions::default()).expect("kernels");
    let params = model.info().param_defaults.clone();
    (Arc::new(model), NonlinearProblem::new(cost, horizon, dt, params, bounds), quad)
}

#[test]
fn affine_batches_equal_a_per_individual_loop() {
    // a diagonal Hessian (summed over its non-zeros) and, with the rate term (τ − prev τ)², one
    // with off-diagonal entries (one dense product)
    affine_case(include_str!("../../models/nlink_planar.ocp"), "reach");
    affine_case(include_str!("../../models/pendulum.ocp"), "swingup");
}

fn affine_case(src: &str, problem: &str) {
    let (model, mut pb, quad) = load(src, problem);
    let (nx, nu, t) = (pb.nx(), pb.nu(), pb.horizon);
    pb.references = (0..pb.references.len()).map(|i| 0.3 * (i as f64 + 1.0)).collect();
    let x0: Vec<f64> = (0..nx).map(|i| 0.1 * (i as f64).sin()).collect();
    let u_prev = vec![0.5; nu];
    let mut ws = model.workspace();
    let lin = linearize(&*model, &x0, &u_prev, &pb.params, pb.dt, Discretization::ZeroOrderHold, &mut ws).unwrap();
    let p = 5;
    let phi = parameterize::interpolation_matrix(parameterize::InputParameterization::LinearKnots(p), t).unwrap();
    let n = 37;
    let rs = Stream::new(3, 0, 0);
    // knots up to ±3 so that clamping to ±2 is exercised
    let pop: Vec<f64> = (0..n * p * nu).map(|i| 6.0 * rs.uniform(i as u64) - 3.0).collect();
    let batch = RolloutBatch {
        problem: &pb,
        phi: &phi,
        knots: p,
        dynamics: BatchDynamics::Affine(&lin),
        x0: &x0,
        u_prev: &u_prev,
        population: &pop,
        feedback: None,
    };
    let mut fast = vec![0.0; n];
    CpuEngine::new(model.clone()).with_quadratic_cost(Some(quad)).evaluate(&batch, &mut fast).unwrap();
    let mut tape = vec![0.0; n];
    CpuEngine::new(model.clone()).evaluate(&batch, &mut tape).unwrap();
    // the reference: one individual at a time
    let mut eval = CostEvaluator::new(pb.cost.clone());
    let mut inputs = vec![0.0; t * nu];
    for i in 0..n {
        batch.inputs_of(i, &mut inputs);
        let (mut x, mut xn) = (x0.clone(), vec![0.0; nx]);
        let mut j = 0.0;
        for k in 0..t {
            let u = &inputs[k * nu..(k + 1) * nu];
            let up = if k == 0 { &u_prev[..] } else { &inputs[(k - 1) * nu..k * nu] };
            j += eval.stage(&x, u, up, &pb);
            lin.step(&x, u, &mut xn);
            std::mem::swap(&mut x, &mut xn);
        }
        j += eval.terminal(&x, &pb);
        for (what, v) in [("matrix products", fast[i]), ("tape", tape[i])] {
            assert!((v - j).abs() <= 1e-9 * j.abs().max(1.0), "{what}: individual {i}: {v} vs {j}");
        }
    }
}

/// Closed loop on the RK4 plant; returns the actual cost Σ ℓ(x_k, u_k, u_{k−1}) and the final state.
fn closed_loop<M: Model>(
    model: &M,
    pb: &NonlinearProblem,
    steps: usize,
    mut control: impl FnMut(&[f64]) -> Vec<f64>,
) -> (f64, Vec<f64>) {
    let (nx, nu) = (pb.nx(), pb.nu());
    let (mut x, mut xn) = (vec![0.0; nx], vec![0.0; nx]);
    let mut integ = Integrator::new(pb.scheme, nx);
    let mut ws = model.workspace();
    let mut eval = CostEvaluator::new(pb.cost.clone());
    let mut up = vec![0.0; nu];
    let mut j = 0.0;
    for _ in 0..steps {
        let u = control(&x);
        j += eval.stage(&x, &u, &up, pb);
        pb.step(model, &mut integ, &x, &u, &mut xn, &mut ws).unwrap();
        std::mem::swap(&mut x, &mut xn);
        up = u;
    }
    (j, x)
}

#[test]
fn empc_in_closed_loop_against_the_qp_mpc() {
    use ocp_backends::lmpc::cost::{CompiledCost, CostSource};
    use ocp_backends::lmpc::{Formulation, LinearMpc, LinearMpcSettings};
    // the 2-link arm of section 5.4.6 (gravity perpendicular to the plane), joint 1 to 0.5 rad
    let src = include_str!("../../models/nlink_planar.ocp").replace("const n = 7", "const n = 2");
    let (model, pb, quad) = load(&src, "reach");
    let (nx, nu) = (pb.nx(), pb.nu());
    let goal = vec![0.5, 0.0];
    let steps = 150;
    let qp_settings = LinearMpcSettings {
        horizon: pb.horizon,
        dt: pb.dt,
        parameterization: parameterize::InputParameterization::LinearKnots(5),
        formulation: Formulation::Condensed,
        solver: "auto".into(),
        solver_options: Default::default(),
        discretization: Discretization::ZeroOrderHold,
        state_bounds: pb.state_bounds.clone(),
        input_bounds: pb.input_bounds.clone(),
        integral: None,
        relinearize_every: 1,
    };
    let cost = CostSource::Compiled(CompiledCost {
        stage: quad.stage.clone(),
        terminal: quad.terminal.clone(),
        params: pb.params.clone(),
        nr: quad.nr,
    });
    let mut qp = LinearMpc::new(model.clone(), pb.params.clone(), cost, qp_settings).unwrap();
    let (j_qp, x_qp) = closed_loop(&*model, &pb, steps, |x| {
        let s = qp.step(x, &goal);
        assert_eq!(s.status, MpcStatus::Solved);
        s.u
    });
    let mut results = Vec::new();
    for generations in [1, 3] {
        let settings = EvolutionSettings {
            population: 256,
            parents: 8,
            generations,
            seed: 5,
            parameterization: parameterize::InputParameterization::LinearKnots(5),
            dynamics: EvolutionDynamics::Linearized(Discretization::ZeroOrderHold),
            ..EvolutionSettings::default()
        };
        let engine = Box::new(CpuEngine::new(model.clone()).with_quadratic_cost(Some(quad.clone())));
        let mut c = Evolution::new(model.clone(), pb.clone(), settings, engine).unwrap();
        c.set_references(&goal).unwrap();
        let mut g = goal.clone();
        g.extend(vec![0.0; nx - nu]);
        c.set_goal_state(Some(g)).unwrap();
        // App. A's step-to-goal individual: the input that holds the goal (no gravity in this plane)
        c.set_goal_input(Some(vec![0.0; nu])).unwrap();
        let (j, x) = closed_loop(&*model, &pb, steps, |x| {
            let s = c.control(x);
            assert_eq!(s.status, MpcStatus::Solved);
            s.u
        });
        println!(
            "EMPC ({generations} generation(s)) 2-link reach: actual cost {j:.3}, QP MPC {j_qp:.3}, ratio {:.3}; final q {:.3?} (QP {:.3?})",
            j / j_qp,
            &x[..nu],
            &x_qp[..nu]
        );
        results.push(j / j_qp);
    }
    // the dissertation's Fig. 5.12: EMPC's cost ratio against the QP is near 1 for few links
    assert!(results.iter().all(|&r| r < 1.5), "{results:?}");
}
