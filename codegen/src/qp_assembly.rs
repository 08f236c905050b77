//! Generated QP assembly for the problems of a model whose solver is `qp(...)`: a module per
//! problem (`pub mod qp_<problem>` inside the model's module) that fills the sparse QP of
//! `ocp_backends::lmpc::blocks` (block 1) in place, specialized at generation time to the sizes,
//! the horizon, Φ and the structural sparsity of the discrete Jacobians. The condensed
//! formulation is left to the runtime `ocp_backends::lmpc::condensed`, whose matrix products run
//! at SIMD speed: generated scalar loops for it measured 2–3.5× slower.
//!
//! Structure comes from the model's kernels: an output of the Jacobian Tape that is the constant
//! 0 is a structural zero of `A_c = ∂ẋ/∂x` or `B_c = ∂ẋ/∂u`. Mechanical models give
//! `ẋ = [q̇, q̈, ṙ]`: the q rows are `[0 I 0]`, and `∂q̈/∂(x, u) = M⁻¹ ∂r/∂(x, u)` is zero in every
//! column where `∂r/∂(x, u)` is structurally zero (M⁻¹ mixes rows, never columns). Euler gives
//! `A_d = I + dt A_c` (pattern I ∪ A_c) and `B_d = dt B_c`; the zero-order hold gives
//! `A_d = exp(dt A_c)`, whose pattern is the reachability closure of A_c's graph (with I), and
//! `B_d = ∫ exp(s A_c) ds B_c` (closure times B_c).
//!
//! The emitted functions take the discrete data and the cost as fixed-size arrays and write the
//! CSC value arrays (patterns emitted as constants, sorted as `ocp_backends::qp::Csc` sorts them,
//! structural zeros dropped), the right-hand side, the linear terms and the bounds at fixed
//! positions: constant-bound loops over constant tables, no search, no allocation. Only
//! piecewise-linear parameterizations (full, linear knots, hold) are emitted: their knot bounds
//! are the input bounds, so the sparse QP has no general rows.

use crate::rust::{array_lines, f64_expr, indented};
use ocp_cas::Tape;
use ocp_dsl::ir::{Problem, Program};
use ocp_dsl::kernels::{KernelKind, ModelKernels};
use std::fmt::Write;

/// Options of the QP-assembly emitter.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct QpOptions {
    /// Emit `qp_<problem>` modules for the model's `qp(...)` problems.
    pub enabled: bool,
    /// Extra horizons to emit (`qp_<problem>_t<T>`) besides the problem's own.
    pub horizons: Vec<usize>,
}

impl Default for QpOptions {
    fn default() -> Self {
        QpOptions { enabled: true, horizons: Vec::new() }
    }
}

/// The structure one QP module is specialized to.
#[derive(Clone, Debug)]
pub struct QpLayout {
    /// States.
    pub nx: usize,
    /// Inputs.
    pub nu: usize,
    /// Horizon T.
    pub horizon: usize,
    /// Knots p.
    pub p: usize,
    /// Step (s).
    pub dt: f64,
    /// Φ, `T × p` row-major.
    pub phi: Vec<f64>,
    /// Structural nonzeros of `A_c` (`nx × nx` row-major).
    pub a_c: Vec<bool>,
    /// Structural nonzeros of `B_c` (`nx × nu` row-major).
    pub b_c: Vec<bool>,
}

fn is_structural_zero(tape: &Tape, output: usize) -> bool {
    let r = tape.outputs()[output] as usize;
    let n_in = tape.n_inputs();
    r >= n_in && r < tape.first_op_register() as usize && tape.constants()[r - n_in] == 0.0
}

