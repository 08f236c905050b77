//! Elaboration: name resolution, shape checking and semantic checks, from [`ast::File`] to
//! [`ir::Program`].
//!
//! Names live in nested scopes (file constants, then a model, then a problem or scenario, then a
//! loop iteration). Definitions are resolved lazily, so `const`, `param` and `let` may be used
//! before they are written; a definition that needs itself is reported as a cycle with its chain.
//! Every error is collected: elaboration goes on after an error with a poisoned value, so one run
//! reports every independent problem of a file.
//!
//! Rules enforced here are listed in `dsl/LANGUAGE.md`; the main ones: declared and unique names,
//! shapes of every operation, constant indices in range, one `der` per state element of a
//! free-form model, positive physical sizes, bounds with lo ≤ hi, horizon/knot combinations that
//! can work, known property keys and solver settings.

mod builtins;
mod expr;
mod model;
mod problem;
mod scenario;
pub(crate) mod value;

use crate::ast::{self, Span};
use crate::diag::Diagnostic;
use crate::ir;
use ocp_cas::{Context, ExprId, SymId};
use rustc_hash::FxHashMap;
use value::{Shape, Value};

/// Elaborates a parsed file into a program and its diagnostics. The program is complete only when
/// no diagnostic is an error.
pub fn elaborate(file: &ast::File) -> (ir::Program, Vec<Diagnostic>) {
    elaborate_with(file, &[])
}

/// Like [`elaborate`], with some `const`s given new values (structural parameters such as the
/// number of links `n`, set from the command line). Every override must name a constant of the
/// file; an unused one is reported.
pub fn elaborate_with(file: &ast::File, const_overrides: &[(String, f64)]) -> (ir::Program, Vec<Diagnostic>) {
    let mut el = Elab::new();
    el.const_overrides = const_overrides.iter().map(|(k, v)| (k.clone(), (*v, false))).collect();
    el.push_scope();
    // File-level constants first: every later scope sees them.
    for item in &file.items {
        if let ast::Item::Const(bs) = item {
            for b in bs {
                el.define(&b.name, DefKind::Const, DefState::Pending(&b.value));
            }
        }
    }
    let mut models: Vec<(String, Span, ModelScope)> = Vec::new();
    let mut out_models = Vec::new();
    for item in &file.items {
        if let ast::Item::Model(m) = item {
            if let Some(d) = duplicate_item("model", &m.name, models.iter().map(|(n, s, _)| (n.as_str(), *s))) {
                el.error(d);
                continue;
            }
            let (model, scope) = el.model(m);
            models.push((m.name.name.clone(), m.name.span, scope));
            out_models.push(model);
        }
    }
    let mut problems: Vec<(String, Span, ProblemScope)> = Vec::new();
    let mut out_problems = Vec::new();
    for item in &file.items {
        if let ast::Item::Problem(p) = item {
            if let Some(d) = duplicate_item("problem", &p.name, problems.iter().map(|(n, s, _)| (n.as_str(), *s))) {
                el.error(d);
                continue;
            }
            let Some(mi) = models.iter().position(|(n, _, _)| *n == p.model.name) else {
                let names: Vec<&str> = models.iter().map(|(n, _, _)| n.as_str()).collect();
                el.error(unknown("model", &p.model, &names));
                continue;
            };
            if let Some((problem, scope)) = el.problem(p, mi, &out_models[mi], &models[mi].2) {
                problems.push((p.name.name.clone(), p.name.span, scope));
                out_problems.push(problem);
            }
        }
    }
    let mut out_scenarios = Vec::new();
    let mut scenario_names: Vec<(String, Span)> = Vec::new();
    for item in &file.items {
        if let ast::Item::Scenario(s) = item {
            if let Some(d) = duplicate_item("scenario", &s.name, scenario_names.iter().map(|(n, sp)| (n.as_str(), *sp)))
            {
                el.error(d);
                continue;
            }
            scenario_names.push((s.name.name.clone(), s.name.span));
            let Some(pi) = problems.iter().position(|(n, _, _)| *n == s.problem.name) else {
                let names: Vec<&str> = problems.iter().map(|(n, _, _)| n.as_str()).collect();
                el.error(unknown("problem", &s.problem, &names));
                continue;
            };
            let prob = &out_problems[pi];
            let model = &out_models[prob.model];
            let mscope = &models[prob.model].2;
            if let Some(sc) = el.scenario(s, pi, prob, model, &problems[pi].2, mscope) {
                out_scenarios.push(sc);
            }
        }
    }
    // Constants that nothing used are still checked.
    el.resolve_all_in_top_scope();
    let program = ir::Program { ctx: el.ctx, models: out_models, problems: out_problems, scenarios: out_scenarios };
    let mut unused: Vec<&String> = el.const_overrides.iter().filter(|(_, (_, used))| !used).map(|(k, _)| k).collect();
    unused.sort();
    for name in unused {
        el.diags.push(
            Diagnostic::error(
                format!("no constant `{name}` to override"),
                Span::default(),
                "override given for an unknown constant",
            )
            .with_help("overrides set `const` values of the file; parameters are set at run time instead"),
        );
    }
    // An error in a loop body is reported once, not once per iteration.
    let mut diags: Vec<Diagnostic> = Vec::with_capacity(el.diags.len());
    for d in el.diags {
        if !diags.contains(&d) {
            diags.push(d);
        }
    }
    (program, diags)
}

