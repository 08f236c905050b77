//! Symbolic exports of one quantity of a model ([`What`]) in one format ([`Format`]).
//!
//! # Quantities
//!
//! | [`What`] | inputs | outputs |
//! |---|---|---|
//! | `Dynamics`, free-form | `x, u, p` | `xdot` = f(x, u, p) |
//! | `Dynamics`, mechanical | `x, u, p` | `M`, `b = τ − C q̇ − g − D q̇ − K q`, `rates` (actuator states) |
//! | `Mass` | `q, p` | `M` |
//! | `Coriolis` | `q, qd, p` | `C` (Christoffel form), `Cqd` = C(q, q̇) q̇ |
//! | `Gravity` | `q, p` | `g` |
//! | `Regressor` | `q, qd, qd_ref, qdd_ref, p` | `Y`, `f0` with M q̈_ref + C q̇_ref + g + D q̇ + K q = Y a + f0 |
//!
//! For mechanical dynamics q̈ = M⁻¹ b is *not* formed symbolically; the export says so. `Mass`,
//! `Coriolis` and `Gravity` need a mechanical model, `Regressor` one with `adaptive` parameters.
//!
//! # Formats
//!
//! * **SymPy** — a Python script (`from sympy import *`): one line `NAME = EXPR` per input symbol
//!   in the order of the inputs (`q_0 = Symbol('q_0')`; names are the model's names made plain
//!   identifiers, `q[0]` → `q_0`, with `_` appended where that would clash or is a SymPy
//!   name such as `gamma`), per common subexpression (`x12 = ...`, nodes of the expression DAG
//!   used more than once, printed once) and per output entry (`M_0_1 = ...`, row-major), then
//!   one `M = Matrix([[M_0_0, ...], ...])` line per output (and `stumpff = Function('stumpff')`
//!   first when Stumpff functions occur). Every `NAME = EXPR` line other than the `Matrix` and
//!   `Function` lines is read by [`ocp_cas::parse::parse_sympy`], with names of earlier lines
//!   standing for their values; comment lines start with `#`.
//! * **LaTeX** — an `aligned` block: the common subexpressions `\chi_{k} = ...`, then each output
//!   as a `bmatrix`.
//! * **JSON** — one object:
//!   `{"model", "what", "note"?, "columns"? (regressor), "inputs": [scalar names in tape input
//!   order], "input_groups": [{"name", "len"}], "parameters": [{"name", "default", "adaptive"}], "outputs": [{"name", "shape": [rows, cols],
//!   "offset"}], "tape": {...}}`. An output's entries are `tape.outputs[offset .. offset +
//!   rows·cols]`, row-major. The tape is `{"n_inputs", "constants": [...], "ops": [...],
//!   "outputs": [registers]}` with the register layout of [`ocp_cas::Tape`]: inputs `0..n_inputs`,
//!   then the constants, then op `i` writes register `n_inputs + len(constants) + i`. Each op is
//!   an array `[name, operands...]`: `["add"|"sub"|"mul"|"div"|"powf"|"atan2"|"min"|"max", a, b]`,
//!   `["neg"|"square"|"recip"|"sqrt"|"sin"|"cos"|"tan"|"exp"|"log"|"abs"|"sign", a]`,
//!   `["powi", a, n]` (integer exponent `n`), `["stumpff", n, a]` (order `n`),
//!   `["cmp", "<"|"<="|">"|">="|"=="|"!=", a, b]` (1 or 0), `["select", c, a, b]` (`a` where
//!   `c ≠ 0`). Non-finite constants are the strings `"inf"`, `"-inf"`, `"nan"`.
//! * **C** — [`crate::c`]'s header and source for the one kernel, as one translation unit.
//! * **Rust** — the items of [`crate::rust::emit_model`] for the one kernel (generic over
//!   `f64`/`f32`, calling `ocp_backends::runtime`).

