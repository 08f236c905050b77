//! Symbolic differentiation: derivative, gradient, Jacobian, Hessian.
//!
//! Derivatives are computed node by node in topological order with memoization, so the result
//! shares structure with the input and its size grows linearly with the DAG (forward mode over
//! the DAG). Rules for the non-smooth nodes: `d|x| = sign(x) dx`, `d sign(x) = 0`,
//! `d min(a, b) = select(a <= b, da, db)`, `d max(a, b) = select(a >= b, da, db)`,
//! `d select(c, a, b) = select(c, da, db)`, comparisons have derivative 0. Stumpff functions
//! stay in their family: `c_n'(s) = (n c_{n+2}(s) − c_{n+1}(s)) / 2`.

use crate::expr::{Context, ExprId, Fn1, Fn2, Node, NodeLimitExceeded, SymId};
use rustc_hash::FxHashMap;

/// Derivatives of intermediate expressions that the caller knows in a better form than the
/// chain rule through their DAG would give (a closed form's exact derivative written with the
/// same series, say): `(e, x) ↦ ∂e/∂x`. Differentiation uses them as given and does not descend
/// into `e`. Each must be the true derivative; nothing checks it.
pub type KnownDerivatives = FxHashMap<(ExprId, SymId), ExprId>;

impl Context {
    /// `∂e/∂x` for each `e` in `roots`, sharing work between the roots.
    pub fn diff_many(&mut self, roots: &[ExprId], x: SymId) -> Vec<ExprId> {
        self.diff_many_known(roots, x, &KnownDerivatives::default())
    }

    /// [`Context::diff_many`] with the derivatives in `known` taken as given.
    pub fn diff_many_known(&mut self, roots: &[ExprId], x: SymId, known: &KnownDerivatives) -> Vec<ExprId> {
        let order = self.reachable_until(roots, |id| known.contains_key(&(id, x)));
        let len = order.last().map_or(0, |l| l.index() + 1);
        let zero = self.zero();
        let mut d: Vec<ExprId> = vec![zero; len];
        for id in order {
            d[id.index()] = match known.get(&(id, x)) {
                Some(&dx) => dx,
                None => self.diff_node(id, x, &d, zero),
            };
        }
        roots.iter().map(|r| d[r.index()]).collect()
    }

    /// `∂e/∂x`.
    pub fn diff(&mut self, e: ExprId, x: SymId) -> ExprId {
        self.diff_many(&[e], x)[0]
    }

    /// Gradient of `e` with respect to `vars`.
    pub fn gradient(&mut self, e: ExprId, vars: &[SymId]) -> Vec<ExprId> {
        vars.iter().map(|&v| self.diff(e, v)).collect()
    }

    /// Jacobian `J[i][j] = ∂f_i/∂x_j`, row-major.
    pub fn jacobian(&mut self, fs: &[ExprId], vars: &[SymId]) -> Vec<Vec<ExprId>> {
        self.jacobian_known(fs, vars, &KnownDerivatives::default())
    }

    /// [`Context::jacobian`] with the derivatives in `known` taken as given.
    pub fn jacobian_known(&mut self, fs: &[ExprId], vars: &[SymId], known: &KnownDerivatives) -> Vec<Vec<ExprId>> {
        let mut rows = vec![Vec::with_capacity(vars.len()); fs.len()];
        for &v in vars {
            let col = self.diff_many_known(fs, v, known);
            for (row, c) in rows.iter_mut().zip(col) {
                row.push(c);
            }
        }
        rows
    }

    /// [`Context::jacobian_known`] that checks the node limit after each column and stops with
    /// the number of columns done when it is exceeded.
    pub fn try_jacobian_known(
        &mut self,
        fs: &[ExprId],
        vars: &[SymId],
        known: &KnownDerivatives,
    ) -> Result<Vec<Vec<ExprId>>, (usize, NodeLimitExceeded)> {
        let mut rows = vec![Vec::with_capacity(vars.len()); fs.len()];
        for (done, &v) in vars.iter().enumerate() {
            self.check_node_limit().map_err(|e| (done, e))?;
            let col = self.diff_many_known(fs, v, known);
            for (row, c) in rows.iter_mut().zip(col) {
                row.push(c);
            }
        }
        self.check_node_limit().map_err(|e| (vars.len(), e))?;
        Ok(rows)
    }

    /// Hessian of `e`, row-major (symmetric; the upper triangle is mirrored, not recomputed).
    pub fn hessian(&mut self, e: ExprId, vars: &[SymId]) -> Vec<Vec<ExprId>> {
        let Ok((_, flat)) = self.hessian_by_columns(e, vars, |_, _| Ok::<(), std::convert::Infallible>(()));
        if vars.is_empty() {
            return Vec::new();
        }
        flat.chunks(vars.len()).map(<[ExprId]>::to_vec).collect()
    }