/// "`kind` `name` is defined twice" when `name` is among the earlier items.
fn duplicate_item<'n>(
    kind: &str,
    name: &ast::Ident,
    earlier: impl Iterator<Item = (&'n str, Span)>,
) -> Option<Diagnostic> {
    let first = earlier.filter(|(n, _)| *n == name.name).map(|(_, s)| s).next()?;
    Some(
        Diagnostic::error(format!("{kind} `{}` is defined twice", name.name), name.span, "second definition")
            .with_note(first, "first defined here"),
    )
}

/// What kind of thing a name is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum DefKind {
    Const,
    Param,
    State,
    Input,
    Let,
    Reference,
    LoopVar,
    Time,
}

impl DefKind {
    fn with_article(self) -> String {
        let d = self.describe();
        if d.starts_with(['a', 'e', 'i', 'o', 'u']) {
            format!("an {d}")
        } else {
            format!("a {d}")
        }
    }

    fn describe(self) -> &'static str {
        match self {
            DefKind::Const => "constant",
            DefKind::Param => "parameter",
            DefKind::State => "state",
            DefKind::Input => "input",
            DefKind::Let => "definition",
            DefKind::Reference => "reference",
            DefKind::LoopVar => "loop variable",
            DefKind::Time => "time",
        }
    }
}

/// Resolution state of a definition.
#[derive(Clone, Debug)]
pub(crate) enum DefState<'a> {
    /// Not evaluated yet.
    Pending(&'a ast::Expr),
    /// Being evaluated (seeing this again is a cycle).
    Busy,
    /// Evaluated.
    Ready(Value),
    /// Evaluation failed (already reported).
    Failed,
}

#[derive(Clone, Debug)]
pub(crate) struct Def<'a> {
    kind: DefKind,
    span: Span,
    state: DefState<'a>,
    /// For parameters and references: the default value (constant), resolved lazily.
    default: Option<DefState<'a>>,
}

/// The names a model defines, kept for its problems and scenarios.
#[derive(Clone, Debug, Default)]
pub(crate) struct ModelScope {
    names: Vec<(String, DefKind, Span, Value)>,
    param_values: FxHashMap<SymId, f64>,
    unit_scales: FxHashMap<String, f64>,
}

/// The names a problem adds (references), kept for its scenarios.
#[derive(Clone, Debug, Default)]
pub(crate) struct ProblemScope {
    names: Vec<(String, DefKind, Span, Value)>,
}

/// Where an expression is evaluated, which decides what it may refer to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Mode {
    /// Numbers only: constants, parameter defaults, loop variables.
    Const,
    /// Parameter-dependent expressions (chain properties, gains).
    Params,
    /// Model equations: states, inputs, parameters, lets.
    Dynamics,
    /// Stage cost and constraints: also references and `prev(u)`.
    Stage,
    /// Terminal cost: like `Stage` without inputs.
    Terminal,
    /// Scenario signals: constants and the time `t`.
    Time,
}

