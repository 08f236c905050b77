//! Criterion benches of the symbolic layer (`cargo bench -p ocp-cas`):
//! building and differentiating a 1,000-node expression, compiling (CSE) the Jacobian of the
//! inverse dynamics of a 3-link planar arm (6 states), and evaluating that Tape.

use criterion::{criterion_group, criterion_main, Criterion};
use ocp_cas::{Context, ExprId, SymId, Tape};
use std::hint::black_box;

/// Steps of [`build_expression`] that give a 1,001-node DAG (10 new nodes per step).
const STEPS_1000: i64 = 100;

/// A deterministic expression over x, y, z: `steps` rounds of `e ← sin(e + k v)·v + cos(e²/(k+1)) + v`.
fn build_expression(c: &mut Context, steps: i64) -> (ExprId, Vec<SymId>) {
    let vars: Vec<ExprId> = ["x", "y", "z"].iter().map(|n| c.symbol(n)).collect();
    let syms: Vec<SymId> = vars.iter().map(|&v| c.as_sym(v).unwrap()).collect();
    let mut e = vars[0];
    let mut k = 1i64;
    while k <= steps {
        let v = vars[(k % 3) as usize];
        let kk = c.int(k);
        let t = c.mul2(kk, v);
        let a = c.add2(e, t);
        let s = c.sin(a);
        let w = c.mul2(s, v);
        let q = c.rational(1, k + 1);
        let p = c.powi(e, 2);
        let pq = c.mul2(q, p);
        let cs = c.cos(pq);
        e = c.add(&[w, cs, v]);
        k += 1;
    }
    (e, syms)
}

/// Inverse dynamics τ(q, q̇, q̈) of an n-link planar arm by Euler–Lagrange, written the naive
/// symbolic way (point masses at link ends): a rigid-chain-sized expression.
fn planar_inverse_dynamics(c: &mut Context, n: usize) -> (Vec<ExprId>, Vec<SymId>, Vec<SymId>) {
    let q: Vec<ExprId> = (0..n).map(|i| c.symbol(&format!("q{i}"))).collect();
    let qd: Vec<ExprId> = (0..n).map(|i| c.symbol(&format!("qd{i}"))).collect();
    let qdd: Vec<ExprId> = (0..n).map(|i| c.symbol(&format!("qdd{i}"))).collect();
    let qs: Vec<SymId> = q.iter().map(|&e| c.as_sym(e).unwrap()).collect();
    let qds: Vec<SymId> = qd.iter().map(|&e| c.as_sym(e).unwrap()).collect();
    let (l, m, g) = (c.float(0.25), c.float(1.0), c.float(9.81));
    // Positions and velocities of each link tip.
    let mut angle = c.zero();
    let mut omega = c.zero();
    let (mut x, mut y, mut vx, mut vy) = (c.zero(), c.zero(), c.zero(), c.zero());
    let mut kinetic = Vec::new();
    let mut potential = Vec::new();
    for i in 0..n {
        angle = c.add2(angle, q[i]);
        omega = c.add2(omega, qd[i]);
        let (ca, sa) = (c.cos(angle), c.sin(angle));
        let dx = c.mul2(l, ca);
        let dy = c.mul2(l, sa);
        x = c.add2(x, dx);
        y = c.add2(y, dy);
        let dvx = c.mul(&[l, sa, omega]);
        vx = c.sub(vx, dvx);
        let dvy = c.mul(&[l, ca, omega]);
        vy = c.add2(vy, dvy);
        let v2 = {
            let a = c.powi(vx, 2);
            let b = c.powi(vy, 2);
            c.add2(a, b)
        };
        let half = c.rational(1, 2);
        kinetic.push(c.mul(&[half, m, v2]));
        potential.push(c.mul(&[m, g, y]));
    }
    let _ = x;
    let t = c.add(&kinetic);
    let v = c.add(&potential);
    let lag = c.sub(t, v);
    // τ_i = Σ_j ∂²L/∂q̇_i∂q̇_j q̈_j + Σ_j ∂²L/∂q̇_i∂q_j q̇_j − ∂L/∂q_i
    let mut tau = Vec::new();
    for i in 0..n {
        let dl_dqd = c.diff(lag, qds[i]);
        let mut terms = Vec::new();
        for j in 0..n {
            let a = c.diff(dl_dqd, qds[j]);
            terms.push(c.mul2(a, qdd[j]));
            let b = c.diff(dl_dqd, qs[j]);
            terms.push(c.mul2(b, qd[j]));
        }
        let dl_dq = c.diff(lag, qs[i]);
        let rhs = c.add(&terms);
        tau.push(c.sub(rhs, dl_dq));
    }
    let states: Vec<SymId> = qs.iter().chain(&qds).copied().collect();
    let mut inputs = states.clone();
    inputs.extend(qdd.iter().map(|&e| c.as_sym(e).unwrap()));
    (tau, states, inputs)
}

fn benches(cr: &mut Criterion) {
    {
        let mut c = Context::new();
        let (e, _) = build_expression(&mut c, STEPS_1000);
        eprintln!("1000-node expression: {} DAG nodes", c.dag_size(&[e]));
    }
    cr.bench_function("build 1000-node expression", |b| {
        b.iter(|| {
            let mut c = Context::new();
            black_box(build_expression(&mut c, STEPS_1000).0)
        })
    });
    cr.bench_function("build + gradient of 1000-node expression", |b| {
        b.iter(|| {
            let mut c = Context::new();
            let (e, syms) = build_expression(&mut c, STEPS_1000);
            black_box(c.gradient(e, &syms))
        })
    });

    let mut c = Context::new();
    let (tau, states, inputs) = planar_inverse_dynamics(&mut c, 3);
    let jac = c.jacobian(&tau, &states);
    let mut outputs = tau.clone();
    outputs.extend(jac.iter().flatten().copied());
    let tape = Tape::compile(&c, &outputs, &inputs).unwrap();
    eprintln!("3-link inverse dynamics + 3x6 Jacobian: {}", tape.stats());
    cr.bench_function("derive 3-link dynamics + Jacobian (6 states)", |b| {
        b.iter(|| {
            let mut c = Context::new();
            let (tau, states, _) = planar_inverse_dynamics(&mut c, 3);
            black_box(c.jacobian(&tau, &states))
        })
    });
    cr.bench_function("CSE/compile Tape of 3-link dynamics Jacobian", |b| {
        b.iter(|| black_box(Tape::compile(&c, &outputs, &inputs).unwrap()))
    });
    let mut ws = tape.workspace();
    let mut out = vec![0.0; tape.n_outputs()];
    let x: Vec<f64> = (0..inputs.len()).map(|i| 0.1 + 0.07 * i as f64).collect();
    cr.bench_function("Tape eval 3-link dynamics + Jacobian", |b| {
        b.iter(|| {
            tape.eval(black_box(&x), &mut out, &mut ws).unwrap();
            black_box(out[0])
        })
    });
    let (e, syms) = build_expression(&mut c, STEPS_1000);
    let big = Tape::compile(&c, &[e], &syms).unwrap();
    let mut ws2 = big.workspace();
    let mut o2 = [0.0];
    eprintln!("1000-node expression tape: {}", big.stats());
    cr.bench_function("Tape eval 1000-node expression", |b| {
        b.iter(|| {
            big.eval(black_box(&[0.3, -0.2, 0.5]), &mut o2, &mut ws2).unwrap();
            black_box(o2[0])
        })
    });
}

criterion_group!(cas, benches);
criterion_main!(cas);
