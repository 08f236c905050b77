//! Structural properties of rigid-chain equations of motion: M symmetric positive definite, the
//! Christoffel C with C q̇ equal to the Newton–Euler C q̇ and Ṁ − 2C skew-symmetric, random chains
//! of every element kind against the independent Jacobian path of `rigid_common`, and
//! parameters that stay symbolic.

#![allow(clippy::needless_range_loop)] // index loops read like the formulas

mod rigid_common;

use ocp_cas::{ExprId, Tape};
use ocp_dsl::ir::Dynamics;
use ocp_dsl::mechanics::{coriolis_matrix, potential_energy, rigid_dynamics};
use rigid_common::*;
use std::f64::consts::PI;

const STRUCTURAL: [&str; 8] = [
    "planar2_gplane",
    "planar7_gplane",
    "planar13_gplane",
    "puma560",
    "swingup3",
    "pendulum",
    "panda",
    "planar3_gperp",
];

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let mut rng = Rng(11);
    for name in STRUCTURAL {
        let r = Robot::load(name);
        let n = r.n;
        for i in 0..n {
            for j in 0..n {
                assert_eq!(r.dynamics.mass_matrix[i][j], r.dynamics.mass_matrix[j][i], "{name}: M[{i}][{j}]");
            }
        }
        let mut m = r.compile(&r.dynamics.mass_matrix_flat());
        for _ in 0..50 {
            let q = rng.vec(n, -PI, PI);
            let mq = m.at(&q, &vec![0.0; n]);
            assert!(cholesky(&mq, n).is_some(), "{name}: M not positive definite at {q:?}");
        }
    }
}

#[test]
fn christoffel_coriolis_matrix_matches_newton_euler_and_makes_mdot_minus_2c_skew() {
    let mut rng = Rng(13);
    for name in STRUCTURAL {
        let mut r = Robot::load(name);
        let n = r.n;
        let (qe, qde) = (r.qe(), r.qde());
        let mm = r.dynamics.mass_matrix.clone();
        let c = coriolis_matrix(&mut r.ctx, &mm, &qe, &qde).unwrap();
        // Ṁ = Σ_k ∂M/∂q_k q̇_k, differentiated here.
        let flat = r.dynamics.mass_matrix_flat();
        let mut mdot = vec![r.ctx.zero(); n * n];
        for k in 0..n {
            let d = r.ctx.diff_many(&flat, r.q[k]);
            for (x, dk) in mdot.iter_mut().zip(d) {
                let t = r.ctx.mul2(dk, qde[k]);
                *x = r.ctx.add2(*x, t);
            }
        }
        let cflat: Vec<ExprId> = c.iter().flatten().copied().collect();
        let mut cm = r.compile(&cflat);
        let mut md = r.compile(&mdot);
        let mut cqd = r.compile(&r.dynamics.coriolis);
        let (mut e_cqd, mut e_skew) = (0.0f64, 0.0f64);
        for _ in 0..20 {
            let q = rng.vec(n, -PI, PI);
            let qd = rng.vec(n, -2.0, 2.0);
            let cv = cm.at(&q, &qd);
            let cq: Vec<f64> = (0..n).map(|i| (0..n).map(|j| cv[i * n + j] * qd[j]).sum()).collect();
            e_cqd = e_cqd.max(max_rel(&cq, &cqd.at(&q, &qd)));
            let mdv = md.at(&q, &qd);
            let nmat: Vec<f64> = (0..n * n).map(|k| mdv[k] - 2.0 * cv[k]).collect();
            for i in 0..n {
                for j in 0..n {
                    let s = nmat[i * n + j] + nmat[j * n + i];
                    e_skew = e_skew.max(s.abs() / (1.0 + nmat[i * n + j].abs()));
                }
            }
        }
        println!("{name:<16} |C qd − RNEA| {e_cqd:.1e}   |N + Nᵀ| {e_skew:.1e}");
        assert!(e_cqd < 1e-11, "{name}: Christoffel C qd differs from Newton–Euler by {e_cqd:e}");
        assert!(e_skew < 1e-11, "{name}: Mdot − 2C is not skew-symmetric ({e_skew:e})");
    }
}

