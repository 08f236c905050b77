//! `problem` blocks: horizon, costs, constraints, input parameterization and solver settings.

use super::scope::{DefKind, DefState, Elab, Mode, ModelScope, ProblemScope};
use super::suggest::{closest, unknown};
use super::units::{unit_scale, unit_text};
use super::value::{element_names, Shape, Value};
use crate::ast::{self, BinOp, ExprKind, Interp, Parameterization, ProblemStmt, PropValue, Span};
use crate::diag::Diagnostic;
use crate::ir;
use ocp_cas::ExprId;

/// A solver kind, its groups of positional options, and its settings.
type SolverTable = (&'static str, &'static [&'static [&'static str]], &'static [(&'static str, Setting)]);

/// Solver kinds, their positional options and their settings (name, minimum value or a word list).
const SOLVERS: &[SolverTable] = &[
    (
        "qp",
        &[&["sparse", "dense", "partial"], &["clarabel", "box", "auto"]],
        &[("block", Setting::Int(1)), ("max_iter", Setting::Int(1)), ("tolerance", Setting::Positive)],
    ),
    (
        "empc",
        &[],
        &[
            ("population", Setting::Int(2)),
            ("parents", Setting::Int(1)),
            ("generations", Setting::Int(1)),
            ("sigma", Setting::Positive),
            ("sigma_min", Setting::NonNegative),
            ("crossover", Setting::Word(&["uniform", "per_dof"])),
            ("device", Setting::Word(&["cpu", "gpu", "auto"])),
            ("seed", Setting::Int(0)),
        ],
    ),
    (
        "nempc",
        &[],
        &[
            ("population", Setting::Int(2)),
            ("parents", Setting::Int(1)),
            ("generations", Setting::Int(1)),
            ("sigma", Setting::Positive),
            ("sigma_min", Setting::NonNegative),
            ("crossover", Setting::Word(&["uniform", "per_dof"])),
            ("device", Setting::Word(&["cpu", "gpu", "auto"])),
            ("integrator", Setting::Word(&["rk4", "euler", "semi_implicit"])),
            ("substeps", Setting::Int(1)),
            ("seed", Setting::Int(0)),
            ("feedback", Setting::Word(&["off", "on"])),
            ("ilqr_steps", Setting::Int(0)),
            ("cold_generations", Setting::Int(1)),
        ],
    ),
    (
        "mppi",
        &[],
        &[
            ("samples", Setting::Int(1)),
            ("lambda", Setting::Positive),
            ("sigma", Setting::Positive),
            ("iterations", Setting::Int(1)),
            ("device", Setting::Word(&["cpu", "gpu", "auto"])),
            ("seed", Setting::Int(0)),
        ],
    ),
    (
        "ddp",
        &[],
        &[("iterations", Setting::Int(1)), ("tolerance", Setting::Positive), ("regularization", Setting::NonNegative)],
    ),
];

#[derive(Clone, Copy)]
enum Setting {
    Int(i64),
    Positive,
    NonNegative,
    Word(&'static [&'static str]),
}

