//! Names and their resolution: the kinds of definition, the nested scopes (file, model,
//! problem or scenario, loop iteration), lazy resolution with cycle detection, and what each
//! evaluation [`Mode`] may refer to. [`Elab`], the elaborator's state, lives here; its other
//! methods are spread over the modules of [`super`] by what they elaborate.

use super::builtins;
use super::suggest::unknown;
use super::value::{Shape, Value};
use crate::ast::{self, Span};
use crate::diag::Diagnostic;
use ocp_cas::{Context, ExprId, SymId};
use rustc_hash::FxHashMap;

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
    /// The kind with its article (`a constant`, `an input`).
    pub(super) fn with_article(self) -> String {
        let d = self.describe();
        if d.starts_with(['a', 'e', 'i', 'o', 'u']) {
            format!("an {d}")
        } else {
            format!("a {d}")
        }
    }

    /// The kind in words (`constant`).
    pub(super) fn describe(self) -> &'static str {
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
    pub(super) kind: DefKind,
    pub(super) span: Span,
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
    pub(super) names: Vec<(String, DefKind, Span, Value)>,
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
    pub(super) prev: FxHashMap<SymId, ExprId>,
    /// Default values of parameter symbols of the current model (for numeric checks).
    pub(super) param_values: FxHashMap<SymId, f64>,
    /// Unit scale factors of the current model's parameters, by name.
    pub(crate) unit_scales: FxHashMap<String, f64>,
    /// Input symbols (and their `prev`) of the current problem's model.
    pub(crate) input_syms: rustc_hash::FxHashSet<SymId>,
    /// Values that replace `const` definitions, and whether each was used.
    pub(super) const_overrides: FxHashMap<String, (f64, bool)>,
}

impl<'a> Elab<'a> {
    /// An elaborator with an empty context and no scope.
    pub(super) fn new() -> Elab<'a> {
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

    /// The innermost definition of `name`.
    pub(super) fn lookup_def(&self, name: &str) -> Option<&Def<'a>> {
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
    pub(super) fn resolve_all_in_top_scope(&mut self) {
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
    pub(super) fn resolve_default(&mut self, id: &ast::Ident, use_span: Span) -> Option<Value> {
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

    /// The numeric value of a parameter-dependent scalar at the parameters' defaults.
    pub(crate) fn value_at_defaults(&self, e: ExprId) -> f64 {
        self.ctx.eval_with(&[e], |s| self.param_values.get(&s).copied().unwrap_or(f64::NAN))[0]
    }

    fn unit_scale_of(&self, name: &str) -> f64 {
        self.unit_scales.get(name).copied().unwrap_or(1.0)
    }

    /// The names of the innermost scope that are resolved and of a kind `keep` accepts, in
    /// source order.
    pub(super) fn resolved_names(&self, keep: impl Fn(DefKind) -> bool) -> Vec<(String, DefKind, Span, Value)> {
        let mut names = Vec::new();
        if let Some(s) = self.scopes.last() {
            for (k, d) in s {
                if let DefState::Ready(v) = &d.state {
                    if keep(d.kind) {
                        names.push((k.clone(), d.kind, d.span, v.clone()));
                    }
                }
            }
        }
        names.sort_by_key(|n| n.2.start);
        names
    }

    /// The names of the current scope with their resolved values.
    pub(super) fn snapshot_scope(&self) -> ModelScope {
        let names = self.resolved_names(|_| true);
        ModelScope { names, param_values: self.param_values.clone(), unit_scales: self.unit_scales.clone() }
    }

    /// Enters resolved names (of a model or a problem) into the innermost scope.
    pub(super) fn enter_names(&mut self, names: &[(String, DefKind, Span, Value)]) {
        let top = self.scopes.last_mut().expect("scope");
        for (name, kind, span, v) in names {
            top.insert(
                name.clone(),
                Def { kind: *kind, span: *span, state: DefState::Ready(v.clone()), default: None },
            );
        }
    }

    /// Re-enters a model's names (states, inputs, parameters, lets) in a new scope.
    pub(super) fn enter_model_scope(&mut self, scope: &ModelScope) {
        self.push_scope();
        self.param_values = scope.param_values.clone();
        self.unit_scales = scope.unit_scales.clone();
        self.enter_names(&scope.names);
    }

    /// Runs `f` in a fresh scope with loop variables bound as constants and iteration-local
    /// `let`s defined.
    pub(crate) fn with_loop_vars<T>(
        &mut self,
        loops: &[(&'a ast::Ident, f64)],
        lets: &[&'a ast::Binding],
        f: impl FnOnce(&mut Self) -> T,
    ) -> T {
        self.push_scope();
        for (id, x) in loops {
            let v = Value::Scalar(self.number(*x));
            let scope = self.scopes.last_mut().expect("scope");
            scope.insert(
                id.name.clone(),
                Def { kind: DefKind::LoopVar, span: id.span, state: DefState::Ready(v), default: None },
            );
        }
        for b in lets {
            self.define(&b.name, DefKind::Let, DefState::Pending(&b.value));
        }
        let r = f(self);
        self.pop_scope();
        r
    }
}
