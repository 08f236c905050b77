//! The affine (EMPC, Algorithm 1) path of the CPU rollout engine: `x⁺ = A x + B u + w` for a
//! whole population, with a quadratic cost summed as quadratic forms (or the interpreted cost).
//!
//! Each thread takes a block of the population and rolls it out chunk by chunk (a chunk is 4 or
//! 8 individuals, one per SIMD lane) through all T steps with register-blocked kernels
//! (`super::affine_kernels`), compiled for AVX2 + FMA when the CPU has them.

#![allow(clippy::needless_range_loop)] // index loops over states, inputs and steps read like the equations

use super::affine_kernels::{rollout_block, Block, Isa, Plan, Quad};
use super::batch::RolloutBatch;
use crate::control::{CostEvaluator, MpcError, NonlinearProblem};
use crate::lmpc::AffineDynamics;
use ocp_cas::{Tape, TapeWorkspace};
use ocp_dsl::quadratic::QuadraticCostKernels;
use rayon::prelude::*;
use std::cell::RefCell;

/// What a batch needs besides the per-thread scratch, kept between batches (per calling thread)
/// so that a batch allocates nothing once the sizes have been seen.
#[derive(Default)]
struct BatchScratch {
    plan: Plan,
    pr: Vec<f64>,
    stage: Vec<f64>,
    terminal: Vec<f64>,
    stage_ws: Option<(Tape, TapeWorkspace)>,
    terminal_ws: Option<(Tape, TapeWorkspace)>,
}

thread_local! {
    /// The batch scratch of the calling thread (taken out while a batch runs, so that a nested
    /// batch on the same thread, through rayon's work stealing, simply gets a fresh one).
    static BATCH: RefCell<BatchScratch> = RefCell::default();
    /// The chunk buffer of a worker thread.
    static CHUNKS: RefCell<Vec<f64>> = const { RefCell::new(Vec::new()) };
}

/// The affine path of [`CpuEngine`](super::CpuEngine): the population is split into one block
/// per thread (`threads`), each a whole number of chunks.
pub(crate) fn affine_batch(
    b: &RolloutBatch<'_>,
    d: &AffineDynamics,
    quadratic: Option<&QuadraticCostKernels>,
    threads: usize,
    costs: &mut [f64],
) -> Result<(), MpcError> {
    affine_batch_with(Isa::detect(), b, d, quadratic, threads, costs)
}

/// [`affine_batch`] with the kernels of `isa`.
fn affine_batch_with(
    isa: Isa,
    b: &RolloutBatch<'_>,
    d: &AffineDynamics,
    quadratic: Option<&QuadraticCostKernels>,
    threads: usize,
    costs: &mut [f64],
) -> Result<(), MpcError> {
    let pb = b.problem;
    let (nx, nu) = (pb.nx(), pb.nu());
    let mut s = BATCH.with(|c| c.take());
    let forms = match quadratic {
        Some(q) if q.nx == nx && q.nu == nu => {
            s.pr.clear();
            s.pr.extend(pb.params.iter().chain(&pb.references));
            let nw = nx + 2 * nu;
            s.stage.resize(1 + nw + nw * nw, 0.0);
            s.terminal.resize(1 + nx + nx * nx, 0.0);
            eval_form(&q.stage, &s.pr, &mut s.stage, &mut s.stage_ws)?;
            eval_form(&q.terminal, &s.pr, &mut s.terminal, &mut s.terminal_ws)?;
            true
        }
        _ => false,
    };
    let forms = forms.then_some((&s.stage[..], &s.terminal[..]));
    plan(&mut s.plan, isa, b, d, forms);
    let plan = &s.plan;
    let n = costs.len();
    let width = isa.width();
    let block = n.div_ceil(threads.max(1)).div_ceil(width).max(1) * width;
    costs.par_chunks_mut(block).enumerate().for_each_init(
        || (!plan.quadratic).then(|| CostEvaluator::new(pb.cost.clone())),
        |eval, (c, out)| {
            let mut buf = CHUNKS.with(|c| c.take());
            rollout_block(isa, plan, b, c * block, out, &mut buf, eval.as_mut());
            CHUNKS.with(|c| c.replace(buf));
        },
    );
    BATCH.with(|c| c.replace(s));
    Ok(())
}

