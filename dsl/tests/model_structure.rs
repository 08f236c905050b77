//! Structure of the equations of motion of every mechanical model in `models/`.
//!
//! For each `.ocp` file in the workspace's `models/` folder (free-form models are skipped), the
//! model is elaborated, its dynamics are built with `model_dynamics` and compiled into Tapes, and
//! on random moderate states we check
//!
//! - M(q) is symmetric and positive definite (a Cholesky factorization succeeds);
//! - Ṁ − 2C is skew-symmetric (Ṁ = Σₖ ∂M/∂qₖ q̇ₖ by `Context::diff`), to 1e-9 relative;
//! - the Coriolis matrix times q̇ equals the `coriolis` vector, to 1e-9 relative;
//! - ∂g/∂q is symmetric (g is the gradient of a potential), to 1e-9 relative;
//! - energy: the passive dynamics M q̈ = −C q̇ − g (no damping, springs or actuation — impedance
//!   and pressure models are run unactuated) integrated by RK4 at 1 kHz for 1 s conserve
//!   T + V to 1e-9 relative. The potential V is computed here, independently of the mechanics
//!   code's own energy bookkeeping, as the line integral of the generalized gravity force
//!   V(q) = ∫₀¹ g(s q) · q ds (Gauss–Legendre, 32 nodes; g = ∂V/∂q with V(0) = 0). If g were not
//!   the gradient of a potential, or if C were inconsistent with M, the energy would drift.
//!
//! Chains of several continuum joints (continuum_chain3, orange_arm) stand upright at q = 0 and,
//! with their springs removed, fall over within the second; the 1 kHz RK4 error of that fall is
//! ~1e-7 and shrinks as h^4 (set OCP_H=5e-4 to see it). So they run twice: without gravity from a
//! random start, and with gravity hanging (first joint bent by π, v₁ = π), where the motion stays
//! bounded. The Panda starts hanging (see `energy_start_offset`). The energy test runs up to `ENERGY_MAX_DOF` degrees of freedom
//! (all current models). Each model prints its Tape op counts and timings (`--nocapture`).

use std::time::Instant;

use ocp_cas::quadrature::gauss_legendre;
use ocp_cas::{Context, ExprId, SymId, Tape};
use ocp_dsl::ir::{Dynamics, Model};
use ocp_dsl::mechanics::continuum::DiscIntegration;
use ocp_dsl::mechanics::model_dynamics;

/// Number of random states of the structural checks.
const STRUCTURE_SAMPLES: usize = 20;
/// Largest number of degrees of freedom for the energy test.
const ENERGY_MAX_DOF: usize = 7;
/// Relative tolerance of the structural identities and of the energy drift.
const TOL: f64 = 1e-9;

fn rng(seed: &mut u64) -> f64 {
    *seed ^= *seed << 13;
    *seed ^= *seed >> 7;
    *seed ^= *seed << 17;
    (*seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

/// Cholesky factorization of a symmetric n×n matrix (row-major); `None` if not positive definite.
fn cholesky(m: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let mut s = m[i * n + j];
            for k in 0..j {
                s -= l[i * n + k] * l[j * n + k];
            }
            if i == j {
                if s <= 0.0 || !s.is_finite() {
                    return None;
                }
                l[i * n + i] = s.sqrt();
            } else {
                l[i * n + j] = s / l[j * n + j];
            }
        }
    }
    Some(l)
}

/// Solves L Lᵀ x = b.
fn chol_solve(l: &[f64], n: usize, b: &[f64]) -> Vec<f64> {
    let mut y = b.to_vec();
    for i in 0..n {
        for k in 0..i {
            y[i] -= l[i * n + k] * y[k];
        }
        y[i] /= l[i * n + i];
    }
    for i in (0..n).rev() {
        for k in i + 1..n {
            y[i] -= l[k * n + i] * y[k];
        }
        y[i] /= l[i * n + i];
    }
    y
}

