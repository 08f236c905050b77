//! The box-QP interface (`ocp_backends::qp::BoxQp`) and its two implementations, the linear MPC's
//! active-set `BoxQpSolver` and the DDP backward pass's `ProjectedNewton`: both against
//! enumeration of the active sets on small random QPs, against each other on larger ones (the
//! same solution and free set to a tolerance, not bit for bit), `solve_free` against the free
//! block of H, the active-set solver's `BoxQp` answer against its `QpSolver` answer (the same
//! method: equal bit for bit), and the errors.

#![allow(clippy::needless_range_loop)]

use ocp_backends::qp::{BoxQp, BoxQpError, BoxQpSolver, DenseQp, ProjectedNewton, QpRef, QpSolver, RowLabel};

/// A tiny deterministic generator for the random QPs.
struct Lcg(u64);

impl Lcg {
    /// Uniform in [−1, 1).
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// A random box QP of size `n`: `H = L Lᵀ + 0.1 I`, `g` of size 3, bounds around 0 (one upper
/// bound infinite where `n > 2`, a fixed variable where `fixed`).
struct Case {
    n: usize,
    h: Vec<f64>,
    g: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
}

fn random_case(rng: &mut Lcg, n: usize, fixed: bool) -> Case {
    let l: Vec<f64> = (0..n * n).map(|_| rng.next()).collect();
    let mut h = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            h[i * n + j] = (0..n).map(|k| l[i * n + k] * l[j * n + k]).sum::<f64>() + if i == j { 0.1 } else { 0.0 };
        }
    }
    let g: Vec<f64> = (0..n).map(|_| 3.0 * rng.next()).collect();
    let mut lo: Vec<f64> = (0..n).map(|_| -rng.next().abs() - 0.05).collect();
    let hi: Vec<f64> = (0..n).map(|i| if i == 2 { f64::INFINITY } else { rng.next().abs() + 0.05 }).collect();
    if fixed && n > 1 {
        lo[1] = hi[1];
    }
    Case { n, h, g, lo, hi }
}

fn value(c: &Case, x: &[f64]) -> f64 {
    let n = c.n;
    (0..n).map(|i| x[i] * (0.5 * (0..n).map(|j| c.h[i * n + j] * x[j]).sum::<f64>() + c.g[i])).sum()
}

/// `A x = b` by Gaussian elimination with partial pivoting (`n × n`, row-major).
fn gauss(a: &[f64], b: &[f64], n: usize) -> Vec<f64> {
    let (mut a, mut x) = (a.to_vec(), b.to_vec());
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| a[i * n + c].abs().total_cmp(&a[j * n + c].abs())).unwrap();
        for j in 0..n {
            a.swap(c * n + j, p * n + j);
        }
        x.swap(c, p);
        for r in c + 1..n {
            let f = a[r * n + c] / a[c * n + c];
            for j in 0..n {
                a[r * n + j] -= f * a[c * n + j];
            }
            x[r] -= f * x[c];
        }
    }
    for c in (0..n).rev() {
        let s: f64 = (c + 1..n).map(|k| a[c * n + k] * x[k]).sum();
        x[c] = (x[c] - s) / a[c * n + c];
    }
    x
}

