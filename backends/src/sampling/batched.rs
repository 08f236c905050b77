//! The CPU engine's batched nonlinear path: [`LANES`] individuals rolled out together on SIMD
//! lanes ([`Lanes`]) — the model's lane ẋ ([`Model::xdot_lanes`]), the integrators' shared
//! arithmetic ([`advance`]), and the problem's compiled cost on lanes, or else its cost Tapes
//! interpreted once per instruction for all lanes ((`ocp_cas::Tape::eval_in`)). It computes the rollout cost of [`crate::control::NonlinearProblem`]
//! exactly as the one-by-one path does, up to the rounding of the lane sin, cos and atan2 (a few
//! ulp of the platform's). A group in which some lane's step fails (a mass matrix that is not
//! positive definite, typically after a lane diverged) is redone one by one by the caller.

use super::batch::{phi_bands, RolloutBatch};
use crate::discretize::advance;
use ocp_cas::Registers;
use ocp_runtime::lanes::{Lanes, LANES};
use ocp_runtime::rt::Real;
use ocp_runtime::{Model, ModelError};

/// Per-thread scratch of the batched path, for one batch's problem.
pub(crate) struct LaneScratch {
    k: [Vec<Lanes>; 4],
    y: Vec<Lanes>,
    x: Vec<Lanes>,
    xn: Vec<Lanes>,
    model_ws: Vec<Lanes>,
    /// Clamped inputs of the group, `T × nu` lane vectors.
    inputs: Vec<Lanes>,
    /// The group's knots side by side (`p × nu` lane vectors).
    knots: Vec<Lanes>,
    /// Φ's row bands.
    bands: Vec<(usize, usize)>,
    /// One lane's state.
    lane_x: Vec<f64>,
    params: Vec<Lanes>,
    u_prev: Vec<Lanes>,
    /// `[x, u, u⁻, p, r]` and `[x, p, r]`, the cost Tapes' inputs (p and r filled once).
    stage_in: Vec<Lanes>,
    terminal_in: Vec<Lanes>,
    stage_regs: Registers<Lanes>,
    terminal_regs: Registers<Lanes>,
}

impl LaneScratch {
    /// Scratch for `b`'s problem (parameters, references and u₋₁ filled in).
    pub(crate) fn new(b: &RolloutBatch<'_>) -> LaneScratch {
        let pb = b.problem;
        let c = &pb.cost;
        let (nx, nu, t) = (pb.nx(), pb.nu(), pb.horizon);
        let splat = |v: &[f64]| v.iter().map(|&v| Lanes::splat(v)).collect::<Vec<_>>();
        let pr = splat(&[pb.params.as_slice(), pb.references.as_slice()].concat());
        let mut stage_in = vec![Lanes::ZERO; nx + 2 * nu];
        stage_in.extend_from_slice(&pr);
        let mut terminal_in = vec![Lanes::ZERO; nx];
        terminal_in.extend_from_slice(&pr);
        LaneScratch {
            k: std::array::from_fn(|_| vec![Lanes::ZERO; nx]),
            y: vec![Lanes::ZERO; nx],
            x: vec![Lanes::ZERO; nx],
            xn: vec![Lanes::ZERO; nx],
            model_ws: Vec::new(),
            inputs: vec![Lanes::ZERO; t * nu],
            knots: vec![Lanes::ZERO; b.knots * nu],
            bands: phi_bands(b.phi, b.knots),
            lane_x: vec![0.0; nx],
            params: splat(&pb.params),
            u_prev: splat(b.u_prev),
            stage_in,
            terminal_in,
            stage_regs: Registers::new(&c.stage),
            terminal_regs: Registers::new(&c.terminal),
        }
    }
}

/// Writes the costs of individuals `first..first + out.len()` (at most [`LANES`]) of `b` into
/// `out`; `false` when a lane's step failed (then nothing is written: redo them one by one).
/// The model must have [`Model::has_lanes`]. Runs with AVX2 where the CPU has it
/// ([`ocp_runtime::lanes::accelerated`]).
pub(crate) fn rollout_lanes<M: Model>(
    model: &M,
    b: &RolloutBatch<'_>,
    first: usize,
    out: &mut [f64],
    s: &mut LaneScratch,
) -> bool {
    ocp_runtime::lanes::accelerated(Group { model, b, first, out, inputs: None, s })
}

/// [`rollout_lanes`] for individuals `first..first + count` that also writes the inputs each
/// one applied (clamped, with `b`'s feedback: its closed-loop inputs), `T × nu` per individual,
/// into `inputs`; `false` as for [`rollout_lanes`].
pub(crate) fn closed_loop_inputs_lanes<M: Model>(
    model: &M,
    b: &RolloutBatch<'_>,
    first: usize,
    count: usize,
    inputs: &mut [f64],
    s: &mut LaneScratch,
) -> bool {
    let mut costs = [0.0; LANES];
    let out = &mut costs[..count];
    ocp_runtime::lanes::accelerated(Group { model, b, first, out, inputs: Some(inputs), s })
}

/// [`rollout_lanes`]' arguments, as work for [`ocp_runtime::lanes::accelerated`].
struct Group<'a, 'b, M> {
    model: &'a M,
    b: &'a RolloutBatch<'b>,
    first: usize,
    out: &'a mut [f64],
    inputs: Option<&'a mut [f64]>,
    s: &'a mut LaneScratch,
}

impl<M: Model> ocp_runtime::lanes::Job for Group<'_, '_, M> {
    type Output = bool;