/// Structural nonzeros of `A_c` and `B_c` from the model's Jacobian kernel (all true without one).
pub fn continuous_patterns(model: &ModelKernels) -> (Vec<bool>, Vec<bool>) {
    let (nx, nu) = (model.nx(), model.nu());
    let mut a = vec![true; nx * nx];
    let mut b = vec![true; nx * nu];
    match model.info.dof {
        None => {
            if let Some(k) = model.kernel(KernelKind::Jacobians) {
                for (i, v) in a.iter_mut().enumerate() {
                    *v = !is_structural_zero(&k.tape, nx + i);
                }
                for (i, v) in b.iter_mut().enumerate() {
                    *v = !is_structural_zero(&k.tape, nx + nx * nx + i);
                }
            }
        }
        Some(n) => {
            let Some(k) = model.kernel(KernelKind::JacobianTerms) else { return (a, b) };
            let na = nx - 2 * n;
            let t = &k.tape;
            let (rx, ru, sx) = (0, n * nx, n * nx + n * nu);
            let su = sx + na * nx;
            for i in 0..nx {
                for j in 0..nx {
                    a[i * nx + j] = if i < n {
                        j == n + i
                    } else if i < 2 * n {
                        (0..n).any(|r| !is_structural_zero(t, rx + r * nx + j))
                    } else {
                        !is_structural_zero(t, sx + (i - 2 * n) * nx + j)
                    };
                }
                for j in 0..nu {
                    b[i * nu + j] = if i < n {
                        false
                    } else if i < 2 * n {
                        (0..n).any(|r| !is_structural_zero(t, ru + r * nu + j))
                    } else {
                        !is_structural_zero(t, su + (i - 2 * n) * nu + j)
                    };
                }
            }
        }
    }
    (a, b)
}

/// The layout of `problem` (horizon `horizon`), if it is a `qp(...)` problem with a
/// piecewise-linear parameterization.
pub fn layout(problem: &Problem, model: &ModelKernels, horizon: usize) -> Option<QpLayout> {
    if problem.solver.kind != "qp" {
        return None;
    }
    let phi = problem.parameterization.piecewise_linear_matrix(horizon)?;
    let (a_c, b_c) = continuous_patterns(model);
    Some(QpLayout { nx: model.nx(), nu: model.nu(), horizon, p: phi.len() / horizon, dt: problem.step, phi, a_c, b_c })
}

/// The `qp_<problem>` modules of model `model_index` of `program` (empty when none applies).
pub fn emit_problem_modules(
    program: &Program,
    model_index: usize,
    model: &ModelKernels,
    options: &QpOptions,
    controllers: &str,
) -> String {
    let mut s = String::new();
    if !options.enabled {
        return s;
    }
    for pb in program.problems.iter().filter(|p| p.model == model_index) {
        let mut horizons = vec![(pb.horizon, format!("qp_{}", pb.name))];
        for &h in &options.horizons {
            if h != pb.horizon && h > 0 {
                horizons.push((h, format!("qp_{}_t{h}", pb.name)));
            }
        }
        for (h, module) in horizons {
            if let Some(l) = layout(pb, model, h) {
                s.push('\n');
                emit_module(&mut s, &module, &pb.name, &l, controllers);
            }
        }
    }
    s
}

// ---------------------------------------------------------------- structure at generation time

/// Discrete patterns: Euler (I ∪ A_c, B_c) or zero-order hold (closure).
fn discrete_patterns(l: &QpLayout, zoh: bool) -> (Vec<bool>, Vec<bool>) {
    let (nx, nu) = (l.nx, l.nu);
    let mut a = l.a_c.clone();
    for i in 0..nx {
        a[i * nx + i] = true;
    }
    if !zoh {
        return (a, l.b_c.clone());
    }
    // transitive closure (Warshall): exp(A) is nonzero only where A's graph reaches
    for m in 0..nx {
        for i in 0..nx {
            if a[i * nx + m] {
                for j in 0..nx {
                    if a[m * nx + j] {
                        a[i * nx + j] = true;
                    }
                }
            }
        }
    }
    let mut b = vec![false; nx * nu];
    for i in 0..nx {
        for j in 0..nu {
            b[i * nu + j] = (0..nx).any(|m| a[i * nx + m] && l.b_c[m * nu + j]);
        }
    }
    (a, b)
}