/// Evaluates a cost form's Tape, reusing the workspace of the last Tape seen (a workspace holds
/// its Tape's constants, so it is kept only for an equal Tape).
fn eval_form(tape: &Tape, pr: &[f64], out: &mut [f64], ws: &mut Option<(Tape, TapeWorkspace)>) -> Result<(), MpcError> {
    if ws.as_ref().is_none_or(|(t, _)| t != tape) {
        *ws = Some((tape.clone(), tape.workspace()));
    }
    let (_, w) = ws.as_mut().expect("set above");
    tape.eval(pr, out, w).map_err(MpcError::Tape)
}

/// Fills `plan` for batch `b`: `[A B]` cut into row blocks for `isa`, Φ's non-zeros, the bounds
/// and the cost forms `[c, g, H]` (stage over `(x, u, u_prev)`, terminal over x) mapped to chunk
/// rows.
fn plan(plan: &mut Plan, isa: Isa, b: &RolloutBatch<'_>, d: &AffineDynamics, forms: Option<(&[f64], &[f64])>) {
    let pb: &NonlinearProblem = b.problem;
    let (nx, nu, t, p) = (pb.nx(), pb.nu(), pb.horizon, b.knots);
    (plan.nx, plan.nu, plan.t, plan.p) = (nx, nu, t, p);
    // row blocks of as even a size as the registers allow
    let nb = nx.div_ceil(isa.max_rows()).max(1);
    plan.blocks.clear();
    plan.mt.clear();
    let mut r0 = 0;
    for i in 0..nb {
        let rows = nx / nb + usize::from(i < nx % nb);
        if rows == 0 {
            continue;
        }
        plan.blocks.push(Block { r0, rows, off: plan.mt.len() });
        for k in 0..nx + nu {
            for r in r0..r0 + rows {
                plan.mt.push(if k < nx { d.a[r * nx + k] } else { d.b[r * nu + k - nx] });
            }
        }
        r0 += rows;
    }
    plan.w.clear();
    plan.w.extend_from_slice(&d.w);
    plan.phi_at.clear();
    plan.phi.clear();
    for k in 0..t {
        plan.phi_at.push(plan.phi.len());
        for j in 0..p {
            let c = b.phi[k * p + j];
            if c != 0.0 {
                plan.phi.push((j, c));
            }
        }
    }
    plan.phi_at.push(plan.phi.len());
    plan.u_lo.clear();
    plan.u_hi.clear();
    plan.u_nan.clear();
    for l in 0..nu {
        let (lo, hi) = pb.input_bounds[l];
        let mut sub = f64::NAN;
        pb.clamp_input_one(l, &mut sub);
        plan.u_lo.push(lo);
        plan.u_hi.push(hi);
        plan.u_nan.push(sub);
    }
    plan.bounded = pb.state_bounds.iter().any(|&(lo, hi)| lo.is_finite() || hi.is_finite());
    plan.x_lo.clear();
    plan.x_hi.clear();
    for r in 0..nx {
        let (lo, hi) = pb.state_bounds.get(r).copied().unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
        plan.x_lo.push(lo);
        plan.x_hi.push(hi);
    }
    plan.rho = pb.state_penalty;
    plan.quadratic = forms.is_some();
    if let Some((stage, terminal)) = forms {
        let nw = nx + 2 * nu;
        for parity in 0..2 {
            let (xr, ur, upr) = (plan.x_row(parity), plan.u_row(parity), plan.u_row(1 - parity));
            let map = |i: usize| {
                if i < nx {
                    xr + i
                } else if i < nx + nu {
                    ur + i - nx
                } else {
                    upr + i - nx - nu
                }
            };
            let mut q = std::mem::take(&mut plan.stage[parity]);
            quad_form(&mut q, stage, nw, map);
            plan.stage[parity] = q;
        }
        let xr = plan.x_row(t & 1);
        let mut q = std::mem::take(&mut plan.terminal);
        quad_form(&mut q, terminal, nx, |i| xr + i);
        plan.terminal = q;
    }
}

