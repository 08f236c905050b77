//! `lmpc::linearize` against independent numbers: the zero-order hold of the linearized damped
//! pendulum against finite differences of a fine RK4 integration of the nonlinear model (eqs.
//! 4.7–4.10 / 5.2), the affine prediction at the linearization point against the RK4 step,
//! Euler's `I + dt A` exactly, and the chapter-4 velocity-map step (eqs. 4.13–4.18): its Jacobian
//! against finite differences of its own step, and `affine_from_discrete` at the linearization
//! point.

#![allow(clippy::needless_range_loop)] // index loops read like the formulas

use ocp_backends::discretize::{Integrator, Scheme};
use ocp_backends::lmpc::linearize::{
    affine_from_discrete, linearize, DiscreteStep, Discretization, VelocityMap, VelocityMapStep,
};
use ocp_backends::lmpc::MpcError;
use ocp_backends::{interpret, Model};
use ocp_dsl::kernels::KernelOptions;

/// m, l, b, g: a 1 kg, 1 m pendulum, for which the tolerances below are reasoned (the file's
/// defaults are a lighter, shorter pendulum).
const PARAMS: [f64; 4] = [1.0, 1.0, 0.1, 9.81];

fn pendulum() -> impl Model {
    let src = include_str!("../../models/pendulum.ocp");
    let mut program = ocp_dsl::check_source(src).program.expect("valid");
    let m = program.models[0].clone();
    let model = interpret(&mut program, &m, &KernelOptions::default()).expect("kernels");
    let names: Vec<&str> = model.info().params.iter().map(String::as_str).collect();
    assert_eq!(names, ["m", "l", "b", "g"], "parameter order");
    model
}

/// x(dt) of the nonlinear model from x with u held, by RK4 with `sub` substeps.
fn flow<M: Model>(m: &M, x: &[f64], u: &[f64], dt: f64, sub: usize) -> Vec<f64> {
    let mut ws = m.workspace();
    let mut int = Integrator::new(Scheme::Rk4, x.len());
    let p = PARAMS.to_vec();
    let (mut a, mut b) = (x.to_vec(), x.to_vec());
    for _ in 0..sub {
        int.step(m, &a, u, &p, dt / sub as f64, &mut b, &mut ws).unwrap();
        std::mem::swap(&mut a, &mut b);
    }
    a
}