impl<'a> Elab<'a> {
    pub(super) fn problem(
        &mut self,
        p: &'a ast::Problem,
        model_index: usize,
        model: &ir::Model,
        scope: &ModelScope,
    ) -> Option<(ir::Problem, ProblemScope)> {
        self.enter_model_scope(scope);
        // prev(u) symbols.
        self.prev.clear();
        self.input_syms.clear();
        self.input_syms.extend(model.inputs.vars.iter().map(|v| v.sym));
        let mut prev_inputs = Vec::new();
        for v in &model.inputs.vars {
            let name = format!("prev({})", v.name);
            let e = self.ctx.symbol(&name);
            if let Some(sym) = self.ctx.as_sym(e) {
                self.prev.insert(v.sym, e);
                self.input_syms.insert(sym);
                prev_inputs.push(ir::Var { name, sym });
            }
        }
        let mut refs: Vec<&'a ast::ParamItem> = Vec::new();
        let mut single: Vec<(&'static str, Span)> = Vec::new();
        let mut once = |el: &mut Self, what: &'static str, span: Span| -> bool {
            if let Some((_, first)) = single.iter().find(|(w, _)| *w == what) {
                el.error(
                    Diagnostic::error(format!("`{what}` is given twice"), span, "second time")
                        .with_note(*first, "first time"),
                );
                return false;
            }
            single.push((what, span));
            true
        };
        for st in &p.stmts {
            match st {
                ProblemStmt::Reference(items) => {
                    for it in items {
                        if let Some(u) = &it.unit {
                            self.unit_scales.insert(it.name.name.clone(), unit_scale(u));
                        }
                        if self.define_full(
                            &it.name,
                            DefKind::Reference,
                            DefState::Pending(&it.value),
                            Some(DefState::Pending(&it.value)),
                        ) {
                            refs.push(it);
                        }
                    }
                }
                ProblemStmt::Let(bs) => {
                    for b in bs {
                        self.define(&b.name, DefKind::Let, DefState::Pending(&b.value));
                    }
                }
                ProblemStmt::Const(bs) => {
                    for b in bs {
                        self.define(&b.name, DefKind::Const, DefState::Pending(&b.value));
                    }
                }
                _ => {}
            }
        }
        let mut references = Vec::new();
        let mut reference_groups = Vec::new();
        for it in &refs {
            let Some(v) = self.resolve_name(&it.name, Mode::Stage, it.name.span) else { continue };
            let id = ast::Ident { name: it.name.name.clone(), span: it.name.span };
            let defaults =
                self.resolve_default(&id, it.name.span).and_then(|d| d.numbers(&self.ctx)).unwrap_or_default();
            let start = references.len();
            for ((&e, name), x) in v.elems().iter().zip(element_names(&it.name.name, v.shape())).zip(defaults) {
                if let Some(sym) = self.ctx.as_sym(e) {
                    references.push(ir::Param {
                        var: ir::Var { name, sym },
                        default: x,
                        unit: it.unit.as_ref().map(unit_text),
                        adaptive: false,
                    });
                }
            }
            if let Some(a) = it.adaptive {
                self.error(Diagnostic::error(
                    "a reference cannot be `adaptive`",
                    a,
                    "only model parameters are adaptive",
                ));
            }
            reference_groups.push(ir::Group {
                name: it.name.name.clone(),
                start,
                len: if v.shape() == Shape::Scalar { None } else { Some(references.len() - start) },
                span: it.name.span,
            });
        }
        let mut horizon = None;
        let mut step = None;
        let mut stage = None;
        let mut terminal = None;
        let mut parameterization = None;
        let mut solver = None;
        let mut state_bounds = vec![(f64::NEG_INFINITY, f64::INFINITY); model.states.len()];
        let mut input_bounds = model.input_bounds.clone();
        let mut constraints = Vec::new();
        for st in &p.stmts {
            match st {
                ProblemStmt::Horizon(e, s) if once(self, "horizon", *s) => {
                    horizon = self.const_count(e, "the horizon", 1)
                }
                ProblemStmt::Step(e, s) if once(self, "step", *s) => {
                    step = self.const_f64(e, "the step").and_then(|x| {
                        if x > 0.0 && x.is_finite() {
                            Some(x)
                        } else {
                            self.error(Diagnostic::error(
                                format!("the step must be positive, found {x}"),
                                e.span,
                                "must be > 0 s",
                            ));
                            None
                        }
                    })
                }
                ProblemStmt::Minimize(e, s) if once(self, "minimize", *s) => stage = self.cost(e, Mode::Stage),
                ProblemStmt::Terminal(e, s) if once(self, "terminal", *s) => terminal = self.cost(e, Mode::Terminal),
                ProblemStmt::Inputs(par, s) if once(self, "inputs", *s) => parameterization = Some((par, *s)),
                ProblemStmt::Solver(sv) if once(self, "solver", sv.span) => solver = self.solver(sv),
                ProblemStmt::Subject(cs) => {
                    for c in cs {
                        self.constraint(c, model, &mut state_bounds, &mut input_bounds, &mut constraints);
                    }
                }
                _ => {}
            }
        }
        let horizon_value = horizon;
        if !single.iter().any(|(w, _)| *w == "horizon") {
            self.error(
                Diagnostic::error(
                    format!("problem `{}` has no `horizon`", p.name.name),
                    p.name.span,
                    "missing `horizon`",
                )
                .with_help("add e.g. `horizon 40` (steps)"),
            );
        }
        if !single.iter().any(|(w, _)| *w == "step") {
            self.error(
                Diagnostic::error(format!("problem `{}` has no `step`", p.name.name), p.name.span, "missing `step`")
                    .with_help("add e.g. `step 0.02` (seconds)"),
            );
        }
        if !single.iter().any(|(w, _)| *w == "minimize") {
            self.error(
                Diagnostic::error(
                    format!("problem `{}` has no `minimize` (stage cost)", p.name.name),
                    p.name.span,
                    "missing cost",
                )
                .with_help("add e.g. `minimize |q - q_goal|^2`"),
            );
        }
        let parameterization = match parameterization {
            None => ir::InputParameterization::Full,
            Some((par, span)) => self.parameterization(par, span, horizon_value)?,
        };
        let solver = solver.unwrap_or(ir::SolverSpec {
            kind: "qp".into(),
            args: vec!["dense".into(), "clarabel".into()],
            settings: Vec::new(),
        });
        self.resolve_all_in_scope(Mode::Stage);
        let names = self.resolved_names(|k| k == DefKind::Reference);
        self.pop_scope();
        let zero = self.ctx.zero();
        let problem = ir::Problem {
            name: p.name.name.clone(),
            span: p.span,
            model: model_index,
            horizon: horizon?,
            step: step?,
            references,
            reference_groups,
            prev_inputs,
            stage_cost: stage?,
            terminal_cost: terminal.unwrap_or(zero),
            state_bounds,
            input_bounds,
            constraints,
            parameterization,
            solver,
        };
        Some((problem, ProblemScope { names }))
    }