/// The form `[c, g, H]` (H row-major `nw × nw`) as a [`Quad`] over chunk rows `map(i)`: only
/// the non-zeros of g and of the symmetrized upper triangle of H.
fn quad_form(q: &mut Quad, form: &[f64], nw: usize, map: impl Fn(usize) -> usize) {
    let (c, g, h) = (form[0], &form[1..1 + nw], &form[1 + nw..1 + nw + nw * nw]);
    q.c = c;
    q.diag.clear();
    q.rows.clear();
    q.ent.clear();
    for r in 0..nw {
        let dr = 0.5 * h[r * nw + r];
        let coupled = (r + 1..nw).any(|cc| h[r * nw + cc] + h[cc * nw + r] != 0.0);
        if !coupled {
            if g[r] != 0.0 || dr != 0.0 {
                q.diag.push((map(r), g[r], dr));
            }
            continue;
        }
        let start = q.ent.len();
        if dr != 0.0 {
            q.ent.push((map(r), dr));
        }
        for cc in r + 1..nw {
            let v = 0.5 * (h[r * nw + cc] + h[cc * nw + r]);
            if v != 0.0 {
                q.ent.push((map(cc), v));
            }
        }
        q.rows.push((map(r), g[r], start, q.ent.len()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parameterize::{interpolation_matrix, InputParameterization};
    use crate::sampling::batch::BatchDynamics;
    use crate::sampling::rng::Stream;
    use std::sync::Arc;

    /// nx = 5, nu = 3: sizes that are no multiple of the chunk widths or row blocks.
    const SRC: &str = "model m {
  state x[5]
  input u[3]
  der x = [x[1], x[2], x[3], x[4], u[0] + u[1] + u[2]]
}
problem p for m {
  horizon 9
  step 0.1
  reference g = 0.4
  minimize (x[0] - g)^2 + 0.5*x[1]^2 + 0.25*(x[0] - x[2])^2 + 0.1*x[3]*x[4] + 0.1*u[0]^2 + 0.2*u[1]^2 + 0.3*(u[2] - prev(u[2]))^2 + 0.05*x[4]*u[1] - 0.3*u[0]
  terminal 2*(x[0] - g)^2 + x[1]^2 + 0.5*(x[1] + x[3])^2 + 0.1*x[4]
  subject to u in [-1, 1.5]
}";

    /// The stage and terminal costs of `SRC`, written out.
    fn stage(x: &[f64], u: &[f64], up: &[f64], g: f64) -> f64 {
        (x[0] - g).powi(2)
            + 0.5 * x[1] * x[1]
            + 0.25 * (x[0] - x[2]).powi(2)
            + 0.1 * x[3] * x[4]
            + 0.1 * u[0] * u[0]
            + 0.2 * u[1] * u[1]
            + 0.3 * (u[2] - up[2]).powi(2)
            + 0.05 * x[4] * u[1]
            - 0.3 * u[0]
    }

    fn terminal(x: &[f64], g: f64) -> f64 {
        2.0 * (x[0] - g).powi(2) + x[1] * x[1] + 0.5 * (x[1] + x[3]).powi(2) + 0.1 * x[4]
    }

    #[test]
    fn kernels_equal_a_per_individual_loop() {
        let mut program = ocp_dsl::check_source(SRC).program.expect("valid");
        let cost = Arc::new(ocp_dsl::cost::cost_kernels(&mut program, 0).expect("cost"));
        let quad = ocp_dsl::quadratic::quadratic_cost(&mut program, 0).expect("quadratic");
        let (nx, nu, t, p, n) = (5, 3, 9, 3, 37);
        let mut pb = NonlinearProblem::new(cost, t, 0.1, vec![], vec![(-1.0, 1.5); nu]);
        pb.state_bounds[0] = (-0.5, 0.5);
        pb.state_bounds[3] = (f64::NEG_INFINITY, 0.3);
        pb.state_penalty = 10.0;
        let g = pb.references[0];
        let rs = Stream::new(7, 0, 0);
        let mut r = 0;
        let mut uniform = |lo: f64, hi: f64| {
            r += 1;
            lo + (hi - lo) * rs.uniform(r)
        };
        let a: Vec<f64> = (0..nx * nx).map(|i| if i % (nx + 1) == 0 { 0.9 } else { uniform(-0.3, 0.3) }).collect();
        let bm: Vec<f64> = (0..nx * nu).map(|_| uniform(-0.5, 0.5)).collect();
        let w: Vec<f64> = (0..nx).map(|_| uniform(-0.1, 0.1)).collect();
        let d = AffineDynamics { nx, nu, a, b: bm, w };
        let x0: Vec<f64> = (0..nx).map(|_| uniform(-0.6, 0.6)).collect();
        let u_prev = vec![0.2, -0.4, 0.7];
        let phi = interpolation_matrix(InputParameterization::LinearKnots(p), t).unwrap();
        // knots in ±2.5: the bounds [−1, 1.5] are active
        let pop: Vec<f64> = (0..n * p * nu).map(|_| uniform(-2.5, 2.5)).collect();
        let batch = RolloutBatch {
            problem: &pb,
            phi: &phi,
            knots: p,
            dynamics: BatchDynamics::Affine(&d),
            x0: &x0,
            u_prev: &u_prev,
            population: &pop,
            feedback: None,
        };
        // the reference: one individual at a time, straight from the definitions
        let mut expected = vec![0.0; n];
        let (mut clamped, mut violations) = (0, 0);
        for (i, e) in expected.iter_mut().enumerate() {
            let knots = &pop[i * p * nu..(i + 1) * p * nu];
            let (mut x, mut up) = (x0.clone(), u_prev.clone());
            let mut j = 0.0;
            for k in 0..t {
                let mut u = vec![0.0; nu];
                for l in 0..nu {
                    for jj in 0..p {
                        u[l] += phi[k * p + jj] * knots[jj * nu + l];
                    }
                    clamped += usize::from(!(-1.0..=1.5).contains(&u[l]));
                    u[l] = u[l].clamp(-1.0, 1.5);
                }
                j += stage(&x, &u, &up, g);
                let xn: Vec<f64> = (0..nx)
                    .map(|r| {
                        d.w[r]
                            + (0..nx).map(|c| d.a[r * nx + c] * x[c]).sum::<f64>()
                            + (0..nu).map(|c| d.b[r * nu + c] * u[c]).sum::<f64>()
                    })
                    .collect();
                for (r, &(lo, hi)) in pb.state_bounds.iter().enumerate() {
                    let dv = if xn[r] < lo { lo - xn[r] } else { (xn[r] - hi).max(0.0) };
                    violations += usize::from(dv > 0.0);
                    j += 10.0 * dv * dv;
                }
                (x, up) = (xn, u);
            }
            *e = j + terminal(&x, g);
        }
        assert!(clamped > n && violations > n, "bounds active: {clamped} clamped inputs, {violations} violations");
        let mut isas = vec![Isa::Portable];
        if Isa::detect() != Isa::Portable {
            isas.push(Isa::detect());
        }
        for isa in isas {
            for threads in [1, 2, 3] {
                for q in [Some(&quad), None] {
                    let mut costs = vec![f64::NAN; n];
                    // twice: the second batch reuses the scratch of the first
                    for _ in 0..2 {
                        affine_batch_with(isa, &batch, &d, q, threads, &mut costs).unwrap();
                        for (i, (&c, &e)) in costs.iter().zip(&expected).enumerate() {
                            let what = if q.is_some() { "quadratic form" } else { "tape" };
                            assert!(
                                (c - e).abs() <= 1e-10 * e.abs().max(1.0),
                                "{isa:?}, {threads} threads, {what}: individual {i}: {c} vs {e}"
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn non_finite_costs_are_infinite() {
        let mut program = ocp_dsl::check_source(SRC).program.expect("valid");
        let cost = Arc::new(ocp_dsl::cost::cost_kernels(&mut program, 0).expect("cost"));
        let quad = ocp_dsl::quadratic::quadratic_cost(&mut program, 0).expect("quadratic");
        let (nx, nu, t, p, n) = (5, 3, 9, 3, 11);
        let pb = NonlinearProblem::new(cost, t, 0.1, vec![], vec![(f64::NEG_INFINITY, f64::INFINITY); nu]);
        // an unstable system: x grows by 1e40 per step and the cost overflows
        let mut a = vec![0.0; nx * nx];
        for r in 0..nx {
            a[r * nx + r] = 1e40;
        }
        let d = AffineDynamics { nx, nu, a, b: vec![0.0; nx * nu], w: vec![0.0; nx] };
        let phi = interpolation_matrix(InputParameterization::LinearKnots(p), t).unwrap();
        let mut pop = vec![0.5; n * p * nu];
        pop[4 * p * nu + 1] = f64::NAN; // a NaN input is replaced by 0 (unbounded), and stays finite
        let x0 = vec![1.0; nx];
        let u_prev = vec![0.0; nu];
        let batch = RolloutBatch {
            problem: &pb,
            phi: &phi,
            knots: p,
            dynamics: BatchDynamics::Affine(&d),
            x0: &x0,
            u_prev: &u_prev,
            population: &pop,
            feedback: None,
        };
        for isa in [Isa::Portable, Isa::detect()] {
            let mut costs = vec![0.0; n];
            affine_batch_with(isa, &batch, &d, Some(&quad), 2, &mut costs).unwrap();
            assert!(costs.iter().all(|&c| c == f64::INFINITY), "{isa:?}: {costs:?}");
        }
    }
}
