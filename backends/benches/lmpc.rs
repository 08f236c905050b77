//! Linear-MPC assembly + solve on the chapter-5 n-link planar robots (section 5.4.6 set-up, 5
//! knots, |τ| ≤ 2): one MPC step from a new linearization ("cold": formulation and solver built
//! afresh) and a step where only x₀ changed ("x0": S and P reused, the box solver warm-started),
//! for the condensed formulation with the box-QP solver and Clarabel, and partial condensing.
//! `cargo bench -p ocp-backends --bench lmpc`; the full table with the Python + OSQP comparison
//! is `ocp experiment qp-scaling`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use ocp_backends::lmpc::{scaling, solve, Formulation, Formulator};
use ocp_backends::qp::solver_by_name;
use std::hint::black_box;

const NLINK: &str = include_str!("../../models/nlink_planar.ocp");

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("lmpc_step");
    g.sample_size(30);
    for (n, t) in [(7, 50), (7, 100), (13, 50), (13, 100)] {
        let case = scaling::planar_cases(NLINK, n, t, 5, 1, 7).unwrap().remove(0);
        let pr = case.problem;
        let id = format!("n{n}_T{t}");
        for (label, f, s) in [
            ("dense_boxqp_cold", Formulation::Condensed, "boxqp"),
            ("dense_clarabel_cold", Formulation::Condensed, "clarabel"),
            ("partial_clarabel_cold", Formulation::Partial(0), "clarabel"),
        ] {
            g.bench_function(BenchmarkId::new(label, &id), |b| {
                b.iter(|| {
                    let mut fm = Formulator::new(f);
                    let mut solver = solver_by_name(s).unwrap();
                    black_box(solve(&pr, &mut fm, solver.as_mut(), None).unwrap().objective)
                })
            });
        }
        let mut fm = Formulator::new(Formulation::Condensed);
        let mut solver = solver_by_name("boxqp").unwrap();
        let mut moving = pr.clone();
        let x0 = pr.x0.clone();
        let mut k = 0usize;
        g.bench_function(BenchmarkId::new("dense_boxqp_x0", &id), |b| {
            b.iter(|| {
                k += 1;
                for (i, v) in moving.x0.iter_mut().enumerate() {
                    *v = x0[i] + 1e-3 * ((k + i) as f64).sin();
                }
                black_box(solve(&moving, &mut fm, solver.as_mut(), None).unwrap().objective)
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
