//! The two QP solvers against each other and against independent numbers (property tests):
//!
//! * random dense SPD box QPs (n = 1..40, some bounds infinite, some fixed lo == hi, bounds that
//!   cut off the unconstrained minimizer): the box solver and Clarabel (tolerance 1e-10) agree on
//!   z and the objective, both KKT residuals are small, the box solver's answer is feasible, and a
//!   warm re-solve after a small change of q equals a cold solve;
//! * random sparse QPs with equalities (and general rows and bounds that stay inactive): Clarabel
//!   against a dense KKT solve `[[P, Eᵀ], [E, 0]] [z; λ] = [−q; e]` by Gaussian elimination;
//! * bad data (NaN, lo > hi, mismatched dimensions): a Failed / Infeasible status, never a panic.

#![allow(clippy::needless_range_loop)] // index loops read like the formulas

use ocp_backends::qp::{
    AutoSolver, BoxQpSolver, ClarabelSolver, Csc, DenseQp, QpRef, QpSolver, QpStatus, RowLabel, SparseQp,
};
use proptest::prelude::*;

/// A small deterministic generator (SplitMix64) driven by a proptest seed.
struct Rng(u64);
impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^ (z >> 31)
    }
    /// Uniform in [−1, 1).
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next_u64() % n
    }
}

const INF: f64 = f64::INFINITY;

/// A random dense SPD box QP: P = M Mᵀ / n + δ I, q of size up to 10, bounds of five kinds.
fn random_box_qp(n: usize, seed: u64) -> DenseQp {
    let mut rng = Rng(seed);
    let m: Vec<f64> = (0..n * n).map(|_| rng.uniform()).collect();
    let delta = 0.1 + 0.9 * (rng.uniform() + 1.0) / 2.0;
    let mut p = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            let s: f64 = (0..n).map(|k| m[i * n + k] * m[j * n + k]).sum();
            p[j * n + i] = s / n as f64 + if i == j { delta } else { 0.0 };
        }
    }
    // symmetrize exactly
    for i in 0..n {
        for j in 0..i {
            let v = 0.5 * (p[j * n + i] + p[i * n + j]);
            p[j * n + i] = v;
            p[i * n + j] = v;
        }
    }
    let q: Vec<f64> = (0..n).map(|_| 10.0 * rng.uniform()).collect();
    let mut lo = vec![-INF; n];
    let mut hi = vec![INF; n];
    for i in 0..n {
        match rng.below(6) {
            0 => {} // free
            1 => {
                // a tight box: the unconstrained minimizer (of size ~|q|/δ) is usually outside
                let c = 0.5 * rng.uniform();
                let w = 0.05 + 0.5 * (rng.uniform() + 1.0) / 2.0;
                lo[i] = c - w;
                hi[i] = c + w;
            }
            2 => {
                let v = rng.uniform();
                lo[i] = v;
                hi[i] = v;
            }
            3 => lo[i] = 0.3 * rng.uniform(),
            4 => hi[i] = 0.3 * rng.uniform(),
            _ => {
                lo[i] = -1.0 - rng.uniform().abs();
                hi[i] = 1.0 + rng.uniform().abs();
            }
        }
    }
    DenseQp {
        n,
        p,
        q,
        c: rng.uniform(),
        lo,
        hi,
        bound_labels: (0..n).map(RowLabel::Variable).collect(),
        g: Vec::new(),
        m: 0,
        glo: Vec::new(),
        ghi: Vec::new(),
        g_labels: Vec::new(),
    }
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |a, b| a.max(b.abs()))
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// The unconstrained minimizer −P⁻¹ q by Gaussian elimination (to check that bounds bite).
fn unconstrained(d: &DenseQp) -> Vec<f64> {
    let n = d.n;
    let mut a = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            a[i * n + j] = d.p[j * n + i];
        }
    }
    let rhs: Vec<f64> = d.q.iter().map(|v| -v).collect();
    gauss_solve(a, rhs, n).expect("P is SPD")
}