/// (ptr, idx) of a boolean `rows × cols` matrix, by rows (CSR) or by columns (CSC).
fn compress(m: &[bool], rows: usize, cols: usize, by_rows: bool) -> (Vec<usize>, Vec<usize>) {
    let (outer, inner) = if by_rows { (rows, cols) } else { (cols, rows) };
    let mut ptr = vec![0];
    let mut idx = Vec::new();
    for o in 0..outer {
        for i in 0..inner {
            let (r, c) = if by_rows { (o, i) } else { (i, o) };
            if m[r * cols + c] {
                idx.push(i);
            }
        }
        ptr.push(idx.len());
    }
    (ptr, idx)
}

struct Structure {
    knot_ptr: Vec<usize>,
    knot_step: Vec<usize>,
    knot_coef: Vec<f64>,
    step_ptr: Vec<usize>,
    step_knot: Vec<usize>,
    step_coef: Vec<f64>,
    k1: Vec<f64>,
    k2: Vec<f64>,
    k3: Vec<f64>,
    pair: Vec<bool>,
}

fn structure(l: &QpLayout) -> Structure {
    let (t, p, phi) = (l.horizon, l.p, &l.phi);
    let mut s = Structure {
        knot_ptr: vec![0],
        knot_step: Vec::new(),
        knot_coef: Vec::new(),
        step_ptr: vec![0],
        step_knot: Vec::new(),
        step_coef: Vec::new(),
        k1: vec![0.0; p * p],
        k2: vec![0.0; p * p],
        k3: vec![0.0; p * p],
        pair: vec![false; p * p],
    };
    for a in 0..p {
        for k in 0..t {
            if phi[k * p + a] != 0.0 {
                s.knot_step.push(k);
                s.knot_coef.push(phi[k * p + a]);
            }
        }
        s.knot_ptr.push(s.knot_step.len());
    }
    for k in 0..t {
        for a in 0..p {
            if phi[k * p + a] != 0.0 {
                s.step_knot.push(a);
                s.step_coef.push(phi[k * p + a]);
            }
        }
        s.step_ptr.push(s.step_knot.len());
    }
    for k in 0..t {
        for a in 0..p {
            for b in 0..p {
                let (ra, rb) = (phi[k * p + a], phi[k * p + b]);
                s.k1[a * p + b] += ra * rb;
                if k + 1 < t {
                    s.k2[a * p + b] += ra * rb;
                }
                if k >= 1 {
                    s.k3[a * p + b] += ra * phi[(k - 1) * p + b];
                }
            }
        }
    }
    for a in 0..p {
        for b in 0..p {
            let i = a * p + b;
            s.pair[i] = s.k1[i] != 0.0 || s.k2[i] != 0.0 || s.k3[i] != 0.0 || s.k3[b * p + a] != 0.0;
        }
    }
    s
}

/// CSC pattern (colptr, rowval) of the sparse Hessian's upper triangle, dense or diagonal weights.
fn hessian_pattern(l: &QpLayout, st: &Structure, diagonal: bool) -> (Vec<usize>, Vec<usize>) {
    let (nx, nu, t, p) = (l.nx, l.nu, l.horizon, l.p);
    let nz = p * nu;
    let mut colptr = vec![0];
    let mut rows = Vec::new();
    for b in 0..p {
        for j in 0..nu {
            for a in 0..=b {
                if !st.pair[a * p + b] {
                    continue;
                }
                if diagonal {
                    rows.push(a * nu + j);
                } else {
                    let last = if a == b { j + 1 } else { nu };
                    rows.extend((0..last).map(|i| a * nu + i));
                }
            }
            colptr.push(rows.len());
        }
    }
    for k in 1..=t {
        for c in 0..nx {
            let col = nz + (k - 1) * nx + c;
            if diagonal {
                rows.push(col);
            } else {
                rows.extend((0..=c).map(|r| nz + (k - 1) * nx + r));
            }
            colptr.push(rows.len());
        }
    }
    (colptr, rows)
}

