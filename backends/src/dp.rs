//! Dynamic programming by value iteration on a grid: the optimal-control baseline of
//! dissertation section 6.3.1 for one-degree-of-freedom systems with two states — an angle
//! (periodic with period 2π) and a velocity on a bounded range — and one input.
//!
//! The state space is an `n_a × n_v` grid: angles `q_i = i · 2π / n_a` (`i < n_a`, so the grid
//! wraps around), velocities evenly spaced over `[v_lo, v_hi]` (both ends included). The input
//! takes `action_levels` evenly spaced values within the problem's input bounds (both ends
//! included). For every node `s` and action `a` the discrete step of the [`NonlinearProblem`]
//! (`x⁺ = step(x_s, a)`) and its cost
//!
//! ```text
//! c(s, a) = ℓ(x_s, a, a, p, r) + ρ ‖viol(x⁺)‖²
//! ```
//!
//! (the stage cost with `prev(u) = u`, so rate terms vanish: the grid state carries no previous
//! input) are computed once and the next state stored as its bilinear interpolation cell: four
//! node indices and four weights (the angle wraps, the velocity is clamped to the range). Value
//! iteration then only gathers:
//!
//! ```text
//! V(s) ← min_a [ c(s, a) + γ Σ_k w_k(s, a) V(n_k(s, a)) ]
//! ```
//!
//! swept in place (Gauss–Seidel: nodes updated earlier in a sweep are used at once; the sweep
//! direction alternates, so values travel quickly both ways along the grid) from `V = 0` until
//! the largest change of a sweep is at most `tolerance` or `max_iterations` sweeps ran. With a
//! short step most of a next state's weight falls on the node itself; each action's self-loop is
//! solved in closed form once, `V = (c + γ Σ_{k≠s} w_k V_k) / (1 − γ w_s)`, which has the same
//! fixed point and needs several times fewer sweeps (90 for the pendulum swing-up of
//! `backends/tests/dp_pendulum.rs` on the default 200 × 201 grid).
//!
//! The default discount is γ = 1 (the undiscounted total cost, what section 6.4 compares):
//! with a cost that is zero only at a goal the controller can hold, the total cost is finite
//! and the iteration stops on the sup-norm change; γ < 1 is allowed for costs that never vanish.
//! The terminal cost of the problem is not used (the horizon is infinite).
//!
//! Online ([`DpController`], a [`Controller`]): from the measured continuous state, a one-step
//! lookahead over the same action levels with the interpolated value function,
//! `u = argmin_a c(x, a) + γ V̂(step(x, a))`, with the true next state rather than a grid node.
//! This chatters less than interpolating a grid policy (the section 6.4 remark about DP's
//! chattering between the torque extremes is what interpolating a bang-bang policy does).

use crate::control::{ControlStep, Controller, CostEvaluator, MpcError, MpcStatus, NonlinearProblem};
use crate::discretize::Integrator;
use ocp_runtime::model::Model;
use std::f64::consts::TAU;
use std::time::Instant;

/// Value of a node from which no action has a finite cost (kept finite so that a zero
/// interpolation weight times it is 0, not NaN).
pub const UNREACHABLE: f64 = 1e300;

/// Settings of the grid, the actions and the value iteration.
#[derive(Clone, Debug, PartialEq)]
pub struct DpSettings {
    /// Which state is the angle (period 2π): 0 or 1; the other one is the velocity. Default 0
    /// (mechanical state order `[q, q̇]`).
    pub angle_index: usize,
    /// Angle nodes `n_a` over one period (≥ 4; even puts both 0 and π on nodes). Default 200.
    pub angle_nodes: usize,
    /// Velocity nodes `n_v` over `velocity_range`, both ends included (≥ 2). Default 201.
    pub velocity_nodes: usize,
    /// The velocity range `[v_lo, v_hi]` of the grid (finite, `v_lo < v_hi`); next velocities
    /// outside it are clamped to it. Default `(−10, 10)`.
    pub velocity_range: (f64, f64),
    /// Number of evenly spaced input levels within the input bounds, both bounds included
    /// (≥ 2; the bounds must be finite). Default 11.
    pub action_levels: usize,
    /// Discount γ in (0, 1]. Default 1 (the undiscounted total cost).
    pub discount: f64,
    /// Largest number of value-iteration sweeps (≥ 1). Default 20 000.
    pub max_iterations: usize,
    /// Stop when no node's value changed by more than this in a sweep (> 0). Default 1e-6.
    pub tolerance: f64,
    /// Threads for the transition precomputation (0: all available). Default 0.
    pub threads: usize,
    /// When true, [`Controller::control`] also rolls the lookahead policy out over the problem's
    /// horizon and returns those inputs as the plan; when false (default) the plan is just the
    /// input applied now.
    pub plan_rollout: bool,
}

