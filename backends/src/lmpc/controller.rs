//! The receding-horizon linear MPC controller (eq. 5.3 and the text after it): at each control
//! step, linearize the model about the measured state and the last applied input, discretize,
//! formulate, solve, and apply the plan's first input.
//!
//! Integral action (eq. 4.22) shifts the goal of chosen state components by the integrated
//! tracking error `k_i Σ (goal − x)`, optionally only while the combined error `Σ |goal − x|` over
//! those components is below a threshold (the dissertation's 0.4 rad rule, against overshoot).
//! The equation as printed, `q_goal,k+1 = q_goal,k + k_i (q_goal,k − q_k)`, has a fixed point at
//! `q_goal = q` wherever q settles, so it cannot remove an offset; the integrated error against
//! the *commanded* goal, used here, can.
//!
//! On a failed or infeasible solve the controller never returns NaN or panics: the status says
//! what happened (for an infeasible problem, the stage and constraint that cannot be met) and the
//! input is the last solved plan shifted by the steps since it was made, clamped to the bounds —
//! or, without one, the last input clamped.

use super::cost::CostSource;
use super::formulation::{solve, Formulation, Formulator};
use super::linearize::{linearize, Discretization};
use super::problem::MpcProblem;
use crate::control::{ControlStep, MpcError, MpcSolution, MpcStatus};
use crate::parameterize::InputParameterization;
use crate::qp::{solver_with, QpSolver, QpStatus, RowLabel, SolverOptions};
use ocp_runtime::model::Model;
use std::time::Instant;

/// Integral action on chosen goal components.
#[derive(Clone, Debug, PartialEq)]
pub struct IntegralAction {
    /// Gain k_i per control step.
    pub gain: f64,
    /// (goal index, state index) pairs: the goal entry is shifted by the error of that state.
    pub pairs: Vec<(usize, usize)>,
    /// Accumulate only while Σ|goal − x| over the pairs is below this (0.4 rad in the
    /// dissertation); `None`: always.
    pub activation: Option<f64>,
}

/// Controller settings.
#[derive(Clone, Debug, PartialEq)]
pub struct LinearMpcSettings {
    /// Horizon T.
    pub horizon: usize,
    /// Step dt in seconds.
    pub dt: f64,
    /// Input parameterization.
    pub parameterization: InputParameterization,
    /// QP formulation.
    pub formulation: Formulation,
    /// Solver name (`clarabel`, `boxqp`, or `auto`: boxqp where it applies and finishes, else
    /// clarabel).
    pub solver: String,
    /// Solver tolerance and iteration limit (solver defaults where `None`).
    pub solver_options: SolverOptions,
    /// Continuous-to-discrete method.
    pub discretization: Discretization,
    /// Bounds on each state at steps 1..T.
    pub state_bounds: Vec<(f64, f64)>,
    /// Bounds on each input.
    pub input_bounds: Vec<(f64, f64)>,
    /// Integral action.
    pub integral: Option<IntegralAction>,
    /// Re-linearize every this many steps (1: every step; the QP matrices are reused between).
    pub relinearize_every: usize,
}

/// The controller.
pub struct LinearMpc<M: Model> {
    model: M,
    params: Vec<f64>,
    settings: LinearMpcSettings,
    cost: CostSource,
    formulator: Formulator,
    solver: Box<dyn QpSolver>,
    ws: M::Workspace,
    last_u: Vec<f64>,
    /// The last solved plan and how many steps ago it was made.
    last_plan: Option<(Vec<f64>, usize)>,
    last_knots: Option<Vec<f64>>,
    dynamics: Option<super::problem::AffineDynamics>,
    steps_since_linearization: usize,
    integral: Vec<f64>,
}

