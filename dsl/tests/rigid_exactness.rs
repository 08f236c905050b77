//! Rigid-chain equations of motion: exact quarter-turn constants, errors for continuum chains
//! and bad arguments, inverse dynamics, and expression sizes that grow linearly with the chain.
//! Run with `--nocapture` to see the DAG/Tape sizes.

#![allow(clippy::needless_range_loop)] // index loops read like the formulas

mod rigid_common;

use ocp_cas::{ExprId, Tape};
use ocp_dsl::ir::Dynamics;
use ocp_dsl::mechanics::{coriolis_matrix, forward_kinematics, rigid_dynamics, MechanicsError};
use rigid_common::*;

/// Quarter-turn twists and offsets are exact: every rotation of the Puma's and the Panda's link
/// frames is built from exact 0, ±1 and sin/cos of the joint angles only (no `cos(π/2) = 6e-17`),
/// so at q = 0 the rotations are exactly signed permutations; the hanging pendulum and swing-up
/// arm have exactly zero gravity torque at q = 0, and the pendulum's M is the constant 1.
#[test]
fn quarter_turn_constants_are_exact() {
    for name in ["puma560", "panda", "swingup3", "pendulum"] {
        let mut r = Robot::load(name);
        let n = r.n;
        let qe = r.qe();
        let frames = forward_kinematics(&mut r.ctx, &r.mech, &qe).unwrap();
        let rots: Vec<ExprId> = frames.iter().flat_map(|f| f.rotation).collect();
        for id in r.ctx.reachable(&rots) {
            if let Some(x) = r.ctx.as_num(id) {
                assert!(x.as_rational().is_some(), "{name}: float constant {} in a link rotation", x.to_f64());
            }
        }
        let mut t = r.compile(&rots);
        for x in t.at(&vec![0.0; n], &vec![0.0; n]) {
            assert!(x == 0.0 || x.abs() == 1.0, "{name}: rotation entry {x:e} at q = 0");
        }
    }
    for name in ["swingup3", "pendulum"] {
        let r = Robot::load(name);
        let g = r.compile(&r.dynamics.gravity).at(&vec![0.0; r.n], &vec![0.0; r.n]);
        assert!(g.iter().all(|&x| x == 0.0), "{name}: g(0) = {g:?}");
    }
    let r = Robot::load("pendulum");
    assert_eq!(r.ctx.as_num(r.dynamics.mass_matrix[0][0]).map(|x| x.to_f64()), Some(1.0));
}

#[test]
fn continuum_chains_and_bad_arguments_are_errors() {
    let src = "model soft {\n  input tau[2]\n  chain { continuum seg { height = 0.2, radius = 0.05, mass = 1 } }\n  actuator torque(tau)\n}\n";
    let checked = ocp_dsl::check_source(src);
    let mut program = checked.program.expect("checks");
    let Dynamics::Mechanical(mech) = &program.models[0].dynamics else { panic!() };
    let q: Vec<ExprId> = (0..2).map(|i| program.ctx.symbol(&format!("q[{i}]"))).collect();
    let err = rigid_dynamics(&mut program.ctx, mech, &q, &q, None).unwrap_err();
    assert!(
        matches!(&err, MechanicsError::Unsupported { element: 0, what: "continuum joint", name: Some(n) } if n == "seg"),
        "{err:?}"
    );
    assert!(err.to_string().contains("continuum"), "{err}");

    let mut r = Robot::load("planar2_gplane");
    let (qe, qde) = (r.qe(), r.qde());
    let err = rigid_dynamics(&mut r.ctx, &r.mech, &qe[..1], &qde, None).unwrap_err();
    assert_eq!(err, MechanicsError::Dimension { what: "q", expected: 2, got: 1 });
    let err = rigid_dynamics(&mut r.ctx, &r.mech, &qe, &qde, Some(&qde[..1])).unwrap_err();
    assert_eq!(err, MechanicsError::Dimension { what: "qdd", expected: 2, got: 1 });
    let two = r.ctx.int(2);
    let mm = r.dynamics.mass_matrix.clone();
    let err = coriolis_matrix(&mut r.ctx, &mm, &[qe[0], two], &qde).unwrap_err();
    assert_eq!(err, MechanicsError::NotASymbol { what: "q", index: 1 });
}