    #[inline(always)]
    fn run(self) -> bool {
        let ok = rollout_group(self.model, self.b, self.first, self.out, self.s);
        if let Some(inputs) = self.inputs {
            let per = self.b.problem.horizon * self.b.problem.nu();
            for (l, one) in inputs.chunks_exact_mut(per).take(self.out.len()).enumerate() {
                for (v, u) in one.iter_mut().zip(&self.s.inputs) {
                    *v = u.0[l];
                }
            }
        }
        ok
    }
}

/// [`rollout_lanes`]' body, inlined into its vector-feature context.
#[inline(always)]
fn rollout_group<M: Model>(
    model: &M,
    b: &RolloutBatch<'_>,
    first: usize,
    out: &mut [f64],
    s: &mut LaneScratch,
) -> bool {
    let pb = b.problem;
    let (nx, nu, t) = (pb.nx(), pb.nu(), pb.horizon);
    let count = out.len();
    debug_assert!((1..=LANES).contains(&count));
    // the group's inputs, lane l = individual first + l (the last one repeated to fill the
    // lanes): the knots side by side, interpolated over Φ's row bands and clamped on lanes, with
    // the same sums in the same order as `RolloutBatch::inputs_of`
    let per = b.knots * nu;
    for l in 0..LANES {
        let i = first + l.min(count - 1);
        for (v, &u) in s.knots.iter_mut().zip(&b.population[i * per..(i + 1) * per]) {
            v.0[l] = u;
        }
    }
    for k in 0..t {
        let (lo, hi) = s.bands[k];
        let o = &mut s.inputs[k * nu..(k + 1) * nu];
        o.fill(Lanes::ZERO);
        for j in lo..hi {
            let c = b.phi[k * b.knots + j];
            if c != 0.0 {
                let c = Lanes::splat(c);
                for (v, &kn) in o.iter_mut().zip(&s.knots[j * nu..(j + 1) * nu]) {
                    *v += c * kn;
                }
            }
        }
        clamp_lanes(pb, o);
    }
    for (x, &v) in s.x.iter_mut().zip(b.x0) {
        *x = Lanes::splat(v);
    }
    let dof = model.info().dof.unwrap_or(0);
    let h = Lanes::splat(pb.dt / pb.substeps as f64);
    let bounded = pb.state_bounds.iter().any(|&(lo, hi)| lo.is_finite() || hi.is_finite());
    let mut j = Lanes::ZERO;
    let mut o = [Lanes::ZERO];
    for k in 0..t {
        if let Some(fb) = &b.feedback {
            // `RolloutFeedback::apply` and the clamp on lanes (K and x̄ are the same in every lane)
            let gains = &fb.gains[k * nu * nx..(k + 1) * nu * nx];
            let nominal = &fb.states[k * nx..(k + 1) * nx];
            let u = &mut s.inputs[k * nu..(k + 1) * nu];
            for (v, row) in u.iter_mut().zip(gains.chunks_exact(nx)) {
                for j in 0..nx {
                    *v += Lanes::splat(row[j]) * (s.x[j] - Lanes::splat(nominal[j]));
                }
            }
            clamp_lanes(pb, u);
        }
        let u = &s.inputs[k * nu..(k + 1) * nu];
        let up = if k == 0 { &s.u_prev[..] } else { &s.inputs[(k - 1) * nu..k * nu] };
        s.stage_in[..nx].copy_from_slice(&s.x);
        s.stage_in[nx..nx + nu].copy_from_slice(u);
        s.stage_in[nx + nu..nx + 2 * nu].copy_from_slice(up);
        j += match &pb.compiled_cost {
            Some(c) => c.stage_lanes(&s.stage_in),
            None => {
                pb.cost.stage.eval_in(&s.stage_in, &mut o, &mut s.stage_regs);
                o[0]
            }
        };
        for sub in 0..pb.substeps {
            if sub > 0 {
                std::mem::swap(&mut s.x, &mut s.xn);
            }
            let (params, ws) = (&s.params, &mut s.model_ws);
            let step = advance(pb.scheme, dof, &s.x, h, &mut s.k, &mut s.y, &mut s.xn, |y, dx| {
                model.xdot_lanes(y, u, params, dx, ws).unwrap_or_else(|| {
                    Err(ModelError::Unsupported { model: model.info().name.clone(), what: "lane ẋ" })
                })
            });
            if step.is_err() {
                return false;
            }
        }
        if bounded {
            for l in 0..LANES {
                for (v, x) in s.lane_x.iter_mut().zip(&s.xn) {
                    *v = x.0[l];
                }
                j.0[l] += pb.state_violation(&s.lane_x);
            }
        }
        std::mem::swap(&mut s.x, &mut s.xn);
        if !j.0.iter().any(|v| v.is_finite()) {
            break;
        }
    }
    if j.0.iter().any(|v| v.is_finite()) {
        s.terminal_in[..nx].copy_from_slice(&s.x);
        j += match &pb.compiled_cost {
            Some(c) => c.terminal_lanes(&s.terminal_in),
            None => {
                pb.cost.terminal.eval_in(&s.terminal_in, &mut o, &mut s.terminal_regs);
                o[0]
            }
        };
    }
    for (l, c) in out.iter_mut().enumerate() {
        let v = j.0[l];
        *c = if v.is_finite() { v } else { f64::INFINITY };
    }
    true
}

/// [`crate::control::NonlinearProblem::clamp_input`] of every lane of `u`.
#[inline(always)]
fn clamp_lanes(pb: &crate::control::NonlinearProblem, u: &mut [Lanes]) {
    for (a, v) in u.iter_mut().enumerate().take(pb.input_bounds.len()) {
        for l in 0..LANES {
            pb.clamp_input_one(a, &mut v.0[l]);
        }
    }
}
