//! Property blocks `{ key = value, … }` of chain elements and actuators: known keys (with a
//! suggestion for a misspelt one), no key twice, and values evaluated as parameter-dependent
//! expressions.

use super::scope::{Elab, Mode};
use super::suggest::closest;
use super::value::Value;
use crate::ast::{self, PropValue, Span};
use crate::diag::Diagnostic;
use rustc_hash::FxHashMap;

impl<'a> Elab<'a> {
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
}