/// With q̈ given, the inverse dynamics equal M q̈ + C q̇ + g.
#[test]
fn inverse_dynamics_is_m_qdd_plus_bias() {
    let mut r = Robot::load("puma560");
    let n = r.n;
    let (qe, qde) = (r.qe(), r.qde());
    let a: Vec<ExprId> = (0..n).map(|i| r.ctx.symbol(&format!("qdd[{i}]"))).collect();
    let d = rigid_dynamics(&mut r.ctx, &r.mech, &qe, &qde, Some(&a)).unwrap();
    let id = d.inverse_dynamics.clone().unwrap();
    let mut inputs = r.inputs();
    inputs.extend(a.iter().map(|&e| r.ctx.as_sym(e).unwrap()));
    let mut roots = id.clone();
    roots.extend(d.mass_matrix_flat());
    roots.extend(&d.bias);
    let mut t = Compiled::new(&r.ctx, &roots, &inputs);
    let mut rng = Rng(31);
    for _ in 0..20 {
        let x = rng.vec(3 * n, -2.0, 2.0);
        t.tape.eval(&x, &mut t.out, &mut t.ws).unwrap();
        let o = &t.out;
        for i in 0..n {
            let want = o[n + n * n + i] + (0..n).map(|j| o[n + i * n + j] * x[2 * n + j]).sum::<f64>();
            assert!(rel(o[i], want) < 1e-12, "τ[{i}] = {} vs {want}", o[i]);
        }
    }
}

fn planar_source(n: usize) -> String {
    robot_source("planar7_gplane").replace("const n = 7", &format!("const n = {n}"))
}

/// DAG sizes of M, C q̇ and g for planar chains of 1…13 links and the Puma 560: C q̇ and g grow
/// linearly with n (constant increments), M with its n² entries.
#[test]
fn expression_size_grows_linearly() {
    println!("{:>4} {:>8} {:>8} {:>8}   (DAG nodes; Tape ops in brackets)", "n", "M", "Cqd", "g");
    let mut sizes = Vec::new();
    let mut tape_ops = Vec::new();
    for n in 1..=13 {
        let r = Robot::from_source(&format!("planar{n}"), &planar_source(n));
        let d = &r.dynamics;
        let (m, c, g) = (d.mass_matrix_flat(), d.coriolis.clone(), d.gravity.clone());
        let s = [r.ctx.dag_size(&m), r.ctx.dag_size(&c), r.ctx.dag_size(&g)];
        let ops = [
            Tape::compile(&r.ctx, &m, &r.inputs()).unwrap().stats().ops,
            Tape::compile(&r.ctx, &c, &r.inputs()).unwrap().stats().ops,
            Tape::compile(&r.ctx, &g, &r.inputs()).unwrap().stats().ops,
        ];
        println!("{n:>4} {:>8} {:>8} {:>8}   [{} {} {}]", s[0], s[1], s[2], ops[0], ops[1], ops[2]);
        sizes.push(s);
        tape_ops.push(ops);
    }
    for name in ["puma560", "panda"] {
        let r = Robot::load(name);
        let d = &r.dynamics;
        for (what, roots) in [("M", d.mass_matrix_flat()), ("Cqd", d.coriolis.clone()), ("g", d.gravity.clone())] {
            let st = Tape::compile(&r.ctx, &roots, &r.inputs()).unwrap().stats();
            println!("{name} {what}: DAG {} nodes, Tape {} ops {:?}", r.ctx.dag_size(&roots), st.ops, st.by_kind);
        }
    }
    for n in [7usize, 13] {
        let r = Robot::from_source(&format!("planar{n}"), &planar_source(n));
        let d = &r.dynamics;
        for (what, roots) in [("M", d.mass_matrix_flat()), ("Cqd", d.coriolis.clone()), ("g", d.gravity.clone())] {
            let st = Tape::compile(&r.ctx, &roots, &r.inputs()).unwrap().stats();
            println!("planar{n} {what}: DAG {} nodes, Tape {} ops {:?}", r.ctx.dag_size(&roots), st.ops, st.by_kind);
        }
    }
    // Linear growth of C q̇ and g, in the DAG and in the Tape: the increment per link stays
    // bounded (from 4…7 links to 10…13 links it may grow by at most a third), and M grows no
    // faster than its n² entries.
    for k in [1usize, 2] {
        for (what, table) in [("DAG", &sizes), ("Tape", &tape_ops)] {
            let inc = |a: usize, b: usize| (table[b - 1][k] - table[a - 1][k]) as f64 / (b - a) as f64;
            assert!(
                inc(10, 13) <= 1.34 * inc(4, 7),
                "{what} of quantity {k}: {} per link at 10…13 links, {} at 4…7",
                inc(10, 13),
                inc(4, 7)
            );
        }
    }
    let per_entry = |n: usize| sizes[n - 1][0] as f64 / (n * n) as f64;
    assert!(per_entry(13) <= 2.0 * per_entry(7), "M: {} vs {} nodes per entry", per_entry(13), per_entry(7));
}
