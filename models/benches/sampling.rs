//! Control-step times of the nonlinear controllers with generated Rust models on the CPU engine
//! (all cores): NEMPC, MPPI and DDP on the 3-link swing-up (500 samples, T = 25, the set-up of
//! section 6.3.2 / Table 6.1), EMPC and NEMPC on the 7-DoF impedance arm at T = 150 (App. A), and
//! the EMPC rollout arithmetic (affine population steps as matrix products) on the 7-link chain at
//! T = 100, population 512, for the rollouts-per-second and GFLOP/s figures.
//!
//! Run: `cargo bench -p ocp-models --bench sampling`.

use criterion::{criterion_group, criterion_main, Criterion};
use ocp_backends::control::{Controller, NonlinearProblem};
use ocp_backends::ddp::{DdpMpc, DdpSettings};
use ocp_backends::lmpc::linearize::{linearize, Discretization};
use ocp_backends::parameterize::{interpolation_matrix, InputParameterization};
use ocp_backends::sampling::rng::Stream;
use ocp_backends::sampling::{
    BatchDynamics, CpuEngine, Evolution, EvolutionDynamics, EvolutionSettings, Mppi, MppiSettings, RolloutBatch,
    RolloutEngine,
};
use ocp_backends::Model;
use std::hint::black_box;
use std::sync::Arc;

fn problem_of(src: &str, name: &str, params: Vec<f64>) -> (NonlinearProblem, ocp_dsl::quadratic::QuadraticCostKernels) {
    let mut program = ocp_dsl::check_source(src).program.expect("valid");
    let pi = program.problems.iter().position(|p| p.name == name).expect("problem");
    let cost = Arc::new(ocp_dsl::cost::cost_kernels(&mut program, pi).expect("cost"));
    let quad = ocp_dsl::quadratic::quadratic_cost(&mut program, pi).ok();
    let pb = &program.problems[pi];
    let mut p = NonlinearProblem::new(cost, pb.horizon, pb.step, params, pb.input_bounds.clone());
    p.state_bounds = pb.state_bounds.clone();
    (p, quad.unwrap_or_else(|| panic!("no quadratic form")))
}

fn swingup(c: &mut Criterion) {
    let model = Arc::new(ocp_models::swingup3::model());
    let src = include_str!("../swingup3.ocp");
    let mut program = ocp_dsl::check_source(src).program.expect("valid");
    let cost = Arc::new(ocp_dsl::cost::cost_kernels(&mut program, 0).expect("cost"));
    let interpreted = NonlinearProblem::new(cost, 25, 0.02, vec![], vec![(-10.0, 10.0); 3]);
    // the problem's cost compiled with the model (`cost_swingup`), as a compiled controller runs it
    let pb = NonlinearProblem {
        compiled_cost: Some(Arc::new(ocp_models::swingup3::cost_swingup::Cost)),
        ..interpreted.clone()
    };
    // a state mid-swing, after the controllers have been warm-started on it
    let x = [1.2, -0.8, 0.5, 3.0, -2.0, 1.0];
    let mut g = c.benchmark_group("swingup3_step");
    g.sample_size(30);
    // the CPU engine's SIMD-lane path (four individuals per call, the default) with the compiled
    // cost and, for the ratio, every individual alone with the interpreted cost Tapes
    for (name, lanes, problem) in
        [("nempc_500x25", true, &pb), ("nempc_500x25_one_by_one_interpreted_cost", false, &interpreted)]
    {
        let settings = EvolutionSettings { population: 500, parents: 20, ..EvolutionSettings::default() };
        let engine = Box::new(CpuEngine::new(model.clone()).with_lanes(lanes));
        let mut nempc = Evolution::new(model.clone(), problem.clone(), settings, engine).unwrap();
        for _ in 0..3 {
            nempc.control(&x);
        }
        g.bench_function(name, |b| b.iter(|| black_box(nempc.control(black_box(&x)))));
    }
    // the set-up that balances the arm: one knot per step, feedback rollouts around the best
    // parent (one iLQR backward pass per step) and four iLQR-step individuals; with 500 and with
    // 50 individuals (which also balances it, see the example `swingup_closed_loop`)
    for (population, parents) in [(500, 20), (50, 5)] {
        let settings = EvolutionSettings {
            population,
            parents,
            parameterization: InputParameterization::LinearKnots(25),
            feedback: true,
            ilqr_steps: 4,
            ..EvolutionSettings::default()
        };
        let engine = Box::new(CpuEngine::new(model.clone()));
        let mut nempc = Evolution::new(model.clone(), pb.clone(), settings, engine).unwrap();
        for _ in 0..3 {
            nempc.control(&x);
        }
        let name = format!("nempc_feedback_{population}x25");
        g.bench_function(name.as_str(), |b| b.iter(|| black_box(nempc.control(black_box(&x)))));
    }
    {
        let settings = MppiSettings { samples: 500, ..MppiSettings::default() };
        let mut mppi = Mppi::new(model.clone(), pb.clone(), settings, Box::new(CpuEngine::new(model.clone()))).unwrap();
        for _ in 0..3 {
            mppi.control(&x);
        }
        g.bench_function("mppi_500x25", |b| b.iter(|| black_box(mppi.control(black_box(&x)))));
    }
    {
        let mut ddp = DdpMpc::new(model.clone(), pb.clone(), DdpSettings::default()).unwrap();
        for _ in 0..3 {
            ddp.control(&x);
        }
        g.bench_function("ddp_warm_t25", |b| b.iter(|| black_box(ddp.control(black_box(&x)))));
    }
    g.finish();
}

