//! Bookkeeping ([`Tally`]), the `ocp eval` path ([`EvalPath`]) and the checks of one point
//! ([`check_point`]) and of one control step ([`check_step`]).

use super::seeds::Rng;
use ocp_backends::lmpc::ControlStep;
use ocp_backends::{KernelKind, Model, ModelError, ModelInfo};
use ocp_cas::{ExprId, SymId, Tape};
use ocp_dsl::ir::{self, Dynamics, Program};
use ocp_dsl::mechanics::continuum::DiscIntegration;
use ocp_dsl::mechanics::model_dynamics;
use std::collections::BTreeMap;
use std::time::Duration;

/// Counts of expected outcomes by kind, and timings.
#[derive(Default)]
pub struct Tally {
    pub counts: BTreeMap<String, u64>,
    pub programs: BTreeMap<&'static str, (u64, Duration)>,
    /// Seconds spent per phase: kernels, the eval path, points, controllers.
    pub phases: [Duration; 4],
    pub points: u64,
    pub fd_columns: u64,
    pub controller_steps: u64,
    /// `OCP_FUZZ_SHOW`: print the first program whose outcome's kind contains this text.
    pub show: Option<String>,
    /// Set when the current program's outcome matched [`Tally::show`].
    pub matched: bool,
}

/// A message with its numbers replaced by `#` (so that counts group by kind), shortened.
pub fn kind_of(msg: &str) -> String {
    let mut out = String::new();
    let mut in_num = false;
    for c in msg.chars() {
        if c.is_ascii_digit() {
            if !in_num {
                out.push('#');
            }
            in_num = true;
        } else {
            in_num = in_num && (c == '.' || c == 'e');
            if !in_num {
                out.push(c);
            }
        }
    }
    let short: String = out.chars().take(110).collect();
    if short.len() < out.len() {
        format!("{short}…")
    } else {
        short
    }
}

impl Tally {
    pub fn count(&mut self, what: &str, why: &str) {
        let key = format!("{what}: {}", kind_of(why));
        if self.show.as_ref().is_some_and(|s| key.contains(s.as_str())) {
            self.matched = true;
        }
        *self.counts.entry(key).or_default() += 1;
    }
    pub fn model_err(&mut self, what: &str, e: &ModelError) {
        self.count(what, &e.to_string());
    }
}

pub fn finite(what: &str, v: &[f64]) -> Result<(), String> {
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(i) => Err(format!("{what} returned Ok with a non-finite entry {what}[{i}] = {}: {v:?}", v[i])),
    }
}

