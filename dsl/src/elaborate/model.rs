//! `model` blocks: declarations, free-form dynamics (`der` equations), and the assembly of a
//! mechanical model from its chain ([`super::chain`]), gravity and actuator.

use super::scope::{DefKind, DefState, Elab, Mode, ModelScope};
use super::suggest::unknown;
use super::units::{unit_scale, unit_text};
use super::value::{element_names, Shape, Value};
use crate::ast::{self, ModelStmt, Span};
use crate::diag::Diagnostic;
use crate::ir;
use ocp_cas::ExprId;
use rustc_hash::FxHashMap;

/// A `der` with the loop variables and iteration-local `let`s in force where it stands.
type PlacedDer<'a> = (&'a ast::Der, Vec<(&'a ast::Ident, f64)>, Vec<&'a ast::Binding>);

struct Decls<'a> {
    params: Vec<&'a ast::ParamItem>,
    ders: Vec<PlacedDer<'a>>,
    chain: Vec<&'a ast::Chain>,
    actuators: Vec<&'a ast::Actuator>,
    gravity: Vec<(&'a ast::Expr, Span)>,
    states: Vec<&'a ast::StateItem>,
}

impl<'a> Elab<'a> {
    pub(super) fn model(&mut self, m: &'a ast::Model) -> (ir::Model, ModelScope) {
        self.push_scope();
        self.param_values.clear();
        self.unit_scales.clear();
        let mut d = Decls {
            params: Vec::new(),
            ders: Vec::new(),
            chain: Vec::new(),
            actuators: Vec::new(),
            gravity: Vec::new(),
            states: Vec::new(),
        };
        let mut states = ir::VarList::default();
        let mut inputs = ir::VarList::default();
        let mut input_bounds = Vec::new();
        // Declarations first (names may be used before they are written).
        for st in &m.stmts {
            match st {
                ModelStmt::Const(bs) => {
                    for b in bs {
                        self.define(&b.name, DefKind::Const, DefState::Pending(&b.value));
                    }
                }
                ModelStmt::Let(bs) => {
                    for b in bs {
                        self.define(&b.name, DefKind::Let, DefState::Pending(&b.value));
                    }
                }
                ModelStmt::Param(ps) => {
                    for p in ps {
                        if let Some(u) = &p.unit {
                            self.unit_scales.insert(p.name.name.clone(), unit_scale(u));
                        }
                        if self.define_full(
                            &p.name,
                            DefKind::Param,
                            DefState::Pending(&p.value),
                            Some(DefState::Pending(&p.value)),
                        ) {
                            d.params.push(p);
                        }
                    }
                }
                ModelStmt::State(items) => d.states.extend(items.iter()),
                ModelStmt::Input(_) => {}
                ModelStmt::Der(der) => d.ders.push((der, Vec::new(), Vec::new())),
                ModelStmt::Gravity(e, s) => d.gravity.push((e, *s)),
                ModelStmt::Chain(c) => d.chain.push(c),
                ModelStmt::Actuator(a) => d.actuators.push(a),
                ModelStmt::For(_) => {}
            }
        }
        // States and inputs need constant sizes; declare them in order.
        for st in &m.stmts {
            match st {
                ModelStmt::State(items) => {
                    for it in items {
                        if let Some(v) = self.declare_vector(&it.name, it.shape.as_ref(), DefKind::State, &mut states) {
                            let _ = v;
                        }
                    }
                }
                ModelStmt::Input(items) => {
                    for it in items {
                        let Some(v) = self.declare_vector(&it.name, it.shape.as_ref(), DefKind::Input, &mut inputs)
                        else {
                            continue;
                        };
                        let n = v.elems().len();
                        let b = self.bounds(it.bounds.as_ref(), n, it.span, "for this declaration").unwrap_or(vec![
                            (
                                f64::NEG_INFINITY,
                                f64::INFINITY
                            );
                            n
                        ]);
                        input_bounds.extend(b);
                    }
                }
                _ => {}
            }
        }
        // Loops (unrolled with the loop variable as a constant).
        for st in &m.stmts {
            if let ModelStmt::For(f) = st {
                self.unroll_model_for(f, &[], &[], &mut d);
            }
        }
        // Parameters in declaration order.
        let mut params = Vec::new();
        let mut param_groups = Vec::new();
        for p in &d.params {
            let Some(v) = self.resolve_name(&p.name, Mode::Params, p.name.span) else { continue };
            let defaults = self.lookup_default_numbers(&p.name.name);
            let start = params.len();
            let names = element_names(&p.name.name, v.shape());
            for ((&e, name), x) in v.elems().iter().zip(names).zip(defaults) {
                let Some(sym) = self.ctx.as_sym(e) else { continue };
                params.push(ir::Param {
                    var: ir::Var { name, sym },
                    default: x,
                    unit: p.unit.as_ref().map(unit_text),
                    adaptive: p.adaptive.is_some(),
                });
            }
            param_groups.push(ir::Group {
                name: p.name.name.clone(),
                start,
                len: if v.shape() == Shape::Scalar { None } else { Some(params.len() - start) },
                span: p.name.span,
            });
        }
        let dynamics = if d.chain.is_empty() {
            for a in &d.actuators {
                self.error(
                    Diagnostic::error("an actuator needs a `chain` in the same model", a.span, "no chain to drive")
                        .with_help("free-form models write their inputs into `der` equations directly"),
                );
            }
            for (_, s) in &d.gravity {
                self.error(
                    Diagnostic::warning("`gravity` has no effect without a `chain`", *s, "ignored")
                        .with_help("in a free-form model write gravity into the `der` equations"),
                );
            }
            self.free_form(&d, &states)
        } else {
            match self.mechanism(m, &d, &mut states, &inputs) {
                Some(mech) => ir::Dynamics::Mechanical(Box::new(mech)),
                None => ir::Dynamics::FreeForm { rhs: Vec::new() },
            }
        };
        // Check every definition, used or not.
        self.resolve_all_in_scope(Mode::Dynamics);
        let scope = self.snapshot_scope();
        self.pop_scope();
        let model = ir::Model {
            name: m.name.name.clone(),
            span: m.span,
            states,
            inputs,
            input_bounds,
            params,
            param_groups,
            dynamics,
        };
        (model, scope)
    }