/// CSC pattern of the equality rows `x_{k+1} − A x_k − B Φ_k U`.
fn equality_pattern(
    l: &QpLayout,
    st: &Structure,
    a_csc: &(Vec<usize>, Vec<usize>),
    b_csc: &(Vec<usize>, Vec<usize>),
) -> (Vec<usize>, Vec<usize>) {
    let (nx, nu, t, p) = (l.nx, l.nu, l.horizon, l.p);
    let mut colptr = vec![0];
    let mut rows = Vec::new();
    for a in 0..p {
        for i in 0..nu {
            for &k in &st.knot_step[st.knot_ptr[a]..st.knot_ptr[a + 1]] {
                rows.extend(b_csc.1[b_csc.0[i]..b_csc.0[i + 1]].iter().map(|&r| k * nx + r));
            }
            colptr.push(rows.len());
        }
    }
    for j in 1..=t {
        for c in 0..nx {
            rows.push((j - 1) * nx + c);
            if j < t {
                rows.extend(a_csc.1[a_csc.0[c]..a_csc.0[c + 1]].iter().map(|&r| j * nx + r));
            }
            colptr.push(rows.len());
        }
    }
    (colptr, rows)
}

// ---------------------------------------------------------------- text

/// A documented `const` array at `indent`, laid out as rustfmt lays it out.
fn const_array(s: &mut String, indent: &str, doc: &str, head: &str, items: &[String]) {
    let _ = writeln!(s, "{indent}/// {doc}");
    let bracketed = format!("[{}]", items.join(", "));
    let one_line = format!("{indent}{head}{bracketed};");
    if one_line.chars().count() <= 100 && bracketed.chars().count() <= 60 {
        let _ = writeln!(s, "{one_line}");
        return;
    }
    // A short array that does not fit after its head goes on the next line, whole.
    let next_line = format!("{indent}    {bracketed};");
    if bracketed.chars().count() <= 60 && next_line.chars().count() <= 100 {
        let _ = writeln!(s, "{indent}{}", head.trim_end());
        let _ = writeln!(s, "{next_line}");
        return;
    }
    let _ = writeln!(s, "{indent}{head}[");
    array_lines(s, indent, items, 99);
    let _ = writeln!(s, "{indent}];");
}

fn ints(v: &[usize]) -> Vec<String> {
    v.iter().map(|x| x.to_string()).collect()
}

fn floats(v: &[f64]) -> Vec<String> {
    v.iter().map(|&x| f64_expr(x)).collect()
}

fn bools(v: &[bool]) -> Vec<String> {
    v.iter().map(|x| x.to_string()).collect()
}