use crate::c::{emit_c_with, COptions};
use ocp_cas::print::{identifier, latex_symbol, latex_with, sympy_with, Lang};
use ocp_cas::tape::Op;
use ocp_cas::{Context, ExprId, Node, SymId, Tape, TapeError};
use ocp_dsl::ir::{Dynamics, Model, Program};
use ocp_dsl::kernels::{model_info, Arg, Kernel, KernelKind, ModelInfo, ModelKernels};
use ocp_dsl::mechanics::continuum::DiscIntegration;
use ocp_dsl::mechanics::model_dynamics;
use ocp_dsl::mechanics::regressor::{regressor, RegressorError};
use ocp_dsl::mechanics::MechanicsError;
use serde_json::{json, Value};
use std::collections::{HashMap, HashSet};
use std::fmt::{self, Write as _};

/// The quantity to export.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum What {
    /// ẋ: the right-hand side (free-form) or M, b and the actuator rates (mechanical).
    Dynamics,
    /// The mass matrix M(q) (mechanical models).
    Mass,
    /// C(q, q̇) and C(q, q̇) q̇ (mechanical models).
    Coriolis,
    /// The gravity torque g(q) (mechanical models).
    Gravity,
    /// The regressor Y and f₀ (mechanical models with adaptive parameters).
    Regressor,
}

impl What {
    /// Every quantity.
    pub const ALL: [What; 5] = [What::Dynamics, What::Mass, What::Coriolis, What::Gravity, What::Regressor];

    /// Lower-case name (`dynamics`, `mass`, …), as the CLI spells it.
    pub fn name(self) -> &'static str {
        match self {
            What::Dynamics => "dynamics",
            What::Mass => "mass",
            What::Coriolis => "coriolis",
            What::Gravity => "gravity",
            What::Regressor => "regressor",
        }
    }

    /// The quantity named `s` ([`What::name`]).
    pub fn from_name(s: &str) -> Option<What> {
        What::ALL.into_iter().find(|w| w.name() == s)
    }
}

/// The output format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Format {
    /// Rust source (not yet available here).
    Rust,
    /// C99 header and source in one text.
    C,
    /// LaTeX math.
    Latex,
    /// A SymPy script.
    Sympy,
    /// JSON with the Tape.
    Json,
}

impl Format {
    /// Every format.
    pub const ALL: [Format; 5] = [Format::Rust, Format::C, Format::Latex, Format::Sympy, Format::Json];

    /// Lower-case name (`rust`, `c`, …), as the CLI spells it.
    pub fn name(self) -> &'static str {
        match self {
            Format::Rust => "rust",
            Format::C => "c",
            Format::Latex => "latex",
            Format::Sympy => "sympy",
            Format::Json => "json",
        }
    }

    /// The format named `s` ([`Format::name`]).
    pub fn from_name(s: &str) -> Option<Format> {
        Format::ALL.into_iter().find(|f| f.name() == s)
    }
}

/// Why an export failed.
#[derive(Clone, Debug)]
pub enum ExportError {
    /// The quantity needs a mechanical model.
    NotMechanical {
        /// The model.
        model: String,
        /// The quantity asked for.
        what: What,
    },
    /// The regressor needs adaptive parameters.
    NoAdaptiveParameters {
        /// The model.
        model: String,
    },
    /// The equations of motion could not be built.
    Mechanics {
        /// The model.
        model: String,
        /// Why.
        source: MechanicsError,
    },
    /// The regressor could not be built.
    Regressor {
        /// The model.
        model: String,
        /// Why.
        source: RegressorError,
    },
    /// A mechanical model with fewer states than 2 × its joints.
    TooFewStates {
        /// The model.
        model: String,
        /// Its joint coordinates.
        dof: usize,
    },
    /// The quantity depends on a symbol that is not a state, input or parameter.
    FreeSymbol {
        /// The quantity.
        what: &'static str,
        /// The model.
        model: String,
        /// The symbol.
        symbol: String,
    },
    /// The expressions could not be compiled to a Tape.
    Tape(TapeError),
    /// The format is not available (yet) for this export.
    Unsupported(String),
}

