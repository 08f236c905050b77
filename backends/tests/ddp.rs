//! The iLQR/DDP MPC baseline (`ocp_backends::ddp`): exact discrete Jacobians against central
//! differences of `NonlinearProblem::step`, one iteration on a linear-quadratic problem against a
//! finite-horizon Riccati recursion written here, the KKT conditions of the box-constrained
//! problem at the BoxQp solution (gradients by finite differences of `NonlinearProblem::rollout`),
//! the box QP against enumeration of active sets, the 3-link swing-up of section 6.3.2 in closed
//! loop (actual cost next to the independent anchor 467.6 of shared/refs/ANCHORS.md), and bad
//! input (NaN or wrong-length state, a failing model).

#![allow(clippy::needless_range_loop)]

use ocp_backends::control::{Controller, CostEvaluator, MpcStatus, NonlinearProblem};
use ocp_backends::ddp::{discrete_jacobians, DdpConstraint, DdpMpc, DdpSettings, StepJacobianScratch};
use ocp_backends::discretize::{Integrator, Scheme};
use ocp_backends::qp::{BoxQp, ProjectedNewton};
use ocp_backends::{interpret, Model, ModelError, ModelInfo};
use ocp_dsl::kernels::KernelOptions;
use std::f64::consts::PI;
use std::sync::Arc;
use std::time::Instant;

/// The model and the named problem of an `.ocp` source, through the Tape interpreter.
fn load(src: &str, problem: &str) -> (impl Model + Clone, NonlinearProblem) {
    let checked = ocp_dsl::check_source(src);
    let mut program = checked.program.unwrap_or_else(|| panic!("invalid source: {:?}", checked.diagnostics));
    let index = program.problems.iter().position(|p| p.name == problem).expect("problem");
    let ir = program.problems[index].clone();
    let m = program.models[ir.model].clone();
    let model = interpret(&mut program, &m, &KernelOptions::default()).expect("kernels");
    let cost = Arc::new(ocp_dsl::cost::cost_kernels(&mut program, index).expect("cost"));
    let params = model.info().param_defaults.clone();
    let mut pb = NonlinearProblem::new(cost, ir.horizon, ir.step, params, ir.input_bounds.clone());
    pb.state_bounds = ir.state_bounds.clone();
    (model, pb)
}

fn swingup() -> (impl Model + Clone, NonlinearProblem) {
    load(include_str!("../../models/swingup3.ocp"), "swingup")
}

fn pendulum() -> (impl Model + Clone, NonlinearProblem) {
    load(include_str!("../../models/pendulum.ocp"), "swingup")
}

fn step<M: Model>(pb: &NonlinearProblem, model: &M, x: &[f64], u: &[f64]) -> Vec<f64> {
    let mut int = Integrator::new(pb.scheme, x.len());
    let mut ws = model.workspace();
    let mut xn = vec![0.0; x.len()];
    pb.step(model, &mut int, x, u, &mut xn, &mut ws).expect("step");
    xn
}

/// Largest |a − b| over max(1, max |b|).
fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) / scale
}

fn check_jacobians<M: Model>(name: &str, model: &M, pb: &NonlinearProblem, x: &[f64], u: &[f64]) {
    let (nx, nu) = (pb.nx(), pb.nu());
    let mut fx = vec![0.0; nx * nx];
    let mut fu = vec![0.0; nx * nu];
    let mut xn = vec![0.0; nx];
    let mut scratch = StepJacobianScratch::new(nx, nu);
    let mut ws = model.workspace();
    discrete_jacobians(pb, model, x, u, &mut xn, &mut fx, &mut fu, &mut scratch, &mut ws).expect("jacobians");
    let reference = step(pb, model, x, u);
    assert!(rel_err(&xn, &reference) < 1e-13, "{name}: x⁺ {xn:?} vs {reference:?}");
    // Central differences of the step, column by column.
    let mut fx_fd = vec![0.0; nx * nx];
    let mut fu_fd = vec![0.0; nx * nu];
    for j in 0..nx + nu {
        let mut zp: Vec<f64> = x.iter().chain(u).copied().collect();
        let mut zm = zp.clone();
        let h = 1e-6 * zp[j].abs().max(1.0);
        zp[j] += h;
        zm[j] -= h;
        let p = step(pb, model, &zp[..nx], &zp[nx..]);
        let m = step(pb, model, &zm[..nx], &zm[nx..]);
        for i in 0..nx {
            let d = (p[i] - m[i]) / (2.0 * h);
            if j < nx {
                fx_fd[i * nx + j] = d;
            } else {
                fu_fd[i * nu + j - nx] = d;
            }
        }
    }
    let (ex, eu) = (rel_err(&fx, &fx_fd), rel_err(&fu, &fu_fd));
    println!("{name}: ∂x⁺/∂x error {ex:.1e}, ∂x⁺/∂u error {eu:.1e}");
    assert!(ex < 1e-6 && eu < 1e-6, "{name}: fx {fx:?}\nvs {fx_fd:?}\nfu {fu:?}\nvs {fu_fd:?}");
}