pub(crate) struct Elab<'a> {
    pub(crate) ctx: Context,
    pub(crate) diags: Vec<Diagnostic>,
    scopes: Vec<FxHashMap<String, Def<'a>>>,
    /// Names being resolved, for cycle messages.
    resolving: Vec<(String, Span)>,
    /// Symbols of `prev(u_i)` for the problem being elaborated, by input symbol.
    prev: FxHashMap<SymId, ExprId>,
    /// Default values of parameter symbols of the current model (for numeric checks).
    param_values: FxHashMap<SymId, f64>,
    /// Unit scale factors of the current model's parameters, by name.
    pub(crate) unit_scales: FxHashMap<String, f64>,
    /// Input symbols (and their `prev`) of the current problem's model.
    pub(crate) input_syms: rustc_hash::FxHashSet<SymId>,
    /// Values that replace `const` definitions, and whether each was used.
    const_overrides: FxHashMap<String, (f64, bool)>,
}

impl<'a> Elab<'a> {
    fn new() -> Elab<'a> {
        Elab {
            ctx: Context::new(),
            diags: Vec::new(),
            scopes: Vec::new(),
            resolving: Vec::new(),
            prev: FxHashMap::default(),
            param_values: FxHashMap::default(),
            unit_scales: FxHashMap::default(),
            input_syms: rustc_hash::FxHashSet::default(),
            const_overrides: FxHashMap::default(),
        }
    }

    pub(crate) fn error(&mut self, d: Diagnostic) {
        self.diags.push(d);
    }

    pub(crate) fn push_scope(&mut self) {
        self.scopes.push(FxHashMap::default());
    }

    pub(crate) fn pop_scope(&mut self) {
        self.scopes.pop();
    }

    /// Defines `name` in the innermost scope; a name already defined in any enclosing scope
    /// (other than file constants, which models may not shadow either) is an error.
    pub(crate) fn define(&mut self, name: &ast::Ident, kind: DefKind, state: DefState<'a>) -> bool {
        self.define_full(name, kind, state, None)
    }

    pub(crate) fn define_full(
        &mut self,
        name: &ast::Ident,
        kind: DefKind,
        state: DefState<'a>,
        default: Option<DefState<'a>>,
    ) -> bool {
        if builtins::is_builtin_name(&name.name) {
            self.error(
                Diagnostic::error(
                    format!("`{}` is a built-in name and cannot be redefined", name.name),
                    name.span,
                    "redefined here",
                )
                .with_help("choose another name"),
            );
            return false;
        }
        if let Some(prev) = self.lookup_def(&name.name) {
            let (pk, ps) = (prev.kind, prev.span);
            self.error(
                Diagnostic::error(format!("`{}` is defined twice", name.name), name.span, "second definition")
                    .with_note(ps, format!("first defined here as {}", pk.with_article())),
            );
            return false;
        }
        let state = match (kind, self.const_overrides.get_mut(&name.name)) {
            (DefKind::Const, Some((value, used))) => {
                *used = true;
                let v = *value;
                DefState::Ready(Value::Scalar(self.number(v)))
            }
            _ => state,
        };
        let scope = self.scopes.last_mut().expect("a scope");
        scope.insert(name.name.clone(), Def { kind, span: name.span, state, default });
        true
    }

    fn lookup_def(&self, name: &str) -> Option<&Def<'a>> {
        self.scopes.iter().rev().find_map(|s| s.get(name))
    }

    fn lookup_def_mut(&mut self, name: &str) -> Option<&mut Def<'a>> {
        self.scopes.iter_mut().rev().find_map(|s| s.get_mut(name))
    }

    /// All names visible now (for suggestions).
    fn visible_names(&self) -> Vec<String> {
        let mut v: Vec<String> = self.scopes.iter().flat_map(|s| s.keys().cloned()).collect();
        v.extend(builtins::builtin_names().map(str::to_string));
        v.sort();
        v.dedup();
        v
    }

    /// Resolves every pending definition of the file scope (unused constants are still checked).
    fn resolve_all_in_top_scope(&mut self) {
        let names: Vec<String> = self.scopes.first().map(|s| s.keys().cloned().collect()).unwrap_or_default();
        let mut names = names;
        names.sort();
        for n in names {
            let span = self.scopes[0][&n].span;
            let id = ast::Ident { name: n, span };
            let _ = self.resolve_name(&id, Mode::Const, id.span);
        }
    }

    /// Resolves every pending definition of the innermost scope in source order.
    pub(crate) fn resolve_all_in_scope(&mut self, mode: Mode) {
        let mut names: Vec<(Span, String)> =
            self.scopes.last().map(|s| s.iter().map(|(k, d)| (d.span, k.clone())).collect()).unwrap_or_default();
        names.sort_by_key(|(s, _)| s.start);
        for (span, n) in names {
            let id = ast::Ident { name: n, span };
            let _ = self.resolve_name(&id, mode, span);
        }
    }

    /// The value of a name used at `use_span` in `mode`, resolving lazily.
    pub(crate) fn resolve_name(&mut self, id: &ast::Ident, mode: Mode, use_span: Span) -> Option<Value> {
        let Some(def) = self.lookup_def(&id.name) else {
            if let Some(x) = builtins::builtin_constant(&id.name) {
                return Some(Value::Scalar(self.ctx.float(x)));
            }
            let names = self.visible_names();
            let refs: Vec<&str> = names.iter().map(|s| s.as_str()).collect();
            self.error(unknown("name", id, &refs));
            return None;
        };
        let kind = def.kind;
        // What each mode may see.
        let allowed = match mode {
            Mode::Const => matches!(kind, DefKind::Const | DefKind::LoopVar | DefKind::Param | DefKind::Reference),
            Mode::Params => matches!(kind, DefKind::Const | DefKind::LoopVar | DefKind::Param),
            Mode::Dynamics => !matches!(kind, DefKind::Reference | DefKind::Time),
            Mode::Stage => kind != DefKind::Time,
            Mode::Terminal => !matches!(kind, DefKind::Input | DefKind::Time),
            Mode::Time => matches!(kind, DefKind::Const | DefKind::LoopVar | DefKind::Time | DefKind::Param),
        };
        if !allowed {
            let what = match mode {
                Mode::Const => "a constant expression",
                Mode::Params => "a property of the model's structure (constants and parameters only)",
                Mode::Dynamics => "the model's equations",
                Mode::Terminal => "the terminal cost (it is a function of the final state only)",
                Mode::Time => "a scenario signal (constants and the time `t` only)",
                Mode::Stage => "this expression",
            };
            let d = Diagnostic::error(
                format!("the {} `{}` cannot be used in {what}", kind.describe(), id.name),
                use_span,
                "not allowed here",
            )
            .with_note(def.span, format!("`{}` is defined here", id.name));
            self.error(d);
            return None;
        }
        // Parameters and references in constant mode stand for their default values.
        if mode == Mode::Const && matches!(kind, DefKind::Param | DefKind::Reference) {
            return self.resolve_default(id, use_span);
        }
        if matches!(kind, DefKind::Param | DefKind::Reference) {
            return self.resolve_param_symbols(id, kind, use_span);
        }
        let state = def.state.clone();
        let def_span = def.span;
        if mode == Mode::Terminal && kind == DefKind::Let {
            // A `let` may have been evaluated first in a stage cost: check what it depends on.
            let v = match state {
                DefState::Ready(v) => Some(v),
                DefState::Pending(e) => {
                    self.set_state(&id.name, DefState::Busy);
                    self.resolving.push((id.name.clone(), use_span));
                    let v = self.eval(e, Mode::Stage);
                    self.resolving.pop();
                    self.set_state(&id.name, v.clone().map_or(DefState::Failed, DefState::Ready));
                    v
                }
                DefState::Busy => {
                    self.cycle_error(&id.name, use_span);
                    None
                }
                DefState::Failed => None,
            }?;
            let uses_input = self.ctx.free_symbols(v.elems()).iter().any(|s| self.input_syms.contains(s));
            if uses_input {
                self.error(
                    Diagnostic::error(
                        format!("`{}` depends on an input and cannot be used in the terminal cost", id.name),
                        use_span,
                        "depends on an input",
                    )
                    .with_note(def_span, format!("`{}` is defined here", id.name)),
                );
                return None;
            }
            return Some(v);
        }
        match state {
            DefState::Ready(v) => Some(v),
            DefState::Failed => None,
            DefState::Busy => {
                self.cycle_error(&id.name, use_span);
                None
            }
            DefState::Pending(e) => {
                let eval_mode = match kind {
                    DefKind::Const => Mode::Const,
                    _ => mode,
                };
                self.set_state(&id.name, DefState::Busy);
                self.resolving.push((id.name.clone(), use_span));
                let v = self.eval(e, eval_mode);
                self.resolving.pop();
                let v = match (kind, v) {
                    (DefKind::Const, Some(v)) => self.require_numbers(v, e.span, "a constant"),
                    (_, v) => v,
                };
                self.set_state(&id.name, v.clone().map_or(DefState::Failed, DefState::Ready));
                v
            }
        }
    }

    fn set_state(&mut self, name: &str, st: DefState<'a>) {
        if let Some(d) = self.lookup_def_mut(name) {
            d.state = st;
        }
    }

    fn cycle_error(&mut self, name: &str, use_span: Span) {
        let start = self.resolving.iter().position(|(n, _)| n == name).unwrap_or(0);
        let mut chain: Vec<&str> = self.resolving[start..].iter().map(|(n, _)| n.as_str()).collect();
        chain.push(name);
        let d = Diagnostic::error(
            format!("`{name}` is defined in terms of itself: {}", chain.join(" → ")),
            use_span,
            "cycle closes here",
        )
        .with_help("break the cycle by defining one of these names without the others");
        self.error(d);
    }

    /// The default value of a parameter or reference (a constant).
    fn resolve_default(&mut self, id: &ast::Ident, use_span: Span) -> Option<Value> {
        let def = self.lookup_def(&id.name)?;
        match def.default.clone() {
            Some(DefState::Ready(v)) => Some(v),
            Some(DefState::Failed) | None => None,
            Some(DefState::Busy) => {
                self.cycle_error(&id.name, use_span);
                None
            }
            Some(DefState::Pending(e)) => {
                if let Some(d) = self.lookup_def_mut(&id.name) {
                    d.default = Some(DefState::Busy);
                }
                self.resolving.push((id.name.clone(), use_span));
                let v = self.eval(e, Mode::Const);
                self.resolving.pop();
                let v = v.and_then(|v| self.require_numbers(v, e.span, "a parameter's default value"));
                let v = v.map(|v| {
                    let scale = self.unit_scale_of(&id.name);
                    if scale == 1.0 {
                        v
                    } else {
                        let s = self.ctx.float(scale);
                        v.map(|x| self.ctx.mul2(s, x))
                    }
                });
                if let Some(d) = self.lookup_def_mut(&id.name) {
                    d.default = Some(v.clone().map_or(DefState::Failed, DefState::Ready));
                }
                v
            }
        }
    }

    /// The symbols of a parameter or reference, created with the shape of its default.
    fn resolve_param_symbols(&mut self, id: &ast::Ident, kind: DefKind, use_span: Span) -> Option<Value> {
        if let Some(DefState::Ready(v)) = self.lookup_def(&id.name).map(|d| d.state.clone()) {
            return Some(v);
        }
        let default = self.resolve_default(id, use_span)?;
        let syms = self.make_symbols(&id.name, default.shape());
        let numbers = default.numbers(&self.ctx).unwrap_or_default();
        for (&s, &x) in syms.elems().iter().zip(&numbers) {
            if let Some(sym) = self.ctx.as_sym(s) {
                self.param_values.insert(sym, x);
            }
        }
        let _ = kind;
        self.set_state(&id.name, DefState::Ready(syms.clone()));
        Some(syms)
    }

    /// Fresh symbols named `name`, `name[i]` or `name[i,j]` for a value of `shape`.
    pub(crate) fn make_symbols(&mut self, name: &str, shape: Shape) -> Value {
        match shape {
            Shape::Scalar => Value::Scalar(self.ctx.symbol(name)),
            Shape::Vector(n) => Value::Vector((0..n).map(|i| self.ctx.symbol(&format!("{name}[{i}]"))).collect()),
            Shape::Matrix(r, c) => Value::Matrix {
                rows: r,
                cols: c,
                data: (0..r * c).map(|k| self.ctx.symbol(&format!("{name}[{},{}]", k / c, k % c))).collect(),
            },
        }
    }

    /// Checks that every element is a number.
    pub(crate) fn require_numbers(&mut self, v: Value, span: Span, what: &str) -> Option<Value> {
        if let Some(xs) = v.numbers(&self.ctx) {
            if let Some(x) = xs.iter().find(|x| !x.is_finite()) {
                self.error(Diagnostic::error(format!("{what} is not finite ({x})"), span, "not a finite number"));
                return None;
            }
            Some(v)
        } else {
            self.error(Diagnostic::error(format!("{what} must be a constant"), span, "not constant"));
            None
        }
    }

    /// Evaluates a constant scalar.
    pub(crate) fn const_f64(&mut self, e: &'a ast::Expr, what: &str) -> Option<f64> {
        let v = self.eval(e, Mode::Const)?;
        match v {
            Value::Scalar(x) => match value::constant_value(&self.ctx, x) {
                Some(v) if !v.is_finite() => {
                    self.error(Diagnostic::error(format!("{what} is not finite ({v})"), e.span, "not a finite number"));
                    None
                }
                Some(v) => Some(v),
                None => {
                    self.error(Diagnostic::error(format!("{what} must be a constant"), e.span, "not constant"));
                    None
                }
            },
            other => {
                self.error(Diagnostic::error(
                    format!("{what} must be a scalar, found {}", other.shape()),
                    e.span,
                    "not a scalar",
                ));
                None
            }
        }
    }

    /// Evaluates a constant non-negative integer.
    pub(crate) fn const_count(&mut self, e: &'a ast::Expr, what: &str, min: i64) -> Option<usize> {
        self.const_count_in(e, what, min, MAX_COUNT)
    }

    /// A constant integer in `min..=max`.
    pub(crate) fn const_count_in(&mut self, e: &'a ast::Expr, what: &str, min: i64, max: usize) -> Option<usize> {
        let x = self.const_f64(e, what)?;
        if x.fract() != 0.0 || !x.is_finite() {
            self.error(Diagnostic::error(format!("{what} must be an integer, found {x}"), e.span, "not an integer"));
            return None;
        }
        if x < min as f64 {
            self.error(Diagnostic::error(
                format!("{what} must be at least {min}, found {x}"),
                e.span,
                format!("must be ≥ {min}"),
            ));
            return None;
        }
        if x > max as f64 {
            self.error(Diagnostic::error(
                format!("{what} must be at most {max}, found {x}"),
                e.span,
                format!("must be ≤ {max}"),
            ));
            return None;
        }
        Some(x as usize)
    }

    /// The numeric value of a parameter-dependent scalar at the parameters' defaults.
    pub(crate) fn value_at_defaults(&self, e: ExprId) -> f64 {
        self.ctx.eval_with(&[e], |s| self.param_values.get(&s).copied().unwrap_or(f64::NAN))[0]
    }

    fn unit_scale_of(&self, name: &str) -> f64 {
        self.unit_scales.get(name).copied().unwrap_or(1.0)
    }
}