    fn cost(&mut self, e: &'a ast::Expr, mode: Mode) -> Option<ExprId> {
        let v = self.eval(e, mode)?;
        match v {
            Value::Scalar(x) => Some(x),
            other => {
                self.error(
                    Diagnostic::error(
                        format!("a cost must be a scalar, found {}", other.shape()),
                        e.span,
                        "not a scalar",
                    )
                    .with_help("use |v|^2 or quad(v, W) for a vector"),
                );
                None
            }
        }
    }

    fn constraint(
        &mut self,
        c: &'a ast::Constraint,
        model: &ir::Model,
        state_bounds: &mut [(f64, f64)],
        input_bounds: &mut [(f64, f64)],
        general: &mut Vec<ir::GeneralConstraint>,
    ) {
        match &c.bounds {
            Some(b) => {
                let Some(v) = self.eval(&c.expr, Mode::Stage) else { return };
                let n = v.elems().len();
                let Some(bs) = self.bounds(Some(b), n, c.span, "for this constraint") else { return };
                for (&e, (lo, hi)) in v.elems().iter().zip(bs) {
                    let sym = self.ctx.as_sym(e);
                    if let Some(i) = sym.and_then(|s| model.states.vars.iter().position(|v| v.sym == s)) {
                        state_bounds[i] = (state_bounds[i].0.max(lo), state_bounds[i].1.min(hi));
                    } else if let Some(i) = sym.and_then(|s| model.inputs.vars.iter().position(|v| v.sym == s)) {
                        input_bounds[i] = (input_bounds[i].0.max(lo), input_bounds[i].1.min(hi));
                        if input_bounds[i].0 > input_bounds[i].1 {
                            self.error(Diagnostic::error(
                                format!(
                                    "bounds of `{}` are empty after combining with the model's",
                                    model.inputs.vars[i].name
                                ),
                                c.span,
                                "no admissible value",
                            ));
                        }
                    } else {
                        general.push(ir::GeneralConstraint { expr: e, lo, hi });
                    }
                }
            }
            None => {
                let ExprKind::Binary(op, a, b) = &c.expr.kind else {
                    self.error(
                        Diagnostic::error(
                            "a constraint is `expr in [lo, hi]` or a comparison",
                            c.expr.span,
                            "not a constraint",
                        )
                        .with_help("e.g. `q in [-2, 2]` or `q[0] + q[1] <= 1`"),
                    );
                    return;
                };
                let (lo_side, upper) = match op {
                    BinOp::Le | BinOp::Lt => (false, true),
                    BinOp::Ge | BinOp::Gt => (false, false),
                    BinOp::Eq => (true, true),
                    _ => {
                        self.error(
                            Diagnostic::error(
                                "a constraint is `expr in [lo, hi]` or a comparison",
                                c.expr.span,
                                "not a constraint",
                            )
                            .with_help("e.g. `q in [-2, 2]` or `q[0] + q[1] <= 1`"),
                        );
                        return;
                    }
                };
                let (va, vb) = (self.eval(a, Mode::Stage), self.eval(b, Mode::Stage));
                let (Some(va), Some(vb)) = (va, vb) else { return };
                if va.shape() != vb.shape() && vb.shape() != Shape::Scalar {
                    self.error(Diagnostic::error(
                        format!("cannot compare {} and {}", va.shape(), vb.shape()),
                        c.expr.span,
                        "shape mismatch",
                    ));
                    return;
                }
                for (k, &x) in va.elems().iter().enumerate() {
                    let y = if vb.shape() == Shape::Scalar { vb.elems()[0] } else { vb.elems()[k] };
                    let d = self.ctx.sub(x, y);
                    let (lo, hi) = if lo_side {
                        (0.0, 0.0)
                    } else if upper {
                        (f64::NEG_INFINITY, 0.0)
                    } else {
                        (0.0, f64::INFINITY)
                    };
                    general.push(ir::GeneralConstraint { expr: d, lo, hi });
                }
            }
        }
    }