#[test]
fn discrete_jacobians_match_central_differences_of_the_step() {
    let (arm, arm_pb) = swingup();
    let (pend, pend_pb) = pendulum();
    let arm_x = [0.4, -1.1, 2.3, 1.5, -2.0, 0.7];
    let arm_u = [3.0, -2.5, 1.2];
    let pend_x = [2.1, -1.3];
    let pend_u = [0.8];
    for (scheme, substeps) in
        [(Scheme::Rk4, 1), (Scheme::Rk4, 3), (Scheme::Euler, 1), (Scheme::Euler, 2), (Scheme::SemiImplicitEuler, 2)]
    {
        let mut pb = arm_pb.clone();
        pb.scheme = scheme;
        pb.substeps = substeps;
        check_jacobians(&format!("swingup3 {scheme:?}×{substeps}"), &arm, &pb, &arm_x, &arm_u);
        let mut pb = pend_pb.clone();
        pb.scheme = scheme;
        pb.substeps = substeps;
        check_jacobians(&format!("pendulum {scheme:?}×{substeps}"), &pend, &pb, &pend_x, &pend_u);
    }
}

const LINEAR: &str = r#"
model lin {
  state x[3]
  input u[2]
  der x[0] = x[1]
  der x[1] = -2*x[0] - 0.3*x[1] + u[0]
  der x[2] = 0.5*x[0] - x[2] + u[1] + 0.2*u[0]
}

problem lq for lin {
  horizon 20
  step 0.1
  reference r = [1, 0, -0.5]
  let e = x - r
  minimize quad(e, [2, 0.5, 1]) + quad(u, [0.1, 0.2])
  terminal quad(e, [10, 1, 5])
}

problem boxed for lin {
  horizon 15
  step 0.1
  reference r = [1.5, 0, -1]
  let e = x - r
  minimize quad(e, [2, 0.5, 1]) + quad(u, [0.01, 0.02])
  terminal quad(e, [10, 1, 5])
  subject to u[0] in [-2, 3], u[1] in [-1.5, 1]
}
"#;

// Small dense helpers for the Riccati recursion.
fn mat_mul(a: &[f64], b: &[f64], n: usize, m: usize, p: usize) -> Vec<f64> {
    let mut c = vec![0.0; n * p];
    for i in 0..n {
        for k in 0..m {
            for j in 0..p {
                c[i * p + j] += a[i * m + k] * b[k * p + j];
            }
        }
    }
    c
}

fn transpose(a: &[f64], n: usize, m: usize) -> Vec<f64> {
    let mut t = vec![0.0; n * m];
    for i in 0..n {
        for j in 0..m {
            t[j * n + i] = a[i * m + j];
        }
    }
    t
}