fn emit_module(s: &mut String, module: &str, problem: &str, l: &QpLayout, rt: &str) {
    let st = structure(l);
    let (nx, nu, t, p) = (l.nx, l.nu, l.horizon, l.p);
    let _ = writeln!(
        s,
        "/// QP assembly of problem `{problem}` over T = {t} steps ({p} knots), specialized to its sizes, Φ"
    );
    let _ = writeln!(s, "/// and the structural sparsity of the Jacobians: the sparse QP of");
    let _ = writeln!(s, "/// `ocp_backends::lmpc::blocks` filled in place, without search or allocation.");
    let _ = writeln!(s, "#[allow(clippy::needless_range_loop)]");
    let _ = writeln!(s, "pub mod {module} {{");
    let i1 = "    ";
    let item = |s: &mut String, doc: &str, head: &str, value: String| {
        let _ = writeln!(s, "{i1}/// {doc}");
        let _ = writeln!(s, "{i1}{head} = {value};");
    };
    item(s, "States.", "pub const NX: usize", nx.to_string());
    item(s, "Inputs.", "pub const NU: usize", nu.to_string());
    item(s, "Horizon (steps).", "pub const T: usize", t.to_string());
    item(s, "Knots (free input vectors).", "pub const P: usize", p.to_string());
    item(s, "Knot variables, `P·NU`.", "pub const NZ: usize", "P * NU".into());
    item(s, "Variables of the sparse QP, `[U; x_1; …; x_T]`.", "pub const N: usize", "NZ + T * NX".into());
    item(s, "Step (s).", "pub const DT: f64", f64_expr(l.dt));
    item(s, "Nonzeros of Φ.", "pub const PHI_NNZ: usize", st.knot_step.len().to_string());
    const_array(
        s,
        i1,
        "Φ (`T × P`, row-major): `u_k = Σ_a Φ_ka U_a`.",
        "pub const PHI: [f64; T * P] = ",
        &floats(&l.phi),
    );
    const_array(
        s,
        i1,
        "Φ by knot: knot `a` acts at `KNOT_STEP[KNOT_PTR[a]..KNOT_PTR[a + 1]]`.",
        "pub const KNOT_PTR: [usize; P + 1] = ",
        &ints(&st.knot_ptr),
    );
    const_array(s, i1, "Steps of each knot.", "pub const KNOT_STEP: [usize; PHI_NNZ] = ", &ints(&st.knot_step));
    const_array(
        s,
        i1,
        "Weights of each knot at those steps.",
        "pub const KNOT_COEF: [f64; PHI_NNZ] = ",
        &floats(&st.knot_coef),
    );
    const_array(
        s,
        i1,
        "Φ by step: step `k` uses `STEP_KNOT[STEP_PTR[k]..STEP_PTR[k + 1]]`.",
        "pub const STEP_PTR: [usize; T + 1] = ",
        &ints(&st.step_ptr),
    );
    const_array(s, i1, "Knots of each step.", "pub const STEP_KNOT: [usize; PHI_NNZ] = ", &ints(&st.step_knot));
    const_array(s, i1, "Weights of those knots.", "pub const STEP_COEF: [f64; PHI_NNZ] = ", &floats(&st.step_coef));
    const_array(s, i1, "`Σ_k Φ_kᵀ Φ_k` (`P × P`).", "pub const K1: [f64; P * P] = ", &floats(&st.k1));
    const_array(
        s,
        i1,
        "`Σ_{k<T−1} Φ_kᵀ Φ_k` (the previous-input terms).",
        "pub const K2: [f64; P * P] = ",
        &floats(&st.k2),
    );
    const_array(
        s,
        i1,
        "`Σ_{k≥1} Φ_kᵀ Φ_{k−1}` (the input-rate cross terms).",
        "pub const K3: [f64; P * P] = ",
        &floats(&st.k3),
    );
    const_array(
        s,
        i1,
        "Knot pairs that share a step (nonzero blocks of the input Hessian).",
        "pub const PAIR: [bool; P * P] = ",
        &bools(&st.pair),
    );
    for (diagonal, tag, what) in [(false, "DENSE", "dense"), (true, "DIAG", "diagonal")] {
        let (colptr, rows) = hessian_pattern(l, &st, diagonal);
        item(
            s,
            &format!("Nonzeros of the sparse Hessian's upper triangle with {what} weights."),
            &format!("pub const P_{tag}_NNZ: usize"),
            rows.len().to_string(),
        );
        const_array(
            s,
            i1,
            &format!("Its column starts (CSC, {what} weights)."),
            &format!("pub const P_{tag}_COLPTR: [usize; N + 1] = "),
            &ints(&colptr),
        );
        const_array(
            s,
            i1,
            &format!("Its rows ({what} weights)."),
            &format!("pub const P_{tag}_ROWVAL: [usize; P_{tag}_NNZ] = "),
            &ints(&rows),
        );
    }
    indented(s, i1, &COMMON.replace("@RT@", rt));
    for (zoh, name, what) in [
        (false, "euler", "forward Euler (`A_d = I + dt A_c`, `B_d = dt B_c`)"),
        (true, "zoh", "the zero-order hold (`A_d = exp(dt A_c)`)"),
    ] {
        let (a, b) = discrete_patterns(l, zoh);
        let a_csr = compress(&a, nx, nx, true);
        let a_csc = compress(&a, nx, nx, false);
        let b_csc = compress(&b, nx, nu, false);
        let e = equality_pattern(l, &st, &a_csc, &b_csc);
        s.push('\n');
        let _ = writeln!(s, "{i1}/// The discrete dynamics of {what}: their structural zeros dropped.");
        let _ = writeln!(s, "{i1}pub mod {name} {{");
        let _ = writeln!(s, "{i1}    use super::*;");
        s.push('\n');
        let i2 = "        ";
        let item2 = |s: &mut String, doc: &str, head: &str, value: String| {
            let _ = writeln!(s, "{i2}/// {doc}");
            let _ = writeln!(s, "{i2}{head} = {value};");
        };
        item2(s, "Structural nonzeros of A_d.", "pub const A_NNZ: usize", a_csr.1.len().to_string());
        const_array(
            s,
            i2,
            "A_d by rows: row `r` has columns `A_COLS[A_ROWPTR[r]..A_ROWPTR[r + 1]]`.",
            "pub const A_ROWPTR: [usize; NX + 1] = ",
            &ints(&a_csr.0),
        );
        const_array(s, i2, "Columns of A_d's rows.", "pub const A_COLS: [usize; A_NNZ] = ", &ints(&a_csr.1));
        const_array(s, i2, "A_d by columns.", "pub const A_COLPTR: [usize; NX + 1] = ", &ints(&a_csc.0));
        const_array(s, i2, "Rows of A_d's columns.", "pub const A_ROWS: [usize; A_NNZ] = ", &ints(&a_csc.1));
        item2(s, "Structural nonzeros of B_d.", "pub const B_NNZ: usize", b_csc.1.len().to_string());
        const_array(
            s,
            i2,
            "B_d by columns: column `i` has rows `B_ROWS[B_COLPTR[i]..B_COLPTR[i + 1]]`.",
            "pub const B_COLPTR: [usize; NU + 1] = ",
            &ints(&b_csc.0),
        );
        const_array(s, i2, "Rows of B_d's columns.", "pub const B_ROWS: [usize; B_NNZ] = ", &ints(&b_csc.1));
        item2(s, "Nonzeros of the equality rows E (`T·NX × N`).", "pub const E_NNZ: usize", e.1.len().to_string());
        const_array(s, i2, "Column starts of E (CSC).", "pub const E_COLPTR: [usize; N + 1] = ", &ints(&e.0));
        const_array(s, i2, "Rows of E.", "pub const E_ROWVAL: [usize; E_NNZ] = ", &ints(&e.1));
        indented(s, i2, VARIANT);
        let _ = writeln!(s, "{i1}}}");
    }
    let _ = writeln!(s, "}}");
}