/// The optimal value by enumeration: every variable at lo, at hi or free (the free block solved),
/// the best feasible combination.
fn enumerate(c: &Case) -> f64 {
    let n = c.n;
    let mut best = f64::INFINITY;
    for code in 0..3usize.pow(n as u32) {
        let mut state = vec![0usize; n];
        let mut k = code;
        for s in state.iter_mut() {
            *s = k % 3;
            k /= 3;
        }
        if (0..n).any(|i| (state[i] == 2 && !c.hi[i].is_finite()) || (state[i] == 0 && c.lo[i] == c.hi[i])) {
            continue;
        }
        let mut x: Vec<f64> = (0..n).map(|i| [0.0, c.lo[i], c.hi[i]][state[i]]).collect();
        let free: Vec<usize> = (0..n).filter(|&i| state[i] == 0).collect();
        if !free.is_empty() {
            let nf = free.len();
            let hf: Vec<f64> =
                free.iter().flat_map(|&i| free.iter().map(move |&j| (i, j))).map(|(i, j)| c.h[i * n + j]).collect();
            let rhs: Vec<f64> = free
                .iter()
                .map(|&i| -c.g[i] - (0..n).filter(|j| state[*j] != 0).map(|j| c.h[i * n + j] * x[j]).sum::<f64>())
                .collect();
            let xf = gauss(&hf, &rhs, nf);
            for (a, &i) in free.iter().enumerate() {
                x[i] = xf[a];
            }
        }
        if (0..n).all(|i| x[i] >= c.lo[i] - 1e-12 && x[i] <= c.hi[i] + 1e-12) {
            best = best.min(value(c, &x));
        }
    }
    best
}

/// Solves `c` through the trait from `x = 0`.
fn solve<B: BoxQp>(solver: &mut B, c: &Case) -> Vec<f64> {
    let mut x = vec![0.0; c.n];
    let info = solver.solve_box(&c.h, &c.g, &c.lo, &c.hi, &mut x).expect("positive definite");
    assert!(info.converged, "{info:?}");
    assert!((0..c.n).all(|i| x[i] >= c.lo[i] && x[i] <= c.hi[i]), "outside the box: {x:?}");
    x
}

fn both_match_enumeration<B: BoxQp>(mut solver: impl FnMut() -> B) {
    let mut rng = Lcg(7);
    for case in 0..300 {
        let c = random_case(&mut rng, 1 + case % 4, case % 5 == 4);
        let x = solve(&mut solver(), &c);
        let (v, best) = (value(&c, &x), enumerate(&c));
        assert!((v - best).abs() <= 1e-10 * (1.0 + best.abs()), "case {case}: {v} vs enumeration {best}");
    }
}

#[test]
fn projected_newton_matches_enumeration_of_active_sets() {
    both_match_enumeration(ProjectedNewton::new);
}

#[test]
fn active_set_solver_matches_enumeration_of_active_sets() {
    both_match_enumeration(BoxQpSolver::new);
}

/// `solve_free` inverts `H` on `free_indices`, and the free set is where the solution is strictly
/// inside its bounds (or on a bound with zero gradient).
fn check_free_set<B: BoxQp>(solver: &B, c: &Case, x: &[f64]) {
    let n = c.n;
    let free = solver.free_indices();
    for i in 0..n {
        let inside = x[i] > c.lo[i] && x[i] < c.hi[i];
        if inside {
            assert!(free.contains(&i), "variable {i} = {} is inside ({}, {}) but not free", x[i], c.lo[i], c.hi[i]);
        }
    }
    let nf = free.len();
    let rhs: Vec<f64> = (0..nf).map(|a| 1.0 + a as f64).collect();
    let mut y = rhs.clone();
    solver.solve_free(&mut y);
    for (a, &i) in free.iter().enumerate() {
        let hy: f64 = free.iter().enumerate().map(|(b, &j)| c.h[i * n + j] * y[b]).sum();
        assert!((hy - rhs[a]).abs() <= 1e-9 * (1.0 + rhs[a].abs()), "H_ff y = {hy}, expected {}", rhs[a]);
    }
}

