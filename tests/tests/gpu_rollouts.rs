//! The GPU rollout engine (`ocp_backends::sampling::GpuEngine`, shader from
//! `ocp_codegen::rollout`) against the CPU engine (`CpuEngine` over the generated Rust model):
//! the same costs for the same population, within f32 tolerance, on the pendulum and the planar
//! 7-link chain with gravity in the plane — every integrator, substeps, clamping of knots
//! outside the input bounds, the state-bound penalty, the affine (EMPC) mode, diverging
//! rollouts (+∞ on both), feedback rollouts, bad input (an error, the engine stays usable), and the multi-pass
//! model step (forced on both models) as well as the looped one, the Tape interpreter (forced on
//! both models), the orange arm (compiled as code), and llvmpipe's loop limit (an error,
//! not a wrong cost).
//!
//! On a machine without a GPU these run on Mesa's lavapipe (software Vulkan, installed by
//! `.ci/run`). Without any adapter they FAIL where `OCP_REQUIRE_GPU=1` (as `.ci/run` sets it) and
//! skip with a notice elsewhere; `OCP_SKIP_GPU=1` skips them explicitly.
//!
//! Tolerance: the GPU computes in f32, the CPU in f64. A cost is a sum of T = 40–90 stage terms,
//! each from states that carry the f32 rounding of every step before, amplified by the
//! dynamics' sensitivity (the 7-link chain's mass matrix is badly conditioned, its Cholesky in
//! f32 loses digits). Measured worst cases (`--nocapture`): pendulum 2.7e-6, 7-link chain
//! 1.8e-4 (RK4) / 9.7e-5 (semi-implicit Euler; interpreted 3.3e-4 / 1.4e-4, as x⁴ rounds
//! differently), affine 1.4e-6, orange arm 8.1e-6 (compiled shader). `TOLERANCE` = 1e-3 relative to
//! max(|J_cpu|, 1) still catches any modelling difference (a wrong clamp, a missing penalty
//! term, an integrator off by one stage change costs by percent).

use ocp_backends::control::NonlinearProblem;
use ocp_backends::discretize::Scheme;
use ocp_backends::lmpc::AffineDynamics;
use ocp_backends::parameterize::interpolation_matrix;
use ocp_backends::sampling::{
    BatchDynamics, CpuEngine, GpuEngine, GpuError, RolloutBatch, RolloutEngine, RolloutFeedback,
};
use ocp_backends::{KernelKind, Model};
use ocp_codegen::rollout::{emit_rollout_shader, RolloutOptions};
use ocp_dsl::cost::{cost_kernels, CostKernels};
use ocp_dsl::ir::Problem;
use ocp_dsl::kernels::{model_kernels, KernelOptions, ModelKernels};
use std::sync::Arc;
use std::time::Instant;

const TOLERANCE: f64 = 1e-3;

/// An open-loop batch of the model's own dynamics.
fn open_loop<'a>(
    problem: &'a NonlinearProblem,
    phi: &'a [f64],
    knots: usize,
    x0: &'a [f64],
    u_prev: &'a [f64],
    population: &'a [f64],
) -> RolloutBatch<'a> {
    RolloutBatch { problem, phi, knots, dynamics: BatchDynamics::Model, x0, u_prev, population, feedback: None }
}

fn skip_gpu() -> bool {
    std::env::var("OCP_SKIP_GPU").is_ok_and(|v| v == "1")
}

