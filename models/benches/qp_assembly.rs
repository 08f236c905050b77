//! Sparse QP assembly of `nlink_planar`'s `reach` problem (n = 7, 5 linear knots; T = 50 and
//! 100): the runtime formulation of `ocp_backends::lmpc` (`Blocks` with block 1) against the
//! generated, layout-specialized fill (`ocp_models::nlink_planar::qp_reach*`), for Euler and
//! zero-order-hold dynamics (`cargo bench -p ocp-models --bench qp_assembly`). The condensed
//! formulation is not generated (see `ocp_codegen::qp_assembly`).
//!
//! Every iteration alternates between two linearizations (different A_d, B_d), so neither side
//! reuses matrices from the previous build: this is the cost of a relinearized MPC step. The
//! runtime side keeps its formulator (recorded CSC patterns, buffers) across iterations; the
//! generated side fills preallocated arrays. Both produce P, q, c, E, its right-hand side and the
//! bounds (the runtime also its row labels); "diag" uses the diagonal-weight fill (the reach cost
//! is diagonal), "dense" the dense-weight one.

use criterion::{criterion_group, criterion_main, Criterion};
use ocp_backends::lmpc::blocks::Blocks;
use ocp_backends::lmpc::linearize::{linearize, Discretization};
use ocp_backends::lmpc::{diagonal, MpcProblem, QuadraticCost, TrackingWeights};
use ocp_backends::parameterize::InputParameterization;
use ocp_backends::Model;
use ocp_models::nlink_planar as m;
use std::hint::black_box;

fn problem(how: Discretization, horizon: usize, shift: f64) -> MpcProblem {
    let model = m::model();
    let mut ws = model.workspace();
    let (nx, nu) = (m::NX, m::NU);
    let x: Vec<f64> = (0..nx).map(|i| 0.4 * ((i as f64) * 0.9 + 0.3 + shift).sin()).collect();
    let u = vec![0.0; nu];
    let dynamics = linearize(&model, &x, &u, &m::PARAM_DEFAULTS, 0.01, how, &mut ws).unwrap();
    let q: Vec<f64> = (0..nx).map(|i| if i < nu { 1.0 } else { 0.01 }).collect();
    let weights = TrackingWeights {
        q: diagonal(&q),
        r: diagonal(&vec![1e-3; nu]),
        r_delta: vec![0.0; nu * nu],
        qt: diagonal(&q),
    };
    let goal: Vec<f64> = (0..nx).map(|i| if i < nu { 0.5 } else { 0.0 }).collect();
    MpcProblem {
        dynamics,
        cost: QuadraticCost::tracking(&weights, nx, nu, horizon, &goal, &vec![0.0; nu]),
        horizon,
        x0: x,
        u_prev: u,
        state_bounds: vec![(f64::NEG_INFINITY, f64::INFINITY); nx],
        input_bounds: vec![(-2.0, 2.0); nu],
        parameterization: InputParameterization::LinearKnots(5),
    }
}

fn boxed<const L: usize>() -> Box<[f64; L]> {
    vec![0.0; L].into_boxed_slice().try_into().unwrap()
}

macro_rules! bench_layout {
    ($c:expr, $g:ident, $v:ident, $how:expr, $label:expr) => {{
        use g::$v as v;
        use ocp_models::nlink_planar::$g as g;
        let prs = [problem($how, g::T, 0.0), problem($how, g::T, 0.3)];
        let (phi, p) = prs[0].validate().unwrap();
        let mut group = $c.benchmark_group(format!("qp_assembly/{}", $label));
        let mut blocks = Blocks::new(1);
        let mut at = 0;
        group.bench_function("sparse runtime", |bch| {
            bch.iter(|| {
                at ^= 1;
                black_box(blocks.build(black_box(&prs[at]), &phi, p).unwrap())
            })
        });
        let arrays: Vec<_> = prs
            .iter()
            .map(|pr| {
                let a: [f64; g::NX * g::NX] = pr.dynamics.a.as_slice().try_into().unwrap();
                let b: [f64; g::NX * g::NU] = pr.dynamics.b.as_slice().try_into().unwrap();
                let w: [f64; g::NX] = pr.dynamics.w.as_slice().try_into().unwrap();
                let x0: [f64; g::NX] = pr.x0.as_slice().try_into().unwrap();
                let up: [f64; g::NU] = pr.u_prev.as_slice().try_into().unwrap();
                (a, b, w, x0, up)
            })
            .collect();
        let ib: [(f64, f64); g::NU] = prs[0].input_bounds.as_slice().try_into().unwrap();
        let sb: [(f64, f64); g::NX] = prs[0].state_bounds.as_slice().try_into().unwrap();
        let mut e_nz = boxed::<{ v::E_NNZ }>();
        let mut e_rhs = boxed::<{ g::T * g::NX }>();
        let mut q = boxed::<{ g::N }>();
        let (mut lo, mut hi) = (boxed::<{ g::N }>(), boxed::<{ g::N }>());
        let mut p_diag = boxed::<{ g::P_DIAG_NNZ }>();
        let mut p_dense = boxed::<{ g::P_DENSE_NNZ }>();
        for (name, diag) in [("sparse generated diag", true), ("sparse generated dense", false)] {
            group.bench_function(name, |bch| {
                bch.iter(|| {
                    at ^= 1;
                    let (a, b, w, x0, up) = &arrays[at];
                    let cost = g::Cost::from_quadratic(&prs[at].cost).unwrap();
                    v::fill_sparse(black_box(a), b, w, x0, &mut e_nz, &mut e_rhs);
                    let c = if diag {
                        g::fill_sparse_cost_diagonal(&cost, x0, up, &mut p_diag, &mut q)
                    } else {
                        g::fill_sparse_cost(&cost, x0, up, &mut p_dense, &mut q)
                    };
                    g::fill_sparse_bounds(&ib, &sb, &mut lo, &mut hi);
                    black_box(c)
                })
            });
        }
        group.finish();
    }};
}

fn benches(c: &mut Criterion) {
    bench_layout!(c, qp_reach, euler, Discretization::Euler, "n7 T50 euler");
    bench_layout!(c, qp_reach, zoh, Discretization::ZeroOrderHold, "n7 T50 zoh");
    bench_layout!(c, qp_reach_t100, euler, Discretization::Euler, "n7 T100 euler");
    bench_layout!(c, qp_reach_t100, zoh, Discretization::ZeroOrderHold, "n7 T100 zoh");
}

criterion_group!(qp, benches);
criterion_main!(qp);