impl<M: Model> LinearMpc<M> {
    /// A controller for `model` with parameters `params`.
    pub fn new(model: M, params: Vec<f64>, cost: CostSource, settings: LinearMpcSettings) -> Result<Self, MpcError> {
        let (nx, nu, np) = (model.info().nx(), model.info().nu(), model.info().np());
        if params.len() != np {
            return Err(MpcError::Dimension { what: "parameters", expected: np, found: params.len() });
        }
        if settings.state_bounds.len() != nx {
            return Err(MpcError::Dimension { what: "state bounds", expected: nx, found: settings.state_bounds.len() });
        }
        if settings.input_bounds.len() != nu {
            return Err(MpcError::Dimension { what: "input bounds", expected: nu, found: settings.input_bounds.len() });
        }
        // A NaN or empty bound would reach `f64::clamp`, which panics on it.
        for (what, bounds) in [("state", &settings.state_bounds), ("input", &settings.input_bounds)] {
            if let Some(index) = bounds.iter().position(|&(lo, hi)| lo.is_nan() || hi.is_nan() || lo > hi) {
                return Err(MpcError::EmptyBound { what, index });
            }
        }
        if let Some(ia) = &settings.integral {
            if let Some(&(g, s)) =
                ia.pairs.iter().find(|&&(g, s)| s >= nx || cost.goal_len().is_some_and(|n| g >= n) || g >= nx + nu)
            {
                return Err(MpcError::Setting(format!("integral action pair (goal {g}, state {s}) is out of range")));
            }
        }
        memory_estimate(nx, nu, &settings)?;
        let solver = make_solver(&settings)?;
        let ws = model.workspace();
        Ok(LinearMpc {
            formulator: Formulator::new(settings.formulation),
            solver,
            ws,
            last_u: vec![0.0; nu],
            last_plan: None,
            last_knots: None,
            dynamics: None,
            steps_since_linearization: 0,
            integral: Vec::new(),
            model,
            params,
            settings,
            cost,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &LinearMpcSettings {
        &self.settings
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// Sets the input applied before the next step (u_{−1}); clamped to bounds.
    pub fn set_last_input(&mut self, u: &[f64]) {
        if u.len() == self.last_u.len() {
            self.last_u = self.clamp(u);
        }
    }

    /// Forgets plans, linearizations and the integrator.
    pub fn reset(&mut self) {
        self.last_plan = None;
        self.last_knots = None;
        self.dynamics = None;
        self.integral.clear();
        self.last_u.iter_mut().for_each(|v| *v = 0.0);
    }

    fn clamp(&self, u: &[f64]) -> Vec<f64> {
        u.iter()
            .zip(&self.settings.input_bounds)
            .map(|(&v, &(lo, hi))| {
                let v = if v.is_finite() { v } else { 0.0 };
                let v = v.clamp(lo.min(hi), hi.max(lo));
                if v.is_finite() {
                    v
                } else {
                    0.0f64.clamp(lo, hi)
                }
            })
            .collect()
    }

    /// The safe input: the last plan shifted, clamped; else the last input clamped.
    fn safe_input(&self) -> Vec<f64> {
        let nu = self.last_u.len();
        if let Some((plan, age)) = &self.last_plan {
            let steps = plan.len() / nu.max(1);
            if steps > 0 {
                let k = (*age + 1).min(steps - 1);
                return self.clamp(&plan[k * nu..(k + 1) * nu]);
            }
        }
        self.clamp(&self.last_u)
    }

    /// The goal with integral action applied (and the integrator advanced).
    fn integrated_goal(&mut self, x: &[f64], goal: &[f64]) -> Vec<f64> {
        let mut g = goal.to_vec();
        let Some(ia) = &self.settings.integral else { return g };
        if self.integral.len() != ia.pairs.len() {
            self.integral = vec![0.0; ia.pairs.len()];
        }
        let err: Vec<f64> = ia.pairs.iter().map(|&(gi, si)| goal.get(gi).copied().unwrap_or(0.0) - x[si]).collect();
        let combined: f64 = err.iter().map(|e| e.abs()).sum();
        if ia.activation.is_none_or(|a| combined < a) {
            for (acc, e) in self.integral.iter_mut().zip(&err) {
                *acc += ia.gain * e;
            }
        }
        for (&(gi, _), acc) in ia.pairs.iter().zip(&self.integral) {
            if let Some(v) = g.get_mut(gi) {
                *v += acc;
            }
        }
        g
    }

    fn fallback(&mut self, status: MpcStatus, t_lin: f64, sol: Option<MpcSolution>) -> ControlStep {
        let u = self.safe_input();
        if let Some((_, age)) = self.last_plan.as_mut() {
            *age += 1;
        }
        self.last_u = u.clone();
        let (assembly, solve, iters) =
            sol.as_ref().map(|s| (s.assembly_time_s, s.solve_time_s, s.iterations)).unwrap_or((0.0, 0.0, 0));
        ControlStep {
            u,
            status,
            plan: Vec::new(),
            objective: f64::NAN,
            linearize_time_s: t_lin,
            assembly_time_s: assembly,
            solve_time_s: solve,
            iterations: iters,
            solution: sol,
        }
    }

    /// One control step from the measured state `x` towards `goal` (see [`CostSource`]).
    pub fn step(&mut self, x: &[f64], goal: &[f64]) -> ControlStep {
        let (nx, nu) = (self.model.info().nx(), self.model.info().nu());
        if x.len() != nx {
            return self.fallback(
                MpcStatus::Failed(format!("the state has {} entries, expected {nx}", x.len())),
                0.0,
                None,
            );
        }
        if x.iter().any(|v| !v.is_finite()) {
            return self.fallback(
                MpcStatus::Failed("the measured state contains NaN or infinite values".into()),
                0.0,
                None,
            );
        }
        let t0 = Instant::now();
        let every = self.settings.relinearize_every.max(1);
        if self.dynamics.is_none() || self.steps_since_linearization >= every {
            let u_lin = self.last_u.clone();
            match linearize(
                &self.model,
                x,
                &u_lin,
                &self.params,
                self.settings.dt,
                self.settings.discretization,
                &mut self.ws,
            ) {
                Ok(d) => {
                    self.dynamics = Some(d);
                    self.steps_since_linearization = 0;
                }
                Err(e) => return self.fallback(MpcStatus::Failed(e.to_string()), t0.elapsed().as_secs_f64(), None),
            }
        }
        self.steps_since_linearization += 1;
        let t_lin = t0.elapsed().as_secs_f64();
        let goal = self.integrated_goal(x, goal);
        let horizon = self.settings.horizon;
        let cost = match self.cost.cost(nx, nu, horizon, &goal) {
            Ok(c) => c,
            Err(e) => return self.fallback(MpcStatus::Failed(e.to_string()), t_lin, None),
        };
        let Some(dynamics) = self.dynamics.clone() else {
            return self.fallback(MpcStatus::Failed("no linearization".into()), t_lin, None);
        };
        let pr = MpcProblem {
            dynamics,
            cost,
            horizon,
            x0: x.to_vec(),
            u_prev: self.last_u.clone(),
            state_bounds: self.settings.state_bounds.clone(),
            input_bounds: self.settings.input_bounds.clone(),
            parameterization: self.settings.parameterization,
        };
        let warm = self.last_knots.clone();
        let sol = match solve(&pr, &mut self.formulator, self.solver.as_mut(), warm.as_deref()) {
            Ok(s) => s,
            Err(e) => return self.fallback(MpcStatus::Failed(e.to_string()), t_lin, None),
        };
        match &sol.status {
            QpStatus::Solved | QpStatus::AlmostSolved
                if sol.plan.iter().all(|v| v.is_finite()) && !sol.plan.is_empty() =>
            {
                let u = self.clamp(&sol.plan[..nu]);
                self.last_u = u.clone();
                self.last_plan = Some((sol.plan.clone(), 0));
                self.last_knots = Some(sol.knots.clone());
                let status = if sol.status == QpStatus::AlmostSolved {
                    MpcStatus::NotConverged("the QP solver reached reduced accuracy only (almost solved)".into())
                } else {
                    MpcStatus::Solved
                };
                ControlStep {
                    u,
                    status,
                    plan: sol.plan.clone(),
                    objective: sol.objective,
                    linearize_time_s: t_lin,
                    assembly_time_s: sol.assembly_time_s,
                    solve_time_s: sol.solve_time_s,
                    iterations: sol.iterations,
                    solution: Some(sol),
                }
            }
            QpStatus::Infeasible(rows) => {
                let mut rows = rows.clone();
                rows.sort_by_key(|r| match r {
                    RowLabel::StateBound { stage, .. } => (0, *stage),
                    RowLabel::InputBound { stage, .. } => (1, *stage),
                    RowLabel::Dynamics { stage, .. } => (2, *stage),
                    RowLabel::Variable(i) => (3, *i),
                });
                self.fallback(MpcStatus::Infeasible { constraints: rows }, t_lin, Some(sol))
            }
            other => {
                let why = format!("the {} solver: {other}", self.solver.name());
                self.fallback(MpcStatus::Failed(why), t_lin, Some(sol))
            }
        }
    }
}

/// Refuses settings whose QP arrays would pass `MAX_CONTROLLER_BYTES`, before any is made: Φ
/// (T × p) in every formulation; the condensed formulation's S ((T + 1) nx × p nu) and P
/// ((p nu)²); the sparse and partial ones' stage blocks and their factorization, about
/// T (nx + nu)² a few times over.
fn memory_estimate(nx: usize, nu: usize, s: &LinearMpcSettings) -> Result<(), MpcError> {
    let t = s.horizon as f64;
    let p = crate::parameterize::free_inputs(s.parameterization, s.horizon) as f64;
    let (nx, nu) = (nx as f64, nu as f64);
    let qp = match s.formulation {
        Formulation::Condensed => (t + 1.0) * nx * p * nu + 2.0 * (p * nu).powi(2),
        Formulation::Sparse | Formulation::Partial(_) => 4.0 * (t + 1.0) * (nx + nu).powi(2),
    };
    crate::control::check_memory(
        &format!("the {} QP MPC", s.formulation.name()),
        t * p + qp,
        "the horizon or the number of knots (or use the sparse formulation)",
    )
}

fn make_solver(s: &LinearMpcSettings) -> Result<Box<dyn QpSolver>, MpcError> {
    solver_with(&s.solver, &s.solver_options).ok_or_else(|| {
        MpcError::Setting(format!("unknown QP solver `{}` (use {})", s.solver, crate::qp::SOLVER_NAMES.join(", ")))
    })
}

/// [`LinearMpc`] behind the [`Controller`](crate::control::Controller) interface: the goal of
/// [`LinearMpc::step`] is held as the controller's references.
pub struct LinearMpcController<M: Model> {
    mpc: LinearMpc<M>,
    goal: Vec<f64>,
}

impl<M: Model> LinearMpcController<M> {
    /// `mpc` steering towards `goal` (see [`CostSource`] for its length).
    pub fn new(mpc: LinearMpc<M>, goal: Vec<f64>) -> Self {
        LinearMpcController { mpc, goal }
    }

    /// The wrapped controller.
    pub fn mpc(&self) -> &LinearMpc<M> {
        &self.mpc
    }
}

impl<M: Model> crate::control::Controller for LinearMpcController<M> {
    fn name(&self) -> &str {
        "qp"
    }

    fn control(&mut self, x: &[f64]) -> ControlStep {
        self.mpc.step(x, &self.goal)
    }

    fn set_references(&mut self, r: &[f64]) -> Result<(), MpcError> {
        if let Some(n) = self.mpc.cost.goal_len() {
            if r.len() != n {
                return Err(MpcError::Dimension { what: "references", expected: n, found: r.len() });
            }
        }
        if r.iter().any(|v| !v.is_finite()) {
            return Err(MpcError::NotFinite("the references"));
        }
        self.goal = r.to_vec();
        Ok(())
    }

    fn reset(&mut self) {
        self.mpc.reset();
    }

    fn set_last_input(&mut self, u: &[f64]) {
        self.mpc.set_last_input(u);
    }
}
