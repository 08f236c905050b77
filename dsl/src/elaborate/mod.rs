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
//!
//! Where things are: this file runs the items in order (models, then problems, then scenarios);
//! `scope.rs` holds the elaborator's state, the scopes and name resolution; `expr.rs` evaluates
//! expressions, with the built-in functions declared in `builtins.rs`; `constants.rs` checks
//! constant numbers, counts, bounds and loop ranges; `model.rs` elaborates `model` blocks, with
//! their `chain` in `chain.rs` and property blocks in `props.rs`; `problem.rs` and `scenario.rs`
//! the other items; `value.rs` the shaped values, `units.rs` units, `suggest.rs` "did you mean".

mod builtins;
mod chain;
mod constants;
mod expr;
mod model;
mod problem;
mod props;
mod scenario;
mod scope;
mod suggest;
mod units;
pub(crate) mod value;

use crate::ast::{self, Span};
use crate::diag::Diagnostic;
use crate::ir;
use scope::{DefKind, DefState, Elab, ModelScope, ProblemScope};
use suggest::unknown;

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