/// Solves `h X = b` (`h` n×n, `b` n×m) by Gaussian elimination with partial pivoting.
fn solve(h: &[f64], b: &[f64], n: usize, m: usize) -> Vec<f64> {
    let mut a = h.to_vec();
    let mut x = b.to_vec();
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| a[i * n + c].abs().total_cmp(&a[j * n + c].abs())).unwrap();
        for j in 0..n {
            a.swap(c * n + j, p * n + j);
        }
        for j in 0..m {
            x.swap(c * m + j, p * m + j);
        }
        for r in c + 1..n {
            let f = a[r * n + c] / a[c * n + c];
            for j in 0..n {
                a[r * n + j] -= f * a[c * n + j];
            }
            for j in 0..m {
                x[r * m + j] -= f * x[c * m + j];
            }
        }
    }
    for c in (0..n).rev() {
        for j in 0..m {
            let mut s = x[c * m + j];
            for k in c + 1..n {
                s -= a[c * n + k] * x[k * m + j];
            }
            x[c * m + j] = s / a[c * n + c];
        }
    }
    x
}

fn diag(w: &[f64]) -> Vec<f64> {
    let n = w.len();
    let mut m = vec![0.0; n * n];
    for i in 0..n {
        m[i * n + i] = w[i];
    }
    m
}

fn settings(constraint: DdpConstraint, iterations: usize) -> DdpSettings {
    DdpSettings { iterations, cold_iterations: iterations, constraint, ..DdpSettings::default() }
}

#[test]
fn one_iteration_on_a_linear_quadratic_problem_is_the_riccati_optimum() {
    let (model, pb) = load(LINEAR, "lq");
    let (nx, nu, t) = (3, 2, pb.horizon);
    // The discrete A, B of the RK4 step of the linear ODE, by stepping unit vectors.
    let mut a = vec![0.0; nx * nx];
    let mut b = vec![0.0; nx * nu];
    for j in 0..nx {
        let mut e = vec![0.0; nx];
        e[j] = 1.0;
        let c = step(&pb, &model, &e, &[0.0; 2]);
        for i in 0..nx {
            a[i * nx + j] = c[i];
        }
    }
    for j in 0..nu {
        let mut e = vec![0.0; nu];
        e[j] = 1.0;
        let c = step(&pb, &model, &[0.0; 3], &e);
        for i in 0..nx {
            b[i * nu + j] = c[i];
        }
    }
    // V_k(x) = xᵀ P x + 2 pᵀ x + c for ℓ = (x − r)ᵀ Q (x − r) + uᵀ R u, ℓ_T = (x − r)ᵀ Q_T (x − r).
    let r = [1.0, 0.0, -0.5];
    let (q, rr, qt) = (diag(&[2.0, 0.5, 1.0]), diag(&[0.1, 0.2]), diag(&[10.0, 1.0, 5.0]));
    let quad = |m: &[f64], v: &[f64]| -> f64 {
        let n = v.len();
        (0..n).map(|i| (0..n).map(|j| v[i] * m[i * n + j] * v[j]).sum::<f64>()).sum()
    };
    let neg = |v: Vec<f64>| v.into_iter().map(|x| -x).collect::<Vec<_>>();
    let mut p = qt.clone();
    let mut pv = neg(mat_mul(&qt, &r, nx, nx, 1));
    let mut c = quad(&qt, &r);
    let (at, bt) = (transpose(&a, nx, nx), transpose(&b, nx, nu));
    let mut gains = Vec::new();
    for _ in 0..t {
        let pa = mat_mul(&p, &a, nx, nx, nx);
        let pb_ = mat_mul(&p, &b, nx, nx, nu);
        let mut h = mat_mul(&bt, &pb_, nu, nx, nu);
        for i in 0..nu * nu {
            h[i] += rr[i];
        }
        let bpa = mat_mul(&bt, &pa, nu, nx, nx);
        let bp = mat_mul(&bt, &pv, nu, nx, 1);
        let k = solve(&h, &bpa, nu, nx);
        let kf = solve(&h, &bp, nu, 1);
        let mut p_new = mat_mul(&at, &pa, nx, nx, nx);
        let apb_k = mat_mul(&transpose(&bpa, nu, nx), &k, nx, nu, nx);
        for i in 0..nx * nx {
            p_new[i] += q[i] - apb_k[i];
        }
        let mut pv_new = mat_mul(&at, &pv, nx, nx, 1);
        let apb_kf = mat_mul(&transpose(&bpa, nu, nx), &kf, nx, nu, 1);
        let qr = mat_mul(&q, &r, nx, nx, 1);
        for i in 0..nx {
            pv_new[i] += -qr[i] - apb_kf[i];
        }
        c += quad(&q, &r) - bp.iter().zip(&kf).map(|(x, y)| x * y).sum::<f64>();
        p = p_new;
        pv = pv_new;
        gains.push((k, kf));
    }
    let x0 = [-0.3, 0.8, 0.4];
    let j_opt = quad(&p, &x0) + 2.0 * pv.iter().zip(&x0).map(|(a, b)| a * b).sum::<f64>() + c;
    let (k0, kf0) = gains.last().unwrap();
    let u0: Vec<f64> = (0..nu).map(|i| -(0..nx).map(|j| k0[i * nx + j] * x0[j]).sum::<f64>() - kf0[i]).collect();

    let mut s = settings(DdpConstraint::BoxQp, 1);
    s.regularization = 0.0;
    for constraint in [DdpConstraint::BoxQp, DdpConstraint::Clamp] {
        s.constraint = constraint;
        let mut ddp = DdpMpc::new(model.clone(), pb.clone(), s.clone()).expect("controller");
        let out = ddp.control(&x0);
        // One iteration is the optimum, but the cap stops the solver before it can see that.
        assert!(
            matches!(&out.status, MpcStatus::NotConverged(m) if m.contains("after 1 iteration ")),
            "{constraint:?}: {}",
            out.status
        );
        assert_eq!(out.iterations, 1);
        println!("{constraint:?}: u0 {:?} vs Riccati {u0:?}; J {} vs {j_opt}", out.u, out.objective);
        assert!(rel_err(&out.u, &u0) < 1e-9, "{constraint:?}: u0 {:?} vs {u0:?}", out.u);
        assert!((out.objective - j_opt).abs() < 1e-9 * j_opt.abs(), "{constraint:?}: J {} vs {j_opt}", out.objective);
    }
}