    fn parameterization(
        &mut self,
        par: &'a Parameterization,
        span: Span,
        horizon: Option<usize>,
    ) -> Option<ir::InputParameterization> {
        match par {
            Parameterization::Full => Some(ir::InputParameterization::Full),
            Parameterization::Knots { count, interp } => {
                let p = self.const_count(count, "the number of knots", 1)?;
                let cubic = matches!(interp, Some((Interp::Cubic, _)));
                if let Some(t) = horizon {
                    if p > t {
                        self.error(
                            Diagnostic::error(
                                format!("{p} knots do not fit a horizon of {t} steps"),
                                count.span,
                                format!("at most {t}"),
                            )
                            .with_note(span, "in this parameterization")
                            .with_help("use at most one knot per step; `knots(T)` equals `full`"),
                        );
                        return None;
                    }
                }
                if cubic && p < 2 {
                    self.error(Diagnostic::error("a cubic spline needs at least 2 knots", count.span, "too few knots"));
                    return None;
                }
                // The same rule the controllers apply (`ocp_backends::parameterize`), here once.
                if !cubic && p < 2 && horizon.is_some_and(|t| t > 1) {
                    self.error(
                        Diagnostic::error(
                            "linear knots need at least 2: one at each end of the horizon",
                            count.span,
                            "too few knots",
                        )
                        .with_note(span, "in this parameterization")
                        .with_help("use `knots(2, linear)`, or `hold(1)` for one input held over the horizon"),
                    );
                    return None;
                }
                Some(if cubic {
                    ir::InputParameterization::CubicKnots(p)
                } else {
                    ir::InputParameterization::LinearKnots(p)
                })
            }
            Parameterization::Hold(count) => {
                let p = self.const_count(count, "the number of blocks", 1)?;
                if let Some(t) = horizon {
                    if p > t {
                        self.error(Diagnostic::error(
                            format!("{p} blocks do not fit a horizon of {t} steps"),
                            count.span,
                            format!("at most {t}"),
                        ));
                        return None;
                    }
                }
                Some(ir::InputParameterization::Hold(p))
            }
        }
    }

