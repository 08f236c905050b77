//! The continuum joint of chapter 3 against the independent quadrature reference in
//! `shared/refs/continuum_single.json` (64-point Gauss–Legendre of exponential-series kinematics
//! with automatic differentiation), including the straight configuration φ = 0 and φ < 1e-6,
//! plus closed form vs quadrature and structural properties on random states.

use ocp_cas::{Context, ExprId, SymId, Tape};
use ocp_dsl::ir::{Dynamics, Element};
use ocp_dsl::mechanics::continuum::{continuum_joint, ContinuumJoint, DiscIntegration};
use ocp_dsl::mechanics::segment::SegmentBody;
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
    joint: ContinuumJoint,
    inputs: Vec<SymId>,
    params: Vec<f64>,
}

/// Elaborates the model file and builds the joint; Tape inputs are [u, v, u̇, v̇, params…].
fn build(method: DiscIntegration) -> Built {
    let src = include_str!("../../tests/fixtures/robots/continuum_single.ocp");
    let checked = ocp_dsl::check_source(src);
    let program = checked.program.expect("model elaborates");
    let model = &program.models[0];
    let Dynamics::Mechanical(mech) = &model.dynamics else { panic!("mechanical model") };
    let Element::Continuum { mass, height, radius, .. } = mech.elements[0].clone() else { panic!("continuum") };
    let mut ctx = program.ctx.clone();
    let st: Vec<ExprId> = model.states.vars.iter().map(|v| ctx.sym(v.sym)).collect();
    let body = SegmentBody { mass, height, radius };
    let joint =
        continuum_joint(&mut ctx, [st[0], st[1]], [st[2], st[3]], &body, mech.gravity, method).expect("joint builds");
    let mut inputs: Vec<SymId> = model.states.vars.iter().map(|v| v.sym).collect();
    inputs.extend(model.param_syms());
    Built { ctx, joint, inputs, params: model.param_defaults() }
}

impl Built {
    /// [M00, M01, M11, C00, C01, C10, C11, Cqd0, Cqd1, g0, g1, com0, com1, com2].
    fn tape(&self) -> Tape {
        let j = &self.joint;
        let mut out = vec![j.mass_matrix[0][0], j.mass_matrix[0][1], j.mass_matrix[1][1]];
        out.extend(j.coriolis_matrix.iter().flatten());
        out.extend(j.coriolis);
        out.extend(j.gravity);
        out.extend(j.com);
        Tape::compile(&self.ctx, &out, &self.inputs).expect("tape")
    }

    fn eval(&self, tape: &Tape, q: [f64; 2], qd: [f64; 2]) -> Vec<f64> {
        let mut x = vec![q[0], q[1], qd[0], qd[1]];
        x.extend(&self.params);
        tape.eval_vec(&x).expect("eval")
    }
}

fn f(v: &Value) -> f64 {
    v.as_f64().expect("number")
}

fn close(got: f64, want: f64, tol: f64) -> bool {
    (got - want).abs() <= tol * (1.0 + want.abs())
}

#[test]
fn matches_the_quadrature_reference_on_all_states_including_straight() {
    let r = refs();
    for method in [DiscIntegration::default(), DiscIntegration::GaussLegendre(24)] {
        let b = build(method);
        let tape = b.tape();
        eprintln!("{method:?}: {}", tape.stats());
        let mut worst = 0.0f64;
        for s in r["states"].as_array().expect("states") {
            let q = [f(&s["q"][0]), f(&s["q"][1])];
            let qd = [f(&s["qd"][0]), f(&s["qd"][1])];
            let o = b.eval(&tape, q, qd);
            let want = [
                f(&s["M"][0][0]),
                f(&s["M"][0][1]),
                f(&s["M"][1][1]),
                f(&s["C"][0][0]),
                f(&s["C"][0][1]),
                f(&s["C"][1][0]),
                f(&s["C"][1][1]),
                f(&s["Cqd"][0]),
                f(&s["Cqd"][1]),
                f(&s["g"][0]),
                f(&s["g"][1]),
                f(&s["com"][0]),
                f(&s["com"][1]),
                f(&s["com"][2]),
            ];
            for (k, (&g, &w)) in o.iter().zip(&want).enumerate() {
                assert!(o[k].is_finite(), "output {k} not finite at phi = {}", f(&s["phi"]));
                worst = worst.max((g - w).abs() / (1.0 + w.abs()));
                assert!(close(g, w, 1e-9), "output {k} at phi = {}: {g} vs {w}", f(&s["phi"]));
            }
            // Forward dynamics with the model's spring and damper: M q̈ = τ − K_d q̇ − K q − C q̇ − g.
            let tau = [f(&s["tau"][0]), f(&s["tau"][1])];
            let rhs: Vec<f64> = (0..2).map(|i| tau[i] - 0.5 * qd[i] - 5.0 * q[i] - o[7 + i] - o[9 + i]).collect();
            let (a, bb, d) = (o[0], o[1], o[2]);
            let det = a * d - bb * bb;
            let qdd = [(d * rhs[0] - bb * rhs[1]) / det, (a * rhs[1] - bb * rhs[0]) / det];
            for i in 0..2 {
                let w = f(&s["qdd"][i]);
                assert!(close(qdd[i], w, 1e-8), "qdd[{i}] at phi = {}: {} vs {w}", f(&s["phi"]), qdd[i]);
            }
        }
        eprintln!("{method:?}: worst |x - ref|/(1 + |ref|) = {worst:.2e}");
    }
}