#[test]
fn box_constrained_plan_satisfies_the_kkt_conditions() {
    let (model, pb) = load(LINEAR, "boxed");
    let (nu, t) = (2, pb.horizon);
    let x0 = [-1.0, 0.5, 0.8];
    let mut s = settings(DdpConstraint::BoxQp, 300);
    s.tolerance = 1e-14;
    let mut ddp = DdpMpc::new(model.clone(), pb.clone(), s).expect("controller");
    let out = ddp.control(&x0);
    assert_eq!(out.status, MpcStatus::Solved);
    let plan = out.plan.clone();
    let mut eval = CostEvaluator::new(pb.cost.clone());
    let up = [0.0; 2];
    let j = |u: &[f64], eval: &mut CostEvaluator| pb.rollout(&model, &x0, &up, u, eval).unwrap().cost;
    let j0 = j(&plan, &mut eval);
    assert!((j0 - out.objective).abs() <= 1e-12 * j0);
    let h = 1e-6;
    let (mut lower, mut upper, mut free) = (0, 0, 0);
    let mut worst: f64 = 0.0;
    for i in 0..t * nu {
        let (lo, hi) = pb.input_bounds[i % nu];
        let mut p = plan.clone();
        let v = plan[i];
        let tol = 1e-5;
        // (δu = lo − ū lands on the bound up to rounding.)
        if v <= lo + 1e-12 {
            p[i] = v + h;
            let g = (j(&p, &mut eval) - j0) / h;
            assert!(g >= -tol, "input {i} at its lower bound with ∂J/∂u = {g}");
            lower += 1;
        } else if v >= hi - 1e-12 {
            p[i] = v - h;
            let g = (j0 - j(&p, &mut eval)) / h;
            assert!(g <= tol, "input {i} at its upper bound with ∂J/∂u = {g}");
            upper += 1;
        } else {
            p[i] = v + h;
            let jp = j(&p, &mut eval);
            p[i] = v - h;
            let jm = j(&p, &mut eval);
            let g = (jp - jm) / (2.0 * h);
            worst = worst.max(g.abs());
            assert!(g.abs() <= tol, "free input {i} = {v} with ∂J/∂u = {g}");
            free += 1;
        }
    }
    println!(
        "box-constrained LQ: J = {j0:.10}, {lower} inputs at the lower bound, {upper} at the upper, {free} free \
         (largest |∂J/∂u| {worst:.1e}), {} iterations",
        out.iterations
    );
    assert!(lower + upper >= 3 && free >= 3, "the test needs active and inactive bounds");
    // The clamping method finds a feasible plan that is no better.
    let mut s = settings(DdpConstraint::Clamp, 300);
    s.tolerance = 1e-14;
    let mut clamp = DdpMpc::new(model.clone(), pb.clone(), s).expect("controller");
    let c = clamp.control(&x0);
    println!("clamping method: J = {:.10} ({} iterations)", c.objective, c.iterations);
    assert!(c.objective.is_finite() && c.objective >= j0 - 1e-9 * j0);
}