pub fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// `a` and `b` agree entry by entry within `rel` of the larger of their max-norms.
pub fn close(what: &str, a: &[f64], b: &[f64], rel: f64) -> Result<(), String> {
    if a.len() != b.len() {
        return Err(format!("{what}: lengths {} and {}", a.len(), b.len()));
    }
    let scale = max_abs(a).max(max_abs(b));
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        let ok = (x - y).abs() <= rel * scale;
        if !ok {
            return Err(format!("{what}: entry {i} differs, {x} against {y} (scale {scale:e}, tolerance {rel:e})"));
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// The `ocp eval` path

/// One Tape of `[x, u, p]`, built the way `ocp eval` builds it.
pub enum EvalPath {
    /// Outputs ẋ (n), A (n × n), B (n × m).
    FreeForm { tape: Tape },
    /// Outputs M, C (dof × dof each), C q̇, g, D q̇, K q, τ (dof each), actuator rates.
    Mechanical { tape: Tape, n: usize },
}

impl EvalPath {
    pub fn build(program: &mut Program, model: &ir::Model) -> Result<EvalPath, String> {
        let ctx = &mut program.ctx;
        let inputs: Vec<SymId> =
            model.states.syms().iter().chain(&model.inputs.syms()).chain(&model.param_syms()).copied().collect();
        match &model.dynamics {
            Dynamics::FreeForm { rhs } => {
                let a = ctx.jacobian(rhs, &model.states.syms());
                let b = ctx.jacobian(rhs, &model.inputs.syms());
                let mut outputs = rhs.clone();
                outputs.extend(a.iter().flatten().copied());
                outputs.extend(b.iter().flatten().copied());
                let tape = Tape::compile(ctx, &outputs, &inputs).map_err(|e| format!("compile: {e}"))?;
                Ok(EvalPath::FreeForm { tape })
            }
            Dynamics::Mechanical(mech) => {
                let n = mech.dof;
                let d = model_dynamics(ctx, model, DiscIntegration::default()).map_err(|e| e.to_string())?;
                let mut outputs: Vec<ExprId> = d.mass_matrix.iter().flatten().copied().collect();
                outputs.extend(d.coriolis_matrix.iter().flatten());
                for v in [&d.coriolis, &d.gravity, &d.damping, &d.spring, &d.actuation] {
                    if v.len() != n {
                        return Err(format!("sizes: {} of {n}", v.len()));
                    }
                    outputs.extend(v.iter());
                }
                outputs.extend(&d.actuator_rates);
                let tape = Tape::compile(ctx, &outputs, &inputs).map_err(|e| format!("compile: {e}"))?;
                Ok(EvalPath::Mechanical { tape, n })
            }
        }
    }

    pub fn eval(&self, x: &[f64], u: &[f64], p: &[f64]) -> Result<Vec<f64>, String> {
        let tape = match self {
            EvalPath::FreeForm { tape } | EvalPath::Mechanical { tape, .. } => tape,
        };
        let values: Vec<f64> = x.iter().chain(u).chain(p).copied().collect();
        tape.eval_vec(&values).map_err(|e| e.to_string())
    }
}

// ---------------------------------------------------------------------------------------------
// Points and checks

/// A random state and input: q in [−π, π], q̇ in [−5, 5], actuator states and inputs inside the
/// input bounds (or [−10, 10] where unbounded); free-form states in [−π, π].
pub fn random_point(info: &ModelInfo, rng: &mut Rng) -> (Vec<f64>, Vec<f64>) {
    let inside = |rng: &mut Rng, (lo, hi): (f64, f64)| {
        let (lo, hi) = match (lo.is_finite(), hi.is_finite()) {
            (true, true) => (lo, hi),
            (true, false) => (lo, lo + 10.0),
            (false, true) => (hi - 10.0, hi),
            (false, false) => (-10.0, 10.0),
        };
        if lo < hi {
            rng.uniform(lo, hi)
        } else {
            lo
        }
    };
    let nx = info.nx();
    let x = match info.dof {
        Some(n) => (0..nx)
            .map(|i| {
                if i < n {
                    rng.uniform(-std::f64::consts::PI, std::f64::consts::PI)
                } else if i < 2 * n {
                    rng.uniform(-5.0, 5.0)
                } else {
                    let b = info.input_bounds.get(i - 2 * n).copied().unwrap_or((-1.0, 1.0));
                    inside(rng, b)
                }
            })
            .collect(),
        None => (0..nx).map(|_| rng.uniform(-std::f64::consts::PI, std::f64::consts::PI)).collect(),
    };
    let u = info.input_bounds.iter().map(|&b| inside(rng, b)).collect();
    (x, u)
}

/// The smallest Cholesky pivot L_jj² of the `n × n` matrix `m` over its largest diagonal entry
/// (about 1/κ(M)); 0 when a pivot is not positive.
pub fn pivot_ratio(m: &[f64], n: usize) -> f64 {
    let mut l = m.to_vec();
    let mut min_pivot = f64::INFINITY;
    for j in 0..n {
        let d = l[j * n + j] - (0..j).map(|k| l[j * n + k] * l[j * n + k]).sum::<f64>();
        if !(d > 0.0) {
            return 0.0;
        }
        min_pivot = min_pivot.min(d);
        let r = d.sqrt();
        l[j * n + j] = r;
        for i in j + 1..n {
            l[i * n + j] = (l[i * n + j] - (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum::<f64>()) / r;
        }
    }
    let max_diag = (0..n).map(|j| m[j * n + j]).fold(0.0, f64::max);
    if n == 0 {
        1.0
    } else {
        min_pivot / max_diag
    }
}

/// The kernels' M, C q̇, g and q̈ (empty where forward dynamics failed) at one point.
pub struct MechResults {
    pub m: Vec<f64>,
    pub cqd: Vec<f64>,
    pub g: Vec<f64>,
    pub qdd: Vec<f64>,
}

/// Checks of one point (with central differences of ẋ where `fd`); `Err` is a property failure.
#[allow(clippy::too_many_arguments)]
pub fn check_point<M: Model>(
    model: &M,
    ws: &mut M::Workspace,
    eval: Option<&EvalPath>,
    x: &[f64],
    u: &[f64],
    p: &[f64],
    fd: bool,
    t: &mut Tally,
) -> Result<(), String> {
    let info = model.info();
    let (nx, nu) = (info.nx(), info.nu());
    let mut xdot = vec![0.0; nx];
    let xdot_ok = match model.xdot(x, u, p, &mut xdot, ws) {
        Ok(()) => {
            finite("xdot", &xdot)?;
            true
        }
        Err(e) => {
            t.model_err("xdot", &e);
            false
        }
    };
    let (mut xd2, mut a, mut b) = (vec![0.0; nx], vec![0.0; nx * nx], vec![0.0; nx * nu]);
    let jac_ok = match model.jacobians(x, u, p, &mut xd2, &mut a, &mut b, ws) {
        Ok(()) => {
            finite("xdot of jacobians", &xd2)?;
            finite("A", &a)?;
            finite("B", &b)?;
            if xdot_ok {
                close("xdot of jacobians against xdot", &xd2, &xdot, 1e-9)?;
            }
            true
        }
        Err(e) => {
            t.model_err("jacobians", &e);
            false
        }
    };
    if xdot_ok != jac_ok {
        t.count("xdot and jacobians", if xdot_ok { "only xdot succeeded" } else { "only jacobians succeeded" });
    }

    // Mechanical: M, C q̇, g, q̈ (and the regressor).
    let mut well_conditioned = true;
    let mut mech: Option<MechResults> = None;
    if let Some(n) = info.dof {
        let (q, qd) = (&x[..n], &x[n..2 * n]);
        let mut m = vec![0.0; n * n];
        let m_ok = match model.mass_matrix(q, p, &mut m, ws) {
            Ok(()) => {
                finite("M", &m)?;
                let scale = max_abs(&m);
                for i in 0..n {
                    for j in 0..i {
                        if (m[i * n + j] - m[j * n + i]).abs() > 1e-10 * scale {
                            return Err(format!(
                                "M is not symmetric: M[{i}][{j}] = {}, M[{j}][{i}] = {}",
                                m[i * n + j],
                                m[j * n + i]
                            ));
                        }
                    }
                }
                true
            }
            Err(e) => {
                t.model_err("mass_matrix", &e);
                false
            }
        };
        let mut cqd = vec![0.0; n];
        let c_ok = match model.coriolis(q, qd, p, &mut cqd, ws) {
            Ok(()) => finite("C q̇", &cqd).map(|()| true)?,
            Err(e) => {
                t.model_err("coriolis", &e);
                false
            }
        };
        let mut g = vec![0.0; n];
        let g_ok = match model.gravity(q, p, &mut g, ws) {
            Ok(()) => finite("g", &g).map(|()| true)?,
            Err(e) => {
                t.model_err("gravity", &e);
                false
            }
        };
        let mut qdd = vec![0.0; n];
        let qdd_ok = match model.forward_dynamics(x, u, p, &mut qdd, ws) {
            Ok(()) => {
                finite("q̈", &qdd)?;
                if xdot_ok {
                    close("q̈ against ẋ", &qdd, &xdot[n..2 * n], 1e-12)?;
                }
                true
            }
            Err(e) => {
                t.model_err("forward_dynamics", &e);
                false
            }
        };
        if xdot_ok != qdd_ok {
            t.count("xdot and forward_dynamics", "only one succeeded");
        }
        if info.has(KernelKind::Regressor) {
            let k = info.regressor_columns.len();
            let (mut y, mut known) = (vec![0.0; n * k], vec![0.0; n]);
            match model.regressor(q, qd, &x[n..2 * n], &qdd, p, &mut y, &mut known, ws) {
                Ok(()) => {
                    finite("regressor Y", &y)?;
                    finite("regressor f₀", &known)?;
                }
                Err(e) => t.model_err("regressor", &e),
            }
        }
        // A numerically singular M (two coaxial joints with nothing between them, which mutations
        // of the DH parameters make) passes Cholesky on rounding-sized pivots and gives a q̈ of
        // 1e20: both A and its differences are then rounding noise.
        well_conditioned = m_ok && pivot_ratio(&m, n) > 1e-8;
        if fd && !well_conditioned {
            t.count("finite differences skipped", "M is singular or ill-conditioned");
        }
        if m_ok && c_ok && g_ok {
            mech = Some(MechResults { m, cqd, g, qdd: if qdd_ok { qdd } else { Vec::new() } });
        }
    }

    // The `ocp eval` path against the kernels.
    if let Some(ev) = eval {
        let out = match ev.eval(x, u, p) {
            Ok(o) => o,
            Err(e) => {
                t.count("eval path", &e);
                return Ok(());
            }
        };
        match ev {
            EvalPath::FreeForm { .. } => {
                if xdot_ok {
                    close("eval ẋ against the kernel", &out[..nx], &xdot, 1e-9)?;
                }
                if jac_ok {
                    close("eval A against the kernel", &out[nx..nx + nx * nx], &a, 1e-9)?;
                    close("eval B against the kernel", &out[nx + nx * nx..], &b, 1e-9)?;
                }
            }
            &EvalPath::Mechanical { n, .. } => {
                let mut rest = out.as_slice();
                let mut take = |k: usize| {
                    let (a, b) = rest.split_at(k.min(rest.len()));
                    rest = b;
                    a.to_vec()
                };
                let (me, ce, cqde, ge) = (take(n * n), take(n * n), take(n), take(n));
                let (de, ke, taue, rates) = (take(n), take(n), take(n), take(nx - 2 * n));
                if let Some(MechResults { m, cqd, g, qdd }) = &mech {
                    close("eval M against the kernel", &me, m, 1e-9)?;
                    close("eval C q̇ against the kernel", &cqde, cqd, 1e-9)?;
                    close("eval g against the kernel", &ge, g, 1e-9)?;
                    finite("eval C", &ce)?;
                    // C (Christoffel) times q̇ against C q̇ (Newton–Euler).
                    let qd = &x[n..2 * n];
                    let cq: Vec<f64> = (0..n).map(|i| (0..n).map(|j| ce[i * n + j] * qd[j]).sum()).collect();
                    let scale = max_abs(&ce) * max_abs(qd) * n as f64 + max_abs(&cqde);
                    for i in 0..n {
                        if (cq[i] - cqde[i]).abs() > 1e-7 * scale {
                            return Err(format!(
                                "eval: (C q̇)[{i}] = {} from C but {} from C q̇ (scale {scale:e})",
                                cq[i], cqde[i]
                            ));
                        }
                    }
                    if !qdd.is_empty() {
                        // M q̈ = τ − C q̇ − g − D q̇ − K q, within a backward-stable solve's residual.
                        let rhs: Vec<f64> = (0..n).map(|i| taue[i] - cqde[i] - ge[i] - de[i] - ke[i]).collect();
                        finite("eval τ − C q̇ − g − D q̇ − K q", &rhs)?;
                        let scale = max_abs(&me) * max_abs(qdd) * n as f64 + max_abs(&rhs);
                        for i in 0..n {
                            let r: f64 = (0..n).map(|j| me[i * n + j] * qdd[j]).sum::<f64>() - rhs[i];
                            if r.abs() > 1e-9 * scale {
                                return Err(format!("q̈ = {qdd:?} leaves a residual {r:e} in row {i} of M q̈ = τ − C q̇ − g − D q̇ − K q (scale {scale:e})"));
                            }
                        }
                    }
                    if xdot_ok {
                        close("eval actuator rates against ẋ", &rates, &xdot[2 * n..], 1e-9)?;
                    }
                }
            }
        }
    }

    // A and B against central differences of ẋ (where they are analytic).
    let analytic =
        if info.dof.is_some() { info.has(KernelKind::JacobianTerms) } else { info.has(KernelKind::Jacobians) };
    if fd && jac_ok && analytic && well_conditioned {
        let mut z: Vec<f64> = x.iter().chain(u).copied().collect();
        let mut f = vec![vec![0.0; nx]; 4];
        'columns: for j in 0..nx + nu {
            let v = z[j];
            let h = 1e-5 * v.abs().max(1.0);
            for (k, step) in [h, -h, h / 2.0, -h / 2.0].into_iter().enumerate() {
                z[j] = v + step;
                let r = model.xdot(&z[..nx], &z[nx..], p, &mut f[k], ws);
                z[j] = v;
                match r {
                    Ok(()) => finite("xdot (perturbed)", &f[k])?,
                    Err(e) => {
                        t.model_err("finite differences", &e);
                        continue 'columns;
                    }
                }
            }
            t.fd_columns += 1;
            let d1: Vec<f64> = (0..nx).map(|i| (f[0][i] - f[1][i]) / (2.0 * h)).collect();
            let d2: Vec<f64> = (0..nx).map(|i| (f[2][i] - f[3][i]) / h).collect();
            let an: Vec<f64> = (0..nx).map(|i| if j < nx { a[i * nx + j] } else { b[i * nu + j - nx] }).collect();
            let col_scale = max_abs(&an).max(max_abs(&d2));
            for i in 0..nx {
                let fmax = f.iter().map(|fk| fk[i].abs()).fold(0.0, f64::max);
                let noise = (d1[i] - d2[i]).abs();
                let allowed = 1e-6 * col_scale + 10.0 * noise + 1e3 * f64::EPSILON * fmax / h;
                let err = (an[i] - d2[i]).abs();
                if err > allowed {
                    let name = if j < nx { format!("A[{i}][{j}]") } else { format!("B[{i}][{}]", j - nx) };
                    return Err(format!(
                        "{name} = {} but central differences give {} (h = {h:e}: {}; allowed {allowed:e})",
                        an[i], d2[i], d1[i]
                    ));
                }
            }
        }
    }
    t.points += 1;
    Ok(())
}

/// Checks a control step's input.
pub fn check_step(what: &str, st: &ControlStep, bounds: &[(f64, f64)], t: &mut Tally) -> Result<(), String> {
    t.controller_steps += 1;
    t.count(what, st.status.word());
    if st.u.len() != bounds.len() {
        return Err(format!("{what}: input of length {} for {} inputs", st.u.len(), bounds.len()));
    }
    for (i, (&v, &(lo, hi))) in st.u.iter().zip(bounds).enumerate() {
        if !v.is_finite() || v < lo || v > hi {
            return Err(format!("{what}: input u[{i}] = {v} outside its bounds [{lo}, {hi}] (status {})", st.status));
        }
    }
    if st.status.plan_applied() && st.plan.iter().any(|v| !v.is_finite()) {
        return Err(format!("{what}: status {} with a non-finite plan", st.status));
    }
    Ok(())
}