    /// The gradient of `e` and its Hessian (row-major, flat), checking the node limit after the
    /// gradient and after each column; stops with the number of columns done when it is exceeded.
    pub fn try_gradient_hessian(
        &mut self,
        e: ExprId,
        vars: &[SymId],
    ) -> Result<(Vec<ExprId>, Vec<ExprId>), (usize, NodeLimitExceeded)> {
        self.hessian_by_columns(e, vars, |c, done| c.check_node_limit().map_err(|e| (done, e)))
    }

    /// Gradient, then column j of the Hessian below the diagonal in one pass over the gradient's
    /// tail; `check(self, columns done)` runs after the gradient and after each column.
    fn hessian_by_columns<E>(
        &mut self,
        e: ExprId,
        vars: &[SymId],
        mut check: impl FnMut(&Self, usize) -> Result<(), E>,
    ) -> Result<(Vec<ExprId>, Vec<ExprId>), E> {
        let g = self.gradient(e, vars);
        check(self, 0)?;
        let n = vars.len();
        let zero = self.zero();
        let mut h = vec![zero; n * n];
        for j in 0..n {
            let col = self.diff_many(&g[j..], vars[j]);
            for (k, c) in col.into_iter().enumerate() {
                h[(j + k) * n + j] = c;
                h[j * n + j + k] = c;
            }
            check(self, j + 1)?;
        }
        Ok((g, h))
    }

