//! The generated QP assembly of `nlink_planar`'s `reach` problem (n = 7; `qp_reach`, T = 50, and
//! `qp_reach_t100`) against the runtime sparse formulation of `ocp_backends::lmpc`: the same QP
//! as `Blocks` (block 1), compared as dense matrices to 1e-12 relative, for Euler and
//! zero-order-hold dynamics from `linearize`, with diagonal and dense weights. (The condensed
//! formulation is not generated: see `ocp_codegen::qp_assembly`.)

use ocp_backends::lmpc::blocks::Blocks;
use ocp_backends::lmpc::linearize::{linearize, Discretization};
use ocp_backends::lmpc::{diagonal, MpcProblem, QuadraticCost, TrackingWeights};
use ocp_backends::parameterize::{interpolation_matrix, InputParameterization};
use ocp_backends::qp::Csc;
use ocp_backends::Model;
use ocp_models::nlink_planar as m;

fn dense_csc(c: &Csc) -> Vec<f64> {
    dense(c.m, c.n, &c.colptr, &c.rowval, &c.nzval)
}

/// Column-major dense copy of a CSC matrix.
fn dense(m: usize, n: usize, colptr: &[usize], rowval: &[usize], nz: &[f64]) -> Vec<f64> {
    assert_eq!(colptr.len(), n + 1);
    assert_eq!(rowval.len(), nz.len());
    let mut d = vec![0.0; m * n];
    for j in 0..n {
        for e in colptr[j]..colptr[j + 1] {
            d[j * m + rowval[e]] += nz[e];
        }
    }
    d
}

fn close(what: &str, want: &[f64], got: &[f64]) {
    assert_eq!(want.len(), got.len(), "{what}: lengths");
    let scale = want.iter().chain(got).fold(0.0f64, |a, v| a.max(v.abs())).max(f64::MIN_POSITIVE);
    for (i, (a, b)) in want.iter().zip(got).enumerate() {
        assert!((a - b).abs() <= 1e-12 * scale, "{what}[{i}]: runtime {a}, generated {b} (scale {scale})");
    }
}

/// The reach problem linearized about a bent, moving configuration.
fn problem(how: Discretization, horizon: usize, dense_weights: bool) -> MpcProblem {
    let model = m::model();
    let mut ws = model.workspace();
    let (nx, nu) = (m::NX, m::NU);
    let x: Vec<f64> = (0..nx).map(|i| 0.4 * ((i as f64) * 0.9 + 0.3).sin()).collect();
    let u: Vec<f64> = (0..nu).map(|i| 0.2 * ((i as f64) * 1.3).cos()).collect();
    let dynamics = linearize(&model, &x, &u, &m::PARAM_DEFAULTS, 0.01, how, &mut ws).unwrap();
    let mut q: Vec<f64> = (0..nx).map(|i| if i < nu { 1.0 } else { 0.01 }).collect();
    let mut weights = TrackingWeights {
        q: diagonal(&q),
        r: diagonal(&vec![1e-3; nu]),
        r_delta: vec![0.0; nu * nu],
        qt: diagonal(&q),
    };
    if dense_weights {
        // symmetric positive definite, every entry nonzero; an input-rate term too
        let sym = |n: usize, d: f64, o: f64| -> Vec<f64> {
            (0..n * n).map(|e| if e / n == e % n { d } else { o / (1.0 + ((e / n) + (e % n)) as f64) }).collect()
        };
        weights = TrackingWeights {
            q: sym(nx, 1.0, 0.05),
            r: sym(nu, 1e-2, 1e-3),
            r_delta: sym(nu, 0.1, 0.01),
            qt: sym(nx, 2.0, 0.1),
        };
        q[0] += 0.5;
    }
    let goal: Vec<f64> = (0..nx).map(|i| if i < nu { 0.3 - 0.1 * i as f64 } else { 0.0 }).collect();
    let u_ref: Vec<f64> = (0..nu).map(|i| 0.05 * i as f64).collect();
    let cost = QuadraticCost::tracking(&weights, nx, nu, horizon, &goal, &u_ref);
    MpcProblem {
        dynamics,
        cost,
        horizon,
        x0: x.iter().map(|v| v + 0.01).collect(),
        u_prev: u.iter().map(|v| -v).collect(),
        state_bounds: vec![(f64::NEG_INFINITY, f64::INFINITY); nx],
        input_bounds: vec![(-2.0, 2.0); nu],
        parameterization: InputParameterization::LinearKnots(5),
    }
}