/// Central differences of the flow map: (∂Φ/∂x, ∂Φ/∂u), row-major.
fn flow_jacobians<M: Model>(m: &M, x: &[f64], u: &[f64], dt: f64) -> (Vec<f64>, Vec<f64>) {
    let (nx, nu) = (x.len(), u.len());
    let eps = 1e-6;
    let mut a = vec![0.0; nx * nx];
    let mut b = vec![0.0; nx * nu];
    for j in 0..nx {
        let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
        xp[j] += eps;
        xm[j] -= eps;
        let (fp, fm) = (flow(m, &xp, u, dt, 200), flow(m, &xm, u, dt, 200));
        for i in 0..nx {
            a[i * nx + j] = (fp[i] - fm[i]) / (2.0 * eps);
        }
    }
    for j in 0..nu {
        let (mut up, mut um) = (u.to_vec(), u.to_vec());
        up[j] += eps;
        um[j] -= eps;
        let (fp, fm) = (flow(m, x, &up, dt, 200), flow(m, x, &um, dt, 200));
        for i in 0..nx {
            b[i * nu + j] = (fp[i] - fm[i]) / (2.0 * eps);
        }
    }
    (a, b)
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// The point: away from equilibrium (gravity torque, damping and input all acting).
const X: [f64; 2] = [0.7, -0.4];
const U: [f64; 1] = [0.5];

#[test]
fn zero_order_hold_matches_finite_differences_of_the_nonlinear_flow() {
    let m = pendulum();
    let p = PARAMS.to_vec();
    let mut ws = m.workspace();
    // Tolerance reasoning: the ZOH matrices are the exact sensitivities of the flow of the
    // linearization *frozen* at (x̄, ū); the nonlinear flow's sensitivities follow the variational
    // equation Ṡ = A(x(t)) S with A(x(t)) = A(x̄) + O(t). The difference is therefore
    // ∫₀^dt O(t) dt = O(dt²): about ½ dt² ‖dA/dt‖ with ‖dA/dt‖ = (g/l)|cos q · q̇| + … ≈ 3–6 s⁻²,
    // i.e. ~2e-4 at dt = 0.01 (finite differences of a 200-substep RK4 add ~1e-10). We bound it by
    // 5 dt² and check the order itself: halving dt divides the mismatch by about 4.
    let mut errs = Vec::new();
    for dt in [0.01, 0.005] {
        let d = linearize(&m, &X, &U, &p, dt, Discretization::ZeroOrderHold, &mut ws).expect("linearizes");
        let (a_fd, b_fd) = flow_jacobians(&m, &X, &U, dt);
        let ea = max_diff(&d.a, &a_fd);
        let eb = max_diff(&d.b, &b_fd);
        assert!(ea < 5.0 * dt * dt, "dt {dt}: A_d differs from finite differences by {ea:e}: {:?} vs {a_fd:?}", d.a);
        assert!(eb < 5.0 * dt * dt, "dt {dt}: B_d differs from finite differences by {eb:e}: {:?} vs {b_fd:?}", d.b);
        // and they are not trivially close to the identity / zero: the entries that matter are O(dt)
        assert!((d.a[1] - dt).abs() < 1e-3 * dt && d.a[2] < -5.0 * dt, "dt {dt}: A_d = {:?}", d.a);
        errs.push(ea.max(eb));
    }
    let ratio = errs[0] / errs[1];
    assert!(
        (3.0..5.5).contains(&ratio),
        "mismatch {:e} → {:e} when halving dt: ratio {ratio:.2}, expected ≈ 4 (O(dt²))",
        errs[0],
        errs[1]
    );
}

#[test]
fn the_affine_prediction_matches_the_rk4_step_at_the_linearization_point() {
    let m = pendulum();
    let p = PARAMS.to_vec();
    let mut ws = m.workspace();
    let dt = 0.01;
    let d = linearize(&m, &X, &U, &p, dt, Discretization::ZeroOrderHold, &mut ws).unwrap();
    let mut pred = vec![0.0; 2];
    d.step(&X, &U, &mut pred);
    let truth = flow(&m, &X, &U, dt, 200);
    // the linear flow from x̄ departs from the nonlinear one by ∫ ½ f_xx (x − x̄)² = O(dt³) ≈ 3e-7
    let rel = max_diff(&pred, &truth) / truth.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    assert!(rel < 1e-6, "A_d x̄ + B_d ū + w_d = {pred:?}, RK4 step {truth:?} ({rel:e} relative)");
    // ... while one plain Euler step is off by O(dt²) (so the check above is not vacuous)
    let e = linearize(&m, &X, &U, &p, dt, Discretization::Euler, &mut ws).unwrap();
    let mut euler = vec![0.0; 2];
    e.step(&X, &U, &mut euler);
    assert!(max_diff(&euler, &truth) > 1e-5, "Euler {euler:?} vs {truth:?}");
}

#[test]
fn euler_discretization_is_identity_plus_dt_a() {
    let m = pendulum();
    let p = PARAMS.to_vec();
    let mut ws = m.workspace();
    let dt = 0.02;
    let mut f = vec![0.0; 2];
    let mut a = vec![0.0; 4];
    let mut b = vec![0.0; 2];
    m.jacobians(&X, &U, &p, &mut f, &mut a, &mut b, &mut ws).unwrap();
    let d = linearize(&m, &X, &U, &p, dt, Discretization::Euler, &mut ws).unwrap();
    let expect_a: Vec<f64> = (0..4).map(|k| if k % 3 == 0 { 1.0 + dt * a[k] } else { dt * a[k] }).collect();
    assert_eq!(d.a, expect_a, "A_d = I + dt A exactly");
    assert_eq!(d.b, b.iter().map(|v| v * dt).collect::<Vec<_>>(), "B_d = dt B exactly");
    for i in 0..2 {
        let w = f[i] - (a[i * 2] * X[0] + a[i * 2 + 1] * X[1] + b[i] * U[0]);
        assert!((d.w[i] - dt * w).abs() <= 1e-15 * (1.0 + w.abs()), "w_d[{i}] = {} vs {}", d.w[i], dt * w);
    }
    // the affine Euler prediction at x̄ is x̄ + dt f(x̄, ū)
    let mut pred = vec![0.0; 2];
    d.step(&X, &U, &mut pred);
    for i in 0..2 {
        assert!((pred[i] - (X[i] + dt * f[i])).abs() < 1e-14, "{pred:?}");
    }
}

#[test]
fn bad_linearization_points_are_errors() {
    let m = pendulum();
    let p = PARAMS.to_vec();
    let mut ws = m.workspace();
    assert!(linearize(&m, &[f64::NAN, 0.0], &U, &p, 0.01, Discretization::ZeroOrderHold, &mut ws).is_err());
    assert!(linearize(&m, &X, &U, &p, 0.0, Discretization::ZeroOrderHold, &mut ws).is_err());
    assert!(linearize(&m, &X, &U, &p, f64::NAN, Discretization::Euler, &mut ws).is_err());
    assert!(linearize(&m, &X, &[f64::INFINITY], &p, 0.01, Discretization::Euler, &mut ws).is_err());
}

/// A smooth hand-written velocity map for two joints driven by two pressures (x = [p; q̇; q]):
/// `q̇⁺_i = q̇_i + dt (c_i tanh(p_i) − d q̇_i − k sin(q_i + 0.3 q_j) + e u_i p_j)`.
struct Map {
    dt: f64,
}

impl Map {
    const C: [f64; 2] = [2.0, 1.5];
    const D: f64 = 0.4;
    const K: f64 = 3.0;
    const E: f64 = 0.2;
}

impl VelocityMap for Map {
    fn dof(&self) -> usize {
        2
    }

    fn eval(&self, x: &[f64], u: &[f64], qd_next: &mut [f64], fx: &mut [f64], fu: &mut [f64]) -> Result<(), MpcError> {
        let nx = 6;
        let dt = self.dt;
        fx.iter_mut().for_each(|v| *v = 0.0);
        fu.iter_mut().for_each(|v| *v = 0.0);
        for i in 0..2 {
            let j = 1 - i;
            let (p, pj, qd, q, qj) = (x[i], x[j], x[2 + i], x[4 + i], x[4 + j]);
            let th = p.tanh();
            let s = (q + 0.3 * qj).sin();
            let c = (q + 0.3 * qj).cos();
            qd_next[i] = qd + dt * (Self::C[i] * th - Self::D * qd - Self::K * s + Self::E * u[i] * pj);
            fx[i * nx + i] = dt * Self::C[i] * (1.0 - th * th);
            fx[i * nx + j] = dt * Self::E * u[i];
            fx[i * nx + 2 + i] = 1.0 - dt * Self::D;
            fx[i * nx + 4 + i] = -dt * Self::K * c;
            fx[i * nx + 4 + j] = -dt * Self::K * c * 0.3;
            fu[i * 2 + i] = dt * Self::E * pj;
        }
        Ok(())
    }
}

fn velocity_step() -> VelocityMapStep<Map> {
    let dt = 0.05;
    VelocityMapStep { map: Map { dt }, alpha: vec![4.0, 6.0], dt }
}

const XV: [f64; 6] = [0.8, -0.3, 0.5, -1.2, 0.4, 1.1];
const UV: [f64; 2] = [1.3, -0.7];

fn next_of(s: &dyn DiscreteStep, x: &[f64], u: &[f64]) -> Vec<f64> {
    let (nx, nu) = (s.nx(), s.nu());
    let mut next = vec![0.0; nx];
    s.step_jacobians(x, u, &mut next, &mut vec![0.0; nx * nx], &mut vec![0.0; nx * nu]).unwrap();
    next
}

#[test]
fn the_velocity_map_step_has_the_jacobian_of_its_step() {
    let s = velocity_step();
    let (nx, nu) = (s.nx(), s.nu());
    assert_eq!((nx, nu), (6, 2));
    let mut next = vec![0.0; nx];
    let mut a = vec![0.0; nx * nx];
    let mut b = vec![0.0; nx * nu];
    s.step_jacobians(&XV, &UV, &mut next, &mut a, &mut b).unwrap();
    // the step itself, eqs. 4.14, 4.11 and 4.13, written out
    let dt = s.dt;
    let mut qd_next = vec![0.0; 2];
    s.map.eval(&XV, &UV, &mut qd_next, &mut [0.0; 12], &mut [0.0; 4]).unwrap();
    for i in 0..2 {
        let ad = s.alpha[i] * dt;
        assert!((next[i] - (ad * UV[i] + (1.0 - ad) * XV[i])).abs() < 1e-15, "pressure {i}");
        assert_eq!(next[2 + i], qd_next[i], "velocity {i}");
        assert!((next[4 + i] - (XV[4 + i] + 0.5 * dt * (XV[2 + i] + qd_next[i]))).abs() < 1e-15, "position {i}");
    }
    // central differences of the step
    let eps = 1e-6;
    let mut a_fd = vec![0.0; nx * nx];
    for j in 0..nx {
        let (mut xp, mut xm) = (XV.to_vec(), XV.to_vec());
        xp[j] += eps;
        xm[j] -= eps;
        let (fp, fm) = (next_of(&s, &xp, &UV), next_of(&s, &xm, &UV));
        for i in 0..nx {
            a_fd[i * nx + j] = (fp[i] - fm[i]) / (2.0 * eps);
        }
    }
    let mut b_fd = vec![0.0; nx * nu];
    for j in 0..nu {
        let (mut up, mut um) = (UV.to_vec(), UV.to_vec());
        up[j] += eps;
        um[j] -= eps;
        let (fp, fm) = (next_of(&s, &XV, &up), next_of(&s, &XV, &um));
        for i in 0..nx {
            b_fd[i * nu + j] = (fp[i] - fm[i]) / (2.0 * eps);
        }
    }
    // central differences: truncation eps² f‴/6 ~ 1e-13, rounding 1e-16/eps ~ 1e-10
    assert!(max_diff(&a, &a_fd) < 1e-8, "A: {a:?}\nvs finite differences {a_fd:?}");
    assert!(max_diff(&b, &b_fd) < 1e-8, "B: {b:?}\nvs finite differences {b_fd:?}");
    // structure of eq. 4.16–4.17: pressures depend only on themselves and their input
    for i in 0..2 {
        for j in 0..nx {
            let expect = if i == j { 1.0 - s.alpha[i] * dt } else { 0.0 };
            assert_eq!(a[i * nx + j], expect, "A[{i}][{j}]");
        }
    }
}

#[test]
fn affine_from_discrete_reproduces_the_step_at_the_linearization_point() {
    let s = velocity_step();
    let d = affine_from_discrete(&s, &XV, &UV).expect("affine model");
    let truth = next_of(&s, &XV, &UV);
    let mut pred = vec![0.0; 6];
    d.step(&XV, &UV, &mut pred);
    assert!(
        max_diff(&pred, &truth) < 1e-12 * (1.0 + truth.iter().fold(0.0f64, |a, b| a.max(b.abs()))),
        "{pred:?} vs {truth:?}"
    );
    // nearby, the affine model is first-order accurate: the error shrinks 4× when δ halves
    let err = |h: f64| {
        let x: Vec<f64> = XV.iter().enumerate().map(|(i, v)| v + h * (1.0 + 0.1 * i as f64)).collect();
        let u: Vec<f64> = UV.iter().map(|v| v - h).collect();
        let mut p = vec![0.0; 6];
        d.step(&x, &u, &mut p);
        max_diff(&p, &next_of(&s, &x, &u))
    };
    let (e1, e2) = (err(1e-2), err(5e-3));
    assert!(
        e1 > 0.0 && (3.0..5.0).contains(&(e1 / e2)),
        "affine error {e1:e} → {e2:e} (ratio {:.2}), expected O(δ²)",
        e1 / e2
    );
    // wrong-length points are errors
    assert!(affine_from_discrete(&s, &XV[..5], &UV).is_err());
    assert!(affine_from_discrete(&s, &XV, &UV[..1]).is_err());
}