/// A tiny deterministic generator for the random QPs.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

#[test]
fn box_qp_matches_enumeration_of_active_sets() {
    let mut rng = Lcg(7);
    let mut qp = ProjectedNewton::new();
    for case in 0..200 {
        let n = 1 + case % 4;
        // H = L Lᵀ + 0.1 I.
        let l: Vec<f64> = (0..n * n).map(|_| rng.next()).collect();
        let mut h = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                h[i * n + j] =
                    (0..n).map(|k| l[i * n + k] * l[j * n + k]).sum::<f64>() + if i == j { 0.1 } else { 0.0 };
            }
        }
        let g: Vec<f64> = (0..n).map(|_| 3.0 * rng.next()).collect();
        let lo: Vec<f64> = (0..n).map(|_| -rng.next().abs() - 0.05).collect();
        let hi: Vec<f64> = (0..n).map(|i| if i == 2 { f64::INFINITY } else { rng.next().abs() + 0.05 }).collect();
        let value = |x: &[f64]| -> f64 {
            (0..n).map(|i| x[i] * (0.5 * (0..n).map(|j| h[i * n + j] * x[j]).sum::<f64>() + g[i])).sum()
        };
        // Enumerate: every variable at lo, at hi or free (solve the free block), keep the best feasible.
        let mut best = f64::INFINITY;
        for code in 0..3usize.pow(n as u32) {
            let mut state = vec![0usize; n];
            let mut c = code;
            for s in state.iter_mut() {
                *s = c % 3;
                c /= 3;
            }
            if (0..n).any(|i| state[i] == 2 && !hi[i].is_finite()) {
                continue;
            }
            let mut x: Vec<f64> = (0..n).map(|i| [0.0, lo[i], hi[i]][state[i]]).collect();
            let free: Vec<usize> = (0..n).filter(|&i| state[i] == 0).collect();
            if !free.is_empty() {
                let nf = free.len();
                let hf: Vec<f64> =
                    free.iter().flat_map(|&i| free.iter().map(move |&j| (i, j))).map(|(i, j)| h[i * n + j]).collect();
                let rhs: Vec<f64> = free
                    .iter()
                    .map(|&i| -g[i] - (0..n).filter(|j| state[*j] != 0).map(|j| h[i * n + j] * x[j]).sum::<f64>())
                    .collect();
                let xf = solve(&hf, &rhs, nf, 1);
                for (a, &i) in free.iter().enumerate() {
                    x[i] = xf[a];
                }
            }
            if (0..n).all(|i| x[i] >= lo[i] - 1e-12 && x[i] <= hi[i] + 1e-12) {
                best = best.min(value(&x));
            }
        }
        let mut x = vec![0.0; n];
        qp.solve_box(&h, &g, &lo, &hi, &mut x).expect("positive definite");
        assert!((0..n).all(|i| x[i] >= lo[i] && x[i] <= hi[i]));
        let v = value(&x);
        assert!((v - best).abs() <= 1e-10 * (1.0 + best.abs()), "case {case}: {v} vs enumeration {best}");
    }
}