fn impedance_arm(c: &mut Criterion) {
    let model = Arc::new(ocp_models::arm7_impedance::model());
    let params = model.info().param_defaults.clone();
    let src = include_str!("../arm7_impedance.ocp");
    let mut program = ocp_dsl::check_source(src).program.expect("valid");
    let pi = program.problems.iter().position(|p| p.name == "step_response").expect("problem");
    let cost = Arc::new(ocp_dsl::cost::cost_kernels(&mut program, pi).expect("cost"));
    let pbi = &program.problems[pi];
    let mut pb = NonlinearProblem::new(cost, pbi.horizon, pbi.step, params, pbi.input_bounds.clone());
    pb.compiled_cost = Some(Arc::new(ocp_models::arm7_impedance::cost_step_response::Cost));
    let x = [0.1, 0.2, 0.0, -0.5, 0.1, 1.0, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let mut g = c.benchmark_group("arm7_impedance_step_t150");
    g.sample_size(20);
    for (name, dynamics) in [
        ("empc_512", EvolutionDynamics::Linearized(Discretization::ZeroOrderHold)),
        ("nempc_512", EvolutionDynamics::Nonlinear),
    ] {
        let settings = EvolutionSettings {
            population: 512,
            parents: 16,
            parameterization: InputParameterization::CubicKnots(4),
            dynamics,
            ..EvolutionSettings::default()
        };
        let mut ctl =
            Evolution::new(model.clone(), pb.clone(), settings, Box::new(CpuEngine::new(model.clone()))).unwrap();
        for _ in 0..2 {
            ctl.control(&x);
        }
        g.bench_function(name, |b| b.iter(|| black_box(ctl.control(black_box(&x)))));
    }
    g.finish();
}

fn affine_rollouts(c: &mut Criterion) {
    let model = Arc::new(ocp_models::nlink_planar::model());
    let params = model.info().param_defaults.clone();
    let (mut pb, quad) = problem_of(include_str!("../nlink_planar.ocp"), "reach", params);
    pb.horizon = 100;
    let (nx, nu, t, p, n) = (pb.nx(), pb.nu(), 100, 3, 512);
    let x0: Vec<f64> = (0..nx).map(|i| 0.1 * (i as f64).cos()).collect();
    let u_prev = vec![0.1; nu];
    let mut ws = model.workspace();
    let lin = linearize(&*model, &x0, &u_prev, &pb.params, pb.dt, Discretization::ZeroOrderHold, &mut ws).unwrap();
    let phi = interpolation_matrix(InputParameterization::LinearKnots(p), t).unwrap();
    let rs = Stream::new(1, 0, 0);
    let pop: Vec<f64> = (0..n * p * nu).map(|i| 4.0 * rs.uniform(i as u64) - 2.0).collect();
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
    let mut costs = vec![0.0; n];
    let mut engine = CpuEngine::new(model.clone()).with_quadratic_cost(Some(quad));
    let mut g = c.benchmark_group("empc_affine_rollouts");
    g.sample_size(30);
    // the rollout arithmetic per individual and step: A x (2 nx²) and B u (2 nx nu) only (the
    // cost's diagonal quadratic form adds about 4 (nx + 2 nu) more, the inputs about 4 nu); the
    // timed batch is everything `evaluate` does, cost included. Criterion's throughput is in
    // these flops ("elem/s" = FLOP/s).
    let flops = (n * t * (2 * nx * nx + 2 * nx * nu)) as f64;
    eprintln!("empc_affine_rollouts/nlink7_t100_512: {:.1} MFLOP of A x + B u per batch", flops * 1e-6);
    g.throughput(criterion::Throughput::Elements(flops as u64));
    g.bench_function("nlink7_t100_512", |b| b.iter(|| engine.evaluate(black_box(&batch), &mut costs).unwrap()));
    g.finish();
    // the GFLOP/s figure: the median of 21 runs of 20 batches
    let mut per_batch: Vec<f64> = (0..21)
        .map(|_| {
            let start = std::time::Instant::now();
            for _ in 0..20 {
                engine.evaluate(black_box(&batch), &mut costs).unwrap();
            }
            start.elapsed().as_secs_f64() / 20.0
        })
        .collect();
    per_batch.sort_by(f64::total_cmp);
    let median = per_batch[per_batch.len() / 2];
    eprintln!(
        "empc_affine_rollouts/nlink7_t100_512: median {:.3} ms per batch = {:.1} GFLOP/s (A x + B u)",
        median * 1e3,
        flops / median * 1e-9
    );
}

criterion_group!(benches, swingup, impedance_arm, affine_rollouts);
criterion_main!(benches);