/// Random chains of every element kind in both conventions, with full inertia tensors and
/// parameters that are not quarter turns, against the Jacobian form.
#[test]
fn random_chains_with_prismatic_and_fixed_elements() {
    let mut rng = Rng(23);
    let mut seen = [false; 3];
    for case in 0..12 {
        let standard = case % 2 == 0;
        let count = 2 + (rng.next() % 5) as usize;
        let mut links = Vec::new();
        for k in 0..count {
            let kind = match (rng.next() % 5, k) {
                (_, 0) => Kind::Revolute,
                (0, _) => Kind::Prismatic,
                (1, _) => Kind::Fixed,
                _ => Kind::Revolute,
            };
            let quarter = |rng: &mut Rng| {
                if rng.next().is_multiple_of(2) {
                    (rng.next() % 4) as f64 * std::f64::consts::FRAC_PI_2 - std::f64::consts::PI
                } else {
                    rng.uniform(-3.0, 3.0)
                }
            };
            // A physically consistent inertia: R diag Rᵀ with random principal moments.
            let (p1, p2) = (rng.uniform(0.01, 0.1), rng.uniform(0.01, 0.1));
            let p3 = rng.uniform((p1 - p2).abs() + 0.001, p1 + p2);
            let rot = mul4(&rz(rng.uniform(-3.0, 3.0)), &rx(rng.uniform(-3.0, 3.0)));
            let mut inertia = [[0.0; 3]; 3];
            for (i, row) in inertia.iter_mut().enumerate() {
                for (j, x) in row.iter_mut().enumerate() {
                    *x = (0..3).map(|k| rot[i][k] * [p1, p2, p3][k] * rot[j][k]).sum();
                }
            }
            links.push(DescLink {
                kind,
                a: rng.uniform(-0.5, 0.5),
                alpha: quarter(&mut rng),
                d: rng.uniform(-0.5, 0.5),
                theta: quarter(&mut rng),
                mass: rng.uniform(0.2, 3.0),
                com: [rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2)],
                inertia,
                damping: rng.uniform(0.0, 0.5),
                spring: rng.uniform(0.0, 20.0),
            });
        }
        let gravity = [rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0), rng.uniform(-10.0, 10.0)];
        let desc = Desc { standard, gravity, links };
        let src = desc.to_ocp("random");
        let mut r = Robot::from_source("random", &src);
        let n = r.n;
        assert_eq!(n, desc.dof());
        let mut eom = Eom::new(&r);
        let qe = r.qe();
        let v = potential_energy(&mut r.ctx, &r.mech, &qe).unwrap();
        let mut pot = r.compile(&[v]);
        let mut spring = r.compile(&r.dynamics.spring);
        for l in &desc.links {
            seen[l.kind as usize] = true;
        }
        for _ in 0..5 {
            let q = rng.vec(n, -2.0, 2.0);
            let qd = rng.vec(n, -2.0, 2.0);
            let em = max_rel(&eom.m.at(&q, &qd), &desc.mass_matrix(&q));
            let eg = max_rel(&eom.g.at(&q, &qd), &desc.gravity_torque(&q));
            let ec = max_rel(&eom.cqd.at(&q, &qd), &desc.coriolis_fd(&q, &qd));
            let ev = rel(pot.at(&q, &qd)[0], desc.potential(&q));
            let joints: Vec<&DescLink> = desc.links.iter().filter(|l| l.kind != Kind::Fixed).collect();
            let bq: Vec<f64> = joints.iter().zip(&qd).map(|(l, v)| l.damping * v).collect();
            let kq: Vec<f64> = joints.iter().zip(&q).map(|(l, x)| l.spring * x).collect();
            let eb = max_rel(&eom.bqd.at(&q, &qd), &bq);
            let ek = max_rel(&spring.at(&q, &qd), &kq);
            assert!(
                em < 1e-12 && eg < 1e-12 && ev < 1e-12 && eb < 1e-15 && ek < 1e-15 && ec < 1e-6,
                "case {case}: M {em:e} g {eg:e} V {ev:e} bqd {eb:e} kq {ek:e} Cqd {ec:e}\n{src}"
            );
        }
    }
    assert_eq!(seen, [true; 3], "the random chains cover revolute, prismatic and fixed elements");
}

