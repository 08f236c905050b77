//! The QP formulations of linear MPC against each other and against independent numbers:
//! the finite-horizon Riccati recursion (unconstrained, full parameterization), an independent
//! rollout of the plan through the dynamics and the cost, KKT residuals, and the two solvers.

#![allow(clippy::needless_range_loop)] // index loops read like the formulas

use ocp_backends::lmpc::{solve, AffineDynamics, Formulation, Formulator, MpcProblem, QuadraticCost, TrackingWeights};
use ocp_backends::parameterize::InputParameterization as Ip;
use ocp_backends::qp::{BoxQpSolver, ClarabelSolver, QpStatus, RowLabel};

/// A small deterministic generator (SplitMix64).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

/// A damped two-mass chain discretized by Euler with dt = 0.05 (nx = 4, nu = 2), plus a drift w.
fn dynamics(rng: &mut Rng, drift: bool) -> AffineDynamics {
    let dt = 0.05;
    let (k, c) = (2.0 + rng.next(), 0.3 + 0.1 * rng.next());
    // x = [q1, q2, v1, v2]
    let ac = [
        0.0,
        0.0,
        1.0,
        0.0, //
        0.0,
        0.0,
        0.0,
        1.0, //
        -2.0 * k,
        k,
        -c,
        0.0, //
        k,
        -k,
        0.0,
        -c,
    ];
    let bc = [0.0, 0.0, 0.0, 0.0, 1.0, 0.2, 0.0, 1.0];
    let mut a = vec![0.0; 16];
    for i in 0..4 {
        for j in 0..4 {
            a[i * 4 + j] = if i == j { 1.0 } else { 0.0 } + dt * ac[i * 4 + j];
        }
    }
    let w = if drift { vec![0.0, 0.0, -0.05, 0.02] } else { vec![0.0; 4] };
    AffineDynamics { nx: 4, nu: 2, a, b: bc.iter().map(|v| v * dt).collect(), w }
}

fn weights(r_delta: f64) -> TrackingWeights {
    let diag = |d: &[f64]| ocp_backends::lmpc::diagonal(d);
    TrackingWeights {
        q: diag(&[1.0, 1.0, 0.01, 0.01]),
        r: diag(&[1e-2, 2e-2]),
        r_delta: diag(&[r_delta, r_delta]),
        qt: diag(&[5.0, 5.0, 0.1, 0.1]),
    }
}

fn problem(param: Ip, t: usize, umax: f64, r_delta: f64, drift: bool) -> MpcProblem {
    let mut rng = Rng(7);
    let d = dynamics(&mut rng, drift);
    let goal = [1.0, -0.5, 0.0, 0.0];
    MpcProblem {
        cost: QuadraticCost::tracking(&weights(r_delta), 4, 2, t, &goal, &[0.0, 0.0]),
        dynamics: d,
        horizon: t,
        x0: vec![0.1, 0.2, 0.0, -0.3],
        u_prev: vec![0.3, -0.1],
        state_bounds: vec![(f64::NEG_INFINITY, f64::INFINITY); 4],
        input_bounds: vec![(-umax, umax); 2],
        parameterization: param,
    }
}