/// Deterministic pseudo-random numbers in [-1, 1).
fn rng(seed: &mut u64) -> f64 {
    *seed ^= *seed << 13;
    *seed ^= *seed >> 7;
    *seed ^= *seed << 17;
    (*seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

#[test]
fn closed_form_and_quadrature_agree_everywhere_and_stay_finite_near_straight() {
    let closed = build(DiscIntegration::default());
    let quad = build(DiscIntegration::GaussLegendre(32));
    let (tc, tq) = (closed.tape(), quad.tape());
    let mut seed = 0x9e3779b97f4a7c15u64;
    let mut worst = 0.0f64;
    let mut states: Vec<([f64; 2], [f64; 2])> = Vec::new();
    for scale in [1e-300, 1e-16, 1e-8, 1e-4, 1e-2, 0.3, 1.0, 1.4, 1.5, 1.6, 2.5] {
        for _ in 0..20 {
            states
                .push(([scale * rng(&mut seed), scale * rng(&mut seed)], [3.0 * rng(&mut seed), 3.0 * rng(&mut seed)]));
        }
    }
    for (q, qd) in states {
        let (a, b) = (closed.eval(&tc, q, qd), quad.eval(&tq, q, qd));
        for (k, (&x, &y)) in a.iter().zip(&b).enumerate() {
            assert!(x.is_finite() && y.is_finite(), "output {k} not finite at {q:?}");
            let scale = if k < 3 { 1e-3 } else { 1.0 };
            let e = (x - y).abs() / (scale + y.abs());
            worst = worst.max(e);
            assert!(e <= 1e-12, "output {k} at q = {q:?}: closed {x} vs quadrature {y}");
        }
    }
    eprintln!("closed vs quadrature: worst {worst:.2e}");
}

#[test]
#[allow(clippy::needless_range_loop)]
fn mass_matrix_is_positive_definite_and_mdot_minus_2c_is_skew() {
    let mut b = build(DiscIntegration::default());
    let (u, v, ud, vd) = (b.inputs[0], b.inputs[1], b.inputs[2], b.inputs[3]);
    // Ṁ = Σ_k ∂M/∂q_k q̇_k, then N = Ṁ − 2C.
    let m = b.joint.mass_matrix;
    let ude = b.ctx.sym(ud);
    let vde = b.ctx.sym(vd);
    let mut n = Vec::new();
    for i in 0..2 {
        for j in 0..2 {
            let du = b.ctx.diff(m[i][j], u);
            let dv = b.ctx.diff(m[i][j], v);
            let a = b.ctx.mul2(du, ude);
            let c = b.ctx.mul2(dv, vde);
            let mdot = b.ctx.add2(a, c);
            let two = b.ctx.int(2);
            let c2 = b.ctx.mul2(two, b.joint.coriolis_matrix[i][j]);
            n.push(b.ctx.sub(mdot, c2));
        }
    }
    let mut outs = vec![m[0][0], m[0][1], m[1][1]];
    outs.extend(&n);
    let tape = Tape::compile(&b.ctx, &outs, &b.inputs).expect("tape");
    let mut seed = 42u64;
    for _ in 0..200 {
        let q = [2.0 * rng(&mut seed), 2.0 * rng(&mut seed)];
        let qd = [3.0 * rng(&mut seed), 3.0 * rng(&mut seed)];
        let o = b.eval(&tape, q, qd);
        assert!(o[0] > 0.0 && o[0] * o[2] - o[1] * o[1] > 0.0, "M not positive definite at {q:?}");
        assert!(o[3].abs() < 1e-12 && o[6].abs() < 1e-12, "diagonal of Mdot - 2C at {q:?}: {o:?}");
        assert!((o[4] + o[5]).abs() < 1e-12, "Mdot - 2C not skew at {q:?}: {o:?}");
    }
}