    fn solver(&mut self, sv: &'a ast::SolverSpec) -> Option<ir::SolverSpec> {
        let names: Vec<&str> = SOLVERS.iter().map(|s| s.0).collect();
        let Some(&(kind, positional, settings)) = SOLVERS.iter().find(|s| s.0 == sv.kind.name) else {
            self.error(unknown("solver", &sv.kind, &names));
            return None;
        };
        let mut args = Vec::new();
        let mut ok = true;
        let mut used: Vec<(usize, Span)> = Vec::new();
        for a in &sv.args {
            match positional.iter().position(|group| group.contains(&a.name.as_str())) {
                Some(g) => {
                    if let Some((_, first)) = used.iter().find(|(u, _)| *u == g) {
                        self.error(
                            Diagnostic::error(
                                format!("conflicting options for solver `{kind}`"),
                                a.span,
                                "second choice of the same kind",
                            )
                            .with_note(*first, "first choice")
                            .with_help(format!("choose one of {}", positional[g].join(", "))),
                        );
                        ok = false;
                    }
                    used.push((g, a.span));
                    args.push(a.name.clone());
                }
                None => {
                    let all: Vec<&str> = positional.iter().flat_map(|g| g.iter().copied()).collect();
                    let d = Diagnostic::error(
                        format!("unknown option `{}` for solver `{kind}`", a.name),
                        a.span,
                        "unknown option",
                    );
                    let d = if all.is_empty() {
                        d.with_help(format!("`{kind}` takes no positional options; use `{{ key = value }}` settings"))
                    } else {
                        d.with_help(format!("options: {}", all.join(", ")))
                    };
                    self.error(d);
                    ok = false;
                }
            }
        }
        let keys: Vec<&str> = settings.iter().map(|s| s.0).collect();
        let mut out = Vec::new();
        if let Some(props) = &sv.props {
            for item in &props.items {
                let k = item.key.name.as_str();
                let Some(&(_, rule)) = settings.iter().find(|s| s.0 == k) else {
                    let d = Diagnostic::error(
                        format!("unknown setting `{k}` for solver `{kind}`"),
                        item.key.span,
                        "unknown setting",
                    );
                    let d = match closest(k, &keys) {
                        Some(s) => d.with_help(format!("did you mean `{s}`? settings: {}", keys.join(", "))),
                        None => d.with_help(format!("settings: {}", keys.join(", "))),
                    };
                    self.error(d);
                    ok = false;
                    continue;
                };
                let value = match (&rule, &item.value) {
                    (Setting::Word(words), v) => {
                        let w = match v {
                            PropValue::Word(w, _) => Some(w.clone()),
                            PropValue::Expr(ast::Expr { kind: ExprKind::Var(id), .. }) => Some(id.name.clone()),
                            _ => None,
                        };
                        match w {
                            Some(w) if words.contains(&w.as_str()) => ir::SettingValue::Word(w),
                            _ => {
                                self.error(Diagnostic::error(
                                    format!("`{k}` must be one of {}", words.join(", ")),
                                    item.value.span(),
                                    "not an option",
                                ));
                                ok = false;
                                continue;
                            }
                        }
                    }
                    (_, PropValue::Word(w, s)) => {
                        self.error(Diagnostic::error(format!("`{k}` needs a number, found `{w}`"), *s, "not a number"));
                        ok = false;
                        continue;
                    }
                    (rule, PropValue::Expr(e)) => {
                        let Some(x) = self.const_f64(e, &format!("`{k}`")) else {
                            ok = false;
                            continue;
                        };
                        let bad = match rule {
                            Setting::Int(min) => {
                                (x.fract() != 0.0 || x < *min as f64).then(|| format!("an integer ≥ {min}"))
                            }
                            Setting::Positive => (!(x > 0.0)).then(|| "positive".to_string()),
                            Setting::NonNegative => (!(x >= 0.0)).then(|| "non-negative".to_string()),
                            Setting::Word(_) => None,
                        };
                        if let Some(b) = bad {
                            self.error(Diagnostic::error(
                                format!("`{k}` must be {b}, found {x}"),
                                e.span,
                                format!("must be {b}"),
                            ));
                            ok = false;
                            continue;
                        }
                        ir::SettingValue::Number(x)
                    }
                };
                out.push((k.to_string(), value, item.value.span()));
            }
        }
        // Cross-setting rules.
        let num = |name: &str| {
            out.iter().find(|s| s.0 == name).and_then(|s| match s.1 {
                ir::SettingValue::Number(x) => Some((x, s.2)),
                _ => None,
            })
        };
        if let (Some((pop, _)), Some((par, ps))) = (num("population"), num("parents")) {
            if par >= pop {
                self.error(
                    Diagnostic::error(
                        format!("{par} parents need a population larger than {pop}"),
                        ps,
                        "parents ≥ population",
                    )
                    .with_help("parents are chosen among the population: use fewer parents"),
                );
                ok = false;
            }
        }
        if num("block").is_some() && !args.iter().any(|a| a == "partial") {
            let s = num("block").map_or(sv.span, |b| b.1);
            self.error(Diagnostic::error("`block` applies to partial condensing only", s, "needs `qp(partial, …)`"));
            ok = false;
        }
        ok.then(|| ir::SolverSpec {
            kind: kind.to_string(),
            args,
            settings: out.into_iter().map(|(k, v, _)| (k, v)).collect(),
        })
    }
}