/// wrap into (−π, π].
fn wrap(a: f64) -> f64 {
    a - 2.0 * PI * ((a - PI) / (2.0 * PI)).ceil()
}

struct Run {
    cost: f64,
    first_upright: Option<f64>,
    upright_from: Option<f64>,
    stays: bool,
    mean_step_s: f64,
    max_step_s: f64,
    iterations: usize,
}

/// 250 closed-loop steps of the swing-up from rest at q = 0, the plant being the same discrete model.
fn swing_up(s: DdpSettings) -> Run {
    let (model, pb) = swingup();
    assert_eq!((pb.horizon, pb.dt, pb.scheme, pb.substeps), (25, 0.02, Scheme::Rk4, 1));
    assert_eq!(pb.input_bounds, vec![(-10.0, 10.0); 3]);
    let mut ddp = DdpMpc::new(model.clone(), pb.clone(), s).expect("controller");
    ddp.set_last_input(&[0.0; 3]).unwrap();
    let goal = [PI, 0.0, 0.0];
    let (w, r) = ([3.0, 2.0, 1.0], 1e-4);
    let upright = |x: &[f64]| (0..3).all(|j| wrap(x[j] - goal[j]).abs() < 0.1);
    let mut x = vec![0.0; 6];
    let mut cost = 0.0;
    let mut first_upright = None;
    let mut upright_from = None;
    let (mut total_s, mut max_s, mut total_it) = (0.0, 0.0f64, 0);
    let steps = 250;
    for k in 0..steps {
        if upright(&x) {
            first_upright.get_or_insert(k as f64 * pb.dt);
            upright_from.get_or_insert(k as f64 * pb.dt);
        } else {
            upright_from = None;
        }
        let t0 = Instant::now();
        let out = ddp.control(&x);
        let dt = t0.elapsed().as_secs_f64();
        total_s += dt;
        max_s = max_s.max(dt);
        total_it += out.iterations;
        // A few iterations a step (real-time iteration): not converged is an honest status here.
        assert!(out.status.plan_applied(), "step {k}: {}", out.status);
        assert!(out.u.iter().all(|v| v.is_finite() && v.abs() <= 10.0));
        cost += (0..3).map(|j| w[j] * wrap(x[j] - goal[j]).powi(2)).sum::<f64>()
            + r * out.u.iter().map(|v| v * v).sum::<f64>();
        x = step(&pb, &model, &x, &out.u);
    }
    if !upright(&x) {
        upright_from = None;
    }
    let stays = upright_from.is_some_and(|t| t <= (steps as f64 - 50.0) * pb.dt + 1e-9);
    Run {
        cost,
        first_upright,
        upright_from,
        stays,
        mean_step_s: total_s / steps as f64,
        max_step_s: max_s,
        iterations: total_it,
    }
}

impl Run {
    fn line(&self) -> String {
        format!(
            "actual cost {:.2}, first upright at {}, upright from {}, mean step {:.2} ms (max {:.1} ms), {:.1} iterations per step",
            self.cost,
            self.first_upright.map_or("never".into(), |t| format!("{t:.2} s")),
            self.upright_from.map_or("—".into(), |t| format!("{t:.2} s")),
            self.mean_step_s * 1e3,
            self.max_step_s * 1e3,
            self.iterations as f64 / 250.0
        )
    }
}

