//! The nonlinear optimal control problem every sampling, DDP and DP controller solves, and the
//! one definition of a rollout's cost.
//!
//! Over a horizon of `T` steps of length `dt`, from `x_0` and the last applied input `u_{−1}`:
//!
//! ```text
//! u_k     = clamp(u_k, lo_u, hi_u)                          (input bounds by clamping)
//! x_{k+1} = step(x_k, u_k)                                  (`substeps` steps of the integrator, u held)
//! J       = Σ_{k<T} [ ℓ(x_k, u_k, u_{k−1}, p, r) + ρ ‖viol(x_{k+1})‖² ] + ℓ_T(x_T, p, r)
//! ```
//!
//! where `viol` is the distance of each state outside its bounds (state bounds are penalties
//! with weight ρ = [`NonlinearProblem::state_penalty`]). A NaN or infinite cost counts as `+∞`
//! (worst), so a diverging rollout is never selected. Every rollout engine (CPU, GPU, linear)
//! implements exactly this; [`NonlinearProblem::rollout`] is its `f64` reference.

use super::compiled_cost::CompiledCost;
use super::error::MpcError;
use crate::discretize::{Integrator, Scheme};
use ocp_cas::TapeWorkspace;
use ocp_dsl::cost::CostKernels;
use ocp_runtime::model::Model;
use std::sync::Arc;

/// A nonlinear MPC problem: the model's discrete step, the cost, bounds and horizon.
#[derive(Clone, Debug)]
pub struct NonlinearProblem {
    /// Horizon T (steps).
    pub horizon: usize,
    /// Step length dt in seconds (the control period).
    pub dt: f64,
    /// Integration scheme of the discrete step.
    pub scheme: Scheme,
    /// Integrator steps per dt (the input is held over all of them).
    pub substeps: usize,
    /// Model parameters.
    pub params: Vec<f64>,
    /// References of the cost (the goal).
    pub references: Vec<f64>,
    /// Input bounds (enforced by clamping).
    pub input_bounds: Vec<(f64, f64)>,
    /// State bounds (penalized, ±∞ where none).
    pub state_bounds: Vec<(f64, f64)>,
    /// Weight ρ of the squared state-bound violation.
    pub state_penalty: f64,
    /// The cost's Tapes (interpreted, and the derivative Tapes DDP uses).
    pub cost: Arc<CostKernels>,
    /// The same cost compiled to Rust (a generated model's `cost_<problem>::Cost`), used in place
    /// of the interpreted stage and terminal Tapes when present.
    pub compiled_cost: Option<Arc<dyn CompiledCost>>,
}

/// A rolled-out trajectory.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// States x_0..x_T, row-major `(T + 1) × nx`.
    pub states: Vec<f64>,
    /// Inputs u_0..u_{T−1} as applied (clamped), row-major `T × nu`.
    pub inputs: Vec<f64>,
    /// J (`+∞` when not finite).
    pub cost: f64,
}

impl NonlinearProblem {
    /// A problem with RK4 (one step per dt), no state bounds and ρ = 1e4, the cost's default
    /// references and the given parameters and input bounds.
    pub fn new(
        cost: Arc<CostKernels>,
        horizon: usize,
        dt: f64,
        params: Vec<f64>,
        input_bounds: Vec<(f64, f64)>,
    ) -> NonlinearProblem {
        let nx = cost.nx;
        NonlinearProblem {
            horizon,
            dt,
            scheme: Scheme::Rk4,
            substeps: 1,
            params,
            references: cost.reference_defaults.clone(),
            input_bounds,
            state_bounds: vec![(f64::NEG_INFINITY, f64::INFINITY); nx],
            state_penalty: 1e4,
            cost,
            compiled_cost: None,
        }
    }

    /// States.
    pub fn nx(&self) -> usize {
        self.cost.nx
    }

    /// Inputs.
    pub fn nu(&self) -> usize {
        self.cost.nu
    }

