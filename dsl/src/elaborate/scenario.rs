//! `scenario` blocks: simulation settings for a problem.

use super::scope::{DefKind, DefState, Elab, Mode, ModelScope, ProblemScope};
use super::suggest::unknown;
use super::value::{Shape, Value};
use crate::ast::{self, RateKind, ScenarioStmt, Span};
use crate::diag::Diagnostic;
use crate::ir;

impl<'a> Elab<'a> {
    pub(super) fn scenario(
        &mut self,
        s: &'a ast::Scenario,
        problem_index: usize,
        problem: &ir::Problem,
        model: &ir::Model,
        pscope: &ProblemScope,
        mscope: &ModelScope,
    ) -> Option<ir::Scenario> {
        self.enter_model_scope(mscope);
        self.enter_names(&pscope.names);
        let t = self.ctx.symbol("t");
        let time = self.ctx.as_sym(t).expect("symbol");
        let tid = ast::Ident { name: "t".into(), span: s.name.span };
        if self.lookup_def("t").is_none() {
            self.define(&tid, DefKind::Time, DefState::Ready(Value::Scalar(t)));
        }
        let mut duration = None;
        let mut initial_state = vec![0.0; model.states.len()];
        let mut schedule = Vec::new();
        let mut mismatch = Vec::new();
        let mut disturbances = Vec::new();
        let mut joint_torques = Vec::new();
        let mut noise = Vec::new();
        let mut control_rate = None;
        let mut plant_rate = None;
        let mut seed = 0u64;
        // `duration`, the rates and `seed` at most once each, as a problem's statements.
        let mut given: Vec<(&'static str, Span)> = Vec::new();
        for st in &s.stmts {
            let what = match st {
                ScenarioStmt::Duration(_, span) => Some(("duration", *span)),
                ScenarioStmt::Rate(RateKind::Control, _, span) => Some(("control_rate", *span)),
                ScenarioStmt::Rate(RateKind::Plant, _, span) => Some(("plant_rate", *span)),
                ScenarioStmt::Seed(_, span) => Some(("seed", *span)),
                _ => None,
            };
            let Some((what, span)) = what else { continue };
            if let Some(&(_, first)) = given.iter().find(|(w, _)| *w == what) {
                self.error(
                    Diagnostic::error(format!("`{what}` is given twice"), span, "second time")
                        .with_note(first, "first time")
                        .with_help(
                            "a scenario states each of duration, control_rate, plant_rate and seed at most once",
                        ),
                );
            } else {
                given.push((what, span));
            }
        }
        for st in &s.stmts {
            if let ScenarioStmt::Duration(e, _) = st {
                duration = self.positive(e, "the duration");
            }
        }
        if !s.stmts.iter().any(|st| matches!(st, ScenarioStmt::Duration(..))) {
            self.error(
                Diagnostic::error(
                    format!("scenario `{}` has no `duration`", s.name.name),
                    s.name.span,
                    "missing `duration`",
                )
                .with_help("add e.g. `duration 10` (seconds)"),
            );
        }
        for st in &s.stmts {
            match st {
                ScenarioStmt::Duration(..) => {}
                ScenarioStmt::Initial(bs) => {
                    for b in bs {
                        if let Some((range, vals)) = self.group_values(&b.name, &b.value, &model.states, "state") {
                            for (i, x) in range.zip(vals) {
                                initial_state[i] = x;
                            }
                        }
                    }
                }
                ScenarioStmt::At(te, bs, _) => {
                    let Some(tv) = self.const_f64(te, "a time") else { continue };
                    if let Some(d) = duration {
                        if !(0.0..=d).contains(&tv) {
                            self.error(Diagnostic::error(
                                format!("time {tv} s is outside the scenario's duration [0, {d}] s"),
                                te.span,
                                "outside the run",
                            ));
                            continue;
                        }
                    }
                    let refs = ir::VarList {
                        vars: problem.references.iter().map(|p| p.var.clone()).collect(),
                        groups: problem.reference_groups.clone(),
                    };
                    let mut sets = Vec::new();
                    for b in bs {
                        if let Some((range, vals)) = self.group_values(&b.name, &b.value, &refs, "reference") {
                            sets.extend(range.zip(vals));
                        }
                    }
                    if let Some((last, _)) = schedule.last() {
                        if tv < *last {
                            self.error(Diagnostic::error(
                                "goal schedule times must increase",
                                te.span,
                                format!("earlier than {last} s"),
                            ));
                        }
                    }
                    schedule.push((tv, sets));
                }
                ScenarioStmt::Mismatch(scales) => {
                    for sc in scales {
                        let Some(f) = self.positive(&sc.factor, "a mismatch factor") else { continue };
                        let Some(g) = model.param_groups.iter().find(|g| g.name == sc.name.name) else {
                            let known: Vec<&str> = model.param_groups.iter().map(|g| g.name.as_str()).collect();
                            self.error(unknown("parameter", &sc.name, &known));
                            continue;
                        };
                        mismatch.extend(g.range().map(|i| (i, f)));
                    }
                }
                ScenarioStmt::Disturbance(bs) => {
                    for b in bs {
                        // A mechanical model's joint positions (the first state group) take a
                        // generalized-force disturbance; everything else names an input.
                        let joints = match &model.dynamics {
                            ir::Dynamics::Mechanical(_) => {
                                model.states.groups.first().filter(|g| g.name == b.name.name).cloned()
                            }
                            ir::Dynamics::FreeForm { .. } => None,
                        };
                        let (g, on_joints) = match (model.inputs.group(&b.name.name).cloned(), joints) {
                            (Some(g), _) => (g, false),
                            (None, Some(g)) => (g, true),
                            (None, None) => {
                                let mut known: Vec<&str> =
                                    model.inputs.groups.iter().map(|g| g.name.as_str()).collect();
                                if let ir::Dynamics::Mechanical(_) = &model.dynamics {
                                    known.extend(model.states.groups.first().map(|g| g.name.as_str()));
                                }
                                self.error(unknown("input", &b.name, &known).with_help(
                                    "a disturbance is added to a model input, or (mechanical models) is a \
                                     generalized force on the joints named by their position state",
                                ));
                                continue;
                            }
                        };
                        let Some(v) = self.eval(&b.value, Mode::Time) else { continue };
                        let ok = v.shape() == Shape::Scalar || v.shape() == Shape::Vector(g.size());
                        if !ok {
                            let what = if on_joints { "joint group" } else { "input" };
                            self.error(Diagnostic::error(
                                format!("{what} `{}` has {} element(s), found {}", g.name, g.size(), v.shape()),
                                b.value.span,
                                "wrong shape",
                            ));
                            continue;
                        }
                        for (k, i) in g.range().enumerate() {
                            let e = if v.elems().len() == 1 { v.elems()[0] } else { v.elems()[k] };
                            if on_joints {
                                joint_torques.push((i, e));
                            } else {
                                disturbances.push((i, e));
                            }
                        }
                    }
                }
                ScenarioStmt::Noise(bs) => {
                    for b in bs {
                        if let Some((range, vals)) = self.group_values(&b.name, &b.value, &model.states, "state") {
                            for (i, x) in range.zip(vals) {
                                if x < 0.0 {
                                    self.error(Diagnostic::error(
                                        format!("noise standard deviation must not be negative, found {x}"),
                                        b.value.span,
                                        "negative",
                                    ));
                                    break;
                                }
                                noise.push((i, x));
                            }
                        }
                    }
                }
                ScenarioStmt::Rate(kind, e, _) => {
                    let r = self.positive(e, "a rate");
                    match kind {
                        RateKind::Control => control_rate = r,
                        RateKind::Plant => plant_rate = r,
                    }
                }
                ScenarioStmt::Seed(e, _) => {
                    if let Some(x) = self.const_f64(e, "the seed") {
                        if x < 0.0 || x.fract() != 0.0 || x > 9.0e15 {
                            self.error(Diagnostic::error(
                                format!("the seed must be a non-negative integer, found {x}"),
                                e.span,
                                "bad seed",
                            ));
                        } else {
                            seed = x as u64;
                        }
                    }
                }
            }
        }
        self.pop_scope();
        let control_rate = control_rate.unwrap_or(1.0 / problem.step);
        let plant_rate = plant_rate.unwrap_or(1000.0);
        if control_rate > plant_rate {
            self.error(Diagnostic::warning(
                format!(
                    "the controller ({control_rate} Hz) runs faster than the plant is integrated ({plant_rate} Hz)"
                ),
                s.name.span,
                "check the rates",
            ));
        }
        Some(ir::Scenario {
            name: s.name.name.clone(),
            span: s.span,
            problem: problem_index,
            duration: duration?,
            initial_state,
            schedule,
            mismatch,
            disturbances,
            joint_torques,
            time,
            noise,
            control_rate,
            plant_rate,
            seed,
        })
    }

    fn positive(&mut self, e: &'a ast::Expr, what: &str) -> Option<f64> {
        let x = self.const_f64(e, what)?;
        if x > 0.0 && x.is_finite() {
            Some(x)
        } else {
            self.error(Diagnostic::error(format!("{what} must be positive, found {x}"), e.span, "must be > 0"));
            None
        }
    }

    /// The index range of group `name` in `list` and constant values for it (a scalar broadcasts).
    fn group_values(
        &mut self,
        name: &ast::Ident,
        value: &'a ast::Expr,
        list: &ir::VarList,
        what: &str,
    ) -> Option<(std::ops::Range<usize>, Vec<f64>)> {
        let Some(g) = list.group(&name.name).cloned() else {
            let known: Vec<&str> = list.groups.iter().map(|g| g.name.as_str()).collect();
            self.error(unknown(what, name, &known));
            return None;
        };
        let vals = self.const_values_for(value, g.size())?;
        let _: Span = g.span;
        Some((g.range(), vals))
    }

    fn const_values_for(&mut self, e: &'a ast::Expr, n: usize) -> Option<Vec<f64>> {
        self.const_values(e, n)
    }
}