macro_rules! check {
    ($g:ident, $v:ident, $how:expr, $dense_weights:expr) => {{
        use ocp_models::nlink_planar::$g as g;
        use g::$v as v;
        let pr = problem($how, g::T, $dense_weights);
        let (phi, p) = pr.validate().unwrap();
        assert_eq!(p, g::P);
        assert_eq!(phi, g::PHI.to_vec(), "Φ");
        let a: &[f64; g::NX * g::NX] = pr.dynamics.a.as_slice().try_into().unwrap();
        let b: &[f64; g::NX * g::NU] = pr.dynamics.b.as_slice().try_into().unwrap();
        let w: &[f64; g::NX] = pr.dynamics.w.as_slice().try_into().unwrap();
        let x0: &[f64; g::NX] = pr.x0.as_slice().try_into().unwrap();
        let up: &[f64; g::NU] = pr.u_prev.as_slice().try_into().unwrap();
        // the dropped entries are exact zeros of the runtime's A_d and B_d
        let mut kept_a = vec![false; g::NX * g::NX];
        for r in 0..g::NX {
            for e in v::A_ROWPTR[r]..v::A_ROWPTR[r + 1] {
                kept_a[r * g::NX + v::A_COLS[e]] = true;
            }
        }
        let mut kept_b = vec![false; g::NX * g::NU];
        for i in 0..g::NU {
            for e in v::B_COLPTR[i]..v::B_COLPTR[i + 1] {
                kept_b[v::B_ROWS[e] * g::NU + i] = true;
            }
        }
        for (i, &k) in kept_a.iter().enumerate() {
            assert!(k || a[i] == 0.0, "A_d[{i}] = {} is not a structural zero", a[i]);
        }
        for (i, &k) in kept_b.iter().enumerate() {
            assert!(k || b[i] == 0.0, "B_d[{i}] = {} is not a structural zero", b[i]);
        }
        let cost = g::Cost::from_quadratic(&pr.cost).unwrap();
        let sp = Blocks::new(1).build(&pr, &phi, p).unwrap();
        let mut e_nz = vec![f64::NAN; v::E_NNZ];
        let mut e_rhs = vec![f64::NAN; g::T * g::NX];
        v::fill_sparse(a, b, w, x0, (&mut e_nz[..]).try_into().unwrap(), (&mut e_rhs[..]).try_into().unwrap());
        assert_eq!((sp.e.m, sp.e.n), (g::T * g::NX, g::N));
        close("E", &dense_csc(&sp.e), &dense(g::T * g::NX, g::N, &v::E_COLPTR, &v::E_ROWVAL, &e_nz));
        close("E rhs", &sp.e_rhs, &e_rhs);
        let mut q = vec![f64::NAN; g::N];
        let mut p_nz = vec![f64::NAN; g::P_DENSE_NNZ];
        let c = g::fill_sparse_cost(&cost, x0, up, (&mut p_nz[..]).try_into().unwrap(), (&mut q[..]).try_into().unwrap());
        let want_p = dense_csc(&sp.p);
        close("P (sparse)", &want_p, &dense(g::N, g::N, &g::P_DENSE_COLPTR, &g::P_DENSE_ROWVAL, &p_nz));
        close("q (sparse)", &sp.q, &q);
        close("c (sparse)", &[sp.c], &[c]);
        if !$dense_weights {
            let mut p_nz = vec![f64::NAN; g::P_DIAG_NNZ];
            let c = g::fill_sparse_cost_diagonal(&cost, x0, up, (&mut p_nz[..]).try_into().unwrap(), (&mut q[..]).try_into().unwrap());
            close("P (sparse, diagonal)", &want_p, &dense(g::N, g::N, &g::P_DIAG_COLPTR, &g::P_DIAG_ROWVAL, &p_nz));
            close("q (sparse, diagonal)", &sp.q, &q);
            close("c (sparse, diagonal)", &[sp.c], &[c]);
        }
        let (mut lo, mut hi) = (vec![0.0; g::N], vec![0.0; g::N]);
        let ib: [(f64, f64); g::NU] = pr.input_bounds.as_slice().try_into().unwrap();
        let sb: [(f64, f64); g::NX] = pr.state_bounds.as_slice().try_into().unwrap();
        g::fill_sparse_bounds(&ib, &sb, (&mut lo[..]).try_into().unwrap(), (&mut hi[..]).try_into().unwrap());
        assert_eq!((sp.lo.clone(), sp.hi.clone()), (lo, hi));
        assert!(sp.g.nzval.is_empty() && sp.glo.is_empty(), "no general rows");
    }};
}

#[test]
fn euler_t50_matches_the_runtime_sparse_qp() {
    check!(qp_reach, euler, Discretization::Euler, false);
    check!(qp_reach, euler, Discretization::Euler, true);
}

#[test]
fn zoh_t50_matches_the_runtime_sparse_qp() {
    check!(qp_reach, zoh, Discretization::ZeroOrderHold, false);
    check!(qp_reach, zoh, Discretization::ZeroOrderHold, true);
}

#[test]
fn t100_matches_the_runtime_sparse_qp() {
    check!(qp_reach_t100, euler, Discretization::Euler, false);
    check!(qp_reach_t100, zoh, Discretization::ZeroOrderHold, true);
}

#[test]
fn euler_patterns_drop_the_structural_zeros() {
    use m::qp_reach::{euler, zoh, NX};
    // q rows: [I dt·I]; q̇ rows: every column but q_1 (M and C do not depend on the base angle)
    assert_eq!(euler::A_NNZ, 7 * 2 + 7 * (NX - 1));
    // B_d = dt B_c: only the q̇ rows
    assert_eq!(euler::B_NNZ, 7 * 7);
    // exp(dt A_c) keeps column q_1 = e_1 and is dense elsewhere
    assert_eq!(zoh::A_NNZ, 1 + NX * (NX - 1));
    assert_eq!(zoh::B_NNZ, NX * 7);
}

#[test]
fn generation_time_phi_is_the_runtime_phi() {
    use InputParameterization::*;
    for t in 1..=24 {
        for p in 1..=t {
            for param in [Full, LinearKnots(p), Hold(p)] {
                let want = interpolation_matrix(param, t).ok();
                assert_eq!(param.piecewise_linear_matrix(t), want, "{param:?}, T = {t}");
            }
        }
    }
    assert_eq!(CubicKnots(3).piecewise_linear_matrix(10), None);
}