    /// Checks sizes against `model` and the values (positive horizon, dt, finite data, lo ≤ hi).
    pub fn validate<M: Model>(&self, model: &M) -> Result<(), MpcError> {
        let info = model.info();
        let c = &self.cost;
        let dims = [
            ("states", info.nx(), c.nx),
            ("inputs", info.nu(), c.nu),
            ("parameters", info.np(), c.np),
            ("parameters", c.np, self.params.len()),
            ("references", c.nr, self.references.len()),
            ("input bounds", c.nu, self.input_bounds.len()),
            ("state bounds", c.nx, self.state_bounds.len()),
        ];
        for (what, expected, found) in dims {
            if expected != found {
                return Err(MpcError::Dimension { what, expected, found });
            }
        }
        if let Some(cc) = &self.compiled_cost {
            let want = (c.stage_inputs(), c.terminal_inputs());
            if cc.input_lengths() != want {
                return Err(MpcError::Setting(format!(
                    "the compiled cost of problem `{}` takes {:?} inputs, the problem's cost {want:?}",
                    cc.problem(),
                    cc.input_lengths()
                )));
            }
        }
        if self.horizon == 0 {
            return Err(MpcError::Setting("the horizon must be at least one step".into()));
        }
        if !(self.dt > 0.0) || !self.dt.is_finite() {
            return Err(MpcError::Setting(format!("the step must be positive and finite, not {}", self.dt)));
        }
        if self.substeps == 0 {
            return Err(MpcError::Setting("substeps must be at least 1".into()));
        }
        if !(self.state_penalty >= 0.0) || !self.state_penalty.is_finite() {
            return Err(MpcError::Setting("the state penalty must be finite and ≥ 0".into()));
        }
        if self.params.iter().chain(&self.references).any(|v| !v.is_finite()) {
            return Err(MpcError::NotFinite("parameters or references"));
        }
        for (what, bounds) in [("input", &self.input_bounds), ("state", &self.state_bounds)] {
            for (index, &(lo, hi)) in bounds.iter().enumerate() {
                if lo.is_nan() || hi.is_nan() || lo > hi {
                    return Err(MpcError::EmptyBound { what, index });
                }
            }
        }
        Ok(())
    }

    /// Replaces the references (the goal); a wrong length or a non-finite value is an error and
    /// leaves them unchanged.
    pub fn set_references(&mut self, r: &[f64]) -> Result<(), MpcError> {
        let nr = self.cost.nr;
        if r.len() != nr {
            return Err(MpcError::Dimension { what: "references", expected: nr, found: r.len() });
        }
        if r.iter().any(|v| !v.is_finite()) {
            return Err(MpcError::NotFinite("references"));
        }
        self.references.copy_from_slice(r);
        Ok(())
    }

    /// Clamps `u` into the input bounds in place (NaN becomes the midpoint of finite bounds, else 0).
    pub fn clamp_input(&self, u: &mut [f64]) {
        for (l, v) in u.iter_mut().enumerate().take(self.input_bounds.len()) {
            self.clamp_input_one(l, v);
        }
    }

    /// [`Self::clamp_input`] of input `l` alone.
    #[inline]
    pub fn clamp_input_one(&self, l: usize, v: &mut f64) {
        let (lo, hi) = self.input_bounds[l];
        if v.is_nan() {
            *v = if lo.is_finite() && hi.is_finite() { 0.5 * (lo + hi) } else { 0.0f64.clamp(lo, hi) };
        }
        *v = v.clamp(lo, hi);
    }

    /// The squared state-bound violation of `x`, weighted by ρ.
    pub fn state_violation(&self, x: &[f64]) -> f64 {
        let mut s = 0.0;
        for (&v, &(lo, hi)) in x.iter().zip(&self.state_bounds) {
            let d = if v < lo {
                lo - v
            } else if v > hi {
                v - hi
            } else {
                0.0
            };
            s += d * d;
        }
        self.state_penalty * s
    }