    fn lookup_default_numbers(&mut self, name: &str) -> Vec<f64> {
        let id = ast::Ident { name: name.to_string(), span: Span::default() };
        match self.resolve_default(&id, Span::default()) {
            Some(v) => v.numbers(&self.ctx).unwrap_or_default(),
            None => Vec::new(),
        }
    }

    /// Declares a state or input scalar/vector and appends its symbols to `list`.
    fn declare_vector(
        &mut self,
        name: &'a ast::Ident,
        shape: Option<&'a ast::Expr>,
        kind: DefKind,
        list: &mut ir::VarList,
    ) -> Option<Value> {
        let len = match shape {
            Some(e) => Some(self.const_count_in(e, "a length", 1, 10_000)?),
            None => None,
        };
        let shape = len.map_or(Shape::Scalar, Shape::Vector);
        let v = self.make_symbols(&name.name, shape);
        if !self.define(name, kind, DefState::Ready(v.clone())) {
            return None;
        }
        let start = list.len();
        for (&e, n) in v.elems().iter().zip(element_names(&name.name, shape)) {
            if let Some(sym) = self.ctx.as_sym(e) {
                list.vars.push(ir::Var { name: n, sym });
            }
        }
        list.groups.push(ir::Group { name: name.name.clone(), start, len, span: name.span });
        Some(v)
    }

