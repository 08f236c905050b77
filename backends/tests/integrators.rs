//! Fixed-step integrators on interpreted models: convergence orders against a fine RK4
//! reference (Euler 1, semi-implicit Euler 1, RK4 4), and the semi-implicit scheme's bounded
//! energy error on an undamped pendulum where explicit Euler's energy grows.

use ocp_backends::discretize::{Integrator, Scheme};
use ocp_backends::{interpret, Model};
use ocp_dsl::kernels::KernelOptions;

const PENDULUM: &str = "model pendulum {
  param m = 1.0, l = 1.0, g = 9.81
  state q, qd
  input tau
  der q = qd
  der qd = (tau - m*g*l*sin(q)) / (m*l^2)
}";

fn model(src: &str) -> impl Model {
    let mut program = ocp_dsl::check_source(src).program.expect("valid");
    let m = program.models[0].clone();
    interpret(&mut program, &m, &KernelOptions::default()).expect("kernels")
}

fn run<M: Model>(m: &M, scheme: Scheme, steps: usize, t: f64, x0: &[f64]) -> Vec<f64> {
    let mut ws = m.workspace();
    let mut int = Integrator::new(scheme, x0.len());
    let p = m.info().param_defaults.clone();
    let (mut x, mut next) = (x0.to_vec(), x0.to_vec());
    for _ in 0..steps {
        int.step(m, &x, &[0.2], &p, t / steps as f64, &mut next, &mut ws).unwrap();
        std::mem::swap(&mut x, &mut next);
    }
    x
}

fn err(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

#[test]
fn convergence_orders() {
    let m = model(PENDULUM);
    let x0 = [1.0, 0.0];
    let reference = run(&m, Scheme::Rk4, 20_000, 1.0, &x0);
    for (scheme, order) in [(Scheme::Euler, 1.0), (Scheme::SemiImplicitEuler, 1.0), (Scheme::Rk4, 4.0)] {
        let (e1, e2) =
            (err(&run(&m, scheme, 50, 1.0, &x0), &reference), err(&run(&m, scheme, 100, 1.0, &x0), &reference));
        let measured = (e1 / e2).log2();
        assert!((measured - order).abs() < 0.3, "{scheme:?}: order {measured:.2} (errors {e1:e}, {e2:e})");
    }
}

/// One rod on a revolute joint (mass 1 kg, length 0.25 m, COM at its middle, gravity −y, no
/// damping): E = ½ (m l²/3) q̇² + m g (l/2) sin q.
const ROD: &str = "model rod {
  param m = 1 kg, l = 0.25 m
  input tau[1]
  gravity [0, -9.81, 0]
  chain standard {
    revolute { a = l, alpha = 0, d = 0, theta = 0, mass = m, com = [-l/2, 0, 0],
               inertia = [0, m*l^2/12, m*l^2/12] }
  }
  actuator torque(tau)
}";

#[test]
fn semi_implicit_euler_keeps_the_energy_of_an_undamped_rod() {
    let m = model(ROD);
    let energy = |x: &[f64]| 0.5 * (0.25f64 * 0.25 / 3.0) * x[1] * x[1] + 9.81 * 0.125 * x[0].sin();
    let x0 = [0.3, 0.0];
    let run0 = |scheme| {
        let mut ws = m.workspace();
        let mut int = Integrator::new(scheme, 2);
        let p = m.info().param_defaults.clone();
        let (mut x, mut next) = (x0.to_vec(), x0.to_vec());
        for _ in 0..5000 {
            int.step(&m, &x, &[0.0], &p, 0.004, &mut next, &mut ws).unwrap();
            std::mem::swap(&mut x, &mut next);
        }
        energy(&x) - energy(&x0)
    };
    let (si, ex) = (run0(Scheme::SemiImplicitEuler), run0(Scheme::Euler));
    let scale = 9.81 * 0.125;
    assert!(si.abs() < 0.02 * scale, "semi-implicit Euler energy drift {si}");
    assert!(ex > 0.2 * scale, "explicit Euler should gain energy, got {ex}");
}

#[test]
fn wrong_dimensions_are_errors() {
    let m = model(PENDULUM);
    let mut ws = m.workspace();
    let mut int = Integrator::new(Scheme::Rk4, 2);
    let mut out = [0.0; 3];
    assert!(int.step(&m, &[0.0, 0.0], &[0.0], &[1.0, 1.0, 9.81], 0.01, &mut out, &mut ws).is_err());
}