    /// One discrete step `x⁺ = step(x, u)` (`substeps` integrator steps).
    pub fn step<M: Model>(
        &self,
        model: &M,
        integrator: &mut Integrator,
        x: &[f64],
        u: &[f64],
        x_next: &mut [f64],
        ws: &mut M::Workspace,
    ) -> Result<(), ocp_runtime::ModelError> {
        let h = self.dt / self.substeps as f64;
        if self.substeps == 1 {
            return integrator.step(model, x, u, &self.params, h, x_next, ws);
        }
        let mut cur = x.to_vec();
        for _ in 0..self.substeps {
            integrator.step(model, &cur, u, &self.params, h, x_next, ws)?;
            cur.copy_from_slice(x_next);
        }
        Ok(())
    }

    /// Rolls out the input sequence `inputs` (row-major `T × nu`, clamped here) from `x0` with
    /// `u_prev` as u_{−1}: the reference implementation of the rollout cost in `f64`.
    pub fn rollout<M: Model>(
        &self,
        model: &M,
        x0: &[f64],
        u_prev: &[f64],
        inputs: &[f64],
        eval: &mut CostEvaluator,
    ) -> Result<Trajectory, MpcError> {
        let (nx, nu, t) = (self.nx(), self.nu(), self.horizon);
        if x0.len() != nx {
            return Err(MpcError::Dimension { what: "x0", expected: nx, found: x0.len() });
        }
        if u_prev.len() != nu {
            return Err(MpcError::Dimension { what: "previous input", expected: nu, found: u_prev.len() });
        }
        if inputs.len() != t * nu {
            return Err(MpcError::Dimension { what: "input sequence", expected: t * nu, found: inputs.len() });
        }
        let mut integrator = Integrator::new(self.scheme, nx);
        let mut ws = model.workspace();
        let mut states = vec![0.0; (t + 1) * nx];
        states[..nx].copy_from_slice(x0);
        let mut applied = inputs.to_vec();
        let mut cost = 0.0;
        let mut finite = true;
        for k in 0..t {
            let (done, rest) = states.split_at_mut((k + 1) * nx);
            let x = &done[k * nx..];
            let u = &mut applied[k * nu..(k + 1) * nu];
            self.clamp_input(u);
            let u = &applied[k * nu..(k + 1) * nu];
            let up = if k == 0 { u_prev } else { &applied[(k - 1) * nu..k * nu] };
            cost += eval.stage(x, u, up, self);
            let xn = &mut rest[..nx];
            if self.step(model, &mut integrator, x, u, xn, &mut ws).is_err() {
                finite = false;
                xn.fill(f64::NAN);
            }
            cost += self.state_violation(xn);
        }
        cost += eval.terminal(&states[t * nx..], self);
        if !finite || !cost.is_finite() {
            cost = f64::INFINITY;
        }
        Ok(Trajectory { states, inputs: applied, cost })
    }
}

/// The cost Tapes of a [`NonlinearProblem`] with their scratch memory (one per thread).
#[derive(Clone, Debug)]
pub struct CostEvaluator {
    cost: Arc<CostKernels>,
    stage_in: Vec<f64>,
    terminal_in: Vec<f64>,
    out: Vec<f64>,
    ws_stage: TapeWorkspace,
    ws_terminal: TapeWorkspace,
    ws_stage_d: Option<TapeWorkspace>,
    ws_terminal_d: Option<TapeWorkspace>,
}

impl CostEvaluator {
    /// Scratch for `cost`.
    pub fn new(cost: Arc<CostKernels>) -> CostEvaluator {
        let nz = cost.nx + cost.nu;
        CostEvaluator {
            stage_in: vec![0.0; cost.stage_inputs()],
            terminal_in: vec![0.0; cost.terminal_inputs()],
            out: vec![0.0; 1 + nz + nz * nz],
            ws_stage: cost.stage.workspace(),
            ws_terminal: cost.terminal.workspace(),
            ws_stage_d: cost.stage_derivatives.as_ref().map(|t| t.workspace()),
            ws_terminal_d: cost.terminal_derivatives.as_ref().map(|t| t.workspace()),
            cost,
        }
    }