impl fmt::Display for ExportError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ExportError::NotMechanical { model, what } => write!(
                f,
                "model `{model}` is free-form (ẋ = f(x, u, p)); `{}` exists only for mechanical models (a chain or \
                 continuum joints); export `dynamics` instead",
                what.name()
            ),
            ExportError::NoAdaptiveParameters { model } => write!(
                f,
                "model `{model}` has no adaptive parameters, so it has no regressor; mark parameters `adaptive` \
                 (e.g. `param m = 1 kg adaptive`)"
            ),
            ExportError::Mechanics { model, source } => {
                write!(f, "cannot build the equations of motion of `{model}`: {source}")
            }
            ExportError::Regressor { model, source } => write!(f, "cannot build the regressor of `{model}`: {source}"),
            ExportError::TooFewStates { model, dof } => {
                write!(f, "model `{model}` has fewer states than 2 × {dof} joints")
            }
            ExportError::FreeSymbol { what, model, symbol } => write!(
                f,
                "cannot compile the expressions: {what} of `{model}` depends on `{symbol}`, which is not a state, \
                 input or parameter"
            ),
            ExportError::Tape(e) => write!(f, "cannot compile the expressions: {e}"),
            ExportError::Unsupported(s) => write!(f, "{s}"),
        }
    }
}

impl std::error::Error for ExportError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ExportError::Mechanics { source, .. } => Some(source),
            ExportError::Regressor { source, .. } => Some(source),
            ExportError::Tape(e) => Some(e),
            _ => None,
        }
    }
}

/// Options of [`export_with`].
#[derive(Clone, Debug)]
pub struct ExportOptions {
    /// Name of the source file, quoted in comments (the model name when `None`).
    pub source_name: Option<String>,
    /// How continuum-joint disc integrals are formed.
    pub disc: DiscIntegration,
    /// C: split kernels above this many instructions ([`COptions::chunk_ops`]).
    pub chunk_ops: usize,
}

impl Default for ExportOptions {
    fn default() -> Self {
        ExportOptions { source_name: None, disc: DiscIntegration::default(), chunk_ops: COptions::default().chunk_ops }
    }
}

/// Exports `what` of `model` (a model of `program`) as `format`, with default options.
pub fn export(program: &mut Program, model: &Model, what: What, format: Format) -> Result<String, ExportError> {
    export_with(program, model, what, format, &ExportOptions::default())
}

/// Exports `what` of `model` as `format` with `options`. New expressions are added to
/// `program.ctx`.
pub fn export_with(
    program: &mut Program,
    model: &Model,
    what: What,
    format: Format,
    options: &ExportOptions,
) -> Result<String, ExportError> {
    let ctx = &mut program.ctx;
    let q = quantity(ctx, model, what, options.disc)?;
    let inputs: HashSet<SymId> = q.input_syms().into_iter().collect();
    if let Some(&s) = ctx.free_symbols(&q.output_exprs()).iter().find(|s| !inputs.contains(s)) {
        return Err(ExportError::FreeSymbol {
            what: what.name(),
            model: model.name.clone(),
            symbol: plain_name(ctx.symbol_name(s)).to_string(),
        });
    }
    let source_name = options.source_name.clone().unwrap_or_else(|| model.name.clone());
    match format {
        Format::Rust | Format::C => {
            let kernel = q.kernel(ctx)?;
            let mut mk = ModelKernels {
                info: ModelInfo { dof: q.dof, regressor_columns: q.columns.clone(), ..model_info(model) },
                kernels: vec![kernel],
                omitted: Vec::new(),
            };
            mk.sync_kinds();
            let mut out = String::new();
            if format == Format::Rust {
                if let Some(note) = &q.note {
                    let _ = writeln!(out, "// {note}");
                }
                let rust = crate::rust::RustOptions {
                    chunk_ops: options.chunk_ops,
                    origin: format!("`{source_name}` by `ocp export`"),
                    ..Default::default()
                };
                out.push_str(&crate::rust::emit_model(&mk, &rust));
                return Ok(out);
            }
            let src = emit_c_with(&mk, &source_name, &COptions { chunk_ops: options.chunk_ops });
            if let Some(note) = &q.note {
                let _ = writeln!(out, "/* {} */", note.replace("*/", "* /"));
            }
            out.push_str(&src.single_file());
            Ok(out)
        }
        Format::Json => json_export(ctx, model, what, &q),
        Format::Sympy => Ok(sympy_export(ctx, model, what, &q, &source_name)),
        Format::Latex => Ok(latex_export(ctx, model, what, &q, &source_name)),
    }
}

