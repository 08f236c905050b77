//! iLQR/DDP model predictive control: the DDP MPC baseline of dissertation section 6.3.2,
//! derived in its Appendix C.3.
//!
//! Each control step optimizes the inputs of a [`NonlinearProblem`] (the same discrete step,
//! cost, bounds and horizon as the sampling and DP controllers) by iterating
//!
//! 1. the derivatives along the nominal trajectory: the exact Jacobians `f_x`, `f_u` of the
//!    discrete step ([`discrete_jacobians`]: chain rule through the integrator's stages), and
//!    the cost's gradient and Hessian in z = [x; u] from the problem's symbolic derivative Tapes
//!    ([`CostEvaluator::stage_derivatives`], central differences of the value Tapes where those
//!    were left out or are not finite), plus the state-bound penalty ρ‖viol(x)‖² (gradient
//!    2ρ·viol, Hessian 2ρ on the violated states);
//! 2. the backward pass of eqs. C.52–C.55 with **Gauss–Newton** dynamics (no second
//!    derivatives of the step: this is Appendix C.3.1's iLQR, not full DDP), Q_uu regularized
//!    by μI;
//! 3. a forward rollout `u = ū + α k + K (x − x̄)`, inputs clamped into their bounds, with a
//!    backtracking line search on α accepting a decrease of at least `armijo` times the
//!    predicted one.
//!
//! Input bounds are handled in one of two ways ([`DdpConstraint`]): `BoxQp` solves the small
//! box-constrained QP of each stage in the backward pass (projected Newton,
//! [`ProjectedNewton`](crate::qp::ProjectedNewton), feedback only on the free inputs —
//! control-limited DDP), `Clamp` is the chapter's clamping method (unconstrained
//! backward pass, inputs saturated in the forward rollout).
//!
//! The rate terms of the cost: the stage Tapes take u⁻ (= `prev(u)`, the previous step's input)
//! but their derivatives are in z = [x; u] only, so in the backward pass u⁻ is held fixed at the
//! nominal previous input (u⁻ of stage 0 is the last applied input, [`DdpMpc::set_last_input`]);
//! the coupling of a rate term into the previous step is therefore left out of the gradient. The
//! line search always measures the exact cost, rate terms included.
//!
//! The controller ([`DdpMpc`]) warm-starts every solve from the last plan shifted by one step
//! (last input repeated); the first solve (and the first after [`Controller::reset`] or a failed
//! step without plan) starts cold from zero inputs clamped into the bounds.

mod jacobian;
mod settings;
mod solver;

pub use jacobian::{discrete_jacobians, StepJacobianScratch};
pub use settings::{DdpConstraint, DdpSettings};

use crate::control::{ControlStep, Controller, CostEvaluator, MpcError, MpcStatus, NonlinearProblem};
use ocp_runtime::model::Model;
pub(crate) use solver::DdpCore;
use std::time::Instant;

/// The iLQR/DDP receding-horizon controller (see the [module](self) documentation).
pub struct DdpMpc<M: Model> {
    model: M,
    problem: NonlinearProblem,
    settings: DdpSettings,
    eval: CostEvaluator,
    ws: M::Workspace,
    core: DdpCore,
    /// u⁻ of the first stage: the last applied input.
    last_u: Vec<f64>,
    /// The last plan (`T × nu`), the warm start of the next step.
    plan: Option<Vec<f64>>,
}

