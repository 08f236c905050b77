//! Regression tests of the fuzzer of valid programs (`fuzz_valid_models.rs`): its checks fail on
//! wrong results (a model that spoils one result at a time), and what it found stays fixed.

mod fuzz;

use fuzz::checks::{check_point, random_point, EvalPath, Tally};
use fuzz::seeds::Rng;
use ocp_backends::{interpret, Model, ModelError, ModelInfo};
use ocp_dsl::ir::Program;
use ocp_dsl::kernels::KernelOptions;

/// How [`Corrupt`] spoils a model's results.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Corruption {
    /// ẋ[0] is NaN inside an `Ok`.
    NanXdot,
    /// B[0][0] is 0.1 % off.
    JacobianB,
    /// A's last entry of its first q̈ row (or of its last row) is 0.1 % off.
    JacobianA,
    /// M[0][0] is 1e-6 relative off.
    MassMatrix,
}

/// A model that delegates to `inner` and then spoils one result, to show that the fuzzer's checks
/// fail on wrong results.
struct Corrupt<M> {
    inner: M,
    how: Corruption,
}

impl<M: Model> Model for Corrupt<M> {
    type Workspace = M::Workspace;
    fn info(&self) -> &ModelInfo {
        self.inner.info()
    }
    fn workspace(&self) -> M::Workspace {
        self.inner.workspace()
    }
    fn xdot(&self, x: &[f64], u: &[f64], p: &[f64], xdot: &mut [f64], ws: &mut M::Workspace) -> Result<(), ModelError> {
        self.inner.xdot(x, u, p, xdot, ws)?;
        if self.how == Corruption::NanXdot {
            xdot[0] = f64::NAN;
        }
        Ok(())
    }
    fn jacobians(
        &self,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        xdot: &mut [f64],
        a: &mut [f64],
        b: &mut [f64],
        ws: &mut M::Workspace,
    ) -> Result<(), ModelError> {
        self.inner.jacobians(x, u, p, xdot, a, b, ws)?;
        let nx = self.info().nx();
        let row = self.info().dof.unwrap_or(nx - 1);
        match self.how {
            Corruption::JacobianB => b[0] += 1e-3 * (1.0 + b[0].abs()),
            Corruption::JacobianA => a[row * nx + nx - 1] += 1e-3 * (1.0 + a[row * nx + nx - 1].abs()),
            _ => {}
        }
        Ok(())
    }
    fn mass_matrix(&self, q: &[f64], p: &[f64], m: &mut [f64], ws: &mut M::Workspace) -> Result<(), ModelError> {
        self.inner.mass_matrix(q, p, m, ws)?;
        if self.how == Corruption::MassMatrix {
            m[0] *= 1.0 + 1e-6;
        }
        Ok(())
    }
    fn coriolis(
        &self,
        q: &[f64],
        qd: &[f64],
        p: &[f64],
        cqd: &mut [f64],
        ws: &mut M::Workspace,
    ) -> Result<(), ModelError> {
        self.inner.coriolis(q, qd, p, cqd, ws)
    }
    fn gravity(&self, q: &[f64], p: &[f64], g: &mut [f64], ws: &mut M::Workspace) -> Result<(), ModelError> {
        self.inner.gravity(q, p, g, ws)
    }
    fn forward_dynamics(
        &self,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        qdd: &mut [f64],
        ws: &mut M::Workspace,
    ) -> Result<(), ModelError> {
        self.inner.forward_dynamics(x, u, p, qdd, ws)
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
        self.inner.regressor(q, qd, qd_ref, qdd_ref, p, y, known, ws)
    }
}

/// The first model of `src`, interpreted, with its program and `ocp eval` path.
fn load(src: &str) -> (Program, ocp_backends::CompiledModel<ocp_backends::TapeKernels>, EvalPath) {
    let mut program = ocp_dsl::check_source(src).program.expect("a valid program");
    let m = program.models[0].clone();
    let model = interpret(&mut program, &m, &KernelOptions::default()).expect("kernels");
    let eval = EvalPath::build(&mut program, &m).expect("the eval path");
    (program, model, eval)
}

