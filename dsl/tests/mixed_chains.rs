//! The general energy-method path for mixed chains, checked against the two independent
//! builders it must agree with (recursive Newton–Euler/CRBA for DH chains, the exact closed form
//! for one continuum joint) and for structure on a three-joint continuum chain.

mod common;
use common::load;
use ocp_cas::{Context, ExprId, SymId, Tape};
use ocp_dsl::ir::Model;
use ocp_dsl::mechanics::continuum::{continuum_joint, DiscIntegration};
use ocp_dsl::mechanics::mixed::mixed_chain_dynamics;
use ocp_dsl::mechanics::rigid_dynamics;
use ocp_dsl::mechanics::segment::SegmentBody;

fn states(ctx: &mut Context, model: &Model) -> (Vec<ExprId>, Vec<ExprId>, Vec<SymId>) {
    let n = model.states.len() / 2;
    let st: Vec<ExprId> = model.states.vars.iter().map(|v| ctx.sym(v.sym)).collect();
    let mut inputs: Vec<SymId> = model.states.vars.iter().map(|v| v.sym).collect();
    inputs.extend(model.param_syms());
    (st[..n].to_vec(), st[n..2 * n].to_vec(), inputs)
}

fn rng(seed: &mut u64) -> f64 {
    *seed ^= *seed << 13;
    *seed ^= *seed >> 7;
    *seed ^= *seed << 17;
    (*seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

fn point(seed: &mut u64, n: usize, scale: f64, model: &Model) -> Vec<f64> {
    let mut x: Vec<f64> = (0..2 * n).map(|_| scale * rng(seed)).collect();
    x.extend(model.param_defaults());
    x
}

#[test]
fn dh_chains_agree_with_recursive_newton_euler() {
    for file in ["planar3_gplane.ocp", "puma560.ocp"] {
        let path = format!("{}/../tests/fixtures/robots/{file}", env!("CARGO_MANIFEST_DIR"));
        let src = std::fs::read_to_string(&path).expect("robot file");
        let (mut ctx, model, mech) = load(&src);
        let (q, qd, inputs) = states(&mut ctx, &model);
        let a = rigid_dynamics(&mut ctx, &mech, &q, &qd, None).expect("rnea");
        let b = mixed_chain_dynamics(&mut ctx, &mech, &q, &qd, &qd, 1).expect("mixed");
        let mut outs = Vec::new();
        for (x, y) in [
            (a.mass_matrix_flat(), b.mass_matrix.concat()),
            (a.coriolis.clone(), b.coriolis.clone()),
            (a.gravity.clone(), b.gravity.clone()),
        ] {
            outs.extend(x);
            outs.extend(y);
        }
        let tape = Tape::compile(&ctx, &outs, &inputs).expect("tape");
        let n = q.len();
        let mut seed = 7u64;
        for _ in 0..50 {
            let o = tape.eval_vec(&point(&mut seed, n, 2.0, &model)).expect("eval");
            let mut k = 0;
            for len in [n * n, n, n] {
                for i in 0..len {
                    let (x, y) = (o[k + i], o[k + len + i]);
                    assert!((x - y).abs() <= 1e-10 * (1.0 + x.abs()), "{file}: {x} vs {y}");
                }
                k += 2 * len;
            }
        }
    }
}

#[test]
fn single_continuum_joint_agrees_with_the_closed_form() {
    let path = format!("{}/../tests/fixtures/robots/continuum_single.ocp", env!("CARGO_MANIFEST_DIR"));
    let src = std::fs::read_to_string(&path).expect("robot file");
    let (mut ctx, model, mech) = load(&src);
    let (q, qd, inputs) = states(&mut ctx, &model);
    let ocp_dsl::ir::Element::Continuum { mass, height, radius, .. } = mech.elements[0].clone() else { panic!() };
    let exact = continuum_joint(
        &mut ctx,
        [q[0], q[1]],
        [qd[0], qd[1]],
        &SegmentBody { mass, height, radius },
        mech.gravity,
        DiscIntegration::default(),
    )
    .expect("closed form");
    let mixed = mixed_chain_dynamics(&mut ctx, &mech, &q, &qd, &qd, 16).expect("mixed");
    let mut outs: Vec<ExprId> = exact.mass_matrix.iter().flatten().copied().collect();
    outs.extend(exact.coriolis);
    outs.extend(exact.gravity);
    outs.extend(mixed.mass_matrix.concat());
    outs.extend(mixed.coriolis.iter().copied());
    outs.extend(mixed.gravity.iter().copied());
    let tape = Tape::compile(&ctx, &outs, &inputs).expect("tape");
    let mut seed = 11u64;
    for scale in [0.0, 1e-9, 0.5, 2.0] {
        for _ in 0..20 {
            let o = tape.eval_vec(&point(&mut seed, 2, scale, &model)).expect("eval");
            for i in 0..8 {
                let (x, y) = (o[i], o[8 + i]);
                assert!(y.is_finite(), "not finite at scale {scale}");
                assert!((x - y).abs() <= 1e-12 * (1e-3 + x.abs()), "output {i} at scale {scale}: {x} vs {y}");
            }
        }
    }
}

#[test]
fn three_continuum_joints_have_a_positive_definite_mass_matrix_and_skew_mdot_minus_2c() {
    let path = format!("{}/../tests/fixtures/robots/continuum_chain3.ocp", env!("CARGO_MANIFEST_DIR"));
    let src = std::fs::read_to_string(&path).expect("robot file");
    let (mut ctx, model, mech) = load(&src);
    let (q, qd, inputs) = states(&mut ctx, &model);
    let d = mixed_chain_dynamics(&mut ctx, &mech, &q, &qd, &qd, 8).expect("mixed");
    let n = q.len();
    // N = Ṁ − 2C must be skew-symmetric.
    let mut outs = d.mass_matrix.concat();
    for i in 0..n {
        for j in 0..n {
            let mut terms = Vec::new();
            for (k, &qk) in q.iter().enumerate() {
                let s = ctx.as_sym(qk).expect("symbol");
                let dm = ctx.diff(d.mass_matrix[i][j], s);
                terms.push(ctx.mul2(dm, qd[k]));
            }
            let mdot = ctx.add(&terms);
            let two = ctx.int(2);
            let c2 = ctx.mul2(two, d.coriolis_matrix[i][j]);
            outs.push(ctx.sub(mdot, c2));
        }
    }
    outs.extend(d.gravity.iter().copied());
    let tape = Tape::compile(&ctx, &outs, &inputs).expect("tape");
    eprintln!("continuum_chain3 M, Mdot-2C, g: {}", tape.stats());
    let mut seed = 3u64;
    for scale in [0.0, 1e-7, 0.5, 1.5] {
        for _ in 0..10 {
            let o = tape.eval_vec(&point(&mut seed, n, scale, &model)).expect("eval");
            assert!(o.iter().all(|x| x.is_finite()), "not finite at scale {scale}");
            // Cholesky of M.
            let mut l = vec![0.0; n * n];
            for i in 0..n {
                for j in 0..=i {
                    let s: f64 = (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum();
                    if i == j {
                        let v = o[i * n + i] - s;
                        assert!(v > 0.0, "M not positive definite at scale {scale}");
                        l[i * n + i] = v.sqrt();
                    } else {
                        l[i * n + j] = (o[i * n + j] - s) / l[j * n + j];
                    }
                }
            }
            let nn = &o[n * n..2 * n * n];
            for i in 0..n {
                for j in 0..n {
                    assert!((nn[i * n + j] + nn[j * n + i]).abs() < 1e-10, "Mdot - 2C not skew at scale {scale}");
                }
            }
            if scale == 0.0 {
                // Straight and upright: no gravity torque.
                assert!(o[2 * n * n..].iter().all(|g| g.abs() < 1e-12));
            }
        }
    }
}

/// `quadrature = n` on a continuum joint switches its disc integrals to Gauss–Legendre; the
/// result agrees with the closed form, and a bad node count is a diagnostic.
#[test]
fn quadrature_option_of_a_continuum_joint_agrees_with_the_closed_form() {
    let path = format!("{}/../tests/fixtures/robots/continuum_single.ocp", env!("CARGO_MANIFEST_DIR"));
    let src = std::fs::read_to_string(&path).expect("robot file");
    let quad_src = src.replace("damping = k_damp }", "damping = k_damp, quadrature = 24 }");
    assert_ne!(src, quad_src, "the robot file's continuum line changed; update this test");
    let outs_of = |text: &str| {
        let checked = ocp_dsl::check_source(text);
        let program = checked.program.unwrap_or_else(|| panic!("{:?}", checked.diagnostics));
        let model = program.models[0].clone();
        let mut ctx = program.ctx.clone();
        let d = ocp_dsl::mechanics::model_dynamics(&mut ctx, &model, DiscIntegration::default()).expect("dynamics");
        let mut outs = d.mass_matrix.concat();
        outs.extend(d.coriolis.iter().copied());
        let mut inputs: Vec<SymId> = model.states.vars.iter().map(|v| v.sym).collect();
        inputs.extend(model.param_syms());
        let tape = Tape::compile(&ctx, &outs, &inputs).expect("tape");
        (tape, model)
    };
    let (closed, model) = outs_of(&src);
    let (quad, _) = outs_of(&quad_src);
    eprintln!(
        "M and C q̇ of one continuum joint: closed form {} ops, 24-node quadrature {} ops",
        closed.stats().ops,
        quad.stats().ops
    );
    let mut seed = 5u64;
    for scale in [0.0, 1e-6, 0.8, 1.8] {
        for _ in 0..10 {
            let x = point(&mut seed, 2, scale, &model);
            let (a, b) = (closed.eval_vec(&x).expect("eval"), quad.eval_vec(&x).expect("eval"));
            for (p, q) in a.iter().zip(&b) {
                assert!((p - q).abs() <= 1e-12 * (1e-3 + p.abs()), "{p} vs {q} at scale {scale}");
            }
        }
    }
    let bad = src.replace("damping = k_damp }", "damping = k_damp, quadrature = 0 }");
    let c = ocp_dsl::check_source(&bad);
    assert!(c.diagnostics.iter().any(|d| d.message.contains("`quadrature` must be")));
}

/// Two algorithms for C q̇ of a three-joint continuum chain: the velocity-product forces of the
/// bodies (Kane's form, what `coriolis` holds) and the Christoffel matrix of M times q̇.
#[test]
fn velocity_product_forces_equal_the_christoffel_form() {
    let path = format!("{}/../tests/fixtures/robots/continuum_chain3.ocp", env!("CARGO_MANIFEST_DIR"));
    let src = std::fs::read_to_string(&path).expect("robot file");
    let (mut ctx, model, mech) = load(&src);
    let (q, qd, inputs) = states(&mut ctx, &model);
    let d = mixed_chain_dynamics(&mut ctx, &mech, &q, &qd, &qd, 8).expect("mixed");
    let n = q.len();
    let mut outs = d.coriolis.clone();
    for row in &d.coriolis_matrix {
        outs.push(ctx.dot(row, &qd));
    }
    let tape = Tape::compile(&ctx, &outs, &inputs).expect("tape");
    let mut seed = 11u64;
    for scale in [1e-7, 0.3, 1.5] {
        for _ in 0..10 {
            let o = tape.eval_vec(&point(&mut seed, n, scale, &model)).expect("eval");
            let size = o.iter().fold(1e-300f64, |m, v| m.max(v.abs()));
            for i in 0..n {
                assert!((o[i] - o[n + i]).abs() <= 1e-11 * size, "C q̇[{i}] at scale {scale}: {} vs {}", o[i], o[n + i]);
            }
        }
    }
}
