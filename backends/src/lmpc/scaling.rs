//! The chapter-5 solve-time study (section 5.4.6): n-link planar robots moving in the plane
//! perpendicular to gravity (1 kg, 0.25 m links, b = 0.01), |τ| ≤ 2 N m, Q = 1 on positions and
//! 0.01 on velocities (to k = T, eq. 5.3), R = 10⁻³ I, dt = 0.01, linearized about a random
//! initial state at rest and discretized exactly (zero-order hold), towards a random goal at rest.
//! Used by the criterion bench and by `ocp experiment qp-scaling`.

use super::formulation::{solve, Formulation, Formulator};
use super::linearize::{linearize, Discretization};
use super::problem::{diagonal, MpcProblem, QuadraticCost, TrackingWeights};
use crate::interpreter::interpret;
use crate::parameterize::InputParameterization;
use crate::qp::solver_by_name;
use ocp_dsl::kernels::KernelOptions;
use ocp_runtime::model::Model;

/// One random problem of the study.
#[derive(Clone, Debug)]
pub struct Case {
    /// Links.
    pub n: usize,
    /// Horizon.
    pub horizon: usize,
    /// Knots.
    pub knots: usize,
    /// The QP data (tracking the goal, linearized at x_0).
    pub problem: MpcProblem,
    /// The goal state.
    pub goal: Vec<f64>,
    /// The weights.
    pub weights: TrackingWeights,
}

/// A small deterministic generator (SplitMix64), so every run draws the same cases.
#[derive(Clone, Debug)]
pub struct SplitMix(pub u64);

impl SplitMix {
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The study's weights for `n` links.
pub fn weights(n: usize) -> TrackingWeights {
    let mut q = vec![1.0; n];
    q.extend(vec![0.01; n]);
    TrackingWeights { q: diagonal(&q), r: diagonal(&vec![1e-3; n]), r_delta: vec![0.0; n * n], qt: diagonal(&q) }
}

/// Builds `count` random cases for `n` links from the text of `models/nlink_planar.ocp`.
pub fn planar_cases(
    source: &str,
    n: usize,
    horizon: usize,
    knots: usize,
    count: usize,
    seed: u64,
) -> Result<Vec<Case>, String> {
    let mut program = ocp_dsl::check_source_with(source, &[("n".to_string(), n as f64)])
        .program
        .ok_or_else(|| "nlink_planar.ocp does not check".to_string())?;
    let m = program.models.first().cloned().ok_or("no model")?;
    let model = interpret(&mut program, &m, &KernelOptions::default()).map_err(|e| e.to_string())?;
    let p = model.info().param_defaults.clone();
    let mut ws = model.workspace();
    let mut rng = SplitMix(seed ^ (n as u64) << 32 ^ horizon as u64);
    let pi = std::f64::consts::PI;
    let w = weights(n);
    let mut cases = Vec::new();
    for _ in 0..count {
        let mut x0: Vec<f64> = (0..n).map(|_| pi * (2.0 * rng.uniform() - 1.0)).collect();
        x0.extend(vec![0.0; n]);
        let mut goal: Vec<f64> = (0..n).map(|_| pi * (2.0 * rng.uniform() - 1.0)).collect();
        goal.extend(vec![0.0; n]);
        let u0 = vec![0.0; n];
        let dynamics =
            linearize(&model, &x0, &u0, &p, 0.01, Discretization::ZeroOrderHold, &mut ws).map_err(|e| e.to_string())?;
        let problem = MpcProblem {
            cost: QuadraticCost::tracking(&w, 2 * n, n, horizon, &goal, &u0),
            dynamics,
            horizon,
            x0,
            u_prev: u0.clone(),
            state_bounds: vec![(f64::NEG_INFINITY, f64::INFINITY); 2 * n],
            input_bounds: vec![(-2.0, 2.0); n],
            parameterization: InputParameterization::LinearKnots(knots),
        };
        cases.push(Case { n, horizon, knots, problem, goal, weights: w.clone() });
    }
    Ok(cases)
}

/// Medians over repeated solves of one case.
#[derive(Clone, Debug)]
pub struct Timing {
    /// Median seconds to build the QP.
    pub assembly_s: f64,
    /// Median seconds in the solver.
    pub solve_s: f64,
    /// J of the solution.
    pub objective: f64,
    /// Solver iterations.
    pub iterations: usize,
    /// Status word.
    pub status: String,
    /// The first input.
    pub u0: Vec<f64>,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

/// Times `repeats` fresh builds and solves of `pr` (new formulator and solver each time, so
/// nothing is reused: the cold cost of one control step with a new linearization).
pub fn time_cold(pr: &MpcProblem, formulation: Formulation, solver: &str, repeats: usize) -> Result<Timing, String> {
    let (mut asm, mut sol_t, mut last) = (Vec::new(), Vec::new(), None);
    for _ in 0..repeats.max(1) {
        let mut f = Formulator::new(formulation);
        let mut s = solver_by_name(solver).ok_or_else(|| format!("unknown solver {solver}"))?;
        let sol = solve(pr, &mut f, s.as_mut(), None).map_err(|e| e.to_string())?;
        asm.push(sol.assembly_time_s);
        sol_t.push(sol.solve_time_s);
        last = Some(sol);
    }
    timing(asm, sol_t, last, pr.dynamics.nu)
}

fn timing(
    mut asm: Vec<f64>,
    mut sol_t: Vec<f64>,
    last: Option<crate::control::MpcSolution>,
    nu: usize,
) -> Result<Timing, String> {
    let sol = last.ok_or("no solve")?;
    Ok(Timing {
        assembly_s: median(&mut asm),
        solve_s: median(&mut sol_t),
        objective: sol.objective,
        iterations: sol.iterations,
        status: sol.status.word().into(),
        u0: sol.plan.iter().take(nu).copied().collect(),
    })
}

/// Times `repeats` solves where only x_0 changes between them (the same linearization): the
/// condensed formulation reuses S and P, the sparse ones update values in place.
pub fn time_warm(pr: &MpcProblem, formulation: Formulation, solver: &str, repeats: usize) -> Result<Timing, String> {
    let mut f = Formulator::new(formulation);
    let mut s = solver_by_name(solver).ok_or_else(|| format!("unknown solver {solver}"))?;
    let mut pr = pr.clone();
    solve(&pr, &mut f, s.as_mut(), None).map_err(|e| e.to_string())?;
    let mut asm = Vec::new();
    let mut sol_t = Vec::new();
    let mut last = None;
    let x0 = pr.x0.clone();
    for r in 0..repeats.max(1) {
        for (i, v) in pr.x0.iter_mut().enumerate() {
            *v = x0[i] + 1e-3 * ((r * 7 + i) as f64).sin();
        }
        let sol = solve(&pr, &mut f, s.as_mut(), None).map_err(|e| e.to_string())?;
        asm.push(sol.assembly_time_s);
        sol_t.push(sol.solve_time_s);
        last = Some(sol);
    }
    timing(asm, sol_t, last, pr.dynamics.nu)
}