    fn unroll_model_for(
        &mut self,
        f: &'a ast::ForBlock<ModelStmt>,
        outer: &[(&'a ast::Ident, f64)],
        outer_lets: &[&'a ast::Binding],
        d: &mut Decls<'a>,
    ) {
        let Some(range) = self.with_loop_vars(outer, outer_lets, |s| s.loop_range(&f.lo, &f.hi, f.inclusive)) else {
            return;
        };
        for i in range {
            let mut loops = outer.to_vec();
            loops.push((&f.var, i as f64));
            // `let`s in a loop body are local to the iteration and visible to its `der`s.
            let mut lets = outer_lets.to_vec();
            for st in &f.body {
                if let ModelStmt::Let(bs) = st {
                    lets.extend(bs.iter());
                }
            }
            for st in &f.body {
                match st {
                    ModelStmt::Der(der) => d.ders.push((der, loops.clone(), lets.clone())),
                    ModelStmt::For(inner) => self.unroll_model_for(inner, &loops, &lets, d),
                    _ => {}
                }
            }
        }
    }

    fn free_form(&mut self, d: &Decls<'a>, states: &ir::VarList) -> ir::Dynamics {
        let n = states.len();
        let mut rhs: Vec<Option<(ExprId, Span)>> = vec![None; n];
        // States whose `der` was written but failed: no second "missing" error for them.
        let mut attempted = vec![false; n];
        for (der, loops, lets) in &d.ders {
            self.with_loop_vars(loops, lets, |el| el.der(der, states, &mut rhs, &mut attempted));
        }
        let zero = self.ctx.zero();
        for g in &states.groups {
            let missing: Vec<String> =
                g.range().filter(|&i| rhs[i].is_none() && !attempted[i]).map(|i| states.vars[i].name.clone()).collect();
            if !missing.is_empty() {
                let what = if g.len.is_some() { format!(" (elements {})", missing.join(", ")) } else { String::new() };
                self.error(
                    Diagnostic::error(
                        format!("state `{}` has no `der` equation{what}", g.name),
                        g.span,
                        "declared here",
                    )
                    .with_help(format!("add `der {} = …`", missing[0])),
                );
            }
        }
        ir::Dynamics::FreeForm { rhs: rhs.into_iter().map(|r| r.map_or(zero, |r| r.0)).collect() }
    }

    fn der(
        &mut self,
        der: &'a ast::Der,
        states: &ir::VarList,
        rhs: &mut [Option<(ExprId, Span)>],
        attempted: &mut [bool],
    ) {
        let name = &der.target;
        let Some(group) = states.group(&name.name).cloned() else {
            match self.lookup_def(&name.name).map(|d| (d.kind, d.span)) {
                Some((k, s)) => self.error(
                    Diagnostic::error(
                        format!("`der` needs a state, but `{}` is {}", name.name, k.with_article()),
                        name.span,
                        "not a state",
                    )
                    .with_note(s, "defined here"),
                ),
                None => {
                    let known: Vec<&str> = states.groups.iter().map(|g| g.name.as_str()).collect();
                    self.error(unknown("state", name, &known));
                }
            }
            return;
        };
        let targets: Vec<usize> = match (&der.index, group.len) {
            (None, _) => group.range().collect(),
            (Some(ie), Some(len)) => {
                let Some(k) = self.const_f64(ie, "an index") else { return };
                if k.fract() != 0.0 || k < 0.0 || k as usize >= len {
                    self.error(
                        Diagnostic::error(
                            format!("index {k} is out of range for state `{}` of length {len}", name.name),
                            ie.span,
                            format!("must be 0..{len}"),
                        )
                        .with_help("indices are 0-based"),
                    );
                    return;
                }
                vec![group.start + k as usize]
            }
            (Some(ie), None) => {
                self.error(Diagnostic::error(
                    format!("state `{}` is a scalar and cannot be indexed", name.name),
                    ie.span,
                    "not a vector",
                ));
                return;
            }
        };
        for &i in &targets {
            attempted[i] = true;
        }
        let Some(v) = self.eval(&der.value, Mode::Dynamics) else { return };
        let ok = match v.shape() {
            Shape::Scalar => targets.len() == 1 || der.index.is_some(),
            Shape::Vector(m) => m == targets.len() && (group.len.is_some() && der.index.is_none()),
            Shape::Matrix(..) => false,
        };
        if !ok {
            let want = if targets.len() == 1 {
                "a scalar".to_string()
            } else {
                format!("a vector of length {}", targets.len())
            };
            self.error(Diagnostic::error(
                format!("`der {}` needs {want}, found {}", name.name, v.shape()),
                der.value.span,
                "wrong shape",
            ));
            return;
        }
        for (k, &i) in targets.iter().enumerate() {
            if let Some((_, first)) = rhs[i] {
                self.error(
                    Diagnostic::error(
                        format!("`{}` has two `der` equations", states.vars[i].name),
                        der.span,
                        "second equation",
                    )
                    .with_note(first, "first equation"),
                );
                return;
            }
            let e = if v.elems().len() == 1 { v.elems()[0] } else { v.elems()[k] };
            rhs[i] = Some((e, der.span));
        }
    }

    fn mechanism(
        &mut self,
        m: &'a ast::Model,
        d: &Decls<'a>,
        states: &mut ir::VarList,
        inputs: &ir::VarList,
    ) -> Option<ir::Mechanism> {
        if d.chain.len() > 1 {
            self.error(
                Diagnostic::error("a model has at most one `chain`", d.chain[1].span, "second chain")
                    .with_note(d.chain[0].span, "first chain"),
            );
        }
        for s in &d.states {
            self.error(
                Diagnostic::error("`state` cannot be combined with a `chain`", s.span, "unsupported combination")
                    .with_help(
                        "a mechanical model's states are q, qd (and p for pressure actuators), created from the chain",
                    ),
            );
        }
        for (der, _, _) in &d.ders {
            self.error(
                Diagnostic::error("`der` cannot be combined with a `chain`", der.span, "unsupported combination")
                    .with_help("the equations of motion of a chain are derived from its elements"),
            );
        }
        let chain = d.chain[0];
        let (convention, elements, dof) = self.chain(chain)?;
        let gravity = match d.gravity.first() {
            Some((e, _)) => {
                let v = self.eval(e, Mode::Params)?;
                match v {
                    Value::Vector(g) if g.len() == 3 => [g[0], g[1], g[2]],
                    other => {
                        self.error(Diagnostic::error(
                            format!("gravity must be a vector of length 3, found {}", other.shape()),
                            e.span,
                            "wrong shape",
                        ));
                        return None;
                    }
                }
            }
            None => {
                let z = self.ctx.zero();
                [z, z, self.ctx.float(-9.81)]
            }
        };
        // Implicit states q, qd (and p below).
        let span = chain.span;
        let q = ast::Ident { name: "q".into(), span };
        let qd = ast::Ident { name: "qd".into(), span };
        self.declare_implicit(&q, dof, states);
        self.declare_implicit(&qd, dof, states);
        let actuation = match d.actuators.as_slice() {
            [] => {
                self.error(
                    Diagnostic::error(
                        format!("model `{}` has a chain but no actuator", m.name.name),
                        chain.span,
                        "nothing drives this chain",
                    )
                    .with_help("add e.g. `input tau[n]` and `actuator torque(tau)`"),
                );
                return None;
            }
            [a] => self.actuator(a, dof, states, inputs)?,
            [a, b, ..] => {
                self.error(
                    Diagnostic::error("a model has at most one actuator", b.span, "second actuator")
                        .with_note(a.span, "first actuator"),
                );
                return None;
            }
        };
        Some(ir::Mechanism { convention, elements, gravity, dof, actuation })
    }

    fn declare_implicit(&mut self, name: &ast::Ident, n: usize, states: &mut ir::VarList) {
        let v = self.make_symbols(&name.name, Shape::Vector(n));
        if !self.define(name, DefKind::State, DefState::Ready(v.clone())) {
            return;
        }
        let start = states.len();
        for (&e, nm) in v.elems().iter().zip(element_names(&name.name, Shape::Vector(n))) {
            if let Some(sym) = self.ctx.as_sym(e) {
                states.vars.push(ir::Var { name: nm, sym });
            }
        }
        states.groups.push(ir::Group { name: name.name.clone(), start, len: Some(n), span: name.span });
    }

    fn actuator(
        &mut self,
        a: &'a ast::Actuator,
        dof: usize,
        states: &mut ir::VarList,
        inputs: &ir::VarList,
    ) -> Option<ir::Actuation> {
        let Some(input) = inputs.group(&a.input.name).cloned() else {
            let known: Vec<&str> = inputs.groups.iter().map(|g| g.name.as_str()).collect();
            self.error(unknown("input", &a.input, &known));
            return None;
        };
        let size_error = |el: &mut Self, want: usize, what: &str| {
            el.error(
                Diagnostic::error(
                    format!("input `{}` has {} element(s), but {what} needs {want}", input.name, input.size()),
                    a.input.span,
                    format!("needs {want}"),
                )
                .with_note(input.span, "declared here")
                .with_help(format!("declare `input {}[{want}]`", input.name)),
            );
        };
        static EMPTY: ast::Props = ast::Props { items: Vec::new(), span: Span { start: 0, end: 0 } };
        let props = a.props.as_ref().unwrap_or(&EMPTY);
        match a.kind {
            ast::ActuatorKind::Torque => {
                if !props.items.is_empty() {
                    self.error(Diagnostic::error(
                        "a torque actuator takes no settings",
                        props.span,
                        "unexpected settings",
                    ));
                }
                if input.size() != dof {
                    size_error(self, dof, "a torque actuator of this chain");
                    return None;
                }
                Some(ir::Actuation::Torque { input })
            }
            ast::ActuatorKind::Impedance => {
                let p = self.props(props, &["kp", "kd"], "an impedance actuator")?;
                if input.size() != dof {
                    size_error(self, dof, "an impedance actuator of this chain");
                    return None;
                }
                let kp = self.gains(&p, "kp", dof, a.span)?;
                let kd = self.gains(&p, "kd", dof, a.span)?;
                Some(ir::Actuation::Impedance { input, kp, kd })
            }
            ast::ActuatorKind::Pressure => {
                let p = self.props(props, &["chambers", "fill_rate", "torque_map", "range"], "a pressure actuator")?;
                let Some((km, kspan)) = p.get("torque_map").cloned() else {
                    self.error(
                        Diagnostic::error("a pressure actuator needs `torque_map`", a.span, "`torque_map` is missing")
                            .with_help("K_prs maps chamber pressures to joint torques (dof × chambers)"),
                    );
                    return None;
                };
                let chambers = match p.get("chambers") {
                    Some((v, s)) => {
                        let x = v.numbers(&self.ctx).and_then(|n| (n.len() == 1).then(|| n[0]));
                        match x {
                            Some(x) if x >= 1.0 && x.fract() == 0.0 => x as usize,
                            _ => {
                                self.error(Diagnostic::error(
                                    "`chambers` must be a positive integer constant",
                                    *s,
                                    "bad count",
                                ));
                                return None;
                            }
                        }
                    }
                    None => match km.shape() {
                        Shape::Matrix(_, c) => c,
                        _ => input.size(),
                    },
                };
                let map = match km {
                    Value::Matrix { rows, cols, data } if rows == dof && cols == chambers => data,
                    Value::Vector(data) if dof == 1 && data.len() == chambers => data,
                    other => {
                        self.error(Diagnostic::error(
                            format!("`torque_map` must be {dof}×{chambers} (dof × chambers), found {}", other.shape()),
                            kspan,
                            "wrong shape",
                        ));
                        return None;
                    }
                };
                if input.size() != chambers {
                    size_error(self, chambers, "a pressure actuator with this many chambers");
                    return None;
                }
                let fill_rate = self.gains(&p, "fill_rate", chambers, a.span)?;
                for &f in &fill_rate {
                    if !(self.value_at_defaults(f) > 0.0) {
                        let s = p.get("fill_rate").map_or(a.span, |x| x.1);
                        self.error(Diagnostic::error("`fill_rate` must be positive", s, "must be > 0"));
                        return None;
                    }
                }
                let range = match p.get("range") {
                    Some((v, s)) => match v.numbers(&self.ctx) {
                        Some(n) if n.len() == 2 && n[0] <= n[1] => (n[0], n[1]),
                        _ => {
                            self.error(Diagnostic::error(
                                "`range` must be a constant [lo, hi] with lo ≤ hi",
                                *s,
                                "bad range",
                            ));
                            return None;
                        }
                    },
                    None => (f64::NEG_INFINITY, f64::INFINITY),
                };
                let pid = ast::Ident { name: "p".into(), span: a.span };
                let start = states.len();
                self.declare_implicit(&pid, chambers, states);
                let state = ir::Group { name: "p".into(), start, len: Some(chambers), span: a.span };
                Some(ir::Actuation::Pressure { input, state, fill_rate, torque_map: map, range })
            }
        }
    }

    fn gains(&mut self, p: &FxHashMap<String, (Value, Span)>, key: &str, n: usize, span: Span) -> Option<Vec<ExprId>> {
        let Some((v, s)) = p.get(key).cloned() else {
            self.error(Diagnostic::error(format!("`{key}` is missing"), span, format!("needs `{key}`")));
            return None;
        };
        match v {
            Value::Scalar(x) => Some(vec![x; n]),
            Value::Vector(x) if x.len() == n => Some(x),
            Value::Matrix { rows, cols, data } if rows == n && cols == n => {
                let off_diagonal = (0..n * n).any(|k| k / n != k % n && !self.ctx.is_zero(data[k]));
                if off_diagonal {
                    self.error(
                        Diagnostic::error(format!("`{key}` must be diagonal"), s, "has off-diagonal entries")
                            .with_help("joint gains act per coordinate; give a vector of diagonal gains"),
                    );
                    return None;
                }
                Some((0..n).map(|i| data[i * n + i]).collect())
            }
            other => {
                self.error(Diagnostic::error(
                    format!(
                        "`{key}` must be a scalar, a vector of length {n} or a diagonal {n}×{n} matrix, found {}",
                        other.shape()
                    ),
                    s,
                    "wrong shape",
                ));
                None
            }
        }
    }
}
