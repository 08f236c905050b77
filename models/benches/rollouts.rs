//! Rollouts per second: the CPU engine (`CpuEngine` over the generated Rust model, all cores)
//! and the GPU engine (`GpuEngine`, the WGSL rollout shader of `ocp_codegen::rollout`) on the
//! planar 7-link chain with gravity in the plane (T = 100, N = 512) and the orange arm (T = 40,
//! N = 64), RK4, knots(5, linear) resp. knots(3, linear)
//! (`cargo bench -p ocp-models --bench rollouts`). Rollouts per second = N / median time per
//! batch (criterion reports the time per batch and, through `Throughput::Elements`, elements/s).
//!
//! Without a GPU adapter the GPU half is skipped with a notice (benches measure, they do not
//! test). On lavapipe (Mesa's software Vulkan) the GPU numbers measure the CPU through the
//! driver, for correctness work only; the shader compile time is printed once per model. The
//! orange arm's GPU half runs only with `OCP_BENCH_ORANGE_GPU=1`: its right-hand side is run
//! by the shader's Tape interpreter, which on lavapipe takes seconds a batch. On lavapipe
//! workgroups of 8 are used (llvmpipe runs one workgroup per thread).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use ocp_backends::control::NonlinearProblem;
use ocp_backends::parameterize::interpolation_matrix;
use ocp_backends::sampling::{BatchDynamics, CpuEngine, GpuEngine, RolloutBatch, RolloutEngine};
use ocp_backends::{KernelKind, Model};
use ocp_codegen::rollout::{emit_rollout_shader, RolloutOptions};
use ocp_dsl::kernels::{model_kernels, KernelOptions};
use std::sync::Arc;
use std::time::Instant;

const PLANAR7_PROBLEM: &str = "
problem bench for nlink_planar_gplane {
  horizon 100
  step 0.01
  reference q_goal = [0.5, -0.3, 0.2, 0.1, -0.2, 0.3, 0.1]
  let e_q = q_goal - q
  minimize quad(e_q, 1) + quad(qd, 0.01) + quad(tau, 1e-3)
  terminal quad(e_q, 10) + quad(qd, 0.1)
  subject to tau in [-4, 4]
  inputs knots(5, linear)
}
";

const ORANGE_PROBLEM: &str = "
problem bench for orange_arm {
  horizon 40
  step 0.02
  reference q_goal = [0.2, -0.1, 0.15, 0.1, -0.2, 0.05]
  let e_q = q_goal - q
  minimize quad(e_q, 10) + quad(qd, 0.1) + 1e-12*|p_ref - prev(p_ref)|^2
  terminal quad(e_q, 100) + quad(qd, 1)
  subject to p_ref in [0, 400e3]
  inputs knots(3, linear)
}
";

/// A case: the problem, Φ and a population, plus the GPU engine when an adapter exists.
struct Case {
    problem: NonlinearProblem,
    phi: Vec<f64>,
    knots: usize,
    x0: Vec<f64>,
    u_prev: Vec<f64>,
    population: Vec<f64>,
    gpu: Option<GpuEngine>,
}