impl Default for DpSettings {
    fn default() -> Self {
        DpSettings {
            angle_index: 0,
            angle_nodes: 200,
            velocity_nodes: 201,
            velocity_range: (-10.0, 10.0),
            action_levels: 11,
            discount: 1.0,
            max_iterations: 20_000,
            tolerance: 1e-6,
            threads: 0,
            plan_rollout: false,
        }
    }
}

/// Most grid transitions (nodes × actions) allowed (about 2.2 GB of tables).
pub const MAX_TRANSITIONS: usize = 50_000_000;

impl DpSettings {
    /// Checks every setting (an out-of-range one is [`MpcError::Setting`]).
    pub fn validate(&self) -> Result<(), MpcError> {
        let bad = |s: String| Err(MpcError::Setting(s));
        if self.angle_index > 1 {
            return bad(format!("the angle index must be 0 or 1, not {}", self.angle_index));
        }
        if self.angle_nodes < 4 {
            return bad(format!("the DP grid needs at least 4 angle nodes, not {}", self.angle_nodes));
        }
        if self.velocity_nodes < 2 {
            return bad(format!("the DP grid needs at least 2 velocity nodes, not {}", self.velocity_nodes));
        }
        let (lo, hi) = self.velocity_range;
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return bad(format!("the velocity range must be finite with lo < hi, not [{lo}, {hi}]"));
        }
        if self.action_levels < 2 {
            return bad(format!("DP needs at least 2 action levels, not {}", self.action_levels));
        }
        let transitions =
            self.angle_nodes.checked_mul(self.velocity_nodes).and_then(|n| n.checked_mul(self.action_levels));
        if transitions.is_none_or(|t| t > MAX_TRANSITIONS) {
            return bad(format!(
                "the DP grid {} × {} with {} actions has more than {MAX_TRANSITIONS} transitions",
                self.angle_nodes, self.velocity_nodes, self.action_levels
            ));
        }
        if !(self.discount > 0.0 && self.discount <= 1.0) {
            return bad(format!("the discount must be in (0, 1], not {}", self.discount));
        }
        if self.max_iterations == 0 {
            return bad("DP needs at least 1 iteration".into());
        }
        if !(self.tolerance > 0.0 && self.tolerance.is_finite()) {
            return bad(format!("the DP tolerance must be positive and finite, not {}", self.tolerance));
        }
        Ok(())
    }
}

/// How the value iteration went.
#[derive(Clone, Debug, PartialEq)]
pub struct DpReport {
    /// Grid nodes `n_a · n_v`.
    pub nodes: usize,
    /// Action levels.
    pub actions: usize,
    /// Sweeps run.
    pub iterations: usize,
    /// Largest change of a node's value in the last sweep.
    pub residual: f64,
    /// Whether the residual reached the tolerance.
    pub converged: bool,
    /// Seconds to compute the transitions (dynamics steps, interpolation cells).
    pub transition_time_s: f64,
    /// Seconds to evaluate the stage costs of all transitions.
    pub cost_time_s: f64,
    /// Seconds of value iteration (the sweeps only).
    pub iteration_time_s: f64,
}

impl DpReport {
    /// Transitions, costs and sweeps together: the whole offline solve.
    pub fn total_time_s(&self) -> f64 {
        self.transition_time_s + self.cost_time_s + self.iteration_time_s
    }
}

/// The grid: node positions and bilinear interpolation.
#[derive(Clone, Debug)]
struct Grid {
    angle_index: usize,
    na: usize,
    nv: usize,
    v_lo: f64,
    dv: f64,
    da: f64,
}

impl Grid {
    fn new(s: &DpSettings) -> Grid {
        let (v_lo, v_hi) = s.velocity_range;
        Grid {
            angle_index: s.angle_index,
            na: s.angle_nodes,
            nv: s.velocity_nodes,
            v_lo,
            dv: (v_hi - v_lo) / (s.velocity_nodes - 1) as f64,
            da: TAU / s.angle_nodes as f64,
        }
    }