/// One exported output: a `rows × cols` matrix (a column vector when `cols == 1`), row-major.
struct Output {
    name: &'static str,
    rows: usize,
    cols: usize,
    exprs: Vec<ExprId>,
}

/// The expressions of one [`What`] with their inputs.
struct Quantity {
    kind: KernelKind,
    inputs: Vec<(&'static str, Vec<SymId>)>,
    outputs: Vec<Output>,
    note: Option<String>,
    columns: Vec<String>,
    dof: Option<usize>,
}

impl Quantity {
    fn input_syms(&self) -> Vec<SymId> {
        self.inputs.iter().flat_map(|(_, s)| s.iter().copied()).collect()
    }

    fn output_exprs(&self) -> Vec<ExprId> {
        self.outputs.iter().flat_map(|o| o.exprs.iter().copied()).collect()
    }

    fn tape(&self, ctx: &Context) -> Result<Tape, ExportError> {
        Tape::compile(ctx, &self.output_exprs(), &self.input_syms()).map_err(ExportError::Tape)
    }

    fn kernel(&self, ctx: &Context) -> Result<Kernel, ExportError> {
        Ok(Kernel {
            kind: self.kind,
            inputs: self.inputs.iter().map(|(n, s)| Arg { name: n, len: s.len() }).collect(),
            outputs: self.outputs.iter().map(|o| Arg { name: o.name, len: o.exprs.len() }).collect(),
            tape: self.tape(ctx)?,
        })
    }
}

fn quantity(ctx: &mut Context, model: &Model, what: What, disc: DiscIntegration) -> Result<Quantity, ExportError> {
    let xs = model.states.syms();
    let us = model.inputs.syms();
    let ps = model.param_syms();
    let vector = |name: &'static str, exprs: Vec<ExprId>| Output { name, rows: exprs.len(), cols: 1, exprs };
    let matrix = |name: &'static str, m: &[Vec<ExprId>]| Output {
        name,
        rows: m.len(),
        cols: m.first().map_or(0, |r| r.len()),
        exprs: m.iter().flatten().copied().collect(),
    };
    if let Dynamics::FreeForm { rhs } = &model.dynamics {
        if what != What::Dynamics {
            return Err(ExportError::NotMechanical { model: model.name.clone(), what });
        }
        return Ok(Quantity {
            kind: KernelKind::Xdot,
            inputs: vec![("x", xs), ("u", us), ("p", ps)],
            outputs: vec![vector("xdot", rhs.clone())],
            note: None,
            columns: Vec::new(),
            dof: None,
        });
    }
    if what == What::Regressor && !model.params.iter().any(|p| p.adaptive) {
        return Err(ExportError::NoAdaptiveParameters { model: model.name.clone() });
    }
    let d = model_dynamics(ctx, model, disc)
        .map_err(|e| ExportError::Mechanics { model: model.name.clone(), source: e })?;
    let n = d.dof;
    if xs.len() < 2 * n {
        return Err(ExportError::TooFewStates { model: model.name.clone(), dof: n });
    }
    let (q, qd) = (xs[..n].to_vec(), xs[n..2 * n].to_vec());
    let mut out = Quantity {
        kind: KernelKind::DynamicsTerms,
        inputs: Vec::new(),
        outputs: Vec::new(),
        note: None,
        columns: Vec::new(),
        dof: Some(n),
    };
    match what {
        What::Dynamics => {
            let b: Vec<ExprId> = (0..n)
                .map(|i| {
                    let loss = ctx.add(&[d.bias[i], d.damping[i], d.spring[i]]);
                    ctx.sub(d.actuation[i], loss)
                })
                .collect();
            out.inputs = vec![("x", xs.clone()), ("u", us), ("p", ps)];
            out.outputs = vec![matrix("M", &d.mass_matrix), vector("b", b), vector("rates", d.actuator_rates.clone())];
            out.note = Some(format!(
                "xdot = [qd, qdd, rates] with M(q) qdd = b, b = tau - C(q, qd) qd - g(q) - D qd - K q; qdd = M^-1 b is \
                 not formed symbolically (solve M qdd = b numerically); rates are the {} actuator-state derivatives",
                d.actuator_rates.len()
            ));
        }
        What::Mass => {
            out.kind = KernelKind::MassMatrix;
            out.inputs = vec![("q", q), ("p", ps)];
            out.outputs = vec![matrix("M", &d.mass_matrix)];
        }
        What::Coriolis => {
            out.kind = KernelKind::Coriolis;
            out.inputs = vec![("q", q), ("qd", qd), ("p", ps)];
            if d.coriolis_matrix.len() == n {
                out.outputs.push(matrix("C", &d.coriolis_matrix));
            }
            out.outputs.push(vector("Cqd", d.coriolis.clone()));
            out.note = Some(if out.outputs.len() == 2 {
                "C(q, qd) in Christoffel form and the vector C(q, qd) qd".into()
            } else {
                "the vector C(q, qd) qd".into()
            });
        }
        What::Gravity => {
            out.kind = KernelKind::Gravity;
            out.inputs = vec![("q", q), ("p", ps)];
            out.outputs = vec![vector("g", d.gravity.clone())];
        }
        What::Regressor => {
            let qd_ref = ctx.fresh_symbols("qd_ref", n);
            let qdd_ref = ctx.fresh_symbols("qdd_ref", n);
            let qd_e: Vec<ExprId> = qd_ref.iter().map(|&s| ctx.sym(s)).collect();
            let qdd_e: Vec<ExprId> = qdd_ref.iter().map(|&s| ctx.sym(s)).collect();
            let reg = regressor(ctx, model, &d, &qd_e, &qdd_e)
                .map_err(|e| ExportError::Regressor { model: model.name.clone(), source: e })?;
            out.kind = KernelKind::Regressor;
            out.inputs = vec![("q", q), ("qd", qd), ("qd_ref", qd_ref), ("qdd_ref", qdd_ref), ("p", ps)];
            out.outputs = vec![matrix("Y", &reg.y), vector("f0", reg.known.clone())];
            if out.outputs[0].cols != reg.columns.len() {
                out.outputs[0].cols = reg.columns.len();
            }
            out.note = Some(format!(
                "M(q) qdd_ref + C(q, qd) qd_ref + g(q) + D qd + K q = Y a + f0, a = [{}]",
                reg.columns.join(", ")
            ));
            out.columns = reg.columns;
        }
    }
    Ok(out)
}