/// The swing-up of section 6.3.2 with the defaults (warm-started steps of at most 10
/// iterations, the cold first solve at most 100, tolerance 1e-6). The box-constrained run must
/// reach upright and stay there for the last second; the clamping method does too with these
/// settings. With μ = 1e-2 this implementation lands in the local optimum of the independent
/// anchor (467.6, upright from 0.68 s); other regularizations land in neighbouring ones (see
/// `swing_up_regularization_study`).
#[test]
fn three_link_swing_up_in_closed_loop() {
    let t0 = Instant::now();
    let boxed = swing_up(DdpSettings::default());
    println!("swing-up, box-constrained DDP MPC (defaults): {} [anchor 467.6, upright from 0.68 s]", boxed.line());
    let clamp = swing_up(DdpSettings { constraint: DdpConstraint::Clamp, ..DdpSettings::default() });
    println!("swing-up, clamping DDP MPC (defaults): {} [anchor 505–1898, upright from 0.76–2.98 s]", clamp.line());
    let anchor = swing_up(DdpSettings { regularization: 1e-2, regularization_min: 1e-2, ..DdpSettings::default() });
    println!("swing-up, box-constrained DDP MPC, μ ≥ 1e-2: {} [anchor 467.6, upright from 0.68 s]", anchor.line());
    println!("three runs: {:.1} s", t0.elapsed().as_secs_f64());
    assert!(boxed.stays, "box-constrained DDP MPC must reach upright and stay there for the last second");
    assert!(boxed.cost.is_finite() && boxed.cost < 520.0, "{}", boxed.cost);
    assert!(clamp.cost.is_finite());
    assert!(clamp.stays, "the clamping method reaches upright with the defaults and must stay there");
    assert!(anchor.stays);
    assert!((anchor.cost - 467.6).abs() < 1.0, "μ ≥ 1e-2: {} vs the anchor's 467.6", anchor.cost);
}

/// How the local optimum found depends on the regularization path (`cargo test --release -p
/// ocp-backends --test ddp -- --ignored --nocapture`): measured, box-constrained, 10/100
/// iterations, tol 1e-6, μ₀ (floor 1e-6 | floor μ₀): 1e-6 → 469.25; 1e-4 → 505.1 | 506.8;
/// 1e-3 → 449.9 | 449.9; 1e-2 → 467.6 | 467.6; 1e-1 → 467.6 | 503.5; 1 → 460.9 | 469.25. The
/// clamping method: 480–2046, and it fails to stay upright in some settings.
#[test]
#[ignore]
fn swing_up_regularization_study() {
    for c in [DdpConstraint::BoxQp, DdpConstraint::Clamp] {
        for (it, cold, tol) in [(10, 100, 1e-6), (50, 500, 1e-9)] {
            for mu in [1e-6, 1e-4, 1e-3, 1e-2, 1e-1, 1.0] {
                for floor in [false, true] {
                    if mu == 1e-6 && floor {
                        continue;
                    }
                    let s = DdpSettings {
                        iterations: it,
                        cold_iterations: cold,
                        tolerance: tol,
                        constraint: c,
                        regularization: mu,
                        regularization_min: if floor { mu } else { 1e-6 },
                        ..DdpSettings::default()
                    };
                    let r = swing_up(s);
                    println!("{c:?} {it}/{cold} iterations, tol {tol:e}, μ₀ {mu:e}, floor {floor}: {}", r.line());
                }
            }
        }
    }
}

/// A model that fails (as a mass matrix that is not positive definite would) when x[0] > 5.
#[derive(Clone)]
struct Failing<M>(M);

impl<M: Model> Failing<M> {
    fn check(x: &[f64]) -> Result<(), ModelError> {
        if x[0] > 5.0 {
            Err(ModelError::MassMatrixNotPositiveDefinite { pivot: 0 })
        } else {
            Ok(())
        }
    }
}