    fn nodes(&self) -> usize {
        self.na * self.nv
    }

    /// Node `s = j · n_a + i` as a state vector.
    fn state(&self, s: usize, x: &mut [f64]) {
        let (i, j) = (s % self.na, s / self.na);
        x[self.angle_index] = i as f64 * self.da;
        x[1 - self.angle_index] = self.v_lo + j as f64 * self.dv;
    }

    /// Bilinear cell of a finite state: node indices and weights (summing to 1).
    fn cell(&self, x: &[f64]) -> ([u32; 4], [f64; 4]) {
        let a = x[self.angle_index].rem_euclid(TAU) / self.da;
        let fl = a.floor();
        let i0 = (fl as usize) % self.na;
        let i1 = (i0 + 1) % self.na;
        let fa = (a - fl).clamp(0.0, 1.0);
        let v = ((x[1 - self.angle_index] - self.v_lo) / self.dv).clamp(0.0, (self.nv - 1) as f64);
        let j0 = (v.floor() as usize).min(self.nv - 2);
        let fv = (v - j0 as f64).clamp(0.0, 1.0);
        let (r0, r1) = (j0 * self.na, (j0 + 1) * self.na);
        let idx = [(r0 + i0) as u32, (r0 + i1) as u32, (r1 + i0) as u32, (r1 + i1) as u32];
        let w = [(1.0 - fa) * (1.0 - fv), fa * (1.0 - fv), (1.0 - fa) * fv, fa * fv];
        (idx, w)
    }

    fn interpolate(&self, v: &[f64], x: &[f64]) -> f64 {
        let (idx, w) = self.cell(x);
        gather(v, &idx, &w)
    }
}

/// Folds the node's own share of its next state into the update: for one action,
/// `V = c + γ (w_self V + Σ_{k ≠ self} w_k V_k)` solved for V is
/// `V = (c + γ Σ_{k ≠ self} w_k V_k) / (1 − γ w_self)`, which has the same fixed point but needs
/// no sweeps to settle the self-loop (with small steps most of a node's weight is its own).
/// Returns the indices, the weights `γ w_k / (1 − γ w_self)` (0 for the node itself) and the
/// scale `1 / (1 − γ w_self)` of the cost. An action that (all but) never leaves the node keeps its
/// plain self-loop (weights `γ w_k`, scale 1): dividing by `1 − γ w_self ≈ 0` would amplify rounding.
fn eliminate_self(s: usize, idx: [u32; 4], w: [f64; 4], gamma: f64) -> ([u32; 4], [f64; 4], f64) {
    // 1 − γ w_self = (1 − γ) + γ Σ_{k ≠ self} w_k, summed from the other weights so that the
    // scaled weights add up to 1 (γ = 1) to rounding, never to 1 + (rounding of 1 − w_self).
    let others: f64 = (0..4).filter(|&k| idx[k] as usize != s).map(|k| w[k]).sum();
    let rest = (1.0 - gamma) + gamma * others;
    if rest <= 1e-12 {
        // The action (all but) never leaves the node: keep the plain self-loop.
        return (idx, w.map(|v| gamma * v), 1.0);
    }
    let scale = 1.0 / rest;
    let mut out = [0.0; 4];
    for k in 0..4 {
        if idx[k] as usize != s {
            out[k] = gamma * w[k] * scale;
        }
    }
    (idx, out, scale)
}

#[inline]
fn gather(v: &[f64], idx: &[u32; 4], w: &[f64; 4]) -> f64 {
    w[0] * v[idx[0] as usize] + w[1] * v[idx[1] as usize] + w[2] * v[idx[2] as usize] + w[3] * v[idx[3] as usize]
}

/// The precomputed transitions of every (node, action), node-major.
#[derive(Clone, Debug, Default)]
struct Transitions {
    /// The interpolation nodes of x⁺.
    idx: Vec<[u32; 4]>,
    /// Their weights times γ / (1 − γ w_self), with the node's own weight w_self set to 0.
    w: Vec<[f64; 4]>,
    /// 1 / (1 − γ w_self) (1 where the self-loop is kept).
    scale: Vec<f64>,
    /// ρ ‖viol(x⁺)‖², `+∞` where the step failed or is not finite.
    penalty: Vec<f64>,
    /// (ℓ + penalty) · scale for the current references.
    cost: Vec<f64>,
}