/// Display name of a symbol: its name without the `#` prefix of generated symbols.
fn plain_name(name: &str) -> &str {
    name.trim_start_matches('#')
}

/// `name` as an ASCII identifier: other characters become `_`, trailing `_` dropped.
fn sanitize(name: &str) -> String {
    let s: String = plain_name(name).chars().map(|c| if c.is_ascii_alphanumeric() { c } else { '_' }).collect();
    let s = s.trim_end_matches('_').trim_start_matches('_').to_string();
    if s.is_empty() || s.as_bytes()[0].is_ascii_digit() {
        format!("s_{s}")
    } else {
        s
    }
}

/// The common-subexpression form of the outputs: named intermediates in dependency order, and
/// the output entries over them.
struct Cse {
    /// (symbol, expression over inputs and earlier intermediates).
    lines: Vec<(SymId, ExprId)>,
    /// Output entries over inputs and intermediates.
    outputs: Vec<ExprId>,
}

/// Names every non-leaf DAG node used more than once (by parents or as an output) and rebuilds
/// each named node and each output over the symbols of the named nodes below it.
fn cse(ctx: &mut Context, roots: &[ExprId]) -> Cse {
    let order = ctx.reachable(roots);
    let mut uses: HashMap<ExprId, u32> = HashMap::new();
    for &id in &order {
        ctx.node(id).for_each_child(|c| *uses.entry(c).or_insert(0) += 1);
    }
    for &r in roots {
        *uses.entry(r).or_insert(0) += 1;
    }
    let is_leaf = |ctx: &Context, id: ExprId| matches!(ctx.node(id), Node::Num(_) | Node::Sym(_));
    let named: Vec<ExprId> =
        order.iter().copied().filter(|&id| !is_leaf(ctx, id) && uses.get(&id).copied().unwrap_or(0) >= 2).collect();
    let syms = ctx.fresh_symbols("cse", named.len());
    let sym_of: HashMap<ExprId, SymId> = named.iter().copied().zip(syms.iter().copied()).collect();
    let mut mapped: HashMap<ExprId, ExprId> = HashMap::new();
    let mut lines = Vec::with_capacity(named.len());
    let mut kids = Vec::new();
    for &id in &order {
        kids.clear();
        let mut changed = false;
        ctx.node(id).for_each_child(|c| {
            let m = mapped[&c];
            changed |= m != c;
            kids.push(m);
        });
        let local = if changed { ctx.rebuild(id, &kids) } else { id };
        match sym_of.get(&id) {
            Some(&s) => {
                lines.push((s, local));
                let e = ctx.sym(s);
                mapped.insert(id, e);
            }
            None => {
                mapped.insert(id, local);
            }
        }
    }
    // An output that is itself named prints as its symbol.
    let outputs = roots.iter().map(|r| mapped[r]).collect();
    Cse { lines, outputs }
}

