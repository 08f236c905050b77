//! The recursive chain dynamics (per-segment closed forms composed along the chain) against the
//! energy method with 16 Gauss–Legendre discs per joint, an independent algorithm: on the
//! three-joint continuum chain, the orange arm, a single joint, DH chains, and at the straight
//! configurations where closed forms are usually singular.

mod common;
use common::load;
use ocp_cas::{ExprId, SymId, Tape};
use ocp_dsl::ir::Model;
use ocp_dsl::mechanics::mixed::mixed_chain_dynamics;
use ocp_dsl::mechanics::recursive::recursive_chain_dynamics;

fn rng(seed: &mut u64) -> f64 {
    *seed ^= *seed << 13;
    *seed ^= *seed >> 7;
    *seed ^= *seed << 17;
    (*seed >> 11) as f64 / (1u64 << 53) as f64
}

/// Both builders' M, C q̇, g, inverse dynamics (and the recursive Christoffel C q̇) in one Tape of
/// [q, qd, p, qdd].
struct Pair {
    tape: Tape,
    model: Model,
    n: usize,
    continuum: Vec<bool>,
}

fn pair(file: &str) -> Pair {
    let src = std::fs::read_to_string(file).expect("robot file");
    let (mut ctx, model, mech) = load(&src);
    let n = mech.dof;
    let st: Vec<ExprId> = model.states.vars.iter().map(|v| ctx.sym(v.sym)).collect();
    let (q, qd) = (st[..n].to_vec(), st[n..2 * n].to_vec());
    let mut inputs: Vec<SymId> = model.states.vars.iter().map(|v| v.sym).collect();
    inputs.extend(model.param_syms());
    let qdd_syms = ctx.fresh_symbols("qdd", n);
    inputs.extend(&qdd_syms);
    let qdd: Vec<ExprId> = qdd_syms.iter().map(|&s| ctx.sym(s)).collect();
    let a = recursive_chain_dynamics(&mut ctx, &mech, &q, &qd, &qdd).expect("recursive");
    let b = mixed_chain_dynamics(&mut ctx, &mech, &q, &qd, &qdd, 16).expect("energy method");
    let mut outs = Vec::new();
    for d in [&a, &b] {
        outs.extend(d.mass_matrix.concat());
        outs.extend(d.coriolis.iter().copied());
        outs.extend(d.gravity.iter().copied());
        // (the energy method's is M q̈ + C q̇ + g composed; the recursion's one pass)
        outs.extend(d.inverse_dynamics.iter().copied());
    }
    for row in &a.coriolis_matrix {
        outs.push(ctx.dot(row, &qd));
    }
    let tape = Tape::compile(&ctx, &outs, &inputs).expect("tape");
    let ops = |e: Vec<ExprId>| Tape::compile(&ctx, &e, &inputs).expect("tape").stats().ops;
    eprintln!(
        "{file}: ops recursive M {}, C q̇ {}, g {}, all {}; energy method (16 discs) M {}, C q̇ {}, g {}",
        ops(a.mass_matrix.concat()),
        ops(a.coriolis.clone()),
        ops(a.gravity.clone()),
        ops([a.mass_matrix.concat(), a.coriolis.clone(), a.gravity.clone()].concat()),
        ops(b.mass_matrix.concat()),
        ops(b.coriolis.clone()),
        ops(b.gravity.clone())
    );
    let mut continuum = Vec::new();
    for el in &mech.elements {
        match el {
            ocp_dsl::ir::Element::Continuum { .. } => continuum.extend([true, true]),
            ocp_dsl::ir::Element::Dh { kind, .. } if *kind != ocp_dsl::ir::JointKind::Fixed => continuum.push(false),
            _ => {}
        }
    }
    Pair { tape, model, n, continuum }
}

/// A state with each continuum joint bent by `phi[k]` in a random direction.
fn state(seed: &mut u64, p: &Pair, phis: &[f64]) -> Vec<f64> {
    let mut x = vec![0.0; 2 * p.n];
    let mut j = 0;
    let mut k = 0;
    while j < p.n {
        if p.continuum[j] {
            let dir = 2.0 * std::f64::consts::PI * rng(seed);
            let phi = phis[k % phis.len()];
            x[j] = phi * dir.cos();
            x[j + 1] = phi * dir.sin();
            j += 2;
        } else {
            x[j] = 3.0 * (2.0 * rng(seed) - 1.0);
            j += 1;
        }
        k += 1;
    }
    for xi in &mut x[p.n..] {
        *xi = 4.0 * (2.0 * rng(seed) - 1.0);
    }
    // Actuator states (the orange arm's pressures) do not enter M, C, g.
    x.resize(p.model.states.len(), 0.0);
    x.extend(p.model.param_defaults());
    x.extend((0..p.n).map(|_| 4.0 * (2.0 * rng(seed) - 1.0)));
    x
}