#[test]
fn the_checks_fail_on_wrong_results() {
    let pendulum = include_str!("../../models/pendulum.ocp");
    let swingup3 = include_str!("../../models/swingup3.ocp");
    // (model, corruption, compare with the eval path, what the failure names)
    let cases = [
        (pendulum, Corruption::NanXdot, true, "non-finite"),
        (pendulum, Corruption::JacobianB, true, "eval B against the kernel"),
        (pendulum, Corruption::JacobianB, false, "B[0][0]"),
        (swingup3, Corruption::JacobianB, false, "B[0][0]"),
        (swingup3, Corruption::JacobianA, false, "A[3][5]"),
        (swingup3, Corruption::MassMatrix, true, "eval M against the kernel"),
    ];
    for (src, how, with_eval, expect) in cases {
        let (_, model, eval) = load(src);
        let eval = if with_eval { Some(&eval) } else { None };
        let p = model.info().param_defaults.clone();
        let bad = Corrupt { inner: model, how };
        let mut ws = bad.workspace();
        let mut rng = Rng::new(1);
        let (x, u) = random_point(bad.info(), &mut rng);
        let mut t = Tally::default();
        match check_point(&bad, &mut ws, eval, &x, &u, &p, true, &mut t) {
            Err(e) => assert!(e.contains(expect), "{how:?}: {e} should mention {expect}"),
            Ok(()) => panic!("{how:?} went unnoticed"),
        }
        // and the same point passes unspoiled
        let good = &bad.inner;
        let mut ws = good.workspace();
        check_point(good, &mut ws, eval, &x, &u, &p, true, &mut t).expect("the model itself passes");
    }
}

/// Found by this fuzzer (pendulum_nogravity.ocp with `l = 0`): ẋ = (τ − b q̇ − m g l sin q)/(m l²)
/// is ±∞ at every state, and `Model::xdot` returned it as `Ok`. Non-finite results are now
/// `ModelError::NotFinite`, for free-form and mechanical models alike (here a damping of 1e308,
/// whose D q̇ overflows).
#[test]
fn non_finite_results_are_errors() {
    let free = "model p {\n  param m = 1, l = 0, b = 0.1\n  state q, qd\n  input tau in [-2, 2]\n  der q = qd\n  der qd = (tau - b*qd) / (m*l^2)\n}\n";
    let chain = "model c {\n  param b = 1e308\n  input tau[1]\n  gravity [0, 0, -9.81]\n  chain standard {\n    revolute { a = 0.5, alpha = 0, d = 0, theta = 0, mass = 1, com = [-0.25, 0, 0], inertia = [0, 0.02, 0.02], damping = b }\n  }\n  actuator torque(tau)\n}\n";
    for (src, x) in [(free, vec![0.3, 1.0]), (chain, vec![0.3, 5.0])] {
        let (_, model, _) = load(src);
        let p = model.info().param_defaults.clone();
        let mut ws = model.workspace();
        let (nx, nu) = (model.info().nx(), model.info().nu());
        let u = vec![0.5; nu];
        let mut xdot = vec![0.0; nx];
        let (mut a, mut b) = (vec![0.0; nx * nx], vec![0.0; nx * nu]);
        let not_finite = |r: Result<(), ModelError>| matches!(r, Err(ModelError::NotFinite { .. }));
        assert!(not_finite(model.xdot(&x, &u, &p, &mut xdot, &mut ws)), "{src}");
        assert!(not_finite(model.jacobians(&x, &u, &p, &mut xdot, &mut a, &mut b, &mut ws)), "{src}");
        if model.info().dof.is_some() {
            let mut qdd = vec![0.0; 1];
            assert!(not_finite(model.forward_dynamics(&x, &u, &p, &mut qdd, &mut ws)));
            // M, C q̇ and g are finite here
            let mut m = vec![0.0; 1];
            model.mass_matrix(&x[..1], &p, &mut m, &mut ws).expect("M");
        }
        let e = model.xdot(&x, &u, &p, &mut xdot, &mut ws).expect_err("not finite");
        assert!(e.to_string().contains("not finite"), "{e}");
        // a finite point of the same model is fine
        let p_ok: Vec<f64> = p.iter().map(|&v| if v == 0.0 { 0.5 } else { v.min(1.0) }).collect();
        model.xdot(&x, &u, &p_ok, &mut xdot, &mut ws).expect("finite");
        assert!(xdot.iter().all(|v| v.is_finite()));
    }
}