    /// The cost this evaluates.
    pub fn kernels(&self) -> &CostKernels {
        &self.cost
    }

    fn fill_stage(&mut self, x: &[f64], u: &[f64], u_prev: &[f64], pb: &NonlinearProblem) {
        let c = &self.cost;
        let s = &mut self.stage_in;
        let (nx, nu, np) = (c.nx, c.nu, c.np);
        s[..nx].copy_from_slice(x);
        s[nx..nx + nu].copy_from_slice(u);
        s[nx + nu..nx + 2 * nu].copy_from_slice(u_prev);
        s[nx + 2 * nu..nx + 2 * nu + np].copy_from_slice(&pb.params);
        s[nx + 2 * nu + np..].copy_from_slice(&pb.references);
    }

    fn fill_terminal(&mut self, x: &[f64], pb: &NonlinearProblem) {
        let (nx, np) = (self.cost.nx, self.cost.np);
        let s = &mut self.terminal_in;
        s[..nx].copy_from_slice(x);
        s[nx..nx + np].copy_from_slice(&pb.params);
        s[nx + np..].copy_from_slice(&pb.references);
    }

    /// ℓ(x, u, u⁻, p, r) (NaN when the Tape fails).
    pub fn stage(&mut self, x: &[f64], u: &[f64], u_prev: &[f64], pb: &NonlinearProblem) -> f64 {
        self.fill_stage(x, u, u_prev, pb);
        if let Some(c) = &pb.compiled_cost {
            return c.stage(&self.stage_in);
        }
        let mut o = [0.0];
        match self.cost.stage.eval(&self.stage_in, &mut o, &mut self.ws_stage) {
            Ok(()) => o[0],
            Err(_) => f64::NAN,
        }
    }

    /// ℓ_T(x, p, r) (NaN when the Tape fails).
    pub fn terminal(&mut self, x: &[f64], pb: &NonlinearProblem) -> f64 {
        self.fill_terminal(x, pb);
        if let Some(c) = &pb.compiled_cost {
            return c.terminal(&self.terminal_in);
        }
        let mut o = [0.0];
        match self.cost.terminal.eval(&self.terminal_in, &mut o, &mut self.ws_terminal) {
            Ok(()) => o[0],
            Err(_) => f64::NAN,
        }
    }

    /// `[ℓ, ∇_z ℓ, ∇²_z ℓ]` with z = [x; u] (row-major Hessian) from the symbolic derivative
    /// Tape, or `None` when it was left out (then differentiate [`Self::stage`] numerically).
    pub fn stage_derivatives(&mut self, x: &[f64], u: &[f64], u_prev: &[f64], pb: &NonlinearProblem) -> Option<&[f64]> {
        self.fill_stage(x, u, u_prev, pb);
        let tape = self.cost.stage_derivatives.as_ref()?;
        let ws = self.ws_stage_d.as_mut()?;
        let n = tape.n_outputs();
        tape.eval(&self.stage_in, &mut self.out[..n], ws).ok()?;
        Some(&self.out[..n])
    }

    /// `[ℓ_T, ∇_x ℓ_T, ∇²_x ℓ_T]`, or `None` when the derivative Tape was left out.
    pub fn terminal_derivatives(&mut self, x: &[f64], pb: &NonlinearProblem) -> Option<&[f64]> {
        self.fill_terminal(x, pb);
        let tape = self.cost.terminal_derivatives.as_ref()?;
        let ws = self.ws_terminal_d.as_mut()?;
        let n = tape.n_outputs();
        tape.eval(&self.terminal_in, &mut self.out[..n], ws).ok()?;
        Some(&self.out[..n])
    }
}