/// Solves the row-major `n × n` system `a x = b` by Gaussian elimination with partial pivoting.
fn gauss_solve(mut a: Vec<f64>, mut b: Vec<f64>, n: usize) -> Option<Vec<f64>> {
    for col in 0..n {
        let piv = (col..n).max_by(|&r, &s| a[r * n + col].abs().total_cmp(&a[s * n + col].abs()))?;
        if a[piv * n + col].abs() < 1e-14 {
            return None;
        }
        if piv != col {
            for j in 0..n {
                a.swap(piv * n + j, col * n + j);
            }
            b.swap(piv, col);
        }
        for r in col + 1..n {
            let f = a[r * n + col] / a[col * n + col];
            if f != 0.0 {
                for j in col..n {
                    a[r * n + j] -= f * a[col * n + j];
                }
                b[r] -= f * b[col];
            }
        }
    }
    let mut x = vec![0.0; n];
    for i in (0..n).rev() {
        let s: f64 = (i + 1..n).map(|j| a[i * n + j] * x[j]).sum();
        x[i] = (b[i] - s) / a[i * n + i];
    }
    Some(x)
}

fn config() -> ProptestConfig {
    // a fixed seed keeps CI reproducible (OCP_PROPTEST_SEED explores others)
    let seed = std::env::var("OCP_PROPTEST_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(2026);
    ProptestConfig {
        cases: 64,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(seed),
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn box_solver_and_clarabel_agree_on_random_box_qps(n in 1usize..40, seed in any::<u64>()) {
        let d = random_box_qp(n, seed);
        let qp = QpRef::Dense(&d);
        let mut bq = BoxQpSolver::new();
        let mut cl = ClarabelSolver::with_tolerance(1e-10);
        let b = bq.solve(qp, None);
        let c = cl.solve(qp, None);
        prop_assert_eq!(&b.status, &QpStatus::Solved, "box solver on n = {}", n);
        prop_assert!(c.status.is_solved(), "clarabel on n = {}: {}", n, c.status);
        let scale = 1.0 + max_abs(&b.z);
        let dz = max_diff(&b.z, &c.z);
        prop_assert!(dz < 1e-6 * scale, "n = {}: z differ by {:e}", n, dz);
        let dj = (b.objective - c.objective).abs() / (1.0 + b.objective.abs());
        prop_assert!(dj < 1e-8, "n = {}: objectives {} vs {} ({:e} relative)", n, b.objective, c.objective, dj);
        prop_assert!((b.objective - qp.objective(&b.z)).abs() <= 1e-12 * (1.0 + b.objective.abs()));
        let kb = qp.kkt_residual(&b.z, &b.y);
        let kc = qp.kkt_residual(&c.z, &c.y);
        prop_assert!(kb < 1e-7, "n = {}: box KKT residual {:e}", n, kb);
        prop_assert!(kc < 1e-7, "n = {}: clarabel KKT residual {:e}", n, kc);
        // the box solver's answer is feasible (exactly: it clamps to the bounds)
        for i in 0..n {
            prop_assert!(d.lo[i] <= b.z[i] && b.z[i] <= d.hi[i], "z[{}] = {} outside [{}, {}]", i, b.z[i], d.lo[i], d.hi[i]);
        }
        prop_assert_eq!(qp.infeasibility(&b.z), 0.0);
        // fixed variables sit on their value
        for i in (0..n).filter(|&i| d.lo[i] == d.hi[i]) {
            prop_assert_eq!(b.z[i], d.lo[i]);
        }
    }

    #[test]
    fn warm_resolve_after_a_small_change_of_q_equals_a_cold_solve(n in 1usize..40, seed in any::<u64>()) {
        let d = random_box_qp(n, seed);
        let mut warm_solver = BoxQpSolver::new();
        let first = warm_solver.solve(QpRef::Dense(&d), None);
        prop_assert_eq!(&first.status, &QpStatus::Solved);
        let mut rng = Rng(seed ^ 0x5555);
        let mut d2 = d.clone();
        for v in d2.q.iter_mut() {
            *v += 0.05 * rng.uniform();
        }
        let warm = warm_solver.solve(QpRef::Dense(&d2), Some(&first.z));
        let cold = BoxQpSolver::new().solve(QpRef::Dense(&d2), None);
        prop_assert_eq!(&warm.status, &QpStatus::Solved);
        prop_assert_eq!(&cold.status, &QpStatus::Solved);
        let dz = max_diff(&warm.z, &cold.z);
        prop_assert!(dz < 1e-9 * (1.0 + max_abs(&cold.z)), "n = {}: warm and cold differ by {:e}", n, dz);
        prop_assert!((warm.objective - cold.objective).abs() < 1e-10 * (1.0 + cold.objective.abs()));
        prop_assert!(QpRef::Dense(&d2).kkt_residual(&warm.z, &warm.y) < 1e-7);
    }
}

/// The bounds really cut off the unconstrained minimizer in most generated problems (so the
/// property test above compares constrained solutions, not just two linear solves).
#[test]
fn the_generated_bounds_make_the_unconstrained_minimizer_infeasible() {
    let mut cut = 0;
    let total = 64;
    for seed in 0..total {
        let d = random_box_qp(1 + (seed as usize * 7) % 39, seed);
        let z = unconstrained(&d);
        if QpRef::Dense(&d).infeasibility(&z) > 1e-6 {
            cut += 1;
        }
    }
    assert!(cut * 10 >= total * 8, "only {cut} of {total} problems have an infeasible unconstrained minimizer");
}

/// A random sparse QP: tridiagonal SPD P (upper triangle stored), `ne` sparse equality rows of
/// full rank, `mg` general rows with wide finite bounds, wide or infinite simple bounds.
fn random_sparse_qp(n: usize, ne: usize, mg: usize, seed: u64) -> SparseQp {
    let mut rng = Rng(seed);
    let mut p = Csc::building(n, n);
    for j in 0..n {
        if j > 0 {
            p.push(j - 1, 0.4 * rng.uniform());
        }
        p.push(j, 1.0 + (rng.uniform() + 1.0));
        p.end_column();
    }
    // E: row i has a unit-ish entry in column i (full row rank since ne ≤ n) plus two random ones
    let mut e_dense = vec![0.0; ne * n];
    for i in 0..ne {
        e_dense[i * n + i] = 1.0 + 0.5 * rng.uniform().abs();
        for _ in 0..2 {
            let j = rng.below(n as u64) as usize;
            if j != i {
                e_dense[i * n + j] += rng.uniform();
            }
        }
    }
    let mut e = Csc::building(ne, n);
    for j in 0..n {
        for i in 0..ne {
            if e_dense[i * n + j] != 0.0 {
                e.push(i, e_dense[i * n + j]);
            }
        }
        e.end_column();
    }
    let mut g = Csc::building(mg, n);
    for j in 0..n {
        for i in 0..mg {
            if (i + j) % 3 == 0 {
                g.push(i, rng.uniform());
            }
        }
        g.end_column();
    }
    let lo: Vec<f64> = (0..n).map(|i| if i % 3 == 0 { -INF } else { -1e3 }).collect();
    let hi: Vec<f64> = (0..n).map(|i| if i % 4 == 1 { INF } else { 1e3 }).collect();
    SparseQp {
        p,
        q: (0..n).map(|_| 3.0 * rng.uniform()).collect(),
        c: 0.0,
        lo,
        hi,
        bound_labels: (0..n).map(RowLabel::Variable).collect(),
        e,
        e_rhs: (0..ne).map(|_| rng.uniform()).collect(),
        e_labels: (0..ne).map(|i| RowLabel::Dynamics { stage: 0, index: i }).collect(),
        g,
        glo: (0..mg).map(|i| if i % 2 == 0 { -1e4 } else { -INF }).collect(),
        ghi: vec![1e4; mg],
        g_labels: (0..mg).map(RowLabel::Variable).collect(),
    }
}

/// The equality-constrained minimizer and multipliers from the dense KKT system.
fn kkt_solve(s: &SparseQp) -> (Vec<f64>, Vec<f64>) {
    let n = s.q.len();
    let ne = s.e_rhs.len();
    let k = n + ne;
    let mut a = vec![0.0; k * k];
    let pd = s.p.to_dense(); // upper triangle, column-major
    for j in 0..n {
        for i in 0..n {
            let v = pd[j * n + i];
            if v != 0.0 {
                a[i * k + j] = v;
                a[j * k + i] = v;
            }
        }
    }
    let ed = s.e.to_dense(); // ne × n column-major
    for j in 0..n {
        for i in 0..ne {
            a[(n + i) * k + j] = ed[j * ne + i];
            a[j * k + n + i] = ed[j * ne + i];
        }
    }
    let mut rhs: Vec<f64> = s.q.iter().map(|v| -v).collect();
    rhs.extend_from_slice(&s.e_rhs);
    let x = gauss_solve(a, rhs, k).expect("nonsingular KKT matrix");
    (x[..n].to_vec(), x[n..].to_vec())
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn clarabel_matches_a_dense_kkt_solve_with_equalities(n in 2usize..30, frac in 0.0f64..1.0, mg in 0usize..4, seed in any::<u64>()) {
        let ne = 1 + ((n - 1) as f64 * frac) as usize; // 1 ≤ ne ≤ n − 1
        let s = random_sparse_qp(n, ne, mg, seed);
        let (z, lambda) = kkt_solve(&s);
        let qp = QpRef::Sparse(&s);
        // no inequality is active at the equality-constrained minimizer (the bounds are wide: the
        // infeasibility left is the rounding of E z = e)
        prop_assume!(qp.infeasibility(&z) < 1e-12 && max_abs(&z) < 1e2);
        // 1e-10 gaps are near f64's reach for some scalings: 1e-9 with room to iterate
        let mut cl = ClarabelSolver::with_tolerance(1e-9);
        cl.set_max_iter(500);
        let c = cl.solve(qp, None);
        prop_assert!(c.status.is_solved(), "{}", c.status);
        let dz = max_diff(&c.z, &z);
        prop_assert!(dz < 1e-6 * (1.0 + max_abs(&z)), "n = {} ne = {}: z differ by {:e}", n, ne, dz);
        let dy = max_diff(&c.y[n..n + ne], &lambda);
        prop_assert!(dy < 1e-5 * (1.0 + max_abs(&lambda)), "equality multipliers differ by {:e}", dy);
        prop_assert!((c.objective - qp.objective(&z)).abs() < 1e-8 * (1.0 + c.objective.abs()));
        prop_assert!(qp.kkt_residual(&c.z, &c.y) < 1e-7, "KKT residual {:e}", qp.kkt_residual(&c.z, &c.y));
        // the multipliers of the inactive bounds and rows are (numerically) zero
        prop_assert!(max_abs(&c.y[..n]) < 1e-6 && max_abs(&c.y[n + ne..]) < 1e-6);
        // the same QP again through the kept solver object (values updated in place)
        let again = cl.solve(qp, None);
        prop_assert!(max_diff(&again.z, &c.z) < 1e-9 * (1.0 + max_abs(&z)));
    }
}

fn small_dense() -> DenseQp {
    random_box_qp(5, 11)
}

fn both() -> Vec<Box<dyn QpSolver>> {
    vec![Box::new(BoxQpSolver::new()), Box::new(ClarabelSolver::with_tolerance(1e-10))]
}

fn refused(status: &QpStatus) -> bool {
    matches!(status, QpStatus::Failed(_) | QpStatus::Infeasible(_))
}

#[test]
fn nan_in_q_is_a_failure() {
    let mut d = small_dense();
    d.q[2] = f64::NAN;
    for mut s in both() {
        let sol = s.solve(QpRef::Dense(&d), None);
        assert!(matches!(sol.status, QpStatus::Failed(_)), "{}: {}", s.name(), sol.status);
    }
    let mut sp = random_sparse_qp(6, 2, 1, 3);
    sp.q[0] = f64::NAN;
    let sol = ClarabelSolver::new().solve(QpRef::Sparse(&sp), None);
    assert!(matches!(sol.status, QpStatus::Failed(_)), "{}", sol.status);
}

#[test]
fn nan_in_a_bound_is_a_failure() {
    let mut d = small_dense();
    d.lo[1] = f64::NAN;
    let sol = BoxQpSolver::new().solve(QpRef::Dense(&d), None);
    assert!(matches!(sol.status, QpStatus::Failed(_)), "boxqp: {}", sol.status);
}

#[test]
fn lower_above_upper_is_infeasible_or_failed() {
    let mut d = small_dense();
    d.lo[3] = 1.0;
    d.hi[3] = -1.0;
    for mut s in both() {
        let sol = s.solve(QpRef::Dense(&d), None);
        assert!(refused(&sol.status), "{}: {}", s.name(), sol.status);
    }
    // the box solver names the bound
    let sol = BoxQpSolver::new().solve(QpRef::Dense(&d), None);
    assert_eq!(sol.status, QpStatus::Infeasible(vec![RowLabel::Variable(3)]));
    let mut sp = random_sparse_qp(6, 2, 1, 3);
    sp.lo[4] = 2.0;
    sp.hi[4] = 1.0;
    let sol = ClarabelSolver::new().solve(QpRef::Sparse(&sp), None);
    assert!(refused(&sol.status), "clarabel sparse: {}", sol.status);
}

/// Runs `f` and reports a panic as an error instead of aborting the test.
fn no_panic<T>(what: &str, f: impl FnOnce() -> T + std::panic::UnwindSafe) -> T {
    std::panic::catch_unwind(f).unwrap_or_else(|_| panic!("{what}: the solver panicked instead of returning Failed"))
}

#[test]
fn dense_dimension_mismatch_is_a_failure_for_the_box_solver() {
    for (what, edit) in [
        (
            "short q",
            (|d: &mut DenseQp| {
                d.q.pop();
            }) as fn(&mut DenseQp),
        ),
        ("short lo", |d: &mut DenseQp| {
            d.lo.pop();
        }),
        ("long hi", |d: &mut DenseQp| d.hi.push(1.0)),
        ("short P", |d: &mut DenseQp| {
            d.p.pop();
        }),
    ] {
        let mut d = small_dense();
        edit(&mut d);
        let sol = no_panic(what, || BoxQpSolver::new().solve(QpRef::Dense(&d), None));
        assert!(matches!(sol.status, QpStatus::Failed(_)), "boxqp, {what}: {}", sol.status);
    }
}

#[test]
fn dense_dimension_mismatch_is_a_failure_for_clarabel() {
    let mut bad = Vec::new();
    for (what, edit) in [
        (
            "short q",
            (|d: &mut DenseQp| {
                d.q.pop();
            }) as fn(&mut DenseQp),
        ),
        ("short lo", |d: &mut DenseQp| {
            d.lo.pop();
        }),
        ("long hi", |d: &mut DenseQp| d.hi.push(1.0)),
        ("long lo and hi", |d: &mut DenseQp| {
            d.lo.push(0.0);
            d.hi.push(1.0);
        }),
        ("short P", |d: &mut DenseQp| {
            d.p.pop();
        }),
    ] {
        let mut d = small_dense();
        edit(&mut d);
        match std::panic::catch_unwind(|| ClarabelSolver::new().solve(QpRef::Dense(&d), None)) {
            Ok(sol) if matches!(sol.status, QpStatus::Failed(_)) => {}
            Ok(sol) => bad.push(format!("{what}: status {}", sol.status)),
            Err(_) => bad.push(format!("{what}: panicked")),
        }
    }
    assert!(bad.is_empty(), "clarabel on mismatched dense QPs: {bad:?}");
}

#[test]
fn sparse_dimension_mismatch_is_a_failure_for_clarabel() {
    let mut bad = Vec::new();
    for (what, edit) in [
        (
            "short e_rhs",
            (|s: &mut SparseQp| {
                s.e_rhs.pop();
            }) as fn(&mut SparseQp),
        ),
        ("long lo and hi", |s: &mut SparseQp| {
            s.lo.push(0.0);
            s.hi.push(1.0);
        }),
        ("short glo", |s: &mut SparseQp| {
            s.glo.pop();
        }),
        ("E with one column too many", |s: &mut SparseQp| {
            s.e.n += 1;
            s.e.colptr.push(*s.e.colptr.last().unwrap());
        }),
    ] {
        let mut s = random_sparse_qp(6, 2, 2, 5);
        edit(&mut s);
        match std::panic::catch_unwind(|| ClarabelSolver::new().solve(QpRef::Sparse(&s), None)) {
            Ok(sol) if matches!(sol.status, QpStatus::Failed(_)) => {}
            Ok(sol) => bad.push(format!("{what}: status {}", sol.status)),
            Err(_) => bad.push(format!("{what}: panicked")),
        }
    }
    assert!(bad.is_empty(), "clarabel on mismatched sparse QPs: {bad:?}");
}

#[test]
fn the_box_solver_refuses_sparse_and_general_rows() {
    let s = random_sparse_qp(6, 2, 1, 3);
    let sol = BoxQpSolver::new().solve(QpRef::Sparse(&s), None);
    assert!(matches!(sol.status, QpStatus::Failed(_)), "{}", sol.status);
    let mut d = small_dense();
    d.m = 1;
    d.g = vec![1.0; d.n];
    d.glo = vec![-1.0];
    d.ghi = vec![1.0];
    d.g_labels = vec![RowLabel::Variable(0)];
    assert!(!BoxQpSolver::new().supports(QpRef::Dense(&d)));
    let sol = BoxQpSolver::new().solve(QpRef::Dense(&d), None);
    assert!(matches!(sol.status, QpStatus::Failed(_)), "{}", sol.status);
}

/// `auto`'s fallback exercised (issue #21): a box QP the box solver cannot finish (P = 0, a
/// linear objective in a box: no Newton step) goes to Clarabel, whose answer `auto` returns —
/// the corner z = (−1, 1) with objective −3.
#[test]
fn auto_falls_back_from_the_box_solver_to_clarabel() {
    let d = DenseQp {
        n: 2,
        p: vec![0.0; 4],
        q: vec![1.0, -2.0],
        c: 0.0,
        lo: vec![-1.0; 2],
        hi: vec![1.0; 2],
        bound_labels: (0..2).map(RowLabel::Variable).collect(),
        g: Vec::new(),
        m: 0,
        glo: Vec::new(),
        ghi: Vec::new(),
        g_labels: Vec::new(),
    };
    let alone = BoxQpSolver::new().solve(QpRef::Dense(&d), None);
    assert!(!alone.status.is_solved(), "the box solver finished on its own ({:?}): no fallback tested", alone.status);
    let auto = AutoSolver::new().solve(QpRef::Dense(&d), None);
    assert!(auto.status.is_solved(), "{:?}", auto.status);
    assert!(max_diff(&auto.z, &[-1.0, 1.0]) < 1e-6, "{:?}", auto.z);
    assert!((auto.objective + 3.0).abs() < 1e-6, "{}", auto.objective);
}
