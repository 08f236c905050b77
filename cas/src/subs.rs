//! Substitution and bottom-up rewriting.

use crate::expr::{Context, ExprId, SymId};
use rustc_hash::FxHashMap;

impl Context {
    /// Rewrites `roots` bottom-up: each node is first rebuilt over its rewritten children, then
    /// `rewrite` may replace the rebuilt node (return `None` to keep it). Returns the new roots.
    /// Nodes are visited once each, in topological order.
    pub fn rewrite(
        &mut self,
        roots: &[ExprId],
        mut rewrite: impl FnMut(&mut Context, ExprId) -> Option<ExprId>,
    ) -> Vec<ExprId> {
        let order = self.reachable(roots);
        let mut map: FxHashMap<ExprId, ExprId> = FxHashMap::default();
        let mut kids = Vec::new();
        for id in order {
            kids.clear();
            let mut changed = false;
            self.node(id).for_each_child(|c| {
                let n = map[&c];
                changed |= n != c;
                kids.push(n);
            });
            let rebuilt = if changed { self.rebuild(id, &kids) } else { id };
            let out = rewrite(self, rebuilt).unwrap_or(rebuilt);
            map.insert(id, out);
        }
        roots.iter().map(|r| map[r]).collect()
    }

    /// Replaces every occurrence of the expressions in `map`'s keys by their values (keys are
    /// matched as whole nodes, before their parents are rebuilt).
    pub fn substitute_many(&mut self, roots: &[ExprId], map: &FxHashMap<ExprId, ExprId>) -> Vec<ExprId> {
        let order = self.reachable(roots);
        let mut done: FxHashMap<ExprId, ExprId> = FxHashMap::default();
        let mut kids = Vec::new();
        for id in order {
            if let Some(&to) = map.get(&id) {
                done.insert(id, to);
                continue;
            }
            kids.clear();
            let mut changed = false;
            self.node(id).for_each_child(|c| {
                let n = done[&c];
                changed |= n != c;
                kids.push(n);
            });
            let out = if changed { self.rebuild(id, &kids) } else { id };
            done.insert(id, out);
        }
        roots.iter().map(|r| done[r]).collect()
    }

    /// `e` with symbol `x` replaced by `value`.
    pub fn substitute(&mut self, e: ExprId, x: SymId, value: ExprId) -> ExprId {
        let xe = self.sym(x);
        let mut map = FxHashMap::default();
        map.insert(xe, value);
        self.substitute_many(&[e], &map)[0]
    }

    /// `e` with each symbol in `pairs` replaced by its expression, simultaneously.
    pub fn substitute_symbols(&mut self, e: ExprId, pairs: &[(SymId, ExprId)]) -> ExprId {
        let mut map = FxHashMap::default();
        for &(s, v) in pairs {
            let se = self.sym(s);
            map.insert(se, v);
        }
        self.substitute_many(&[e], &map)[0]
    }
}

#[cfg(test)]
mod tests {
    use crate::Context;

    #[test]
    fn substitution_simplifies() {
        let mut c = Context::new();
        let x = c.symbol("x");
        let y = c.symbol("y");
        let xs = c.as_sym(x).unwrap();
        let e = c.sub(x, y);
        let r = c.substitute(e, xs, y);
        assert!(c.is_zero(r));
        let s = c.sin(x);
        let z = c.zero();
        let r = c.substitute(s, xs, z);
        assert!(c.is_zero(r));
    }
}