/// Unique display names: inputs (sanitized), intermediates `<prefix><k>`, output entries.
struct Naming {
    names: HashMap<SymId, String>,
    intermediates: Vec<String>,
    taken: HashSet<String>,
}

impl Naming {
    fn new(ctx: &Context, inputs: &[SymId], cse: &Cse, output_names: &[&str], prefix: &str) -> Naming {
        let mut naming = Naming { names: HashMap::new(), intermediates: Vec::new(), taken: HashSet::new() };
        for o in output_names {
            naming.taken.insert((*o).to_string());
        }
        for &s in inputs {
            let n = naming.unique(sanitize(ctx.symbol_name(s)));
            naming.names.insert(s, n);
        }
        // Intermediates: a prefix whose `<prefix><digits>` names clash with nothing taken.
        let mut prefix = prefix.to_string();
        let clashes = |p: &str, taken: &HashSet<String>| {
            taken.iter().any(|t| t.strip_prefix(p).is_some_and(|rest| rest.chars().all(|c| c.is_ascii_digit())))
        };
        while clashes(&prefix, &naming.taken) {
            prefix.push('_');
        }
        for (k, (s, _)) in cse.lines.iter().enumerate() {
            let n = format!("{prefix}{k}");
            naming.taken.insert(n.clone());
            naming.names.insert(*s, n.clone());
            naming.intermediates.push(n);
        }
        naming
    }

    /// `s`, with `_` appended until it is unused and SymPy reads it as a plain symbol.
    fn unique(&mut self, mut s: String) -> String {
        while self.taken.contains(&s) || identifier(&s, Lang::Sympy) != s {
            s.push('_');
        }
        self.taken.insert(s.clone());
        s
    }
}

