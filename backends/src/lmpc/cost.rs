//! Where the quadratic cost of a controller comes from: tracking weights (eq. 5.3 with the rate
//! term of eq. 4.19), or a `.ocp` problem's own cost compiled to its quadratic form by
//! `ocp_dsl::quadratic` (stage and terminal Tapes of the parameters and references).

use super::problem::{QuadraticCost, TrackingWeights};
use crate::control::MpcError;
use ocp_cas::Tape;

/// A cost whose matrices are fixed and whose linear terms follow a goal.
#[derive(Clone, Debug)]
pub enum CostSource {
    /// Tracking weights; the goal is `x_ref` (nx) or `[x_ref; u_ref]` (nx + nu).
    Tracking(TrackingWeights),
    /// A problem's compiled quadratic form; the goal is the problem's references (in order).
    Compiled(CompiledCost),
}

/// The quadratic form of a `.ocp` problem's cost (see `ocp_dsl::quadratic`).
#[derive(Clone, Debug)]
pub struct CompiledCost {
    /// `stage(p, r) → [ℓ(0), ∇ℓ(0), H]` over `w = [x; u; u⁻]`.
    pub stage: Tape,
    /// `terminal(p, r) → [ℓ_T(0), ∇ℓ_T(0), H_T]`.
    pub terminal: Tape,
    /// Model parameters of the Tapes' first inputs.
    pub params: Vec<f64>,
    /// Number of references.
    pub nr: usize,
}

impl CostSource {
    /// The length of the goal vector this source expects (`None`: either nx or nx + nu).
    pub fn goal_len(&self) -> Option<usize> {
        match self {
            CostSource::Tracking(_) => None,
            CostSource::Compiled(c) => Some(c.nr),
        }
    }

    /// The cost over `horizon` steps towards `goal`.
    pub fn cost(&self, nx: usize, nu: usize, horizon: usize, goal: &[f64]) -> Result<QuadraticCost, MpcError> {
        if goal.iter().any(|v| !v.is_finite()) {
            return Err(MpcError::NotFinite("the goal"));
        }
        match self {
            CostSource::Tracking(w) => {
                let (x_ref, u_ref) = if goal.len() == nx {
                    (goal.to_vec(), vec![0.0; nu])
                } else if goal.len() == nx + nu {
                    (goal[..nx].to_vec(), goal[nx..].to_vec())
                } else if goal.len() == (horizon + 1) * nx {
                    (goal.to_vec(), vec![0.0; nu])
                } else {
                    return Err(MpcError::Dimension { what: "goal", expected: nx, found: goal.len() });
                };
                Ok(QuadraticCost::tracking(w, nx, nu, horizon, &x_ref, &u_ref))
            }
            CostSource::Compiled(c) => c.cost(nx, nu, horizon, goal),
        }
    }
}

impl CompiledCost {
    fn eval(tape: &Tape, params: &[f64], goal: &[f64]) -> Result<Vec<f64>, MpcError> {
        let mut ins = params.to_vec();
        ins.extend_from_slice(goal);
        if ins.len() != tape.n_inputs() {
            return Err(MpcError::Dimension {
                what: "cost parameters and references",
                expected: tape.n_inputs(),
                found: ins.len(),
            });
        }
        let out = tape.eval_vec(&ins).map_err(MpcError::Tape)?;
        if out.iter().any(|v| !v.is_finite()) {
            return Err(MpcError::NotFinite("the cost's quadratic form at these parameters"));
        }
        Ok(out)
    }

    /// The cost over `horizon` steps for references `goal`.
    pub fn cost(&self, nx: usize, nu: usize, horizon: usize, goal: &[f64]) -> Result<QuadraticCost, MpcError> {
        if goal.len() != self.nr {
            return Err(MpcError::Dimension { what: "references", expected: self.nr, found: goal.len() });
        }
        let nw = nx + 2 * nu;
        let s = Self::eval(&self.stage, &self.params, goal)?;
        let tm = Self::eval(&self.terminal, &self.params, goal)?;
        if s.len() != 1 + nw + nw * nw || tm.len() != 1 + nx + nx * nx {
            return Err(MpcError::Dimension { what: "cost Tape outputs", expected: 1 + nw + nw * nw, found: s.len() });
        }
        let h = &s[1 + nw..];
        let at = |i: usize, j: usize| h[i * nw + j];
        for i in 0..nx {
            for j in nx..nw {
                if at(i, j) != 0.0 {
                    return Err(MpcError::Setting(
                        "the stage cost couples states and inputs (a cross term x·u); the QP formulations need them \
                         separate"
                            .into(),
                    ));
                }
            }
        }
        let block = |r0: usize, c0: usize, n: usize, m: usize| -> Vec<f64> {
            (0..n).flat_map(|i| (0..m).map(move |j| (i, j))).map(|(i, j)| at(r0 + i, c0 + j)).collect()
        };
        let t = horizon;
        let g = &s[1..1 + nw];
        let mut gx = Vec::with_capacity((t + 1) * nx);
        let mut gu = Vec::with_capacity(t * nu);
        let mut gd = Vec::with_capacity(t * nu);
        for _ in 0..t {
            gx.extend_from_slice(&g[..nx]);
            gu.extend_from_slice(&g[nx..nx + nu]);
            gd.extend_from_slice(&g[nx + nu..]);
        }
        gx.extend_from_slice(&tm[1..1 + nx]);
        Ok(QuadraticCost {
            hxx: block(0, 0, nx, nx),
            huu: block(nx, nx, nu, nu),
            hud: block(nx, nx + nu, nu, nu),
            hdd: block(nx + nu, nx + nu, nu, nu),
            ht: tm[1 + nx..].to_vec(),
            gx,
            gu,
            gd,
            c: t as f64 * s[0] + tm[0],
        })
    }
}