    fn diff_node(&mut self, id: ExprId, x: SymId, d: &[ExprId], zero: ExprId) -> ExprId {
        let node = self.node(id).clone();
        let mut all_zero = true;
        node.for_each_child(|c| all_zero &= d[c.index()] == zero);
        match node {
            Node::Num(_) => zero,
            Node::Sym(s) => {
                if s == x {
                    self.one()
                } else {
                    zero
                }
            }
            _ if all_zero => zero,
            Node::Add(xs) => {
                let ts: Vec<ExprId> = xs.iter().map(|c| d[c.index()]).collect();
                self.add(&ts)
            }
            Node::Mul(xs) => {
                let mut terms = Vec::with_capacity(xs.len());
                for i in 0..xs.len() {
                    let di = d[xs[i].index()];
                    if di == zero {
                        continue;
                    }
                    let mut fs: Vec<ExprId> = Vec::with_capacity(xs.len());
                    fs.push(di);
                    fs.extend(xs.iter().enumerate().filter(|&(j, _)| j != i).map(|(_, &f)| f));
                    terms.push(self.mul(&fs));
                }
                self.add(&terms)
            }
            Node::Pow(b, e) => {
                let (db, de) = (d[b.index()], d[e.index()]);
                if de == zero {
                    // e · b^(e−1) · b'
                    let m1 = self.int(-1);
                    let em1 = self.add2(e, m1);
                    let p = self.pow(b, em1);
                    self.mul(&[e, p, db])
                } else {
                    // b^e · (e' log b + e b'/b)
                    let lb = self.log(b);
                    let t1 = self.mul2(de, lb);
                    let rb = self.recip(b);
                    let t2 = self.mul(&[e, db, rb]);
                    let s = self.add2(t1, t2);
                    self.mul2(id, s)
                }
            }
            Node::Fn1(f, a) => {
                let da = d[a.index()];
                let fp = match f {
                    Fn1::Sin => self.cos(a),
                    Fn1::Cos => {
                        let s = self.sin(a);
                        self.neg(s)
                    }
                    Fn1::Tan => {
                        let one = self.one();
                        let t2 = self.powi(id, 2);
                        self.add2(one, t2)
                    }
                    Fn1::Exp => id,
                    Fn1::Log => self.recip(a),
                    Fn1::Abs => self.sign(a),
                    Fn1::Sign => return zero,
                };
                self.mul2(fp, da)
            }
            Node::Fn2(f, a, b) => {
                let (da, db) = (d[a.index()], d[b.index()]);
                match f {
                    Fn2::Atan2 => {
                        // atan2(y, x)' = (x y' − y x') / (x² + y²)
                        let xdy = self.mul2(b, da);
                        let ydx = self.mul2(a, db);
                        let num = self.sub(xdy, ydx);
                        let a2 = self.powi(a, 2);
                        let b2 = self.powi(b, 2);
                        let den = self.add2(a2, b2);
                        self.div(num, den)
                    }
                    Fn2::Min => {
                        let c = self.le(a, b);
                        self.select(c, da, db)
                    }
                    Fn2::Max => {
                        let c = self.ge(a, b);
                        self.select(c, da, db)
                    }
                }
            }
            Node::Stumpff(n, s) => {
                let ds = d[s.index()];
                let c1 = self.stumpff(n + 1, s);
                let c2 = self.stumpff(n + 2, s);
                let nn = self.int(n as i64);
                let nc2 = self.mul2(nn, c2);
                let diff = self.sub(nc2, c1);
                let half = self.rational(1, 2);
                self.mul(&[half, diff, ds])
            }
            Node::Cmp(..) => zero,
            Node::Select(c, a, b) => {
                let (da, db) = (d[a.index()], d[b.index()]);
                self.select(c, da, db)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::Context;

    /// The size counts nodes and operands; a Jacobian stops at the limit with the columns done,
    /// and passes with the limit at the size it needs.
    #[test]
    fn jacobian_stops_at_the_size_limit() {
        let mut c = Context::new();
        let xs: Vec<_> = (0..6).map(|i| c.symbol(&format!("x{i}"))).collect();
        let syms: Vec<_> = xs.iter().map(|&x| c.as_sym(x).unwrap()).collect();
        let before = c.size();
        let s = c.add(&xs);
        assert_eq!(c.size(), before + 1 + 6, "a sum of six terms is one node and six operands");
        let sines: Vec<_> = xs.iter().map(|&x| c.sin(x)).collect();
        let p = c.mul(&sines);
        let fs = [s, p];
        let mut free = c.clone();
        let start = free.size();
        let full = free.try_jacobian_known(&fs, &syms, &Default::default()).expect("no limit");
        let needed = free.size();
        assert_eq!(full, free.jacobian(&fs, &syms));
        let mut exact = c.clone();
        exact.set_node_limit(Some(needed));
        assert!(exact.try_jacobian_known(&fs, &syms, &Default::default()).is_ok());
        let mut tight = c.clone();
        tight.set_node_limit(Some(start + (needed - start) / 3));
        let (done, e) = tight.try_jacobian_known(&fs, &syms, &Default::default()).expect_err("over the limit");
        assert!(done < syms.len(), "stopped after {done} columns");
        assert!(e.nodes > e.limit && tight.check_node_limit().is_err());
    }

    #[test]
    fn basic_rules() {
        let mut c = Context::new();
        let x = c.symbol("x");
        let xs = c.as_sym(x).unwrap();
        let x3 = c.powi(x, 3);
        let d = c.diff(x3, xs);
        let three = c.int(3);
        let x2 = c.powi(x, 2);
        assert_eq!(d, c.mul2(three, x2));
        let s = c.sin(x);
        let ds = c.diff(s, xs);
        assert_eq!(ds, c.cos(x));
    }

    /// A known derivative is used as given and the DAG below it is not entered: with the true
    /// derivative the result equals the chain rule's value; with a marker it shows where it went.
    #[test]
    fn known_derivatives_are_taken_as_given() {
        let mut c = Context::new();
        let x = c.symbol("x");
        let xs = c.as_sym(x).unwrap();
        // g = 1 + x + x²/2 + x³/6 (a Horner chain), f = sin(g) · g
        let sixth = c.rational(1, 6);
        let half = c.rational(1, 2);
        let one = c.one();
        let t = c.mul2(sixth, x);
        let t = c.add2(half, t);
        let t = c.mul2(x, t);
        let t = c.add2(one, t);
        let t = c.mul2(x, t);
        let g = c.add2(one, t);
        let sg = c.sin(g);
        let f = c.mul2(sg, g);
        let plain = c.diff(f, xs);
        // g' = 1 + x + x²/2
        let x2 = c.powi(x, 2);
        let hx2 = c.mul2(half, x2);
        let dg = c.add(&[one, x, hx2]);
        let mut known = super::KnownDerivatives::default();
        known.insert((g, xs), dg);
        let given = c.diff_many_known(&[f], xs, &known)[0];
        for at in [-1.3, 0.0, 0.4, 2.0] {
            let (a, b) = (c.eval(plain, &[at]), c.eval(given, &[at]));
            assert!((a - b).abs() <= 1e-14 * (1.0 + a.abs()), "at {at}: {a} vs {b}");
        }
        let marker = c.symbol("marker");
        known.insert((g, xs), marker);
        let marked = c.diff_many_known(&[f], xs, &known)[0];
        let cg = c.cos(g);
        let want = {
            let a = c.mul(&[cg, marker, g]);
            let b = c.mul2(sg, marker);
            c.add2(a, b)
        };
        assert_eq!(marked, want);
        // The Jacobian form agrees with the single-variable one.
        assert_eq!(c.jacobian_known(&[f], &[xs], &known)[0][0], marked);
    }
}