fn sympy_export(ctx: &mut Context, model: &Model, what: What, q: &Quantity, source: &str) -> String {
    let roots = q.output_exprs();
    let cse = cse(ctx, &roots);
    let inputs = q.input_syms();
    let out_names: Vec<&str> = q.outputs.iter().map(|o| o.name).collect();
    let mut naming = Naming::new(ctx, &inputs, &cse, &out_names, "x");
    // Output entry names.
    let mut entry_names: Vec<String> = Vec::new();
    for o in &q.outputs {
        for i in 0..o.exprs.len() {
            let n = if o.cols == 1 {
                format!("{}_{i}", o.name)
            } else {
                format!("{}_{}_{}", o.name, i / o.cols, i % o.cols)
            };
            entry_names.push(naming.unique(n));
        }
    }
    let text_of = |s: SymId| -> String {
        let fallback = sanitize(ctx.symbol_name(s));
        identifier(naming.names.get(&s).map_or(fallback.as_str(), |n| n.as_str()), Lang::Sympy)
    };
    let mut out = String::new();
    let _ = writeln!(out, "# {} of model `{}` (from {source}), generated by ocp-codegen.", what.name(), model.name);
    if let Some(note) = &q.note {
        let _ = writeln!(out, "# {note}");
    }
    out.push_str(
        "# Each `NAME = EXPR` line except the Matrix and Function lines is one expression; names of earlier\n",
    );
    out.push_str("# lines stand for their values. Matrices are row-major; vectors are column matrices.\n");
    out.push_str("from sympy import *\n\n");
    if ctx.reachable(&roots).iter().any(|&e| matches!(ctx.node(e), Node::Stumpff(..))) {
        out.push_str("# stumpff(n, s) is the Stumpff function c_n(s) = Sum((-s)**k/factorial(2*k + n), (k, 0, oo)).\n");
        out.push_str("stumpff = Function('stumpff')\n\n");
    }
    for &s in &inputs {
        let _ = writeln!(out, "{} = Symbol('{}')", text_of(s), sanitize(ctx.symbol_name(s)));
    }
    out.push('\n');
    for &(s, e) in &cse.lines {
        let _ = writeln!(out, "{} = {}", text_of(s), sympy_with(ctx, e, &text_of));
    }
    if !cse.lines.is_empty() {
        out.push('\n');
    }
    let mut k = 0;
    for o in &q.outputs {
        let first = k;
        for &e in &cse.outputs[k..k + o.exprs.len()] {
            let _ = writeln!(out, "{} = {}", entry_names[k], sympy_with(ctx, e, &text_of));
            k += 1;
        }
        let names = &entry_names[first..k];
        let body = if o.cols == 1 {
            names.join(", ")
        } else {
            let rows: Vec<String> = names.chunks(o.cols.max(1)).map(|r| format!("[{}]", r.join(", "))).collect();
            rows.join(", ")
        };
        if o.exprs.is_empty() {
            let _ = writeln!(out, "{} = zeros({}, {})", o.name, o.rows, o.cols);
        } else {
            let _ = writeln!(out, "{} = Matrix([{body}])", o.name);
        }
    }
    out
}