fn relative(a: &[f64], b: &[f64]) -> f64 {
    let size = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let err = a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    if size == 0.0 {
        err
    } else {
        err / size
    }
}

fn check(p: &Pair, x: &[f64], tol: f64, label: &str) -> f64 {
    let o = p.tape.eval_vec(x).expect("eval");
    assert!(o.iter().all(|v| v.is_finite()), "{label}: not finite at {x:?}");
    let n = p.n;
    let len = n * n + 3 * n;
    let (a, b) = (&o[..len], &o[len..2 * len]);
    let mut worst = 0.0f64;
    let parts = [
        ("M", 0..n * n),
        ("C q̇", n * n..n * n + n),
        ("g", n * n + n..n * n + 2 * n),
        ("M q̈ + C q̇ + g", n * n + 2 * n..len),
    ];
    for (what, r) in parts {
        let e = relative(&a[r.clone()], &b[r]);
        assert!(e <= tol, "{label}: {what} differs by {e:e} (relative) at {x:?}");
        worst = worst.max(e);
    }
    // C q̇ by the Newton–Euler pass and by the Christoffel symbols of M.
    let e = relative(&o[2 * len..], &a[n * n..n * n + n]);
    assert!(e <= 1e3 * tol, "{label}: Christoffel C q̇ differs by {e:e}");
    worst
}

fn robots(name: &str) -> String {
    format!("{}/../tests/fixtures/robots/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn models(name: &str) -> String {
    format!("{}/../models/{name}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn continuum_chains_agree_with_the_energy_method() {
    for file in [
        robots("continuum_chain3.ocp"),
        models("orange_arm.ocp"),
        robots("continuum_single.ocp"),
        models("continuum_joint.ocp"),
        models("grub.ocp"),
    ] {
        let p = pair(&file);
        let mut seed = 0x5eed_u64;
        let mut worst = 0.0f64;
        for i in 0..1000 {
            let phis: Vec<f64> = (0..3).map(|_| 3.0 * rng(&mut seed)).collect();
            worst = worst.max(check(&p, &state(&mut seed, &p, &phis), 1e-12, &format!("{file} #{i}")));
        }
        // Straight and nearly straight joints, alone and mixed with bent ones.
        let special = [0.0, 1e-300, 1e-12, 1e-6, 1e-3, 3.0];
        for &a in &special {
            for &b in &special {
                for &c in &[0.0, 1e-6, 2.5] {
                    worst = worst.max(check(
                        &p,
                        &state(&mut seed, &p, &[a, b, c]),
                        1e-12,
                        &format!("{file} φ = {a}, {b}, {c}"),
                    ));
                }
            }
        }
        eprintln!("{file}: largest relative difference {worst:e}");
    }
}

#[test]
fn dh_chains_agree_with_the_energy_method() {
    for file in [robots("planar3_gplane.ocp"), robots("puma560.ocp"), robots("panda.ocp")] {
        let p = pair(&file);
        let mut seed = 9u64;
        for i in 0..50 {
            check(&p, &state(&mut seed, &p, &[0.0]), 1e-11, &format!("{file} #{i}"));
        }
    }
}

/// The continuum chains' kernels, Jacobians included, stay within the kernel budget (so QP MPC
/// linearizes them exactly and every back end compiles them); their sizes are printed.
#[test]
fn continuum_chain_kernels_fit_the_budget() {
    for file in [models("orange_arm.ocp"), robots("continuum_chain3.ocp"), models("continuum_joint.ocp")] {
        let src = std::fs::read_to_string(&file).expect("robot file");
        let mut program = ocp_dsl::check_source(&src).program.expect("program");
        let model = program.models[0].clone();
        let t = std::time::Instant::now();
        let options = ocp_dsl::kernels::KernelOptions { regressor: false, ..Default::default() };
        let k = ocp_dsl::kernels::model_kernels(&mut program.ctx, &model, &options).expect("kernels");
        let sizes: Vec<String> =
            k.kernels.iter().map(|k| format!("{} {}", k.kind.name(), k.tape.ops().len())).collect();
        eprintln!("{file}: {} ({:.2} s)", sizes.join(", "), t.elapsed().as_secs_f64());
        assert!(k.omitted.is_empty(), "{file}: omitted {:?}", k.omitted);
    }
}