/// A small deterministic generator (xorshift), values in [0, 1).
struct Rng(u64);
impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The model, its kernels for the shader (only what `xdot` needs), the named problem's cost and
/// the problem itself, from a model file plus (optionally) extra problem text.
fn load(file: &str, consts: &[(&str, f64)], extra: &str, problem: &str) -> (ModelKernels, CostKernels, Problem) {
    let path = format!("{}/../models/{file}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap() + "\n" + extra;
    let consts: Vec<(String, f64)> = consts.iter().map(|(n, v)| (n.to_string(), *v)).collect();
    let checked = ocp_dsl::check_source_with(&text, &consts);
    let mut program = checked.program.unwrap_or_else(|| panic!("{file}: {:?}", checked.diagnostics));
    let index = program.problems.iter().position(|p| p.name == problem).unwrap_or_else(|| panic!("no {problem}"));
    let pb = program.problems[index].clone();
    let model = program.models[pb.model].clone();
    let mechanical = matches!(model.dynamics, ocp_dsl::ir::Dynamics::Mechanical(_));
    let only = if mechanical { KernelKind::DynamicsTerms } else { KernelKind::Xdot };
    let options = KernelOptions { jacobians: false, regressor: false, only: Some(vec![only]), ..Default::default() };
    let mk = model_kernels(&mut program.ctx, &model, &options).unwrap();
    let cost = cost_kernels(&mut program, index).unwrap();
    (mk, cost, pb)
}

/// The GPU engine for the model and cost, or `None` when `OCP_SKIP_GPU=1`.
fn gpu(label: &str, mk: &ModelKernels, cost: &CostKernels) -> Option<GpuEngine> {
    gpu_with(label, mk, cost, &RolloutOptions::default())
}

/// [`gpu`] with explicit emission options.
fn gpu_with(label: &str, mk: &ModelKernels, cost: &CostKernels, options: &RolloutOptions) -> Option<GpuEngine> {
    if skip_gpu() {
        eprintln!("{label}: OCP_SKIP_GPU=1, GPU rollouts not tested");
        return None;
    }
    let t = Instant::now();
    let s = emit_rollout_shader(mk, cost, options).unwrap();
    let emitted = t.elapsed();
    let shader = s;
    let bytes = shader.source.len();
    match GpuEngine::new(shader) {
        Ok(e) => {
            eprintln!(
                "{label}: {} — shader {bytes} bytes emitted in {emitted:.2?}, set up (validation + driver compile) in {:.2?}",
                e.describe(),
                e.setup_time()
            );
            Some(e)
        }
        Err(e @ GpuError::NoAdapter(_)) => {
            assert!(
                std::env::var("OCP_REQUIRE_GPU").as_deref() != Ok("1"),
                "{label}: {e}. OCP_REQUIRE_GPU=1: GPU tests fail without an adapter (.ci/run installs lavapipe)"
            );
            eprintln!("{label}: {e}; GPU rollouts not tested (OCP_REQUIRE_GPU=1 makes this a failure)");
            None
        }
        Err(e) => panic!("{label}: {e}"),
    }
}

/// A problem from the file's problem: horizon, step, bounds and the model's default parameters.
fn problem_of(cost: &CostKernels, pb: &Problem, mk: &ModelKernels, horizon: usize) -> NonlinearProblem {
    let mut p = NonlinearProblem::new(
        Arc::new(cost.clone()),
        horizon,
        pb.step,
        mk.info.param_defaults.clone(),
        mk.info.input_bounds.clone(),
    );
    for (b, &(lo, hi)) in p.input_bounds.iter_mut().zip(&pb.input_bounds) {
        *b = (b.0.max(lo), b.1.min(hi));
    }
    p
}

/// A random population of `n` individuals with `knots` knots: uniform within the input bounds
/// (or [-1, 1] where unbounded), about 15% of the values up to half a range outside them.
fn population(p: &NonlinearProblem, knots: usize, n: usize, rng: &mut Rng) -> Vec<f64> {
    let nu = p.nu();
    let mut v = Vec::with_capacity(n * knots * nu);
    for _ in 0..n * knots {
        for &(lo, hi) in &p.input_bounds {
            let (lo, hi) = if lo.is_finite() && hi.is_finite() { (lo, hi) } else { (-1.0, 1.0) };
            let w = hi - lo;
            let x = if rng.uniform() < 0.15 { lo - 0.5 * w + 2.0 * w * rng.uniform() } else { lo + w * rng.uniform() };
            v.push(x);
        }
    }
    v
}

/// Evaluates one batch on both engines; returns the worst relative difference and the number of
/// infinite costs (which must agree exactly).
fn compare<M: Model>(label: &str, cpu: &mut CpuEngine<M>, gpu: &mut GpuEngine, batch: &RolloutBatch<'_>) -> f64 {
    let n = batch.size();
    let (mut c, mut g) = (vec![0.0; n], vec![0.0; n]);
    let t = Instant::now();
    cpu.evaluate(batch, &mut c).unwrap();
    let tc = t.elapsed();
    let t = Instant::now();
    gpu.evaluate(batch, &mut g).unwrap_or_else(|e| panic!("{label}: {e}"));
    let tg = t.elapsed();
    let mut worst = 0.0f64;
    for (i, (&a, &b)) in c.iter().zip(&g).enumerate() {
        if a.is_infinite() || b.is_infinite() {
            assert_eq!(a, b, "{label}: individual {i}: cpu {a} gpu {b}");
            continue;
        }
        let rel = (a - b).abs() / a.abs().max(1.0);
        worst = worst.max(rel);
        assert!(rel < TOLERANCE, "{label}: individual {i}: cpu {a} gpu {b} (relative {rel:e})");
    }
    let spread = c.iter().cloned().fold(f64::INFINITY, f64::min)..c.iter().cloned().fold(0.0, f64::max);
    eprintln!(
        "{label}: N = {n}, worst relative difference {worst:.1e}, costs {spread:.3?}, cpu {tc:.2?}, gpu {tg:.2?}"
    );
    worst
}

/// Feedback around a made-up nominal trajectory (x0 plus noise) with gains of size `scale`:
/// `(states, gains)` for [`RolloutFeedback`].
fn feedback_of(x0: &[f64], nu: usize, horizon: usize, scale: f64, rng: &mut Rng) -> (Vec<f64>, Vec<f64>) {
    let nx = x0.len();
    let states = (0..horizon * nx).map(|i| x0[i % nx] + 0.2 * (rng.uniform() - 0.5)).collect();
    let gains = (0..horizon * nu * nx).map(|_| scale * (2.0 * rng.uniform() - 1.0)).collect();
    (states, gains)
}

fn phi_of(pb: &Problem, horizon: usize) -> (Vec<f64>, usize) {
    let phi = interpolation_matrix(pb.parameterization, horizon).unwrap();
    let knots = phi.len() / horizon;
    (phi, knots)
}

#[test]
fn pendulum_gpu_matches_cpu_for_every_integrator_with_clamping_and_penalty() {
    let (mk, cost, pb) = load("pendulum.ocp", &[], "", "swingup");
    let Some(mut looped) = gpu("pendulum", &mk, &cost) else { return };
    // the multi-pass model step (what large models get), forced on the small model
    let forced = RolloutOptions { passes_above_ops: 0, ..Default::default() };
    let Some(mut passes) = gpu_with("pendulum, multi-pass", &mk, &cost, &forced) else { return };
    // every Tape (model and costs) run by the shader's Tape interpreter, as large models get it
    let interpreted = RolloutOptions { interpret_above_ops: 0, ..Default::default() };
    let Some(mut interp) = gpu_with("pendulum, interpreted", &mk, &cost, &interpreted) else { return };
    for g in [&mut looped, &mut passes, &mut interp] {
        pendulum_checks(&mk, &cost, &pb, g);
    }
}

fn pendulum_checks(mk: &ModelKernels, cost: &CostKernels, pb: &Problem, g: &mut GpuEngine) {
    let (mk, cost, pb) = (mk, cost, pb);
    let mode = match (g.shader().model_passes, g.shader().registers > 0) {
        (true, true) => "interpreted multi-pass",
        (true, false) => "multi-pass",
        (false, true) => "interpreted",
        (false, false) => "looped",
    };
    let mut cpu = CpuEngine::new(Arc::new(ocp_models::pendulum::model()));
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    let t = pb.horizon;
    let (phi, knots) = phi_of(pb, t);
    let mut p = problem_of(cost, pb, mk, t);
    let pop = population(&p, knots, 256, &mut rng);
    let (x0, up) = ([0.3, -0.5], [0.5]);
    for (scheme, substeps) in [(Scheme::Rk4, 1), (Scheme::Euler, 1), (Scheme::SemiImplicitEuler, 3), (Scheme::Rk4, 2)] {
        p.scheme = scheme;
        p.substeps = substeps;
        let b = open_loop(&p, &phi, knots, &x0, &up, &pop);
        compare(&format!("pendulum {mode} {scheme:?} × {substeps}"), &mut cpu, g, &b);
    }
    // State bounds that most rollouts leave: the penalty dominates the cost.
    p.scheme = Scheme::Rk4;
    p.substeps = 1;
    p.state_bounds = vec![(-0.4, 0.6), (-1.0, 1.0)];
    p.state_penalty = 50.0;
    let b = open_loop(&p, &phi, knots, &x0, &up, &pop);
    compare(&format!("pendulum {mode}, state-bound penalty"), &mut cpu, g, &b);
    // Feedback rollouts u = clamp(ū + K (x − x̄)), then open loop again on the same engine.
    let (states, gains) = feedback_of(&x0, 1, t, 3.0, &mut rng);
    let fb = RolloutBatch { feedback: Some(RolloutFeedback { states: &states, gains: &gains }), ..b };
    compare(&format!("pendulum {mode}, feedback"), &mut cpu, g, &fb);
    compare(&format!("pendulum {mode}, open loop after feedback"), &mut cpu, g, &b);
    // A different horizon and population size with the same pipelines (buffers grow).
    let t2 = 90;
    let (phi2, k2) = phi_of(pb, t2);
    let mut p2 = problem_of(cost, pb, mk, t2);
    p2.references = vec![1.0];
    let pop2 = population(&p2, k2, 700, &mut rng);
    let b = open_loop(&p2, &phi2, k2, &x0, &up, &pop2);
    compare(&format!("pendulum {mode}, T = 90, N = 700, new reference"), &mut cpu, g, &b);
    // A diverging rollout costs +∞ on both: an absurd step makes the Euler rollout overflow.
    p2.scheme = Scheme::Euler;
    p2.dt = 1e6;
    let b = open_loop(&p2, &phi2, k2, &x0, &up, &pop2[..k2 * 4]);
    let mut c = vec![0.0; 4];
    g.evaluate(&b, &mut c).unwrap();
    assert!(c.iter().all(|v| *v == f64::INFINITY), "diverging rollouts cost +inf, got {c:?}");

    // Bad input is an error, not a panic, and leaves the engine usable.
    let short = RolloutBatch { population: &pop[..5], ..b };
    assert!(g.evaluate(&short, &mut [0.0; 1]).is_err());
    let mut wrong = vec![0.0; 3];
    assert!(g.evaluate(&b, &mut wrong).is_err());
    let p_bad = NonlinearProblem { substeps: 0, ..p.clone() };
    let bad = open_loop(&p_bad, &phi, knots, &x0, &up, &pop);
    assert!(g.evaluate(&bad, &mut vec![0.0; 256]).is_err());
    let ok = open_loop(&p, &phi, knots, &x0, &up, &pop);
    compare(&format!("pendulum {mode}, after errors"), &mut cpu, g, &ok);

    // A horizon whose loops run past llvmpipe's 65 535 iterations per invocation (at least five
    // per step: the horizon loop and the RK4 stages; T = 3000 still fits): on a software
    // adapter an error naming the limit (never a wrong cost), and the engine stays usable; on a
    // real GPU the same costs as the CPU.
    if !g.shader().model_passes {
        let t3 = 20_000;
        let (phi3, k3) = phi_of(pb, t3);
        let p3 = problem_of(cost, pb, mk, t3);
        let pop3 = population(&p3, k3, 8, &mut rng);
        let long = open_loop(&p3, &phi3, k3, &x0, &up, &pop3);
        if g.is_software() {
            let e = g.evaluate(&long, &mut [0.0; 8]).expect_err("the loop limit is reported");
            assert!(e.to_string().contains("65 535"), "{e}");
            compare(&format!("pendulum {mode}, after the loop limit"), &mut cpu, g, &ok);
        } else {
            compare(&format!("pendulum {mode}, T = {t3}"), &mut cpu, g, &long);
        }
    }
}

/// A free-form model whose right-hand side uses every Tape operation (each function, `powi`,
/// `pow`, Stumpff on both sides of 0, every comparison, `select`), and a cost.
const EVERY_OP: &str = "
model every_op {
  param k = 0.7
  state x, v
  input f in [-1, 1]
  der x = v + 0.1*tan(0.3*x) + 0.05*log(2 + x^2) - 0.1*atan2(v, 1 + x^2) + 0.02*exp(-x^2) + 0.05*sin(v)*cos(x)
  der v = f - k*x + 0.2*min(x, v) - 0.1*max(x, -v, 0.2) + 0.05*sign(x)*abs(v) + 0.1*stumpff(2, x^2 + v) + 0.1*stumpff(5, 3*v) + 0.01*(1 + x^2)^0.3 + 0.02*x^5 - 0.1*sqrt(1 + v^2) + 0.05/(2 + x) + (if x < v then 0.01 else -0.01) + (if x >= 0.1 then 0.02*v else 0) + (if x <= v then 0.01 else 0) + (if v > 0 then 0.01 else 0) + (if x == 0.25 then 1 else 0) + (if v != 0.5 then 0.01 else 0) + 1/(3 + v^2)
}
problem go for every_op {
  horizon 30
  step 0.05
  reference x_goal = 0.5
  minimize (x - x_goal)^2 + 0.1*v^2 + 0.01*f^2 + 0.01*(if x > x_goal then x - x_goal else 0)
  terminal 10*(x - x_goal)^2
  inputs knots(4, linear)
}
";

/// Every Tape operation on the GPU, as straight-line code and through the interpreter, against
/// the CPU engine over the interpreted model (f64).
#[test]
fn every_tape_operation_gives_the_cpu_costs_as_code_and_interpreted() {
    let mut program = ocp_dsl::check_source(EVERY_OP).program.expect("the model checks");
    let pb = program.problems[0].clone();
    let model = program.models[0].clone();
    let options =
        KernelOptions { jacobians: false, regressor: false, only: Some(vec![KernelKind::Xdot]), ..Default::default() };
    let mk = model_kernels(&mut program.ctx, &model, &options).unwrap();
    let cost = cost_kernels(&mut program, 0).unwrap();
    let kinds = mk.kernel(KernelKind::Xdot).unwrap().tape.stats().by_kind;
    let every = [
        "add", "sub", "mul", "div", "neg", "square", "recip", "sqrt", "powi", "powf", "sin", "cos", "tan", "exp",
        "log", "abs", "sign", "atan2", "min", "max", "stumpff", "select",
    ];
    assert!(every.iter().all(|k| kinds.contains_key(k)) && kinds["cmp"] == 6, "{kinds:?}");
    let cpu_model = ocp_backends::CompiledModel::new(ocp_backends::interpreter::TapeKernels::new(mk.clone()));
    let mut cpu = CpuEngine::new(Arc::new(cpu_model));
    let interpreted = RolloutOptions { interpret_above_ops: 0, ..Default::default() };
    let Some(mut code) = gpu("every op", &mk, &cost) else { return };
    let Some(mut interp) = gpu_with("every op, interpreted", &mk, &cost, &interpreted) else { return };
    let mut rng = Rng(0x51_7cc1_b727_220a);
    let (phi, knots) = phi_of(&pb, pb.horizon);
    let p = problem_of(&cost, &pb, &mk, pb.horizon);
    let pop = population(&p, knots, 128, &mut rng);
    for x0 in [[0.3, -0.5], [-0.2, 0.8], [0.25, 0.5]] {
        let b = open_loop(&p, &phi, knots, &x0, &[0.0], &pop);
        compare(&format!("every op from {x0:?}, code"), &mut cpu, &mut code, &b);
        compare(&format!("every op from {x0:?}, interpreted"), &mut cpu, &mut interp, &b);
    }
}

#[test]
fn the_engine_and_the_emitter_agree_on_the_loop_limit_marker() {
    assert_eq!(ocp_backends::sampling::LOOPS_CUT_BITS, ocp_codegen::rollout::LOOPS_CUT_BITS);
}

const PLANAR7_PROBLEM: &str = "
problem hold for nlink_planar_gplane {
  horizon 50
  step 0.01
  reference q_goal = [0.5, -0.3, 0.2, 0.1, -0.2, 0.3, 0.1]
  let e_q = q_goal - q
  minimize quad(e_q, 1) + quad(qd, 0.01) + quad(tau, 1e-3) + 0.01*|tau - prev(tau)|^2
  terminal quad(e_q, 10) + quad(qd, 0.1)
  subject to tau in [-4, 4]
  inputs knots(5, linear)
}
";

#[test]
fn planar7_gpu_matches_cpu_nonlinear_affine_and_penalty() {
    let (mk, cost, pb) = load("nlink_planar_gplane.ocp", &[("n", 7.0)], PLANAR7_PROBLEM, "hold");
    let Some(mut looped) = gpu("planar7", &mk, &cost) else { return };
    let forced = RolloutOptions { passes_above_ops: 0, ..Default::default() };
    let Some(mut passes) = gpu_with("planar7, multi-pass", &mk, &cost, &forced) else { return };
    // the orange arm's configuration: the model step run by the Tape interpreter, one dispatch
    // per evaluation
    let interpreted = RolloutOptions { interpret_above_ops: 0, passes_above_ops: 0, ..Default::default() };
    let Some(mut interp) = gpu_with("planar7, interpreted", &mk, &cost, &interpreted) else { return };
    for g in [&mut looped, &mut passes, &mut interp] {
        planar7_checks(&cost, &pb, &mk, g);
    }
}

fn planar7_checks(cost: &CostKernels, pb: &Problem, mk: &ModelKernels, g: &mut GpuEngine) {
    let mode = match (g.shader().model_passes, g.shader().registers > 0) {
        (true, true) => "interpreted multi-pass",
        (true, false) => "multi-pass",
        (false, true) => "interpreted",
        (false, false) => "looped",
    };
    let model = Arc::new(ocp_models::planar7::model());
    let mut cpu = CpuEngine::new(model.clone());
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let t = pb.horizon;
    let (phi, knots) = phi_of(pb, t);
    let mut p = problem_of(cost, pb, mk, t);
    let pop = population(&p, knots, 256, &mut rng);
    let x0: Vec<f64> = (0..14).map(|i| if i < 7 { 0.2 * (i as f64 - 3.0) / 3.0 } else { 0.1 }).collect();
    let up = vec![0.5; 7];
    let b = open_loop(&p, &phi, knots, &x0, &up, &pop);
    compare(&format!("planar7 {mode} RK4"), &mut cpu, g, &b);
    // joint PD feedback (u_a −= 5 (q_a − q̄_a) + (q̇_a − q̄̇_a)) plus a small random coupling: a
    // transposed or shifted gain would change the costs by far more than f32 rounding
    let (states, mut gains) = feedback_of(&x0, 7, t, 0.05, &mut rng);
    for k in 0..t {
        for a in 0..7 {
            gains[(k * 7 + a) * 14 + a] -= 5.0;
            gains[(k * 7 + a) * 14 + 7 + a] -= 1.0;
        }
    }
    let fb = RolloutBatch { feedback: Some(RolloutFeedback { states: &states, gains: &gains }), ..b };
    // Feedback feeds the f32 rounding of the states back into the inputs: measured median 3.9e-5,
    // 90th percentile 1.6e-4, worst 8.9e-3 (without gains 2.7e-6, 1.3e-5, 1.8e-4). Gains or
    // nominal states shifted by one step move the median (on the CPU) to 2.3e-2 / 2.9e-2.
    let (mut c1, mut g1) = (vec![0.0; 256], vec![0.0; 256]);
    cpu.evaluate(&fb, &mut c1).unwrap();
    g.evaluate(&fb, &mut g1).unwrap();
    let mut rel: Vec<f64> = c1.iter().zip(&g1).map(|(a, b)| (a - b).abs() / a.abs().max(1.0)).collect();
    rel.sort_by(f64::total_cmp);
    eprintln!("planar7 {mode} RK4, feedback: median {:.1e}, 90 % {:.1e}, worst {:.1e}", rel[128], rel[230], rel[255]);
    assert!(rel[128] < 2e-4 && rel[230] < 1e-3 && rel[255] < 3e-2, "planar7 {mode}, feedback: {rel:?}");
    p.scheme = Scheme::SemiImplicitEuler;
    p.substeps = 2;
    let b = open_loop(&p, &phi, knots, &x0, &up, &pop);
    compare(&format!("planar7 {mode} semi-implicit Euler × 2"), &mut cpu, g, &b);

    // Joint limits |q_i| ≤ 0.3: the penalty term.
    p.scheme = Scheme::Rk4;
    p.substeps = 1;
    for i in 0..7 {
        p.state_bounds[i] = (-0.3, 0.3);
    }
    p.state_penalty = 100.0;
    let b = open_loop(&p, &phi, knots, &x0, &up, &pop);
    compare(&format!("planar7 {mode} RK4, joint-limit penalty"), &mut cpu, g, &b);

    // Affine dynamics (EMPC): the Euler discretization of the linearization at x0.
    let (nx, nu) = (14, 7);
    let info_p = model.info().param_defaults.clone();
    let (mut a, mut bm) = (vec![0.0; nx * nx], vec![0.0; nx * nu]);
    let mut ws = model.workspace();
    let mut f = vec![0.0; nx];
    model.jacobians(&x0, &up, &info_p, &mut f, &mut a, &mut bm, &mut ws).unwrap();
    let dt = p.dt;
    let mut ad =
        AffineDynamics { nx, nu, a: vec![0.0; nx * nx], b: bm.iter().map(|v| dt * v).collect(), w: vec![0.0; nx] };
    for r in 0..nx {
        for c in 0..nx {
            ad.a[r * nx + c] = f64::from(u8::from(r == c)) + dt * a[r * nx + c];
        }
        // w = dt (f(x0, u0) − A x0 − B u0)
        let ax: f64 = (0..nx).map(|c| a[r * nx + c] * x0[c]).sum();
        let bu: f64 = (0..nu).map(|c| bm[r * nu + c] * up[c]).sum();
        ad.w[r] = dt * (f[r] - ax - bu);
    }
    let b = RolloutBatch { dynamics: BatchDynamics::Affine(&ad), ..open_loop(&p, &phi, knots, &x0, &up, &pop) };
    compare(&format!("planar7 {mode} affine, joint-limit penalty"), &mut cpu, g, &b);
    p.state_bounds = vec![(f64::NEG_INFINITY, f64::INFINITY); nx];
    let b = RolloutBatch { dynamics: BatchDynamics::Affine(&ad), ..open_loop(&p, &phi, knots, &x0, &up, &pop) };
    compare(&format!("planar7 {mode} affine"), &mut cpu, g, &b);
    // and back to the model's step: the data buffer keeps its A, B, w, the pipeline switches.
    let b = open_loop(&p, &phi, knots, &x0, &up, &pop);
    compare(&format!("planar7 {mode} RK4 after affine"), &mut cpu, g, &b);
}

const ORANGE_PROBLEM: &str = "
problem reach for orange_arm {
  horizon 20
  step 0.02
  reference q_goal = [0.2, -0.1, 0.15, 0.1, -0.2, 0.05]
  let e_q = q_goal - q
  minimize quad(e_q, 10) + quad(qd, 0.1) + 1e-12*|p_ref - prev(p_ref)|^2
  terminal quad(e_q, 100) + quad(qd, 1)
  subject to p_ref in [0, 400e3]
  inputs knots(3, linear)
}
";

/// The orange arm (3 continuum joints, 24 states, 12 pressure inputs): its right-hand side of
/// 8 943 instructions (the recursive closed forms; 89 831 by the energy method, which only the
/// shader's Tape interpreter could run) compiled as straight-line WGSL, the whole rollout in one
/// dispatch (under `passes_above_ops`, 10 000), against the CPU engine on lavapipe: set up
/// (validation and llvmpipe's compile) in about 2 s, worst relative difference 3.3e-6 over 16
/// individuals at T = 20 (`--nocapture`).
#[test]
fn orange_arm_gpu_matches_cpu() {
    let t0 = Instant::now();
    let (mk, cost, pb) = load("orange_arm.ocp", &[], ORANGE_PROBLEM, "reach");
    eprintln!("orange arm: kernels derived in {:.2?}", t0.elapsed());
    // Workgroups of 8 (one SIMD row of llvmpipe): the 16 individuals then run on two threads.
    let options = RolloutOptions { workgroup_size: 8, ..Default::default() };
    let Some(mut g) = gpu_with("orange arm", &mk, &cost, &options) else { return };
    assert!(g.shader().registers == 0, "the model step is compiled as code, not interpreted");
    assert!(!g.shader().model_passes, "under passes_above_ops: the horizon loop runs in the shader");
    let mut cpu = CpuEngine::new(Arc::new(ocp_models::orange_arm::model()));
    let mut rng = Rng(0xdead_beef_cafe_f00d);
    let t = pb.horizon;
    let (phi, knots) = phi_of(&pb, t);
    let mut p = problem_of(&cost, &pb, &mk, t);
    let pop = population(&p, knots, 16, &mut rng);
    let mut x0 = vec![0.0; 24];
    for (i, v) in x0.iter_mut().enumerate() {
        *v = match i {
            0..6 => 0.05 * (i as f64 - 2.5),
            6..12 => 0.1,
            _ => 2e5,
        };
    }
    let up = vec![2e5; 12];
    let b = open_loop(&p, &phi, knots, &x0, &up, &pop);
    compare("orange arm RK4", &mut cpu, &mut g, &b);
    p.state_bounds[0] = (-0.1, 0.1);
    p.state_bounds[3] = (-0.1, 0.1);
    p.state_penalty = 1e3;
    let b = open_loop(&p, &phi, knots, &x0, &up, &pop);
    compare("orange arm RK4, penalty", &mut cpu, &mut g, &b);
}