fn latex_export(ctx: &mut Context, model: &Model, what: What, q: &Quantity, source: &str) -> String {
    let roots = q.output_exprs();
    let cse = cse(ctx, &roots);
    let inputs = q.input_syms();
    let mut names: HashMap<SymId, String> = HashMap::new();
    for &s in &inputs {
        names.insert(s, latex_symbol(&sanitize(ctx.symbol_name(s))));
    }
    for (k, (s, _)) in cse.lines.iter().enumerate() {
        names.insert(*s, format!("\\chi_{{{k}}}"));
    }
    let text_of =
        |s: SymId| -> String { names.get(&s).cloned().unwrap_or_else(|| latex_symbol(&sanitize(ctx.symbol_name(s)))) };
    let mut out = String::new();
    let _ = writeln!(out, "% {} of model `{}` (from {source}), generated by ocp-codegen.", what.name(), model.name);
    if let Some(note) = &q.note {
        let _ = writeln!(out, "% {note}");
    }
    out.push_str("\\begin{aligned}\n");
    for &(s, e) in &cse.lines {
        let _ = writeln!(out, "{} &= {} \\\\", text_of(s), latex_with(ctx, e, &text_of));
    }
    let mut k = 0;
    for (j, o) in q.outputs.iter().enumerate() {
        let entries: Vec<String> =
            cse.outputs[k..k + o.exprs.len()].iter().map(|&e| latex_with(ctx, e, &text_of)).collect();
        k += o.exprs.len();
        let rows: Vec<String> = entries.chunks(o.cols.max(1)).map(|r| r.join(" & ")).collect();
        let end = if j + 1 < q.outputs.len() { " \\\\" } else { "" };
        let _ = writeln!(
            out,
            "{} &= \\begin{{bmatrix}} {} \\end{{bmatrix}}{end}",
            latex_symbol(o.name),
            rows.join(" \\\\ ")
        );
    }
    out.push_str("\\end{aligned}\n");
    out
}

fn number(v: f64) -> Value {
    if v.is_nan() {
        json!("nan")
    } else if v.is_infinite() {
        json!(if v > 0.0 { "inf" } else { "-inf" })
    } else {
        json!(v)
    }
}

fn op_json(op: &Op) -> Value {
    match *op {
        Op::Add(a, b) => json!(["add", a, b]),
        Op::Sub(a, b) => json!(["sub", a, b]),
        Op::Mul(a, b) => json!(["mul", a, b]),
        Op::Div(a, b) => json!(["div", a, b]),
        Op::Neg(a) => json!(["neg", a]),
        Op::Square(a) => json!(["square", a]),
        Op::Recip(a) => json!(["recip", a]),
        Op::Sqrt(a) => json!(["sqrt", a]),
        Op::PowI(a, n) => json!(["powi", a, n]),
        Op::PowF(a, b) => json!(["powf", a, b]),
        Op::Fn1(f, a) => json!([f.name(), a]),
        Op::Fn2(f, a, b) => json!([f.name(), a, b]),
        Op::Stumpff(n, a) => json!(["stumpff", n, a]),
        Op::Cmp(c, a, b) => {
            let s = c.symbol();
            json!(["cmp", s, a, b])
        }
        Op::Select(c, a, b) => json!(["select", c, a, b]),
    }
}

fn json_export(ctx: &Context, model: &Model, what: What, q: &Quantity) -> Result<String, ExportError> {
    let tape = q.tape(ctx)?;
    let inputs: Vec<&str> = q.input_syms().iter().map(|&s| plain_name(ctx.symbol_name(s))).collect();
    let groups: Vec<Value> = q.inputs.iter().map(|(n, s)| json!({"name": n, "len": s.len()})).collect();
    let mut offset = 0;
    let outputs: Vec<Value> = q
        .outputs
        .iter()
        .map(|o| {
            let v = json!({"name": o.name, "shape": [o.rows, o.cols], "offset": offset});
            offset += o.exprs.len();
            v
        })
        .collect();
    let mut obj = json!({
        "model": model.name,
        "what": what.name(),
        "inputs": inputs,
        "input_groups": groups,
        "parameters": model.params.iter().map(|p| json!({"name": p.var.name, "default": number(p.default), "adaptive": p.adaptive})).collect::<Vec<_>>(),
        "outputs": outputs,
        "tape": {
            "n_inputs": tape.n_inputs(),
            "constants": tape.constants().iter().map(|&c| number(c)).collect::<Vec<_>>(),
            "ops": tape.ops().iter().map(op_json).collect::<Vec<_>>(),
            "outputs": tape.outputs(),
        },
    });
    if let Some(note) = &q.note {
        obj["note"] = json!(note);
    }
    if !q.columns.is_empty() {
        obj["columns"] = json!(q.columns);
    }
    Ok(obj.to_string() + "\n")
}