#[test]
fn the_two_solvers_agree_on_larger_box_qps_to_a_tolerance() {
    let mut rng = Lcg(2026);
    let mut identical = 0;
    for case in 0..100 {
        let n = 2 + case % 30;
        let c = random_case(&mut rng, n, case % 3 == 0);
        let mut pn = ProjectedNewton::new();
        let mut bq = BoxQpSolver::new();
        let a = solve(&mut pn, &c);
        let b = solve(&mut bq, &c);
        check_free_set(&pn, &c, &a);
        check_free_set(&bq, &c, &b);
        let scale = 1.0 + a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let dx = a.iter().zip(&b).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max);
        assert!(dx <= 1e-8 * scale, "case {case} (n = {n}): solutions differ by {dx:e}");
        let (va, vb) = (value(&c, &a), value(&c, &b));
        assert!((va - vb).abs() <= 1e-12 * (1.0 + va.abs()), "case {case}: values {va} and {vb}");
        let (mut fa, mut fb) = (pn.free_indices().to_vec(), bq.free_indices().to_vec());
        fa.sort_unstable();
        fb.sort_unstable();
        assert_eq!(fa, fb, "case {case}: free sets");
        identical += usize::from(a == b);
    }
    // Different methods, different rounding (shown with --nocapture).
    eprintln!("{identical} of 100 solutions equal bit for bit");
}

#[test]
fn the_active_set_solvers_box_qp_answer_is_its_qp_solver_answer() {
    let mut rng = Lcg(99);
    for case in 0..60 {
        let n = 1 + case % 20;
        let c = random_case(&mut rng, n, case % 4 == 0);
        let d = DenseQp {
            n,
            p: c.h.clone(),
            q: c.g.clone(),
            c: 0.0,
            lo: c.lo.clone(),
            hi: c.hi.clone(),
            bound_labels: (0..n).map(RowLabel::Variable).collect(),
            g: Vec::new(),
            m: 0,
            glo: Vec::new(),
            ghi: Vec::new(),
            g_labels: Vec::new(),
        };
        let qp = BoxQpSolver::new().solve(QpRef::Dense(&d), None);
        let mut x = vec![0.0; n];
        let info = BoxQpSolver::new().solve_box(&c.h, &c.g, &c.lo, &c.hi, &mut x).expect("solved");
        assert_eq!(x, qp.z, "case {case}");
        assert_eq!(info.iterations, qp.iterations, "case {case}");
    }
}

#[test]
fn bad_data_are_errors() {
    let h = [2.0, 0.0, 0.0, 2.0];
    let (g, lo, hi) = ([1.0, -1.0], [-1.0, -1.0], [1.0, 1.0]);
    let mut x = [0.0; 2];
    let mut bq = BoxQpSolver::new();
    assert_eq!(bq.solve_box(&[f64::NAN, 0.0, 0.0, 2.0], &g, &lo, &hi, &mut x), Err(BoxQpError::NotFinite));
    assert_eq!(bq.solve_box(&h, &[1.0, f64::INFINITY], &lo, &hi, &mut x), Err(BoxQpError::NotFinite));
    assert_eq!(bq.solve_box(&h, &g, &[-1.0, 2.0], &hi, &mut x), Err(BoxQpError::EmptyBounds(1)));
    assert_eq!(bq.solve_box(&h, &g, &[f64::NAN, -1.0], &hi, &mut x), Err(BoxQpError::EmptyBounds(0)));
    assert!(bq.free_indices().is_empty());
    // Indefinite H with both variables free at the start.
    let indefinite = [1.0, 0.0, 0.0, -1.0];
    let wide = [-1e3, -1e3];
    let up = [1e3, 1e3];
    assert_eq!(bq.solve_box(&indefinite, &[0.1, 0.1], &wide, &up, &mut x), Err(BoxQpError::NotPositiveDefinite));
    let mut pn = ProjectedNewton::new();
    let mut x = [0.0; 2];
    assert_eq!(pn.solve_box(&indefinite, &[0.1, 0.1], &wide, &up, &mut x), Err(BoxQpError::NotPositiveDefinite));
    // A good solve after the errors.
    let mut x = [5.0, f64::NAN];
    bq.solve_box(&h, &g, &lo, &hi, &mut x).expect("solved");
    assert!((x[0] + 0.5).abs() < 1e-15 && (x[1] - 0.5).abs() < 1e-15, "{x:?}");
    assert_eq!(bq.free_indices().len(), 2);
}