/// Largest length of a vector, horizon or count (generated models beyond this are a mistake
/// rather than a model).
pub(crate) const MAX_COUNT: usize = 100_000;

/// "unknown X `name`" with a suggestion of the closest known name.
pub(crate) fn unknown(what: &str, id: &ast::Ident, known: &[&str]) -> Diagnostic {
    let label = if what == "name" { "not defined".to_string() } else { format!("no {what} of this name") };
    let d = Diagnostic::error(format!("unknown {what} `{}`", id.name), id.span, label);
    match closest(&id.name, known) {
        Some(s) => d.with_help(format!("did you mean `{s}`?")),
        None if known.is_empty() => d,
        None if known.len() <= 12 => d.with_help(format!("known: {}", known.join(", "))),
        None => d,
    }
}

/// The known name within a small edit distance, if any.
pub(crate) fn closest<'k>(name: &str, known: &[&'k str]) -> Option<&'k str> {
    // One edit per three characters; names of one or two characters get no guess.
    let limit = name.chars().count() / 3;
    if limit == 0 {
        return None;
    }
    known
        .iter()
        .map(|k| (edit_distance(name, k), *k))
        .filter(|(d, _)| *d <= limit)
        .min_by_key(|(d, k)| (*d, k.len()))
        .map(|(_, k)| k)
}

fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for i in 1..=a.len() {
        let mut cur = vec![i; b.len() + 1];
        for j in 1..=b.len() {
            let sub = prev[j - 1] + usize::from(a[i - 1] != b[j - 1]);
            cur[j] = sub.min(prev[j] + 1).min(cur[j - 1] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    use crate::check_source;
    use crate::ir::{Dynamics, InputParameterization};

    fn program(src: &str) -> crate::ir::Program {
        let c = check_source(src);
        let errs: Vec<_> = c.diagnostics.iter().filter(|d| d.is_error()).collect();
        assert!(errs.is_empty(), "{}", crate::diag::render("t.ocp", src, &c.diagnostics));
        c.program.expect("program")
    }

    #[test]
    fn units_convert_to_si_and_defaults_may_depend_on_each_other() {
        let p = program(
            "model m {\n param a = 90 deg, l = 250 mm, I = mass*l^2, mass = 2 kg\n state x\n der x = a*l*I*mass\n}\n",
        );
        let m = &p.models[0];
        let get = |n: &str| m.param(n).unwrap().1.default;
        assert!((get("a") - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        assert!((get("l") - 0.25).abs() < 1e-15);
        assert!((get("I") - 2.0 * 0.0625).abs() < 1e-15);
        assert_eq!(m.param("a").unwrap().1.unit.as_deref(), Some("deg"));
    }

    #[test]
    fn vectors_matrices_and_builtins_have_the_documented_values() {
        let p = program(
            "model m {\n const n = 2\n param K = [1, 2; 3, 4], w = [0.5, 2]\n state x[n]\n input u[n] in [-1, 1]\n let y = K * x + diag(w) * u\n der x = y\n}\n",
        );
        let m = &p.models[0];
        assert_eq!(m.params.len(), 6);
        assert_eq!(m.params[1].var.name, "K[0,1]");
        let Dynamics::FreeForm { rhs } = &m.dynamics else { panic!() };
        // ẋ0 = K00 x0 + K01 x1 + w0 u0 at K = [1,2;3,4], w = [0.5, 2], x = (1, -1), u = (2, 3).
        let mut vals = vec![f64::NAN; p.ctx.symbol_count()];
        for prm in &m.params {
            vals[prm.var.sym.index()] = prm.default;
        }
        for (v, x) in m.states.vars.iter().zip([1.0, -1.0]) {
            vals[v.sym.index()] = x;
        }
        for (v, x) in m.inputs.vars.iter().zip([2.0, 3.0]) {
            vals[v.sym.index()] = x;
        }
        assert_eq!(p.ctx.eval(rhs[0], &vals), 1.0 - 2.0 + 0.5 * 2.0);
        assert_eq!(p.ctx.eval(rhs[1], &vals), 3.0 - 4.0 + 2.0 * 3.0);
        assert_eq!(m.input_bounds, vec![(-1.0, 1.0); 2]);
    }

    #[test]
    fn loops_unroll_ders() {
        let p =
            program("model m {\n const n = 3\n state x[n]\n for i in 0..n {\n  der x[i] = -(i + 1) * x[i]\n }\n}\n");
        let Dynamics::FreeForm { rhs } = &p.models[0].dynamics else { panic!() };
        let mut vals = vec![1.0; p.ctx.symbol_count()];
        vals[p.models[0].states.vars[2].sym.index()] = 2.0;
        assert_eq!(p.ctx.eval(rhs[2], &vals), -6.0);
    }

    #[test]
    fn mechanical_models_get_implicit_states_in_order() {
        let src = |n: usize| {
            format!(
                "model arm {{\n input tau[{n}]\n chain {{\n  for i in 0..2 {{ revolute {{ a = 0.25, mass = 1 }} }}\n  continuum {{ height = 0.2, radius = 0.05, mass = 0.5 }}\n }}\n actuator torque(tau)\n}}\n"
            )
        };
        let p = program(&src(4));
        let m = &p.models[0];
        let names: Vec<&str> = m.states.vars.iter().map(|v| v.name.as_str()).collect();
        // Two revolute joints and one continuum joint (u, v): 4 coordinates.
        assert_eq!(names, ["q[0]", "q[1]", "q[2]", "q[3]", "qd[0]", "qd[1]", "qd[2]", "qd[3]"]);
        let Dynamics::Mechanical(mech) = &m.dynamics else { panic!() };
        assert_eq!(mech.dof, 4);
        assert_eq!(mech.elements.len(), 3);
        let bad = src(3);
        let c = check_source(&bad);
        assert_eq!(c.diagnostics.len(), 1);
        assert_eq!(c.diagnostics[0].line_column(&bad), (7, 18));
        let _ = InputParameterization::Full;
    }

    #[test]
    fn const_overrides_change_structure_and_unknown_ones_are_reported() {
        let src = "const n = 3\nmodel arm {\n input tau[n]\n chain { for i in 0..n { revolute { a = 0.25, mass = 1 } } }\n actuator torque(tau)\n}\n";
        let c = crate::check_source_with(src, &[("n".into(), 5.0)]);
        let p = c.program.expect("valid");
        assert_eq!(p.models[0].states.len(), 10);
        let c = crate::check_source_with(src, &[("links".into(), 5.0)]);
        assert!(c.program.is_none());
        assert!(c.diagnostics.iter().any(|d| d.message.contains("no constant `links`")));
    }
}