/// Items shared by both discretizations (placed in the problem's module).
const COMMON: &str = r#"
/// A quadratic cost in the conventions of `ocp_backends::lmpc::QuadraticCost` (row-major
/// symmetric Hessians; `gx` has `T + 1` rows, the last one terminal).
#[derive(Clone, Copy, Debug)]
pub struct Cost<'a> {
    /// ∂²ℓ/∂x².
    pub hxx: &'a [f64; NX * NX],
    /// ∂²ℓ/∂u².
    pub huu: &'a [f64; NU * NU],
    /// ∂²ℓ/∂u∂u⁻.
    pub hud: &'a [f64; NU * NU],
    /// ∂²ℓ/∂u⁻².
    pub hdd: &'a [f64; NU * NU],
    /// ∂²ℓ_T/∂x².
    pub ht: &'a [f64; NX * NX],
    /// Linear state terms.
    pub gx: &'a [f64; (T + 1) * NX],
    /// Linear input terms.
    pub gu: &'a [f64; T * NU],
    /// Linear previous-input terms.
    pub gd: &'a [f64; T * NU],
    /// Constant.
    pub c: f64,
}

impl<'a> Cost<'a> {
    /// A view of a runtime cost (`None` if a size differs).
    pub fn from_quadratic(c: &'a @RT@::lmpc::QuadraticCost) -> Option<Self> {
        Some(Cost {
            hxx: c.hxx.as_slice().try_into().ok()?,
            huu: c.huu.as_slice().try_into().ok()?,
            hud: c.hud.as_slice().try_into().ok()?,
            hdd: c.hdd.as_slice().try_into().ok()?,
            ht: c.ht.as_slice().try_into().ok()?,
            gx: c.gx.as_slice().try_into().ok()?,
            gu: c.gu.as_slice().try_into().ok()?,
            gd: c.gd.as_slice().try_into().ok()?,
            c: c.c,
        })
    }
}