/// Parameters stay symbols until they are substituted: the planar arm's equations, compiled with
/// m, l, b as Tape inputs, match the Jacobian form of an arm with other masses and lengths.
#[test]
fn parameters_stay_symbolic() {
    let src = robot_source("planar2_gplane");
    let checked = ocp_dsl::check_source(&src);
    let mut program = checked.program.unwrap();
    let model = program.models[0].clone();
    let Dynamics::Mechanical(mech) = &model.dynamics else { panic!() };
    let states = model.states.syms();
    let xs: Vec<ExprId> = states.iter().map(|&s| program.ctx.sym(s)).collect();
    let d = rigid_dynamics(&mut program.ctx, mech, &xs[..2], &xs[2..], None).unwrap();
    let mut roots = d.mass_matrix_flat();
    roots.extend(&d.gravity);
    roots.extend(&d.coriolis);
    roots.extend(&d.damping);
    let mut inputs = states.clone();
    inputs.extend(model.param_syms());
    assert_eq!(model.params.iter().map(|p| p.var.name.as_str()).collect::<Vec<_>>(), ["m", "l", "b"]);
    let tape = Tape::compile(&program.ctx, &roots, &inputs).unwrap();
    let (m, l, b) = (2.5, 0.4, 0.03);
    let link = DescLink {
        kind: Kind::Revolute,
        a: l,
        alpha: 0.0,
        d: 0.0,
        theta: 0.0,
        mass: m,
        com: [-l / 2.0, 0.0, 0.0],
        inertia: [[0.0; 3], [0.0, m * l * l / 12.0, 0.0], [0.0, 0.0, m * l * l / 12.0]],
        damping: b,
        spring: 0.0,
    };
    let desc = Desc { standard: true, gravity: [0.0, -9.81, 0.0], links: vec![link.clone(), link] };
    let mut rng = Rng(37);
    for _ in 0..10 {
        let q = rng.vec(2, -PI, PI);
        let qd = rng.vec(2, -2.0, 2.0);
        let x = [q[0], q[1], qd[0], qd[1], m, l, b];
        let out = tape.eval_vec(&x).unwrap();
        assert!(max_rel(&out[..4], &desc.mass_matrix(&q)) < 1e-14);
        assert!(max_rel(&out[4..6], &desc.gravity_torque(&q)) < 1e-14);
        assert!(max_rel(&out[6..8], &desc.coriolis_fd(&q, &qd)) < 1e-8);
        assert!(max_rel(&out[8..10], &[b * qd[0], b * qd[1]]) < 1e-15);
    }
}

#[test]
fn panda_mass_matrix_is_positive_definite_at_random_states() {
    let r = Robot::load("panda");
    assert_eq!(r.n, 7);
    let mut m = r.compile(&r.dynamics.mass_matrix_flat());
    let mut rng = Rng(29);
    for _ in 0..200 {
        let q = rng.vec(7, -PI, PI);
        let mq = m.at(&q, &[0.0; 7]);
        for i in 0..7 {
            for j in 0..7 {
                assert!((mq[i * 7 + j] - mq[j * 7 + i]).abs() <= 1e-15 * (1.0 + mq[i * 7 + j].abs()));
            }
        }
        assert!(cholesky(&mq, 7).is_some(), "M not positive definite at {q:?}");
    }
}