fn solve_with(pr: &MpcProblem, f: Formulation) -> ocp_backends::lmpc::MpcSolution {
    let mut fm = Formulator::new(f);
    let mut s = ClarabelSolver::with_tolerance(1e-11);
    let sol = solve(pr, &mut fm, &mut s, None).expect("formulates");
    assert_eq!(sol.status, QpStatus::Solved, "{f}");
    sol
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// J recomputed from the plan by simulating the dynamics and summing the cost term by term.
fn independent_cost(pr: &MpcProblem, plan: &[f64], w: &TrackingWeights, goal: &[f64]) -> f64 {
    let (nx, nu) = (4, 2);
    let mut x = pr.x0.clone();
    let mut up = pr.u_prev.clone();
    let mut j = 0.0;
    let quad = |m: &[f64], v: &[f64]| -> f64 {
        let n = v.len();
        (0..n).map(|i| (0..n).map(|k| v[i] * m[i * n + k] * v[k]).sum::<f64>()).sum()
    };
    for k in 0..pr.horizon {
        let u = &plan[k * nu..(k + 1) * nu];
        let e: Vec<f64> = (0..nx).map(|i| x[i] - goal[i]).collect();
        let du: Vec<f64> = (0..nu).map(|i| u[i] - up[i]).collect();
        j += quad(&w.q, &e) + quad(&w.r, u) + quad(&w.r_delta, &du);
        let mut next = vec![0.0; nx];
        pr.dynamics.step(&x, u, &mut next);
        x = next;
        up = u.to_vec();
    }
    let e: Vec<f64> = (0..nx).map(|i| x[i] - goal[i]).collect();
    j + quad(&w.qt, &e)
}

#[test]
fn sparse_condensed_and_partial_agree_with_active_bounds() {
    for param in [Ip::LinearKnots(5), Ip::Full, Ip::Hold(4), Ip::CubicKnots(4)] {
        for drift in [false, true] {
            let pr = problem(param, 24, 0.6, 0.05, drift);
            let dense = solve_with(&pr, Formulation::Condensed);
            // the bound is active somewhere, so this is a constrained comparison
            assert!(dense.plan.iter().any(|u| (u.abs() - 0.6).abs() < 1e-6), "{param:?}: bounds inactive");
            for f in [Formulation::Sparse, Formulation::Partial(3), Formulation::Partial(7), Formulation::Partial(24)] {
                let other = solve_with(&pr, f);
                let du = max_diff(&dense.plan, &other.plan);
                let dj = (dense.objective - other.objective).abs() / dense.objective.abs();
                assert!(du < 1e-6, "{param:?} {f}: inputs differ by {du:e}");
                assert!(dj < 1e-8, "{param:?} {f}: objectives differ by {dj:e} relative");
                assert!(other.kkt_residual < 1e-7, "{param:?} {f}: KKT residual {:e}", other.kkt_residual);
            }
            assert!(dense.kkt_residual < 1e-7, "{param:?}: KKT residual {:e}", dense.kkt_residual);
            let j = independent_cost(&pr, &dense.plan, &weights(0.05), &[1.0, -0.5, 0.0, 0.0]);
            assert!(
                (j - dense.objective).abs() < 1e-9 * j.abs(),
                "{param:?}: J {j} vs QP objective {}",
                dense.objective
            );
        }
    }
}

#[test]
fn knots_equal_to_the_horizon_reproduce_the_traditional_formulation() {
    let t = 15;
    for f in [Formulation::Condensed, Formulation::Sparse, Formulation::Partial(4)] {
        let full = solve_with(&problem(Ip::Full, t, 0.5, 0.02, true), f);
        let knots = solve_with(&problem(Ip::LinearKnots(t), t, 0.5, 0.02, true), f);
        assert!(max_diff(&full.plan, &knots.plan) < 1e-12, "{f}");
        assert!((full.objective - knots.objective).abs() < 1e-12 * full.objective.abs(), "{f}");
    }
}

/// Finite-horizon LQR by the backward Riccati recursion: u_0 = −K_0 x_0, J* = x_0ᵀ P_0 x_0.
fn riccati(pr: &MpcProblem, w: &TrackingWeights) -> (Vec<f64>, f64) {
    let (nx, nu) = (4, 2);
    let a = &pr.dynamics.a;
    let b = &pr.dynamics.b;
    let mm = |x: &[f64], y: &[f64], n: usize, k: usize, m: usize| -> Vec<f64> {
        let mut o = vec![0.0; n * m];
        for i in 0..n {
            for l in 0..k {
                for j in 0..m {
                    o[i * m + j] += x[i * k + l] * y[l * m + j];
                }
            }
        }
        o
    };
    let tr = |x: &[f64], n: usize, m: usize| -> Vec<f64> { (0..m * n).map(|idx| x[(idx % n) * m + idx / n]).collect() };
    let mut p = w.qt.clone();
    let mut k0 = vec![0.0; nu * nx];
    for _ in 0..pr.horizon {
        let bt = tr(b, nx, nu);
        let pb = mm(&p, b, nx, nx, nu);
        let mut s = mm(&bt, &pb, nu, nx, nu);
        for i in 0..nu * nu {
            s[i] += w.r[i];
        }
        // 2×2 inverse
        let det = s[0] * s[3] - s[1] * s[2];
        let sinv = [s[3] / det, -s[1] / det, -s[2] / det, s[0] / det];
        let pa = mm(&p, a, nx, nx, nx);
        let k = mm(&sinv, &mm(&bt, &pa, nu, nx, nx), nu, nu, nx);
        let mut acl = a.clone();
        let bk = mm(b, &k, nx, nu, nx);
        for i in 0..nx * nx {
            acl[i] -= bk[i];
        }
        let at = tr(a, nx, nx);
        let mut pn = mm(&at, &mm(&p, &acl, nx, nx, nx), nx, nx, nx);
        for i in 0..nx * nx {
            pn[i] += w.q[i];
        }
        p = pn;
        k0 = k;
    }
    let x0 = &pr.x0;
    let u0 = (0..nu).map(|i| -(0..nx).map(|j| k0[i * nx + j] * x0[j]).sum::<f64>()).collect();
    let j = (0..nx).map(|i| (0..nx).map(|j| x0[i] * p[i * nx + j] * x0[j]).sum::<f64>()).sum();
    (u0, j)
}

#[test]
fn unconstrained_full_parameterization_matches_the_riccati_recursion() {
    let t = 30;
    let mut pr = problem(Ip::Full, t, f64::INFINITY, 0.0, false);
    let w = weights(0.0);
    pr.cost = QuadraticCost::tracking(&w, 4, 2, t, &[0.0; 4], &[0.0, 0.0]);
    let (u0, j) = riccati(&pr, &w);
    for f in [Formulation::Condensed, Formulation::Sparse, Formulation::Partial(5)] {
        let sol = solve_with(&pr, f);
        assert!(max_diff(&sol.plan[..2], &u0) < 1e-7, "{f}: u0 {:?} vs Riccati {u0:?}", &sol.plan[..2]);
        assert!((sol.objective - j).abs() < 1e-8 * j, "{f}: J {} vs Riccati {j}", sol.objective);
    }
}

#[test]
fn the_box_solver_agrees_with_clarabel_and_is_warm_started() {
    for param in [Ip::LinearKnots(5), Ip::Full, Ip::Hold(3)] {
        let pr = problem(param, 30, 0.4, 0.05, true);
        let reference = solve_with(&pr, Formulation::Condensed);
        let mut fm = Formulator::new(Formulation::Condensed);
        let mut bq = BoxQpSolver::new();
        let cold = solve(&pr, &mut fm, &mut bq, None).unwrap();
        assert_eq!(cold.status, QpStatus::Solved);
        assert!(
            max_diff(&cold.plan, &reference.plan) < 1e-6,
            "{param:?}: {:e} after {} iterations, J {} vs {}",
            max_diff(&cold.plan, &reference.plan),
            cold.iterations,
            cold.objective,
            reference.objective
        );
        assert!((cold.objective - reference.objective).abs() < 1e-8 * reference.objective.abs());
        assert!(cold.kkt_residual < 1e-9, "{param:?}: KKT {:e}", cold.kkt_residual);
        // the same problem again: the kept active set is already optimal
        let warm = solve(&pr, &mut fm, &mut bq, Some(&cold.knots)).unwrap();
        assert!(fm.reused(), "S and P are reused when nothing changed");
        assert_eq!(warm.iterations, 1, "{param:?}: a warm start from the optimum takes one iteration");
        assert!(max_diff(&warm.plan, &cold.plan) < 1e-12);
    }
}

#[test]
fn condensed_matrices_are_reused_when_only_the_state_changes() {
    let mut pr = problem(Ip::LinearKnots(4), 20, 0.5, 0.0, false);
    let mut fm = Formulator::new(Formulation::Condensed);
    let mut s = ClarabelSolver::new();
    solve(&pr, &mut fm, &mut s, None).unwrap();
    assert!(!fm.reused());
    pr.x0 = vec![-0.3, 0.1, 0.2, 0.0];
    let again = solve(&pr, &mut fm, &mut s, None).unwrap();
    assert!(fm.reused());
    let fresh = solve_with(&pr, Formulation::Sparse);
    assert!(max_diff(&again.plan, &fresh.plan) < 1e-6);
    pr.dynamics.a[0] += 1e-3;
    solve(&pr, &mut fm, &mut s, None).unwrap();
    assert!(!fm.reused(), "a new A rebuilds S and P");
}

#[test]
fn state_bounds_are_respected_by_every_formulation() {
    let mut pr = problem(Ip::LinearKnots(6), 25, 2.0, 0.0, false);
    pr.state_bounds[0] = (f64::NEG_INFINITY, 0.6); // the goal q1 = 1 lies beyond it
    pr.state_bounds[3] = (-0.8, 0.8);
    let dense = solve_with(&pr, Formulation::Condensed);
    let worst = (1..=25).map(|k| dense.states[k * 4]).fold(f64::NEG_INFINITY, f64::max);
    assert!(worst <= 0.6 + 1e-7 && worst > 0.59, "q1 peaks at {worst}");
    for f in [Formulation::Sparse, Formulation::Partial(4)] {
        let other = solve_with(&pr, f);
        assert!(max_diff(&dense.plan, &other.plan) < 1e-6, "{f}");
        assert!((dense.objective - other.objective).abs() < 1e-8 * dense.objective, "{f}");
    }
}

#[test]
fn an_unreachable_state_bound_is_reported_with_its_stage() {
    let mut pr = problem(Ip::LinearKnots(5), 20, 0.1, 0.0, false);
    // q2 must be above 5 from step 3 on: with |u| ≤ 0.1 it cannot get there
    pr.state_bounds[1] = (5.0, f64::INFINITY);
    for f in [Formulation::Condensed, Formulation::Sparse, Formulation::Partial(5)] {
        let mut fm = Formulator::new(f);
        let mut s = ClarabelSolver::new();
        let sol = solve(&pr, &mut fm, &mut s, None).unwrap();
        match &sol.status {
            QpStatus::Infeasible(rows) => {
                assert!(
                    rows.iter().any(|r| matches!(r, RowLabel::StateBound { index: 1, .. })),
                    "{f}: certificate rows {rows:?}"
                );
            }
            other => panic!("{f}: expected infeasible, got {other}"),
        }
    }
}

#[test]
fn bad_data_are_errors_not_panics() {
    let mut pr = problem(Ip::LinearKnots(5), 20, 1.0, 0.0, false);
    pr.x0[2] = f64::NAN;
    let mut fm = Formulator::new(Formulation::Condensed);
    let mut s = ClarabelSolver::new();
    assert!(solve(&pr, &mut fm, &mut s, None).is_err());
    let mut pr = problem(Ip::LinearKnots(30), 20, 1.0, 0.0, false);
    assert!(solve(&pr, &mut fm, &mut s, None).is_err(), "30 knots do not fit 20 steps");
    pr.parameterization = Ip::LinearKnots(4);
    pr.input_bounds[1] = (1.0, -1.0);
    assert!(solve(&pr, &mut fm, &mut s, None).is_err());
    let mut pr = problem(Ip::LinearKnots(4), 20, 1.0, 0.0, false);
    pr.dynamics.b.pop();
    assert!(solve(&pr, &mut fm, &mut s, None).is_err());
}