struct Built {
    ctx: Context,
    model: Model,
    dof: usize,
    mass: Vec<ExprId>,
    cmat: Vec<ExprId>,
    coriolis: Vec<ExprId>,
    gravity: Vec<ExprId>,
    /// Tape inputs: states, inputs, parameters.
    inputs: Vec<SymId>,
    qd_syms: Vec<SymId>,
    q_syms: Vec<SymId>,
}

/// The Tape input vector: random states (q scaled by `q_scale`, q̇ by `qd_scale`, pressures in
/// [0, 2e5]), zero inputs, parameter defaults.
fn point(b: &Built, seed: &mut u64, q_scale: f64, qd_scale: f64) -> Vec<f64> {
    let n = b.dof;
    let ns = b.model.states.len();
    let mut x = Vec::with_capacity(b.inputs.len());
    for i in 0..ns {
        let r = rng(seed);
        x.push(if i < n {
            q_scale * r
        } else if i < 2 * n {
            qd_scale * r
        } else {
            1e5 * (1.0 + r)
        });
    }
    x.extend(std::iter::repeat_n(0.0, b.model.inputs.len()));
    x.extend(b.model.param_defaults());
    x
}

fn compile(ctx: &Context, outs: &[ExprId], inputs: &[SymId]) -> Tape {
    Tape::compile(ctx, outs, inputs).expect("tape")
}

fn check_structure(name: &str, b: &mut Built) {
    let n = b.dof;
    // Ṁ = Σₖ ∂M/∂qₖ q̇ₖ.
    let mut mdot = vec![b.ctx.zero(); n * n];
    for k in 0..n {
        let d = b.ctx.diff_many(&b.mass, b.q_syms[k]);
        let qdk = b.ctx.sym(b.qd_syms[k]);
        for (e, dk) in mdot.iter_mut().zip(d) {
            let t = b.ctx.mul2(dk, qdk);
            *e = b.ctx.add2(*e, t);
        }
    }
    // ∂g/∂q, symmetric since g = ∂V/∂q.
    let mut dg = Vec::with_capacity(n * n);
    for k in 0..n {
        dg.extend(b.ctx.diff_many(&b.gravity, b.q_syms[k]));
    }
    let mut outs = b.mass.clone();
    outs.extend(&b.cmat);
    outs.extend(&b.coriolis);
    outs.extend(&mdot);
    outs.extend(&dg);
    let tape = compile(&b.ctx, &outs, &b.inputs);
    let mut seed = 0x5eed_u64 ^ (name.len() as u64 * 7919);
    for _ in 0..STRUCTURE_SAMPLES {
        let x = point(b, &mut seed, 1.0, 1.0);
        let o = tape.eval_vec(&x).expect("eval");
        let (m, rest) = o.split_at(n * n);
        let (c, rest) = rest.split_at(n * n);
        let (cqd, rest) = rest.split_at(n);
        let (md, dg) = rest.split_at(n * n);
        let qd = &x[n..2 * n];
        // M symmetric, positive definite.
        let mscale = m.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for i in 0..n {
            for j in 0..n {
                let (a, bb) = (m[i * n + j], m[j * n + i]);
                assert!((a - bb).abs() <= 1e-12 * mscale, "{name}: M not symmetric at ({i},{j}): {a} vs {bb}");
            }
        }
        assert!(cholesky(m, n).is_some(), "{name}: M not positive definite at {x:?}");
        // Ṁ − 2C skew-symmetric.
        let scale = md.iter().chain(c.iter()).fold(0.0f64, |a, v| a.max(v.abs())).max(1e-300) * 3.0;
        for i in 0..n {
            for j in 0..n {
                let s = md[i * n + j] - 2.0 * c[i * n + j] + md[j * n + i] - 2.0 * c[j * n + i];
                assert!(s.abs() <= TOL * scale, "{name}: Ṁ − 2C not skew at ({i},{j}): {s} (scale {scale})");
            }
        }
        // ∂g/∂q symmetric (g is the gradient of a potential).
        let gscale = dg.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for i in 0..n {
            for j in 0..i {
                let (a, bb) = (dg[i * n + j], dg[j * n + i]);
                assert!((a - bb).abs() <= TOL * gscale, "{name}: ∂g/∂q not symmetric at ({i},{j}): {a} vs {bb}");
            }
        }
        // C q̇ = coriolis.
        for i in 0..n {
            let mut s = 0.0;
            let mut mag = 0.0;
            for j in 0..n {
                s += c[i * n + j] * qd[j];
                mag += (c[i * n + j] * qd[j]).abs();
            }
            let scale = mag.max(cqd[i].abs()).max(1e-12 * mscale);
            assert!((s - cqd[i]).abs() <= TOL * scale, "{name}: (C q̇)[{i}] = {s}, coriolis = {}", cqd[i]);
        }
    }
}