impl<M: Model> DdpMpc<M> {
    /// A controller for `model` on `problem` (checked by [`NonlinearProblem::validate`]) with
    /// `settings` (checked by [`DdpSettings::validate`]). u⁻ starts at zero clamped into the bounds.
    pub fn new(model: M, problem: NonlinearProblem, settings: DdpSettings) -> Result<Self, MpcError> {
        problem.validate(&model)?;
        settings.validate()?;
        let (nx, nu) = (problem.nx(), problem.nu());
        let mut last_u = vec![0.0; nu];
        problem.clamp_input(&mut last_u);
        Ok(DdpMpc {
            eval: CostEvaluator::new(problem.cost.clone()),
            ws: model.workspace(),
            core: DdpCore::new(nx, nu, problem.horizon, &problem),
            model,
            problem,
            settings,
            last_u,
            plan: None,
        })
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The problem being solved.
    pub fn problem(&self) -> &NonlinearProblem {
        &self.problem
    }

    /// The settings.
    pub fn settings(&self) -> &DdpSettings {
        &self.settings
    }

    /// The last plan u_0..u_{T−1} (row-major `T × nu`, clamped), `None` before the first step
    /// and after [`Controller::reset`].
    pub fn plan(&self) -> Option<&[f64]> {
        self.plan.as_deref()
    }

    /// Sets u⁻, the previous input seen by the first stage's cost (`prev(u)`). It is also set
    /// to the returned input by every control step. Wrong length or non-finite values are an
    /// error; the value is clamped into the bounds.
    pub fn set_last_input(&mut self, u: &[f64]) -> Result<(), MpcError> {
        let nu = self.problem.nu();
        if u.len() != nu {
            return Err(MpcError::Dimension { what: "last input", expected: nu, found: u.len() });
        }
        if u.iter().any(|v| !v.is_finite()) {
            return Err(MpcError::NotFinite("last input"));
        }
        self.last_u.copy_from_slice(u);
        self.problem.clamp_input(&mut self.last_u);
        Ok(())
    }

    /// The last plan shifted by one step (its last input repeated), or `None` without a plan.
    fn shifted_plan(&self) -> Option<Vec<f64>> {
        let nu = self.problem.nu();
        let plan = self.plan.as_ref()?;
        let mut s = plan[nu.min(plan.len())..].to_vec();
        let last = plan[plan.len() - nu..].to_vec();
        s.extend_from_slice(&last);
        for u in s.chunks_mut(nu.max(1)) {
            self.problem.clamp_input(u);
        }
        Some(s)
    }

    /// A safe input after a failure: the first input of the shifted plan, else zeros, clamped;
    /// the shifted plan stays as the next warm start.
    fn fail(&mut self, reason: String, start: Instant) -> ControlStep {
        let nu = self.problem.nu();
        let shifted = self.shifted_plan();
        let mut u = match &shifted {
            Some(s) => s[..nu].to_vec(),
            None => vec![0.0; nu],
        };
        self.problem.clamp_input(&mut u);
        if shifted.is_some() {
            self.plan = shifted;
        }
        self.last_u.copy_from_slice(&u);
        ControlStep::failed(u, reason, start.elapsed().as_secs_f64())
    }
}

impl<M: Model> Controller for DdpMpc<M> {
    fn name(&self) -> &str {
        "ddp"
    }

    fn set_last_input(&mut self, u: &[f64]) {
        let _ = DdpMpc::set_last_input(self, u);
    }

    fn control(&mut self, x: &[f64]) -> ControlStep {
        let start = Instant::now();
        let (nx, nu, t) = (self.problem.nx(), self.problem.nu(), self.problem.horizon);
        if x.len() != nx {
            return self.fail(format!("the state has {} entries, expected {nx}", x.len()), start);
        }
        if x.iter().any(|v| !v.is_finite()) {
            return self.fail("the state contains NaN or infinite values".into(), start);
        }
        if !self.core.fits(&self.problem) {
            self.core = DdpCore::new(nx, nu, t, &self.problem);
        }
        let warm = self.shifted_plan();
        let cold = || vec![0.0; t * nu];
        let (mut iterations, mut initial) = match warm {
            Some(w) => (self.settings.iterations, w),
            None => (self.settings.cold_iterations, cold()),
        };
        let pb = &self.problem;
        let u_prev = self.last_u.clone();
        let mut j = f64::INFINITY;
        for attempt in 0..2 {
            self.core.us.copy_from_slice(&initial);
            j = self.core.rollout_nominal(&self.model, pb, &mut self.eval, &mut self.ws, x, &u_prev);
            if j.is_finite() || attempt == 1 {
                break;
            }
            // The warm start diverges: start cold instead.
            initial = cold();
            iterations = self.settings.cold_iterations;
        }
        if !j.is_finite() {
            return self.fail("the rollout of the initial inputs is not finite (model failure)".into(), start);
        }
        let info = match self.core.solve(
            &self.model,
            pb,
            &mut self.eval,
            &mut self.ws,
            x,
            &u_prev,
            iterations,
            &self.settings,
        ) {
            Ok(info) => info,
            Err(reason) => return self.fail(reason, start),
        };
        let plan = self.core.us.clone();
        let objective = match pb.rollout(&self.model, x, &u_prev, &plan, &mut self.eval) {
            Ok(tr) => tr.cost,
            Err(e) => return self.fail(e.to_string(), start),
        };
        let mut u = plan[..nu].to_vec();
        pb.clamp_input(&mut u);
        self.last_u.copy_from_slice(&u);
        self.plan = Some(plan.clone());
        let n = info.iterations;
        let iterations = format!("{n} iteration{}", if n == 1 { "" } else { "s" });
        let status = if info.converged {
            MpcStatus::Solved
        } else if info.regularization_limit {
            MpcStatus::NotConverged(format!(
                "the regularization passed its maximum after {iterations} (no descent step found)"
            ))
        } else {
            MpcStatus::NotConverged(format!("stopped after {iterations} without meeting the tolerance"))
        };
        ControlStep {
            u,
            status,
            plan,
            objective,
            linearize_time_s: 0.0,
            assembly_time_s: 0.0,
            solve_time_s: start.elapsed().as_secs_f64(),
            iterations: info.iterations,
            solution: None,
        }
    }

    fn set_references(&mut self, r: &[f64]) -> Result<(), MpcError> {
        self.problem.set_references(r)
    }

    fn reset(&mut self) {
        self.plan = None;
    }
}