/// The tables, opaque to the optimizer: loops over them stay loops (LLVM would otherwise
/// unroll and constant-fold them entry by entry, at great compile time and no run-time gain).
#[inline(always)]
fn opaque<X: ?Sized>(table: &X) -> &X {
    std::hint::black_box(table)
}

/// `q[..NZ] = Σ_k Φ_kᵀ g̃_k` with `g̃_k = gu_k + gd_{k+1} (k < T − 1) + Hud u_{−1} (k = 0)`.
fn knot_linear(cost: &Cost, u_prev: &[f64; NU], q: &mut [f64]) {
    let mut hud_up = [0.0; NU];
    for i in 0..NU {
        for j in 0..NU {
            hud_up[i] += cost.hud[i * NU + j] * u_prev[j];
        }
    }
    q[..NZ].fill(0.0);
    for k in 0..T {
        for s in opaque(&STEP_PTR)[k]..opaque(&STEP_PTR)[k + 1] {
            let (a, c) = (opaque(&STEP_KNOT)[s], opaque(&STEP_COEF)[s]);
            for i in 0..NU {
                let mut g = cost.gu[k * NU + i];
                if k == 0 {
                    g += hud_up[i];
                }
                if k + 1 < T {
                    g += cost.gd[(k + 1) * NU + i];
                }
                q[a * NU + i] += c * g;
            }
        }
    }
}

/// The constant of the u_{−1} terms of step 0.
fn input_constant(cost: &Cost, u_prev: &[f64; NU]) -> f64 {
    let mut c = 0.0;
    for i in 0..NU {
        let mut hd = 0.0;
        for j in 0..NU {
            hd += cost.hdd[i * NU + j] * u_prev[j];
        }
        c += 0.5 * u_prev[i] * hd + cost.gd[i] * u_prev[i];
    }
    c
}

/// `½ x0ᵀ Hxx x0 + gx_0ᵀ x0`.
fn state_constant(cost: &Cost, x0: &[f64; NX]) -> f64 {
    let mut c = 0.0;
    for i in 0..NX {
        let mut hx = 0.0;
        for j in 0..NX {
            hx += cost.hxx[i * NX + j] * x0[j];
        }
        c += 0.5 * x0[i] * hx + cost.gx[i] * x0[i];
    }
    c
}

/// The sparse QP's Hessian values (pattern `P_DENSE_*`), q, and the returned constant.
pub fn fill_sparse_cost(
    cost: &Cost,
    x0: &[f64; NX],
    u_prev: &[f64; NU],
    p_nz: &mut [f64; P_DENSE_NNZ],
    q: &mut [f64; N],
) -> f64 {
    let (huu, hud, hdd) = (cost.huu, cost.hud, cost.hdd);
    let mut pos = 0;
    for b in 0..P {
        for j in 0..NU {
            for a in 0..=b {
                if !opaque(&PAIR)[a * P + b] {
                    continue;
                }
                let (c1, c2) = (opaque(&K1)[a * P + b], opaque(&K2)[a * P + b]);
                let (c3, c3t) = (opaque(&K3)[a * P + b], opaque(&K3)[b * P + a]);
                let last = if a == b { j + 1 } else { NU };
                for i in 0..last {
                    let (ij, ji) = (i * NU + j, j * NU + i);
                    p_nz[pos] = c1 * huu[ij] + c2 * hdd[ij] + c3 * hud[ij] + c3t * hud[ji];
                    pos += 1;
                }
            }
        }
    }
    for k in 1..=T {
        let h = if k == T { cost.ht } else { cost.hxx };
        for c in 0..NX {
            for r in 0..=c {
                p_nz[pos] = h[r * NX + c];
                pos += 1;
            }
        }
    }
    knot_linear(cost, u_prev, q);
    q[NZ..].copy_from_slice(&cost.gx[NX..]);
    cost.c + state_constant(cost, x0) + input_constant(cost, u_prev)
}