fn threads(requested: usize, work: usize) -> usize {
    let n = if requested == 0 { std::thread::available_parallelism().map_or(1, |n| n.get()) } else { requested };
    n.clamp(1, work.max(1))
}

/// The DP baseline as a [`Controller`]: the value function of the problem on the grid and the
/// one-step lookahead policy.
pub struct DpController<M: Model> {
    model: M,
    problem: NonlinearProblem,
    settings: DpSettings,
    grid: Grid,
    actions: Vec<f64>,
    /// Action indices in the order the lookahead tries them (smallest |u| first, so ties go to
    /// the gentlest input).
    order: Vec<usize>,
    tr: Transitions,
    values: Vec<f64>,
    report: DpReport,
    integrator: Integrator,
    ws: M::Workspace,
    eval: CostEvaluator,
}

impl<M: Model> DpController<M> {
    /// Validates the problem (2 states, 1 input, finite input bounds) and the settings,
    /// precomputes the transitions and their costs and runs the value iteration.
    pub fn solve(model: M, problem: NonlinearProblem, settings: DpSettings) -> Result<Self, MpcError> {
        problem.validate(&model)?;
        settings.validate()?;
        if problem.nx() != 2 {
            return Err(MpcError::Dimension { what: "DP states", expected: 2, found: problem.nx() });
        }
        if problem.nu() != 1 {
            return Err(MpcError::Dimension { what: "DP inputs", expected: 1, found: problem.nu() });
        }
        let (lo, hi) = problem.input_bounds[0];
        if !(lo.is_finite() && hi.is_finite()) {
            return Err(MpcError::Setting(format!("DP needs finite input bounds, not [{lo}, {hi}]")));
        }
        let n = settings.action_levels;
        let actions: Vec<f64> =
            (0..n).map(|k| if k + 1 == n { hi } else { lo + (hi - lo) * k as f64 / (n - 1) as f64 }).collect();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| actions[a].abs().total_cmp(&actions[b].abs()));
        let grid = Grid::new(&settings);
        let integrator = Integrator::new(problem.scheme, 2);
        let ws = model.workspace();
        let eval = CostEvaluator::new(problem.cost.clone());
        let report = DpReport {
            nodes: grid.nodes(),
            actions: n,
            iterations: 0,
            residual: f64::INFINITY,
            converged: false,
            transition_time_s: 0.0,
            cost_time_s: 0.0,
            iteration_time_s: 0.0,
        };
        let mut dp = DpController {
            model,
            problem,
            settings,
            values: vec![0.0; grid.nodes()],
            grid,
            actions,
            order,
            tr: Transitions::default(),
            report,
            integrator,
            ws,
            eval,
        };
        dp.transitions()?;
        dp.costs();
        dp.iterate();
        Ok(dp)
    }

    /// Next states of every (node, action) as interpolation cells, and their penalties.
    fn transitions(&mut self) -> Result<(), MpcError> {
        let t0 = Instant::now();
        let na = self.actions.len();
        let total = self.grid.nodes() * na;
        let mut tr = Transitions {
            idx: vec![[0; 4]; total],
            w: vec![[0.0; 4]; total],
            scale: vec![0.0; total],
            penalty: vec![0.0; total],
            cost: vec![0.0; total],
        };
        let nodes = self.grid.nodes();
        let nt = threads(self.settings.threads, nodes);
        let per = nodes.div_ceil(nt);
        let (model, problem, grid, actions) = (&self.model, &self.problem, &self.grid, &self.actions);
        let gamma = self.settings.discount;
        let failures: Option<usize> = std::thread::scope(|scope| {
            let mut handles = Vec::new();
            let chunks = tr
                .idx
                .chunks_mut(per * na)
                .zip(tr.w.chunks_mut(per * na))
                .zip(tr.scale.chunks_mut(per * na))
                .zip(tr.penalty.chunks_mut(per * na));
            for (c, (((idx, w), scale), pen)) in chunks.enumerate() {
                handles.push(scope.spawn(move || {
                    let mut integrator = Integrator::new(problem.scheme, 2);
                    let mut ws = model.workspace();
                    let (mut x, mut xn) = ([0.0; 2], [0.0; 2]);
                    let mut failures = 0;
                    let rows = idx.iter_mut().zip(w.iter_mut()).zip(scale.iter_mut()).zip(pen.iter_mut());
                    for (k, (((idx, w), scale), pen)) in rows.enumerate() {
                        let (s, a) = (c * per + k / na, k % na);
                        grid.state(s, &mut x);
                        let ok = problem.step(model, &mut integrator, &x, &[actions[a]], &mut xn, &mut ws).is_ok();
                        if ok && xn.iter().all(|v| v.is_finite()) {
                            let (i, wt) = grid.cell(&xn);
                            (*idx, *w, *scale) = eliminate_self(s, i, wt, gamma);
                            *pen = problem.state_violation(&xn);
                        } else {
                            // A failed step: an infinite cost.
                            (*idx, *w, *scale) = ([s as u32; 4], [0.0; 4], 1.0);
                            *pen = f64::INFINITY;
                            failures += 1;
                        }
                    }
                    failures
                }));
            }
            // A worker that panicked (a model implementation bug) leaves its chunk unfilled.
            handles.into_iter().map(|h| h.join().ok()).sum::<Option<usize>>()
        });
        let Some(failures) = failures else {
            return Err(MpcError::WorkerPanicked);
        };
        if failures == total {
            return Err(MpcError::Diverged("the discrete step at every DP grid node"));
        }
        self.tr = tr;
        self.report.transition_time_s = t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// c(s, a) = ℓ(x_s, a, a) + penalty for the current references.
    fn costs(&mut self) {
        let t0 = Instant::now();
        let na = self.actions.len();
        let mut x = [0.0; 2];
        let tr = &mut self.tr;
        for (k, (c, (&pen, &scale))) in tr.cost.iter_mut().zip(tr.penalty.iter().zip(&tr.scale)).enumerate() {
            let (s, a) = (k / na, k % na);
            self.grid.state(s, &mut x);
            let u = [self.actions[a]];
            let l = self.eval.stage(&x, &u, &u, &self.problem);
            let v = l + pen;
            // NaN counts as +∞ (worst), as in every rollout.
            *c = if v.is_nan() { f64::INFINITY } else { v * scale };
        }
        self.report.cost_time_s = t0.elapsed().as_secs_f64();
    }

    /// Gauss–Seidel value iteration from V = 0.
    fn iterate(&mut self) {
        let t0 = Instant::now();
        let na = self.actions.len();
        let v = &mut self.values;
        v.fill(0.0);
        let tr = &self.tr;
        let (mut residual, mut iterations) = (f64::INFINITY, 0);
        let n = v.len();
        while iterations < self.settings.max_iterations {
            iterations += 1;
            residual = 0.0f64;
            // Alternate the sweep direction, so values travel both ways along the grid quickly.
            let forward = iterations % 2 == 1;
            for t in 0..n {
                let s = if forward { t } else { n - 1 - t };
                let mut best = UNREACHABLE;
                for k in s * na..(s + 1) * na {
                    let q = tr.cost[k] + gather(v, &tr.idx[k], &tr.w[k]);
                    if q < best {
                        best = q;
                    }
                }
                let d = (best - v[s]).abs();
                if d > residual {
                    residual = d;
                }
                v[s] = best;
            }
            if residual <= self.settings.tolerance {
                break;
            }
        }
        self.report.iterations = iterations;
        self.report.residual = residual;
        self.report.converged = residual <= self.settings.tolerance;
        self.report.iteration_time_s = t0.elapsed().as_secs_f64();
    }

    /// How the last value iteration went (sizes, sweeps, residual, times).
    pub fn report(&self) -> &DpReport {
        &self.report
    }

    /// The settings.
    pub fn settings(&self) -> &DpSettings {
        &self.settings
    }

    /// The problem (its references are the current goal).
    pub fn problem(&self) -> &NonlinearProblem {
        &self.problem
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The input levels, ascending.
    pub fn actions(&self) -> &[f64] {
        &self.actions
    }

    /// The value function on the grid, node `j · n_a + i` at angle `i · 2π / n_a` and velocity
    /// `v_lo + j (v_hi − v_lo) / (n_v − 1)`.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// V̂(x): the value function interpolated at `x` (NaN for a state of the wrong length or
    /// with non-finite entries).
    pub fn value(&self, x: &[f64]) -> f64 {
        if x.len() != 2 || !x.iter().all(|v| v.is_finite()) {
            return f64::NAN;
        }
        self.grid.interpolate(&self.values, x)
    }

    /// The lookahead at a finite state: the best action level and its value
    /// `c(x, u) + γ V̂(step(x, u))`; `None` when every action's step or cost fails.
    pub fn lookahead(&mut self, x: &[f64]) -> Option<(f64, f64)> {
        if x.len() != 2 || !x.iter().all(|v| v.is_finite()) {
            return None;
        }
        let gamma = self.settings.discount;
        let mut best: Option<(f64, f64)> = None;
        let mut xn = [0.0; 2];
        for &a in &self.order {
            let u = [self.actions[a]];
            if self.problem.step(&self.model, &mut self.integrator, x, &u, &mut xn, &mut self.ws).is_err()
                || !xn.iter().all(|v| v.is_finite())
            {
                continue;
            }
            let q = self.eval.stage(x, &u, &u, &self.problem)
                + self.problem.state_violation(&xn)
                + gamma * self.grid.interpolate(&self.values, &xn);
            if q.is_finite() && best.is_none_or(|(_, b)| q < b) {
                best = Some((u[0], q));
            }
        }
        best
    }

    /// The input applied on failure: 0 clamped into the input bounds.
    fn safe_input(&self) -> Vec<f64> {
        let mut u = vec![0.0];
        self.problem.clamp_input(&mut u);
        u
    }

    fn failed(&self, why: String, t0: Instant) -> ControlStep {
        ControlStep::failed(self.safe_input(), why, t0.elapsed().as_secs_f64())
    }
}

impl<M: Model> Controller for DpController<M> {
    fn name(&self) -> &str {
        "dp"
    }

    /// The lookahead input at `x`. The objective is the lookahead value, the estimated
    /// infinite-horizon cost-to-go from `x`; the plan is `[u]`, or with
    /// [`DpSettings::plan_rollout`] the greedy lookahead rollout over the problem's horizon.
    /// `solve_time_s` is the time of this online step (the offline solve is in
    /// [`DpController::report`]); `iterations` is 0 (nothing is iterated online). A state of the wrong length or with NaN/∞ entries fails with
    /// the safe input (0 clamped into the bounds).
    fn control(&mut self, x: &[f64]) -> ControlStep {
        let t0 = Instant::now();
        if x.len() != 2 {
            return self.failed(format!("the state has {} entries, expected 2", x.len()), t0);
        }
        if !x.iter().all(|v| v.is_finite()) {
            return self.failed("the state contains NaN or infinite values".into(), t0);
        }
        let Some((u, objective)) = self.lookahead(x) else {
            return self.failed("the model or cost failed for every action level".into(), t0);
        };
        let mut plan = vec![u];
        if self.settings.plan_rollout {
            let mut cur = [x[0], x[1]];
            let mut xn = [0.0; 2];
            for _ in 1..self.problem.horizon {
                let uk = [*plan.last().unwrap_or(&u)];
                if self.problem.step(&self.model, &mut self.integrator, &cur, &uk, &mut xn, &mut self.ws).is_err() {
                    break;
                }
                cur = xn;
                match self.lookahead(&cur) {
                    Some((un, _)) => plan.push(un),
                    None => break,
                }
            }
        }
        ControlStep {
            u: vec![u],
            status: MpcStatus::Solved,
            plan,
            objective,
            linearize_time_s: 0.0,
            assembly_time_s: 0.0,
            solve_time_s: t0.elapsed().as_secs_f64(),
            iterations: 0,
            solution: None,
        }
    }

    /// New references re-solve the value function for the new goal (the transitions are kept:
    /// only the costs and the value iteration are redone). Wrong length or non-finite values
    /// are an error and leave everything as it was.
    fn set_references(&mut self, r: &[f64]) -> Result<(), MpcError> {
        if r == self.problem.references.as_slice() {
            return Ok(());
        }
        self.problem.set_references(r)?;
        self.costs();
        self.iterate();
        Ok(())
    }

    /// Nothing to forget: the policy keeps no warm-start data.
    fn reset(&mut self) {}
}
