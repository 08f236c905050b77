//! Direct numerical evaluation of expressions over the DAG (no compilation step).
//!
//! This is the slow, obviously-correct evaluator used for constant folding checks and tests; the
//! fast path is [`crate::Tape`]. Both share [`crate::numeric`] so they round identically.

use crate::expr::{Context, ExprId, Node, SymId};
use crate::numeric;

impl Context {
    /// Evaluates `roots` with symbol values from `value_of` (called once per symbol occurrence
    /// node). Walks the DAG iteratively in topological order, so deep expressions cannot overflow
    /// the stack.
    pub fn eval_with(&self, roots: &[ExprId], mut value_of: impl FnMut(SymId) -> f64) -> Vec<f64> {
        let order = self.reachable(roots);
        let len = order.last().map_or(0, |l| l.index() + 1);
        let mut v = vec![0.0f64; len];
        for id in order {
            v[id.index()] = self.eval_node(id, &v, &mut value_of);
        }
        roots.iter().map(|r| v[r.index()]).collect()
    }

    /// Evaluates one expression; symbols are looked up in `values` by [`SymId::index`] (missing
    /// symbols evaluate to NaN).
    pub fn eval(&self, root: ExprId, values: &[f64]) -> f64 {
        self.eval_with(&[root], |s| values.get(s.index()).copied().unwrap_or(f64::NAN))[0]
    }

    /// Evaluates one expression with `(symbol, value)` pairs; missing symbols give NaN.
    pub fn eval_pairs(&self, root: ExprId, pairs: &[(SymId, f64)]) -> f64 {
        self.eval_with(&[root], |s| pairs.iter().find(|p| p.0 == s).map_or(f64::NAN, |p| p.1))[0]
    }

    fn eval_node(&self, id: ExprId, v: &[f64], value_of: &mut impl FnMut(SymId) -> f64) -> f64 {
        let g = |e: &ExprId| v[e.index()];
        match self.node(id) {
            Node::Num(n) => n.to_f64(),
            Node::Sym(s) => value_of(*s),
            Node::Add(xs) => xs.iter().map(g).fold(0.0, |a, b| a + b),
            Node::Mul(xs) => xs.iter().map(g).fold(1.0, |a, b| a * b),
            Node::Pow(b, e) => numeric::pow(g(b), g(e)),
            Node::Fn1(f, a) => numeric::fn1(*f, g(a)),
            Node::Fn2(f, a, b) => numeric::fn2(*f, g(a), g(b)),
            Node::Stumpff(n, s) => crate::arc::stumpff(*n, g(s)),
            Node::Cmp(op, a, b) => {
                if op.apply(g(a), g(b)) {
                    1.0
                } else {
                    0.0
                }
            }
            Node::Select(c, a, b) => {
                if g(c) != 0.0 {
                    g(a)
                } else {
                    g(b)
                }
            }
        }
    }
}