/// [`fill_sparse_cost`] for diagonal Hessians (pattern `P_DIAG_*`; off-diagonals are ignored).
pub fn fill_sparse_cost_diagonal(
    cost: &Cost,
    x0: &[f64; NX],
    u_prev: &[f64; NU],
    p_nz: &mut [f64; P_DIAG_NNZ],
    q: &mut [f64; N],
) -> f64 {
    let mut pos = 0;
    for b in 0..P {
        for j in 0..NU {
            let jj = j * NU + j;
            let (huu, hud, hdd) = (cost.huu[jj], cost.hud[jj], cost.hdd[jj]);
            for a in 0..=b {
                if !opaque(&PAIR)[a * P + b] {
                    continue;
                }
                let (c1, c2) = (opaque(&K1)[a * P + b], opaque(&K2)[a * P + b]);
                let c3 = opaque(&K3)[a * P + b] + opaque(&K3)[b * P + a];
                p_nz[pos] = c1 * huu + c2 * hdd + c3 * hud;
                pos += 1;
            }
        }
    }
    for k in 1..=T {
        let h = if k == T { cost.ht } else { cost.hxx };
        for c in 0..NX {
            p_nz[pos] = h[c * NX + c];
            pos += 1;
        }
    }
    knot_linear(cost, u_prev, q);
    q[NZ..].copy_from_slice(&cost.gx[NX..]);
    cost.c + state_constant(cost, x0) + input_constant(cost, u_prev)
}

/// Simple bounds of the sparse QP: input bounds on the knots, state bounds on x_1..x_T.
pub fn fill_sparse_bounds(
    input: &[(f64, f64); NU],
    state: &[(f64, f64); NX],
    lo: &mut [f64; N],
    hi: &mut [f64; N],
) {
    for v in 0..N {
        let (l, h) = if v < NZ {
            input[v % NU]
        } else {
            state[(v - NZ) % NX]
        };
        lo[v] = l;
        hi[v] = h;
    }
}
"#;

/// Items of one discretization (placed in its submodule).
const VARIANT: &str = r#"
/// The equality rows of the sparse QP: values of E (pattern `E_*`) and its right-hand side
/// (`w + A x0` for the first step, `w` after).
pub fn fill_sparse(
    a_d: &[f64; NX * NX],
    b_d: &[f64; NX * NU],
    w_d: &[f64; NX],
    x0: &[f64; NX],
    e_nz: &mut [f64; E_NNZ],
    e_rhs: &mut [f64; T * NX],
) {
    let mut pos = 0;
    // knot columns: −Φ_ka B_d[:, i] on the rows of every step k of knot a
    for a in 0..P {
        for i in 0..NU {
            for s in opaque(&KNOT_PTR)[a]..opaque(&KNOT_PTR)[a + 1] {
                let c = opaque(&KNOT_COEF)[s];
                for e in opaque(&B_COLPTR)[i]..opaque(&B_COLPTR)[i + 1] {
                    e_nz[pos] = -c * b_d[opaque(&B_ROWS)[e] * NU + i];
                    pos += 1;
                }
            }
        }
    }
    // state columns x_j: +1 in the equation of step j − 1, −A_d[:, c] in that of step j
    for j in 1..=T {
        for c in 0..NX {
            e_nz[pos] = 1.0;
            pos += 1;
            if j < T {
                for e in opaque(&A_COLPTR)[c]..opaque(&A_COLPTR)[c + 1] {
                    e_nz[pos] = -a_d[opaque(&A_ROWS)[e] * NX + c];
                    pos += 1;
                }
            }
        }
    }
    for r in 0..NX {
        let mut acc = w_d[r];
        for e in opaque(&A_ROWPTR)[r]..opaque(&A_ROWPTR)[r + 1] {
            acc += a_d[r * NX + opaque(&A_COLS)[e]] * x0[opaque(&A_COLS)[e]];
        }
        e_rhs[r] = acc;
    }
    for k in 1..T {
        e_rhs[k * NX..(k + 1) * NX].copy_from_slice(w_d);
    }
}
"#;
