//! Regressors of adaptive parameters (issue #4, item 5): `Y · a + f₀ = f` on random states for a
//! continuum joint and a DH chain, the continuum columns against the independent reference
//! `Y_base_cols_mh2_mr2_mh` of `shared/refs/continuum_single.json`, and errors for parameters
//! that enter non-polynomially.

use ocp_cas::{Context, ExprId, SymId};
use ocp_dsl::ir::Model;
use ocp_dsl::mechanics::continuum::DiscIntegration;
use ocp_dsl::mechanics::model_dynamics;
use ocp_dsl::mechanics::regressor::{regressor, regressor_with, Regressor, RegressorError, RegressorOptions};
use serde_json::Value;

fn refs() -> Value {
    let dir = std::env::var("OCP_REFS_DIR")
        .unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/refs").into());
    let path = format!("{dir}/continuum_single.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("reference file {path}: {e}"));
    serde_json::from_str(&text).expect("valid JSON")
}

struct Built {
    ctx: Context,
    model: Model,
    /// States [q, qd], then qd_ref, then qdd_ref.
    syms: Vec<SymId>,
    result: Result<Regressor, RegressorError>,
}

fn build(src: &str, options: &RegressorOptions) -> Built {
    let checked = ocp_dsl::check_source(src);
    let program = checked.program.expect("model elaborates");
    let model = program.models[0].clone();
    let mut ctx = program.ctx.clone();
    let dyn_ = model_dynamics(&mut ctx, &model, DiscIntegration::default()).expect("dynamics");
    let n = dyn_.dof;
    let qd_ref: Vec<ExprId> = (0..n).map(|i| ctx.symbol(&format!("qd_ref[{i}]"))).collect();
    let qdd_ref: Vec<ExprId> = (0..n).map(|i| ctx.symbol(&format!("qdd_ref[{i}]"))).collect();
    let mut syms: Vec<SymId> = model.states.vars.iter().map(|v| v.sym).collect();
    syms.extend(qd_ref.iter().chain(&qdd_ref).map(|&e| ctx.as_sym(e).expect("symbol")));
    let result = regressor_with(&mut ctx, &model, &dyn_, &qd_ref, &qdd_ref, options);
    Built { ctx, model, syms, result }
}

/// A small deterministic generator in [-1, 1).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// (f, Y, monomials, f₀) at the state values `x` (in `syms` order) and the parameter defaults
/// scaled by `scale` (one factor per parameter).
fn evaluate(b: &Built, r: &Regressor, x: &[f64], scale: &[f64]) -> (Vec<f64>, Vec<Vec<f64>>, Vec<f64>, Vec<f64>) {
    let mut pairs: Vec<(SymId, f64)> = b.syms.iter().copied().zip(x.iter().copied()).collect();
    for (p, s) in b.model.params.iter().zip(scale) {
        pairs.push((p.var.sym, p.default * s));
    }
    let mut roots: Vec<ExprId> = r.f.clone();
    roots.extend(r.y.iter().flatten());
    roots.extend(&r.monomials);
    roots.extend(&r.known);
    let vals = b.ctx.eval_with(&roots, |s| pairs.iter().find(|p| p.0 == s).map_or(f64::NAN, |p| p.1));
    let (n, k) = (r.f.len(), r.columns.len());
    let f = vals[..n].to_vec();
    let y = (0..n).map(|i| vals[n + i * k..n + (i + 1) * k].to_vec()).collect();
    let a = vals[n + n * k..n + n * k + k].to_vec();
    let known = vals[n + n * k + k..].to_vec();
    (f, y, a, known)
}

/// max_i |Y a + f₀ − f|_i / max |f| over `count` random states and parameter scalings, with
/// |q| ≥ `min_norm` (to reach the closed form of a continuum joint, past its series guard).
fn check_linear(b: &Built, count: usize, q_range: f64, min_norm: f64, seed: u64) -> f64 {
    let r = b.result.as_ref().expect("regressor");
    let mut rng = Lcg(seed);
    let mut worst = 0.0f64;
    let n = r.f.len();
    for _ in 0..count {
        let mut x: Vec<f64> = (0..b.syms.len()).map(|i| rng.next() * if i < n { q_range } else { 2.0 }).collect();
        let norm = x[..n].iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm < min_norm {
            let s = (min_norm + rng.next().abs()) / norm.max(1e-3);
            x[..n].iter_mut().for_each(|v| *v = if norm < 1e-3 { min_norm + 0.1 } else { *v * s });
        }
        let scale: Vec<f64> = b.model.params.iter().map(|_| 1.0 + 0.5 * rng.next()).collect();
        let (f, y, a, known) = evaluate(b, r, &x, &scale);
        let fmax = f.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for i in 0..n {
            let ya: f64 = y[i].iter().zip(&a).map(|(p, q)| p * q).sum::<f64>() + known[i];
            assert!(ya.is_finite() && f[i].is_finite(), "non-finite at {x:?}");
            worst = worst.max((ya - f[i]).abs() / (1e-300 + fmax));
        }
    }
    worst
}

/// Y is free of every adaptive parameter (non-adaptive ones, like a link length, may remain).
fn assert_no_params(b: &Built, r: &Regressor) {
    let roots: Vec<ExprId> = r.y.iter().flatten().copied().collect();
    let free = b.ctx.free_symbols(&roots);
    for p in b.model.params.iter().filter(|p| p.adaptive) {
        assert!(!free.contains(&p.var.sym), "Y depends on parameter `{}`", p.var.name);
    }
}

#[test]
fn continuum_joint_is_linear_in_m_h2_m_r2_m_h_and_matches_the_reference() {
    let t0 = std::time::Instant::now();
    let b = build(include_str!("../../tests/fixtures/robots/continuum_adaptive.ocp"), &RegressorOptions::default());
    let r = b.result.as_ref().expect("regressor");
    eprintln!("columns {:?} (built in {:?})", r.columns, t0.elapsed());
    let mut cols = r.columns.clone();
    cols.sort();
    assert_eq!(cols, ["k_damp", "k_spring", "m*h", "m*h^2", "m*r^2"]);
    assert_no_params(&b, r);
    assert!(r.depends_on_frozen.is_empty());
    assert!(r.known.iter().all(|&k| b.ctx.is_zero(k)), "no adaptive-free part");
    // Random states on both sides of the series guard (φ < 1.5) and parameter values.
    let series = check_linear(&b, 8, 1.0, 0.0, 7);
    let closed = check_linear(&b, 8, 2.0, 1.6, 9);
    eprintln!("continuum: max |Y a - f| / |f| = {series:e} (series, φ < 1.5), {closed:e} (closed form)");
    let worst = series.max(closed);
    assert!(worst < 1e-10, "Y a != f: {worst:e}");

    // Against the independent reference.
    let refs = refs();
    let col = |name: &str| r.columns.iter().position(|c| c == name).expect("column");
    let base = [col("m*h^2"), col("m*r^2"), col("m*h")];
    let (ks, kd) = (col("k_spring"), col("k_damp"));
    let mut worst_y = 0.0f64;
    let mut worst_f = 0.0f64;
    let num = |v: &Value| v.as_f64().expect("number");
    for s in refs["states"].as_array().expect("states") {
        let mut x: Vec<f64> = Vec::new();
        for key in ["q", "qd", "qd_ref", "qdd_ref"] {
            x.extend(s[key].as_array().expect("vector").iter().map(num));
        }
        let (_, y, a, _) = evaluate(&b, r, &x, &[1.0; 5]);
        for i in 0..2 {
            let mut fi = 0.0;
            for (j, &c) in base.iter().enumerate() {
                let want = num(&s["Y_base_cols_mh2_mr2_mh"][i][j]);
                worst_y = worst_y.max((y[i][c] - want).abs() / (1.0 + want.abs()));
                fi += y[i][c] * a[c];
            }
            let want = num(&s["f"][i]);
            worst_f = worst_f.max((fi - want).abs() / (1.0 + want.abs()));
            // Spring and damper columns are diag(q), diag(q̇).
            assert_eq!(y[i][ks], x[i]);
            assert_eq!(y[i][kd], x[2 + i]);
        }
    }
    eprintln!("continuum vs reference: Y {worst_y:e}, f {worst_f:e}; total {:?}", t0.elapsed());
    assert!(worst_y < 1e-9, "Y vs reference: {worst_y:e}");
    assert!(worst_f < 1e-9, "f vs reference: {worst_f:e}");
}

#[test]
fn dh_chain_is_linear_in_each_link_mass() {
    let b = build(include_str!("../../tests/fixtures/robots/planar2_adaptive.ocp"), &RegressorOptions::default());
    let r = b.result.as_ref().expect("regressor");
    assert_eq!(r.columns, ["m[0]", "m[1]", "b"]);
    assert_no_params(&b, r);
    let worst = check_linear(&b, 20, 3.0, 0.0, 11);
    eprintln!("planar2: max |Y a - f| / |f| = {worst:e}");
    assert!(worst < 1e-12, "Y a != f: {worst:e}");
}

#[test]
fn an_angle_offset_inside_the_kinematics_is_reported_and_can_be_frozen() {
    let src = include_str!("../../tests/fixtures/robots/planar2_adaptive_offset.ocp");
    let b = build(src, &RegressorOptions::default());
    match &b.result {
        Err(e @ RegressorError::NotPolynomial { param, context }) => {
            assert_eq!(param, "off");
            assert!(context.contains("sin") || context.contains("cos"), "{context}");
            let msg = e.to_string();
            assert!(msg.starts_with("f is not linear in any monomial of `off`"), "{msg}");
        }
        other => panic!("expected NotPolynomial, got {other:?}"),
    }
    // Frozen in the kinematics: link length and mass still form monomials.
    let b = build(src, &RegressorOptions { frozen: vec!["off".into()], ..Default::default() });
    let r = b.result.as_ref().expect("regressor");
    eprintln!("frozen offset: columns {:?}", r.columns);
    assert!(r.columns.iter().all(|c| c.contains('m')), "{:?}", r.columns);
    assert!(r.columns.contains(&"m*l^2".to_string()) && r.columns.contains(&"m*l".to_string()), "{:?}", r.columns);
    assert_eq!(r.depends_on_frozen, ["off"]);
    let worst = check_linear(&b, 20, 3.0, 0.0, 5);
    assert!(worst < 1e-12, "Y a != f: {worst:e}");
    // Other errors.
    let unknown = build(src, &RegressorOptions { frozen: vec!["nope".into()], ..Default::default() });
    assert_eq!(unknown.result.err(), Some(RegressorError::UnknownFrozen("nope".into())));
}

#[test]
fn a_model_without_adaptive_parameters_is_an_error() {
    let checked = ocp_dsl::check_source(include_str!("../../tests/fixtures/robots/planar2_gplane.ocp"));
    let program = checked.program.expect("model elaborates");
    let model = &program.models[0];
    let mut ctx = program.ctx.clone();
    let d = model_dynamics(&mut ctx, model, DiscIntegration::default()).expect("dynamics");
    let z = ctx.zero();
    let e = regressor(&mut ctx, model, &d, &[z, z], &[z, z]).err();
    assert!(matches!(e, Some(RegressorError::NoAdaptiveParameters(_))), "{e:?}");
    let e = regressor(&mut ctx, model, &d, &[z], &[z, z]).err();
    assert!(matches!(e, Some(RegressorError::Dimension { what: "qd_ref", .. })), "{e:?}");
}

/// `offset_torques` appends an identity block (section 7.4.2) and leaves the other columns alone.
#[test]
fn offset_torques_append_an_identity_block() {
    let src = include_str!("../../tests/fixtures/robots/continuum_adaptive.ocp");
    let plain = build(src, &RegressorOptions::default());
    let with = build(src, &RegressorOptions { offset_torques: true, ..Default::default() });
    let (a, b) = (plain.result.expect("regressor"), with.result.expect("regressor"));
    let (k, n) = (a.columns.len(), a.y.len());
    assert_eq!(b.columns.len(), k + n);
    assert_eq!(&b.columns[..k], &a.columns[..]);
    for i in 0..n {
        assert_eq!(b.columns[k + i], format!("offset[{i}]"));
        assert_eq!(&b.y[i][..k], &a.y[i][..], "existing columns change");
        for j in 0..n {
            let want = if i == j { 1.0 } else { 0.0 };
            assert_eq!(with.ctx.as_num(b.y[i][k + j]).map(|x| x.to_f64()), Some(want));
        }
    }
    assert!(b.exponents.iter().all(|e| e.len() == b.params.len()));
}
