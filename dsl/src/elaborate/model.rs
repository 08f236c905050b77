//! `model` blocks: declarations, free-form dynamics, and the structure of mechanical chains.

use super::value::{Shape, Value};
use super::{closest, DefKind, DefState, Elab, Mode, ModelScope};
use crate::ast::{self, ChainItem, ElemKind, ModelStmt, PropValue, Span};
use crate::diag::{join_or, Diagnostic};
use crate::ir;
use crate::keywords;
use ocp_cas::ExprId;
use rustc_hash::FxHashMap;

/// Scale factor to SI of a written unit.
pub(crate) fn unit_scale(u: &ast::Unit) -> f64 {
    let mut s = 1.0f64;
    for a in &u.atoms {
        let f: f64 = match a.name.as_str() {
            "mm" => 1e-3,
            "cm" => 1e-2,
            "ms" => 1e-3,
            "deg" => std::f64::consts::PI / 180.0,
            "kPa" => 1e3,
            "MPa" => 1e6,
            "bar" => 1e5,
            _ => 1.0,
        };
        let f = f.powi(a.exp);
        s = if a.divide { s / f } else { s * f };
    }
    s
}

/// The unit as text, e.g. `kg*m^2`.
pub(crate) fn unit_text(u: &ast::Unit) -> String {
    let mut out = String::new();
    for (i, a) in u.atoms.iter().enumerate() {
        if i > 0 {
            out.push(if a.divide { '/' } else { '*' });
        }
        out.push_str(&a.name);
        if a.exp != 1 {
            out.push_str(&format!("^{}", a.exp));
        }
    }
    out
}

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

    /// The names of the current scope with their resolved values.
    pub(super) fn snapshot_scope(&self) -> ModelScope {
        let mut names = Vec::new();
        if let Some(s) = self.scopes.last() {
            for (k, d) in s {
                if let DefState::Ready(v) = &d.state {
                    names.push((k.clone(), d.kind, d.span, v.clone()));
                }
            }
        }
        names.sort_by_key(|n| n.2.start);
        ModelScope { names, param_values: self.param_values.clone(), unit_scales: self.unit_scales.clone() }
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

    /// Bounds `[lo, hi]` for `n` scalars (scalar bounds apply to every element).
    pub(crate) fn bounds(
        &mut self,
        b: Option<&'a (ast::Expr, ast::Expr)>,
        n: usize,
        span: Span,
        note: &str,
    ) -> Option<Vec<(f64, f64)>> {
        let Some((lo, hi)) = b else { return Some(vec![(f64::NEG_INFINITY, f64::INFINITY); n]) };
        let l = self.const_values(lo, n)?;
        let h = self.const_values(hi, n)?;
        let mut out = Vec::with_capacity(n);
        for (i, (a, b)) in l.into_iter().zip(h).enumerate() {
            if let Some((x, e)) = [(a, lo), (b, hi)].into_iter().find(|(x, _)| !x.is_finite()) {
                let which = if n > 1 { format!(" (element {i})") } else { String::new() };
                self.error(
                    Diagnostic::error(format!("bound {x} is not a finite number{which}"), e.span, "not finite")
                        .with_note(span, note.to_string())
                        .with_help("leave a side unbounded by writing no bounds, or give a finite number"),
                );
                return None;
            }
            if a > b {
                let which = if n > 1 { format!(" (element {i})") } else { String::new() };
                self.error(
                    Diagnostic::error(
                        format!("lower bound {a} is above upper bound {b}{which}"),
                        lo.span.to(hi.span),
                        "empty interval",
                    )
                    .with_note(span, note.to_string())
                    .with_help("write bounds as [lower, upper]"),
                );
                return None;
            }
            out.push((a, b));
        }
        Some(out)
    }

    /// A constant scalar (broadcast) or vector of length `n`.
    pub(crate) fn const_values(&mut self, e: &'a ast::Expr, n: usize) -> Option<Vec<f64>> {
        let v = self.eval(e, Mode::Const)?;
        let Some(nums) = v.numbers(&self.ctx) else {
            self.error(Diagnostic::error("bounds must be constants", e.span, "not constant"));
            return None;
        };
        match v.shape() {
            Shape::Scalar => Some(vec![nums[0]; n]),
            Shape::Vector(m) if m == n => Some(nums),
            s => {
                self.error(Diagnostic::error(
                    format!("expected a scalar or a vector of length {n}, found {s}"),
                    e.span,
                    "wrong shape",
                ));
                None
            }
        }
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

    /// The integer values of a loop range (at most 10,000).
    pub(crate) fn loop_range(&mut self, lo: &'a ast::Expr, hi: &'a ast::Expr, inclusive: bool) -> Option<Vec<i64>> {
        let a = self.const_f64(lo, "a loop bound")?;
        let b = self.const_f64(hi, "a loop bound")?;
        if a.fract() != 0.0 || b.fract() != 0.0 {
            self.error(Diagnostic::error("loop bounds must be integers", lo.span.to(hi.span), "not integers"));
            return None;
        }
        let end = b + if inclusive { 1.0 } else { 0.0 };
        if end - a > 10_000.0 || a.abs() > 1e9 || end.abs() > 1e9 {
            self.error(Diagnostic::error(
                "a loop may run at most 10,000 times",
                lo.span.to(hi.span),
                "too many iterations",
            ));
            return None;
        }
        Some((a as i64..end as i64).collect())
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
                super::Def { kind: DefKind::LoopVar, span: id.span, state: DefState::Ready(v), default: None },
            );
        }
        for b in lets {
            self.define(&b.name, DefKind::Let, DefState::Pending(&b.value));
        }
        let r = f(self);
        self.pop_scope();
        r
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
                    self.error(super::unknown("state", name, &known));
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
        let convention = match chain.convention.as_ref().map(|c| c.0.as_str()) {
            Some("modified") => ir::DhConvention::Modified,
            _ => ir::DhConvention::Standard,
        };
        let mut elements = Vec::new();
        let errors_before = self.diags.iter().filter(|d| d.is_error()).count();
        for item in &chain.items {
            self.chain_item(item, &[], &mut elements);
        }
        if self.diags.iter().filter(|d| d.is_error()).count() > errors_before {
            return None;
        }
        let dof: usize = elements.iter().map(ir::Element::dof).sum();
        if dof == 0 {
            self.error(
                Diagnostic::error("the chain has no joint", chain.span, "no degrees of freedom")
                    .with_help(format!("add {} elements", join_or(&keywords::elem_kind_words(true)))),
            );
            return None;
        }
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

    fn chain_item(&mut self, item: &'a ChainItem, loops: &[(&'a ast::Ident, f64)], out: &mut Vec<ir::Element>) {
        match item {
            ChainItem::Elem(e) => {
                if let Some(el) = self.with_loop_vars(loops, &[], |s| s.chain_elem(e)) {
                    out.push(el);
                }
            }
            ChainItem::For(f) => {
                let Some(range) = self.with_loop_vars(loops, &[], |s| s.loop_range(&f.lo, &f.hi, f.inclusive)) else {
                    return;
                };
                for i in range {
                    let mut inner = loops.to_vec();
                    inner.push((&f.var, i as f64));
                    for it in &f.body {
                        self.chain_item(it, &inner, out);
                    }
                }
            }
        }
    }

    fn chain_elem(&mut self, e: &'a ast::ChainElem) -> Option<ir::Element> {
        let (what, keys, required): (&str, &[&str], &[&str]) = match e.kind {
            ElemKind::Revolute | ElemKind::Prismatic | ElemKind::Fixed => {
                ("a DH joint", &["a", "alpha", "d", "theta", "mass", "com", "inertia", "damping", "spring"], &[])
            }
            ElemKind::Continuum => (
                "a continuum joint",
                &["height", "radius", "mass", "spring", "damping", "quadrature"],
                &["height", "radius", "mass"],
            ),
            ElemKind::Rigid => ("a rigid link", &["length", "mass", "radius", "com", "inertia"], &["length"]),
        };
        let props = self.props(&e.props, keys, what)?;
        for r in required {
            if !props.contains_key(*r) {
                self.error(
                    Diagnostic::error(format!("{what} needs `{r}`"), e.span, format!("`{r}` is missing"))
                        .with_help(format!("add `{r} = …` to the braces")),
                );
                return None;
            }
        }
        let name = e.name.as_ref().map(|n| n.name.clone());
        let zero = self.ctx.zero();
        let scalar = |el: &mut Self, key: &str, min: Bound| -> Option<ExprId> {
            match props.get(key) {
                None => Some(el.ctx.zero()),
                Some((v, span)) => el.checked_scalar(v.clone(), *span, key, min),
            }
        };
        let mass =
            scalar(self, "mass", if e.kind == ElemKind::Continuum { Bound::Positive } else { Bound::NonNegative })?;
        let damping = scalar(self, "damping", Bound::WarnNegative)?;
        let spring = scalar(self, "spring", Bound::WarnNegative)?;
        match e.kind {
            ElemKind::Continuum => {
                let height = scalar(self, "height", Bound::Positive)?;
                let radius = scalar(self, "radius", Bound::Positive)?;
                let quadrature = match props.get("quadrature") {
                    None => None,
                    Some((v, span)) => match v.numbers(&self.ctx).as_deref() {
                        Some([n]) if n.fract() == 0.0 && (1.0..=256.0).contains(n) => Some(*n as usize),
                        _ => {
                            self.error(
                                Diagnostic::error(
                                    "`quadrature` must be a constant integer from 1 to 256",
                                    *span,
                                    "bad node count",
                                )
                                .with_help(
                                    "the number of Gauss–Legendre nodes along the spine, e.g. `quadrature = 16`",
                                ),
                            );
                            return None;
                        }
                    },
                };
                Some(ir::Element::Continuum { name, height, radius, mass, spring, damping, quadrature })
            }
            ElemKind::Rigid => {
                let length = scalar(self, "length", Bound::NonNegative)?;
                let radius = scalar(self, "radius", Bound::NonNegative)?;
                let com = match props.get("com") {
                    Some((v, s)) => self.vec3(v.clone(), *s, "com")?,
                    None => {
                        let half = self.ctx.rational(1, 2);
                        [zero, zero, self.ctx.mul2(half, length)]
                    }
                };
                let inertia = match props.get("inertia") {
                    Some((v, s)) => self.inertia(v.clone(), *s)?,
                    None => {
                        // Uniform solid cylinder about its centre, axis along z.
                        let r2 = self.ctx.powi(radius, 2);
                        let l2 = self.ctx.powi(length, 2);
                        let three = self.ctx.int(3);
                        let t = self.ctx.mul2(three, r2);
                        let s = self.ctx.add2(t, l2);
                        let twelfth = self.ctx.rational(1, 12);
                        let ixx = self.ctx.mul(&[twelfth, mass, s]);
                        let half = self.ctx.rational(1, 2);
                        let izz = self.ctx.mul(&[half, mass, r2]);
                        [ixx, zero, zero, zero, ixx, zero, zero, zero, izz]
                    }
                };
                Some(ir::Element::Rigid { name, length, body: ir::Body { mass, com, inertia } })
            }
            kind => {
                let row = ir::DhRow {
                    a: scalar(self, "a", Bound::Any)?,
                    alpha: scalar(self, "alpha", Bound::Any)?,
                    d: scalar(self, "d", Bound::Any)?,
                    theta: scalar(self, "theta", Bound::Any)?,
                };
                let com = match props.get("com") {
                    Some((v, s)) => self.vec3(v.clone(), *s, "com")?,
                    None => [zero; 3],
                };
                let inertia = match props.get("inertia") {
                    Some((v, s)) => self.inertia(v.clone(), *s)?,
                    None => [zero; 9],
                };
                let kind = match kind {
                    ElemKind::Prismatic => ir::JointKind::Prismatic,
                    ElemKind::Fixed => ir::JointKind::Fixed,
                    _ => ir::JointKind::Revolute,
                };
                Some(ir::Element::Dh { name, kind, row, body: ir::Body { mass, com, inertia }, damping, spring })
            }
        }
    }

    /// Evaluates a property block against its known keys.
    pub(crate) fn props(
        &mut self,
        p: &'a ast::Props,
        keys: &[&str],
        what: &str,
    ) -> Option<FxHashMap<String, (Value, Span)>> {
        let mut out: FxHashMap<String, (Value, Span)> = FxHashMap::default();
        let mut seen: FxHashMap<String, Span> = FxHashMap::default();
        let mut ok = true;
        for item in &p.items {
            let k = &item.key.name;
            if !keys.contains(&k.as_str()) {
                let d = Diagnostic::error(format!("unknown property `{k}` for {what}"), item.key.span, "unknown key");
                let d = match closest(k, keys) {
                    Some(s) => d.with_help(format!("did you mean `{s}`? valid keys: {}", keys.join(", "))),
                    None => d.with_help(format!("valid keys: {}", keys.join(", "))),
                };
                self.error(d);
                ok = false;
                continue;
            }
            if let Some(first) = seen.get(k) {
                self.error(
                    Diagnostic::error(format!("property `{k}` is given twice"), item.key.span, "second value")
                        .with_note(*first, "first value"),
                );
                ok = false;
                continue;
            }
            seen.insert(k.clone(), item.key.span);
            match &item.value {
                PropValue::Expr(e) => match self.eval(e, Mode::Params) {
                    Some(v) => {
                        out.insert(k.clone(), (v, e.span));
                    }
                    None => ok = false,
                },
                PropValue::Word(w, s) => {
                    self.error(Diagnostic::error(format!("`{k}` needs a number, found `{w}`"), *s, "not a number"));
                    ok = false;
                }
            }
        }
        ok.then_some(out)
    }

    fn checked_scalar(&mut self, v: Value, span: Span, key: &str, min: Bound) -> Option<ExprId> {
        let Some(x) = v.scalar() else {
            self.error(Diagnostic::error(
                format!("`{key}` must be a scalar, found {}", v.shape()),
                span,
                "not a scalar",
            ));
            return None;
        };
        let at = self.value_at_defaults(x);
        let bad = match min {
            Bound::Any => None,
            Bound::Positive if !(at > 0.0) => Some("must be positive"),
            Bound::NonNegative if !(at >= 0.0) => Some("must not be negative"),
            Bound::WarnNegative if at < 0.0 => {
                self.error(
                    Diagnostic::warning(format!("`{key}` is negative ({at})"), span, "negative value")
                        .with_help("a negative damping or stiffness feeds energy into the system"),
                );
                None
            }
            _ => None,
        };
        if let Some(msg) = bad {
            self.error(Diagnostic::error(format!("`{key}` {msg}, found {at}"), span, msg.to_string()));
            return None;
        }
        Some(x)
    }

    fn vec3(&mut self, v: Value, span: Span, key: &str) -> Option<[ExprId; 3]> {
        match v {
            Value::Vector(x) if x.len() == 3 => Some([x[0], x[1], x[2]]),
            other => {
                self.error(Diagnostic::error(
                    format!("`{key}` must be a vector of length 3, found {}", other.shape()),
                    span,
                    "wrong shape",
                ));
                None
            }
        }
    }

    /// An inertia tensor from `[Ixx, Iyy, Izz]`, `[Ixx, Iyy, Izz, Ixy, Ixz, Iyz]` or a 3×3 matrix.
    fn inertia(&mut self, v: Value, span: Span) -> Option<[ExprId; 9]> {
        let z = self.ctx.zero();
        let t = match &v {
            Value::Vector(x) if x.len() == 3 => [x[0], z, z, z, x[1], z, z, z, x[2]],
            Value::Vector(x) if x.len() == 6 => [x[0], x[3], x[4], x[3], x[1], x[5], x[4], x[5], x[2]],
            Value::Matrix { rows: 3, cols: 3, data } => {
                let mut a = [z; 9];
                a.copy_from_slice(data);
                a
            }
            other => {
                self.error(
                    Diagnostic::error(
                        format!("`inertia` must have 3, 6 or 3×3 entries, found {}", other.shape()),
                        span,
                        "wrong shape",
                    )
                    .with_help(
                        "[Ixx, Iyy, Izz], [Ixx, Iyy, Izz, Ixy, Ixz, Iyz] or a 3×3 matrix about the centre of mass",
                    ),
                );
                return None;
            }
        };
        let (ixx, iyy, izz) =
            (self.value_at_defaults(t[0]), self.value_at_defaults(t[4]), self.value_at_defaults(t[8]));
        let tol = 1e-12 * (ixx.abs() + iyy.abs() + izz.abs());
        if ixx < 0.0
            || iyy < 0.0
            || izz < 0.0
            || ixx + iyy + tol < izz
            || ixx + izz + tol < iyy
            || iyy + izz + tol < ixx
        {
            self.error(
                Diagnostic::warning(
                    format!("inertia diagonal ({ixx}, {iyy}, {izz}) is not physically consistent"),
                    span,
                    "violates Ixx + Iyy ≥ Izz (and permutations) or is negative",
                )
                .with_help("some published data sets (e.g. the Puma 560) have such values; check the source"),
            );
        }
        Some(t)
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
            self.error(super::unknown("input", &a.input, &known));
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

/// Lower bounds checked for a property.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Bound {
    Any,
    Positive,
    NonNegative,
    WarnNegative,
}

/// Printable element names of a value named `name` of `shape`.
pub(crate) fn element_names(name: &str, shape: Shape) -> Vec<String> {
    match shape {
        Shape::Scalar => vec![name.to_string()],
        Shape::Vector(n) => (0..n).map(|i| format!("{name}[{i}]")).collect(),
        Shape::Matrix(r, c) => (0..r * c).map(|k| format!("{name}[{},{}]", k / c, k % c)).collect(),
    }
}