#[allow(clippy::too_many_arguments)]
fn case(
    label: &str,
    file: &str,
    consts: &[(&str, f64)],
    extra: &str,
    n: usize,
    x0: Vec<f64>,
    u_prev: Vec<f64>,
    with_gpu: bool,
) -> Case {
    let text = std::fs::read_to_string(format!("{}/{file}", env!("CARGO_MANIFEST_DIR"))).unwrap() + extra;
    let consts: Vec<(String, f64)> = consts.iter().map(|(n, v)| (n.to_string(), *v)).collect();
    let mut program = ocp_dsl::check_source_with(&text, &consts).program.unwrap();
    let index = program.problems.iter().position(|p| p.name == "bench").unwrap();
    let pb = program.problems[index].clone();
    let model = program.models[pb.model].clone();
    let options = KernelOptions {
        jacobians: false,
        regressor: false,
        only: Some(vec![KernelKind::DynamicsTerms]),
        ..Default::default()
    };
    let mk = model_kernels(&mut program.ctx, &model, &options).unwrap();
    let cost = ocp_dsl::cost::cost_kernels(&mut program, index).unwrap();
    let problem = NonlinearProblem::new(
        Arc::new(cost.clone()),
        pb.horizon,
        pb.step,
        mk.param_defaults.clone(),
        pb.input_bounds.clone(),
    );
    let phi = interpolation_matrix(pb.parameterization, pb.horizon).unwrap();
    let knots = phi.len() / pb.horizon;
    // deterministic pseudo-random knots within the bounds
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    let mut population = Vec::with_capacity(n * knots * problem.nu());
    for _ in 0..n * knots {
        for &(lo, hi) in &problem.input_bounds {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            population.push(lo + (hi - lo) * ((s >> 11) as f64 / (1u64 << 53) as f64));
        }
    }
    let t = Instant::now();
    if !with_gpu {
        eprintln!("{label}: GPU rollouts not benchmarked (set OCP_BENCH_ORANGE_GPU=1)");
        return Case { problem, phi, knots, x0, u_prev, population, gpu: None };
    }
    // On a software adapter: workgroups of 8 (one llvmpipe SIMD row) spread a small population
    // over the cores (llvmpipe runs one workgroup per thread), and one dispatch per evaluation of
    // the model keeps each invocation under llvmpipe's 65 535 loop iterations.
    let software = GpuEngine::probe(&Default::default()).is_ok_and(|a| a.software);
    let options = if software {
        RolloutOptions { workgroup_size: 8, passes_above_ops: 0, ..Default::default() }
    } else {
        RolloutOptions::default()
    };
    let src = emit_rollout_shader(&mk, &cost, &options).unwrap();
    let gpu = match GpuEngine::new(src) {
        Ok(g) => {
            eprintln!("{label}: {} set up in {:.2?} (shader validation and driver compile)", g.describe(), t.elapsed());
            Some(g)
        }
        Err(e) => {
            eprintln!("{label}: no GPU rollouts: {e}");
            None
        }
    };
    Case { problem, phi, knots, x0, u_prev, population, gpu }
}

fn run<M: Model>(c: &mut Criterion, label: &str, model: M, mut case: Case, n: usize) {
    let mut cpu = CpuEngine::new(Arc::new(model));
    let mut group = c.benchmark_group(label);
    group.throughput(Throughput::Elements(n as u64));
    group.sample_size(10);
    let mut costs = vec![0.0; n];
    let batch = RolloutBatch {
        problem: &case.problem,
        phi: &case.phi,
        knots: case.knots,
        dynamics: BatchDynamics::Model,
        x0: &case.x0,
        u_prev: &case.u_prev,
        population: &case.population,
        feedback: None,
    };
    group.bench_function(cpu.describe(), |b| b.iter(|| cpu.evaluate(&batch, &mut costs).unwrap()));
    if let Some(g) = case.gpu.as_mut() {
        match g.evaluate(&batch, &mut costs) {
            Ok(()) => {
                let name = g.describe();
                group.bench_function(name, |b| b.iter(|| g.evaluate(&batch, &mut costs).unwrap()));
            }
            Err(e) => eprintln!("{label}: GPU rollouts not benchmarked: {e}"),
        }
    }
    group.finish();
}

fn rollouts(c: &mut Criterion) {
    let n = 512;
    let x0: Vec<f64> = (0..14).map(|i| if i < 7 { 0.1 * i as f64 } else { 0.0 }).collect();
    let planar =
        case("planar7 T=100", "nlink_planar_gplane.ocp", &[("n", 7.0)], PLANAR7_PROBLEM, n, x0, vec![0.0; 7], true);
    run(c, "rollouts planar7 T=100 N=512", ocp_models::planar7::model(), planar, n);

    let n = 64;
    let orange_gpu = std::env::var("OCP_BENCH_ORANGE_GPU").is_ok_and(|v| v == "1");
    let mut x0 = vec![0.0; 24];
    for v in &mut x0[12..] {
        *v = 2e5;
    }
    let orange = case("orange arm T=40", "orange_arm.ocp", &[], ORANGE_PROBLEM, n, x0, vec![2e5; 12], orange_gpu);
    run(c, "rollouts orange_arm T=40 N=64", ocp_models::orange_arm::model(), orange, n);
}

criterion_group!(benches, rollouts);
criterion_main!(benches);