/// RK4 of M q̈ = −C q̇ − g at 1 kHz for 1 s; returns the relative energy drift.
fn energy_drift(name: &str, b: &Built, dyn_tape: &Tape, g_tape: &Tape, offset: &[(usize, f64)]) -> f64 {
    energy_drift_from(name, b, dyn_tape, g_tape, offset, 0.2, 0.5)
}

/// As [`energy_drift`], starting from |q| ≤ `q_scale`, |q̇| ≤ `qd_scale` (plus `offset`).
fn energy_drift_from(
    name: &str,
    b: &Built,
    dyn_tape: &Tape,
    g_tape: &Tape,
    offset: &[(usize, f64)],
    q_scale: f64,
    qd_scale: f64,
) -> f64 {
    let n = b.dof;
    let (gl_x, gl_w) = gauss_legendre(32);
    let mut seed = 0xe4e7_u64 ^ (name.len() as u64 * 104729);
    let mut x0 = point(b, &mut seed, q_scale, qd_scale);
    for &(i, v) in offset {
        x0[i] += v;
    }
    let base = x0.clone();
    let qdd = |q: &[f64], qd: &[f64]| -> Vec<f64> {
        let mut x = base.clone();
        x[..n].copy_from_slice(q);
        x[n..2 * n].copy_from_slice(qd);
        let o = dyn_tape.eval_vec(&x).expect("eval");
        let l = cholesky(&o[..n * n], n).unwrap_or_else(|| panic!("{name}: M not positive definite at q = {q:?}"));
        let rhs: Vec<f64> = (0..n).map(|i| -o[n * n + i] - o[n * n + n + i]).collect();
        chol_solve(&l, n, &rhs)
    };
    // (T, V) at (q, q̇): V by Gauss–Legendre along s ↦ s q (nodes on [-1, 1] mapped to [0, 1]).
    let energy = |q: &[f64], qd: &[f64]| -> (f64, f64) {
        let mut x = base.clone();
        x[..n].copy_from_slice(q);
        x[n..2 * n].copy_from_slice(qd);
        let o = dyn_tape.eval_vec(&x).expect("eval");
        let mut t = 0.0;
        for i in 0..n {
            for j in 0..n {
                t += 0.5 * qd[i] * o[i * n + j] * qd[j];
            }
        }
        let mut v = 0.0;
        for (&xi, &wi) in gl_x.iter().zip(&gl_w) {
            let s = 0.5 * (xi + 1.0);
            for k in 0..n {
                x[k] = s * q[k];
            }
            let g = g_tape.eval_vec(&x).expect("eval");
            v += 0.5 * wi * (0..n).map(|k| g[k] * q[k]).sum::<f64>();
        }
        (t, v)
    };
    let mut q = x0[..n].to_vec();
    let mut qd = x0[n..2 * n].to_vec();
    let (t0, v0) = energy(&q, &qd);
    let mut e_scale = t0 + v0.abs();
    // OCP_H overrides the step (a diagnostic: RK4 drift shrinking as h^4 is integration error).
    let h: f64 = std::env::var("OCP_H").ok().and_then(|v| v.parse().ok()).unwrap_or(1e-3);
    let steps = (1.0 / h).round() as usize;
    let axpy = |a: &[f64], s: f64, d: &[f64]| -> Vec<f64> { a.iter().zip(d).map(|(x, y)| x + s * y).collect() };
    for step in 1..=steps {
        let k1q = qd.clone();
        let k1v = qdd(&q, &qd);
        let q2 = axpy(&q, h / 2.0, &k1q);
        let v2 = axpy(&qd, h / 2.0, &k1v);
        let k2v = qdd(&q2, &v2);
        let q3 = axpy(&q, h / 2.0, &v2);
        let v3 = axpy(&qd, h / 2.0, &k2v);
        let k3v = qdd(&q3, &v3);
        let q4 = axpy(&q, h, &v3);
        let v4 = axpy(&qd, h, &k3v);
        let k4v = qdd(&q4, &v4);
        for i in 0..n {
            q[i] += h / 6.0 * (k1q[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
            qd[i] += h / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
        }
        if step % (steps / 10) == 0 {
            let (t, v) = energy(&q, &qd);
            e_scale = e_scale.max(t + v.abs());
        }
    }
    let (t1, v1) = energy(&q, &qd);
    ((t1 + v1) - (t0 + v0)).abs() / e_scale.max(1e-300)
}

/// Offsets added to the random initial q of the energy test, to start near a hanging (stable)
/// configuration: the Panda stands upright at q = 0 (an unstable equilibrium it falls from within
/// the 1 s, where the 1 kHz RK4 error grows to ~4e-8); with q₂ = π the arm hangs down from its
/// shoulder (through the floor, which the dynamics do not know about) and swings moderately.
/// The other models hang at q = 0 (swingup3), move in a horizontal plane (nlink_planar), have no
/// gravity (arm7_impedance) or springs are not needed over 1 s (continuum joint, puma560,
/// nlink_planar_gplane).
fn energy_start_offset(file: &str) -> &'static [(usize, f64)] {
    match file {
        "panda.ocp" => &[(1, std::f64::consts::PI)],
        _ => &[],
    }
}

/// Builds the dynamics of `model` in (a clone of) its program's context.
fn build(mut ctx: Context, model: &Model) -> Built {
    let d = model_dynamics(&mut ctx, model, DiscIntegration::default()).expect("dynamics");
    let sym_of = |e: ExprId, ctx: &Context| match ctx.node(e) {
        ocp_cas::Node::Sym(s) => *s,
        other => panic!("state is not a symbol: {other:?}"),
    };
    let q_syms: Vec<SymId> = d.q.iter().map(|&e| sym_of(e, &ctx)).collect();
    let qd_syms: Vec<SymId> = d.qd.iter().map(|&e| sym_of(e, &ctx)).collect();
    let mut inputs: Vec<SymId> = model.states.vars.iter().map(|v| v.sym).collect();
    inputs.extend(model.inputs.vars.iter().map(|v| v.sym));
    inputs.extend(model.param_syms());
    Built {
        ctx,
        model: model.clone(),
        dof: d.dof,
        mass: d.mass_matrix.concat(),
        cmat: d.coriolis_matrix.concat(),
        coriolis: d.coriolis.clone(),
        gravity: d.gravity.clone(),
        inputs,
        qd_syms,
        q_syms,
    }
}

fn dynamics_tapes(b: &Built) -> (Tape, Tape) {
    let mut outs = b.mass.clone();
    outs.extend(&b.coriolis);
    outs.extend(&b.gravity);
    (compile(&b.ctx, &outs, &b.inputs), compile(&b.ctx, &b.gravity, &b.inputs))
}

#[test]
fn every_mechanical_model_has_the_structure_of_mechanics() {
    let dir = format!("{}/../models", env!("CARGO_MANIFEST_DIR"));
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("models folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "ocp"))
        .collect();
    files.sort();
    assert!(!files.is_empty());
    let mut report = Vec::new();
    let mut checked = 0;
    let mut failures: Vec<String> = Vec::new();
    for path in &files {
        let file = path.file_name().unwrap().to_string_lossy().to_string();
        let src = std::fs::read_to_string(path).expect("model file");
        let c = ocp_dsl::check_source(&src);
        let program = c.program.unwrap_or_else(|| panic!("{file}: {:?}", c.diagnostics));
        for model in &program.models {
            let name = format!("{file}:{}", model.name);
            let Dynamics::Mechanical(mech) = &model.dynamics else {
                report.push(format!("{name}: free-form, skipped"));
                continue;
            };
            let n_cont = mech.elements.iter().filter(|e| matches!(e, ocp_dsl::ir::Element::Continuum { .. })).count();
            let t_start = Instant::now();
            let mut b = build(program.ctx.clone(), model);
            let n = b.dof;
            let t_build = t_start.elapsed().as_secs_f64();
            let sm = compile(&b.ctx, &b.mass, &b.inputs).stats().ops;
            let sc = compile(&b.ctx, &b.coriolis, &b.inputs).stats().ops;
            let sg = compile(&b.ctx, &b.gravity, &b.inputs).stats().ops;
            check_structure(&name, &mut b);
            let t_struct = t_start.elapsed().as_secs_f64();
            let mut energy = String::from("energy: skipped (dof > ENERGY_MAX_DOF)");
            if n_cont >= 1 {
                // A chain of continuum joints (or a single joint) stands upright at q = 0 and,
                // with its springs removed, falls over within the 1 s (a single joint curls up
                // without end: its centre of mass keeps falling as φ grows, past a full circle): the 1 kHz RK4 truncation error of the fall
                // is ~1e-7 (it shrinks as h^4, so it measures the integrator, not the model).
                // Run it without gravity instead (g is covered by the ∂g/∂q symmetry check).
                let mut m0 = model.clone();
                if let Dynamics::Mechanical(mech) = &mut m0.dynamics {
                    let z = b.ctx.zero();
                    mech.gravity = [z, z, z];
                }
                let b0 = build(b.ctx.clone(), &m0);
                let (dyn_tape, g_tape) = dynamics_tapes(&b0);
                let drift = energy_drift(&name, &b0, &dyn_tape, &g_tape, &[]);
                if drift >= TOL {
                    failures.push(format!("{name} (no gravity): relative energy drift {drift:e}"));
                }
                // With gravity, hanging: the first joint bent by π (v₁ = π) points the rest of the
                // chain down, so the motion stays bounded and RK4 stays accurate (upright, the
                // chain is unstable at ~10 /s and 1 kHz RK4 cannot reach 1e-9 whatever the start).
                // A lone joint has no hanging equilibrium (it curls on, past the 4 rad range of
                // its series): its gravity is covered by the ∂g/∂q symmetry check.
                if n_cont > 1 {
                    let (dyn_g, g_g) = dynamics_tapes(&b);
                    let drift_g = energy_drift_from(&name, &b, &dyn_g, &g_g, &[(1, std::f64::consts::PI)], 0.05, 0.1);
                    if drift_g >= TOL {
                        failures.push(format!("{name} (gravity, hanging): relative energy drift {drift_g:e}"));
                    }
                    energy = format!(
                        "energy drift {drift:.1e} (gravity removed, random start), {drift_g:.1e} (gravity, hanging)"
                    );
                } else {
                    energy = format!("energy drift {drift:.1e} (gravity removed, random start)");
                }
            } else if n <= ENERGY_MAX_DOF {
                let (dyn_tape, g_tape) = dynamics_tapes(&b);
                let drift = energy_drift(&name, &b, &dyn_tape, &g_tape, energy_start_offset(&file));
                if drift >= TOL {
                    failures.push(format!("{name}: relative energy drift {drift:e}"));
                }
                energy = format!("energy drift {drift:.1e}");
            }
            let t_all = t_start.elapsed().as_secs_f64();
            report.push(format!(
                "{name}: dof {n}, ops M {sm}, C q̇ {sc}, g {sg}; {energy}; build {t_build:.2} s, \
                 structure {:.2} s, energy {:.2} s",
                t_struct - t_build,
                t_all - t_struct
            ));
            checked += 1;
        }
    }
    for line in &report {
        println!("{line}");
    }
    assert!(failures.is_empty(), "{failures:#?}");
    assert!(checked >= 8, "only {checked} mechanical models were checked");
}

/// For every model with `adaptive` parameters: the regressor reproduces f, Y a + f₀ = f, to 1e-10
/// relative on random states and references (a = the column monomials at the defaults).
#[test]
fn every_adaptive_model_has_an_exact_regressor() {
    use ocp_dsl::mechanics::regressor::{regressor, Regressor};
    let dir = format!("{}/../models", env!("CARGO_MANIFEST_DIR"));
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("models folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "ocp"))
        .collect();
    files.sort();
    let mut checked = 0;
    for path in &files {
        let src = std::fs::read_to_string(path).expect("model file");
        let program = ocp_dsl::check_source(&src).program.expect("valid model file");
        for model in &program.models {
            if !matches!(model.dynamics, Dynamics::Mechanical(_)) || !model.params.iter().any(|p| p.adaptive) {
                continue;
            }
            let t0 = Instant::now();
            let mut ctx = program.ctx.clone();
            let d = ocp_dsl::mechanics::model_dynamics(&mut ctx, model, DiscIntegration::default()).expect("dynamics");
            let n = d.dof;
            let qd_ref: Vec<ExprId> = (0..n).map(|i| ctx.symbol(&format!("qd_ref[{i}]"))).collect();
            let qdd_ref: Vec<ExprId> = (0..n).map(|i| ctx.symbol(&format!("qdd_ref[{i}]"))).collect();
            let r: Regressor =
                regressor(&mut ctx, model, &d, &qd_ref, &qdd_ref).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            // Y a + f₀ − f, row by row.
            let mut residual = Vec::with_capacity(n);
            for i in 0..n {
                let mut terms: Vec<ExprId> = r.y[i].iter().zip(&r.monomials).map(|(&y, &m)| ctx.mul2(y, m)).collect();
                terms.push(r.known[i]);
                let lhs = ctx.add(&terms);
                residual.push(ctx.sub(lhs, r.f[i]));
            }
            let mut outs = residual.clone();
            outs.extend(&r.f);
            let mut inputs: Vec<SymId> = model.states.vars.iter().map(|v| v.sym).collect();
            inputs.extend(model.inputs.vars.iter().map(|v| v.sym));
            inputs.extend(qd_ref.iter().chain(&qdd_ref).map(|&e| ctx.as_sym(e).expect("symbol")));
            inputs.extend(model.param_syms());
            let tape = compile(&ctx, &outs, &inputs);
            let mut seed = 99u64;
            for _ in 0..5 {
                let mut x: Vec<f64> =
                    (0..model.states.len() + model.inputs.len() + 2 * n).map(|_| 0.8 * rng(&mut seed)).collect();
                x.extend(model.param_defaults());
                let o = tape.eval_vec(&x).expect("eval");
                let scale = o[n..].iter().fold(1.0f64, |a, b| a.max(b.abs()));
                for (i, res) in o[..n].iter().enumerate() {
                    assert!(res.abs() <= 1e-10 * scale, "{}: Y a + f0 - f = {res} in row {i}", path.display());
                }
            }
            eprintln!("{}: regressor columns {:?} ({:.2} s)", path.display(), r.columns, t0.elapsed().as_secs_f64());
            checked += 1;
        }
    }
    assert!(checked >= 2, "expected adaptive models in models/");
}