impl<M: Model> Model for Failing<M> {
    type Workspace = M::Workspace;
    fn info(&self) -> &ModelInfo {
        self.0.info()
    }
    fn workspace(&self) -> M::Workspace {
        self.0.workspace()
    }
    fn xdot(&self, x: &[f64], u: &[f64], p: &[f64], xd: &mut [f64], ws: &mut M::Workspace) -> Result<(), ModelError> {
        Self::check(x)?;
        self.0.xdot(x, u, p, xd, ws)
    }
    fn jacobians(
        &self,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        xd: &mut [f64],
        a: &mut [f64],
        b: &mut [f64],
        ws: &mut M::Workspace,
    ) -> Result<(), ModelError> {
        Self::check(x)?;
        self.0.jacobians(x, u, p, xd, a, b, ws)
    }
    fn mass_matrix(&self, q: &[f64], p: &[f64], m: &mut [f64], ws: &mut M::Workspace) -> Result<(), ModelError> {
        self.0.mass_matrix(q, p, m, ws)
    }
    fn coriolis(
        &self,
        q: &[f64],
        qd: &[f64],
        p: &[f64],
        c: &mut [f64],
        ws: &mut M::Workspace,
    ) -> Result<(), ModelError> {
        self.0.coriolis(q, qd, p, c, ws)
    }
    fn gravity(&self, q: &[f64], p: &[f64], g: &mut [f64], ws: &mut M::Workspace) -> Result<(), ModelError> {
        self.0.gravity(q, p, g, ws)
    }
    fn forward_dynamics(
        &self,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        qdd: &mut [f64],
        ws: &mut M::Workspace,
    ) -> Result<(), ModelError> {
        self.0.forward_dynamics(x, u, p, qdd, ws)
    }
    fn regressor(
        &self,
        q: &[f64],
        qd: &[f64],
        qd_ref: &[f64],
        qdd_ref: &[f64],
        p: &[f64],
        y: &mut [f64],
        known: &mut [f64],
        ws: &mut M::Workspace,
    ) -> Result<(), ModelError> {
        self.0.regressor(q, qd, qd_ref, qdd_ref, p, y, known, ws)
    }
}

#[test]
fn bad_input_gives_a_failed_status_and_a_safe_input() {
    let (model, mut pb) = pendulum();
    pb.input_bounds = vec![(0.5, 2.0)];
    let mut ddp = DdpMpc::new(Failing(model), pb.clone(), settings(DdpConstraint::BoxQp, 5)).expect("controller");
    assert_eq!(ddp.name(), "ddp");
    let finite_in_bounds = |u: &[f64]| u.len() == 1 && u[0].is_finite() && (0.5..=2.0).contains(&u[0]);
    // No plan yet: zeros clamped into [0.5, 2].
    for x in [vec![f64::NAN, 0.0], vec![0.1], vec![0.0, f64::INFINITY, 1.0]] {
        let out = ddp.control(&x);
        assert!(matches!(out.status, MpcStatus::Failed(_)), "{x:?}: {:?}", out.status);
        assert!(out.objective.is_nan() && out.plan.is_empty());
        assert_eq!(out.u, vec![0.5]);
    }
    // A model failure on every rollout from this state.
    let out = ddp.control(&[6.0, 0.0]);
    assert!(matches!(&out.status, MpcStatus::Failed(r) if r.contains("model")), "{:?}", out.status);
    assert!(finite_in_bounds(&out.u));
    // After a solved step the safe input is the plan's next input.
    let out = ddp.control(&[0.3, 0.0]);
    assert_eq!(out.status, MpcStatus::Solved);
    assert!(out.objective.is_finite() && out.plan.len() == pb.horizon);
    let next = out.plan[1];
    let bad = ddp.control(&[f64::NAN, 0.0]);
    assert!(matches!(bad.status, MpcStatus::Failed(_)));
    assert_eq!(bad.u, vec![next]);
    assert!(finite_in_bounds(&bad.u));
    // Settings and problems are validated.
    let s = DdpSettings { line_search_factor: 1.5, ..DdpSettings::default() };
    assert!(DdpMpc::new(pendulum().0, pb.clone(), s).is_err());
    assert!(DdpSettings { regularization: f64::NAN, ..DdpSettings::default() }.validate().is_err());
    assert!(DdpSettings { regularization_min: 0.0, ..DdpSettings::default() }.validate().is_err());
    assert!(DdpSettings { armijo: 1.0, ..DdpSettings::default() }.validate().is_err());
    assert!(DdpSettings::default().validate().is_ok());
    assert!(DdpSettings { iterations: 0, ..DdpSettings::default() }.validate().is_err());
    let mut short = pb.clone();
    short.input_bounds.clear();
    assert!(DdpMpc::new(pendulum().0, short, DdpSettings::default()).is_err());
    assert!(ddp.set_references(&[f64::NAN]).is_err());
    assert!(ddp.set_references(&[1.0, 2.0]).is_err());
    assert!(ddp.set_references(&[3.0]).is_ok());
    assert!(ddp.set_last_input(&[f64::NAN]).is_err());
}
