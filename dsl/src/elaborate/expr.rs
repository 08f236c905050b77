//! Expressions: from AST to [`Value`]s of CAS expressions, with shape checks and built-ins.

use super::builtins::{builtin_function, Builtin, BuiltinFunction, BUILTIN_FUNCTIONS};
use super::constants::MAX_COUNT;
use super::scope::{Elab, Mode};
use super::suggest::unknown;
use super::value::{Shape, Value};
use crate::ast::{BinOp, Expr, ExprKind, Span, UnOp};
use crate::diag::Diagnostic;
use ocp_cas::{CmpOp, ExprId};

impl<'a> Elab<'a> {
    /// Evaluates `e` in `mode`; `None` after reporting an error.
    pub(crate) fn eval(&mut self, e: &'a Expr, mode: Mode) -> Option<Value> {
        match &e.kind {
            ExprKind::Num(x) => {
                if !x.is_finite() {
                    self.error(Diagnostic::error("number out of range", e.span, "not a finite number"));
                    return None;
                }
                Some(Value::Scalar(self.number(*x)))
            }
            ExprKind::Bool(b) => Some(Value::Scalar(self.ctx.int(i64::from(*b)))),
            ExprKind::Var(id) => self.resolve_name(id, mode, e.span),
            ExprKind::Call(f, args) => self.call(&f.name, f.span, args, e.span, mode),
            ExprKind::Index(base, idx) => {
                let v = self.eval(base, mode)?;
                self.index(v, idx, base.span, mode)
            }
            ExprKind::Unary(op, a) => {
                let v = self.eval(a, mode)?;
                Some(match op {
                    UnOp::Neg => v.map(|x| self.ctx.neg(x)),
                    UnOp::Not => {
                        let x = self.scalar_of(v, a.span, "`not`")?;
                        let z = self.ctx.zero();
                        Value::Scalar(self.ctx.cmp(CmpOp::Eq, x, z))
                    }
                })
            }
            ExprKind::Binary(BinOp::Pow, a, b) => {
                let (va, vb) = (self.eval(a, mode), self.eval(b, mode));
                let (va, vb) = (va?, vb?);
                self.binary(BinOp::Pow, va, vb, a.span, b.span, e.span)
            }
            ExprKind::Binary(..) => {
                // Left-associative chains (`a + b + c + …`) are left-deep trees: walk the spine
                // iteratively so that long generated sums cannot overflow the stack.
                let mut spine: Vec<(&'a Expr, BinOp, &'a Expr)> = Vec::new();
                let mut cur = e;
                while let ExprKind::Binary(op, l, r) = &cur.kind {
                    if *op == BinOp::Pow {
                        break;
                    }
                    spine.push((cur, *op, r));
                    cur = l;
                }
                let mut acc = self.eval(cur, mode);
                let mut acc_span = cur.span;
                for (node, op, r) in spine.into_iter().rev() {
                    let vr = self.eval(r, mode);
                    acc = match (acc, vr) {
                        (Some(a), Some(b)) => self.binary(op, a, b, acc_span, r.span, node.span),
                        _ => None,
                    };
                    acc_span = node.span;
                }
                acc
            }
            ExprKind::If(c, a, b) => {
                let vc = self.eval(c, mode);
                let (va, vb) = (self.eval(a, mode), self.eval(b, mode));
                let (vc, va, vb) = (vc?, va?, vb?);
                let cond = self.scalar_of(vc, c.span, "the condition of `if`")?;
                if va.shape() != vb.shape() {
                    self.error(
                        Diagnostic::error(
                            format!("the branches of `if` have different shapes: {} and {}", va.shape(), vb.shape()),
                            b.span,
                            format!("this is {}", vb.shape()),
                        )
                        .with_note(a.span, format!("this is {}", va.shape())),
                    );
                    return None;
                }
                let data: Vec<ExprId> =
                    va.elems().iter().zip(vb.elems()).map(|(&x, &y)| self.ctx.select(cond, x, y)).collect();
                Some(Value::with_shape(va.shape(), data))
            }
            ExprKind::Matrix(rows) => self.matrix(rows, e.span, mode),
            ExprKind::Norm(a) => {
                let v = self.eval(a, mode)?;
                match v {
                    Value::Scalar(x) => Some(Value::Scalar(self.ctx.abs(x))),
                    Value::Vector(xs) => {
                        let sq: Vec<ExprId> = xs.iter().map(|&x| self.ctx.powi(x, 2)).collect();
                        let s = self.ctx.add(&sq);
                        Some(Value::Scalar(self.ctx.sqrt(s)))
                    }
                    Value::Matrix { .. } => {
                        self.error(
                            Diagnostic::error("`|…|` of a matrix is not defined", a.span, "a matrix")
                                .with_help("use `|v|` for vectors; for a Frobenius norm write sqrt(sum of squares)"),
                        );
                        None
                    }
                }
            }
        }
    }

    /// A literal: exact integers stay exact, other numbers are floats.
    pub(crate) fn number(&mut self, x: f64) -> ExprId {
        if x.fract() == 0.0 && x.abs() < 9.0e15 {
            self.ctx.int(x as i64)
        } else {
            self.ctx.float(x)
        }
    }

    pub(crate) fn scalar_of(&mut self, v: Value, span: Span, what: &str) -> Option<ExprId> {
        match v {
            Value::Scalar(x) => Some(x),
            other => {
                self.error(Diagnostic::error(
                    format!("{what} needs a scalar, found {}", other.shape()),
                    span,
                    format!("this is {}", other.shape()),
                ));
                None
            }
        }
    }

    fn index(&mut self, v: Value, idx: &'a [Expr], base_span: Span, _mode: Mode) -> Option<Value> {
        let mut ks = Vec::new();
        for e in idx {
            let x = self.const_f64(e, "an index")?;
            if x.fract() != 0.0 || x < 0.0 {
                self.error(
                    Diagnostic::error(format!("index {x} is not a non-negative integer"), e.span, "bad index")
                        .with_help("indices are 0-based integers"),
                );
                return None;
            }
            ks.push((x as usize, e.span));
        }
        let oob = |el: &mut Self, k: usize, n: usize, s: Span| {
            el.error(
                Diagnostic::error(format!("index {k} is out of range for length {n}"), s, format!("must be < {n}"))
                    .with_help("indices are 0-based"),
            );
        };
        match (&v, ks.as_slice()) {
            (Value::Vector(xs), [(k, s)]) => {
                if *k >= xs.len() {
                    oob(self, *k, xs.len(), *s);
                    return None;
                }
                Some(Value::Scalar(xs[*k]))
            }
            (Value::Matrix { rows, cols, data }, [(i, si)]) => {
                if *i >= *rows {
                    oob(self, *i, *rows, *si);
                    return None;
                }
                Some(Value::Vector(data[i * cols..(i + 1) * cols].to_vec()))
            }
            (Value::Matrix { rows, cols, data }, [(i, si), (j, sj)]) => {
                if *i >= *rows {
                    oob(self, *i, *rows, *si);
                    return None;
                }
                if *j >= *cols {
                    oob(self, *j, *cols, *sj);
                    return None;
                }
                Some(Value::Scalar(data[i * cols + j]))
            }
            _ => {
                self.error(Diagnostic::error(
                    format!("{} cannot be indexed with {} indices", v.shape(), ks.len()),
                    base_span,
                    format!("this is {}", v.shape()),
                ));
                None
            }
        }
    }

    fn matrix(&mut self, rows: &'a [Vec<Expr>], span: Span, mode: Mode) -> Option<Value> {
        if rows.is_empty() {
            self.error(Diagnostic::error("empty vector", span, "has no elements"));
            return None;
        }
        let mut vals: Vec<Vec<Value>> = Vec::new();
        let mut failed = false;
        for r in rows {
            let mut row = Vec::new();
            for e in r {
                match self.eval(e, mode) {
                    Some(v) => row.push(v),
                    None => failed = true,
                }
            }
            vals.push(row);
        }
        if failed {
            return None;
        }
        // [a, b, c] → vector; [[…], […]] → matrix; [a, b; c, d] → matrix.
        if vals.len() == 1 {
            let row = &vals[0];
            if row.iter().all(|v| v.shape() == Shape::Scalar) {
                return Some(Value::Vector(row.iter().map(|v| v.elems()[0]).collect()));
            }
            if let Some(Shape::Vector(n)) = row.first().map(|v| v.shape()) {
                if row.iter().all(|v| v.shape() == Shape::Vector(n)) {
                    let data = row.iter().flat_map(|v| v.elems().to_vec()).collect();
                    return Some(Value::Matrix { rows: row.len(), cols: n, data });
                }
            }
            self.error(
                Diagnostic::error(
                    "elements of a vector must all be scalars, or all vectors of one length",
                    span,
                    "mixed shapes",
                )
                .with_help("write a matrix as [a, b; c, d] or [[a, b], [c, d]]"),
            );
            return None;
        }
        let cols = vals[0].len();
        for (r, row) in vals.iter().enumerate() {
            if row.len() != cols || row.iter().any(|v| v.shape() != Shape::Scalar) {
                let s = rows[r].first().map_or(span, |e| e.span);
                self.error(Diagnostic::error(
                    format!("row {r} of the matrix has {} scalars, the first row has {cols}", row.len()),
                    s,
                    "ragged row",
                ));
                return None;
            }
        }
        let data = vals.iter().flat_map(|row| row.iter().map(|v| v.elems()[0])).collect();
        Some(Value::Matrix { rows: vals.len(), cols, data })
    }

    fn binary(&mut self, op: BinOp, a: Value, b: Value, sa: Span, sb: Span, span: Span) -> Option<Value> {
        use Value::*;
        let mismatch = |el: &mut Self, what: &str, a: &Value, b: &Value| {
            el.error(
                Diagnostic::error(
                    format!("cannot {what} {} and {}", a.shape(), b.shape()),
                    span,
                    format!("`{}` needs matching shapes", op.symbol()),
                )
                .with_note(sa, format!("this is {}", a.shape()))
                .with_note(sb, format!("this is {}", b.shape())),
            );
        };
        let inner_mismatch = |el: &mut Self, a: &Value, b: &Value| {
            el.error(
                Diagnostic::error(
                    format!("cannot multiply {} and {}", a.shape(), b.shape()),
                    span,
                    "inner sizes differ",
                )
                .with_note(sa, format!("this is {}", a.shape()))
                .with_note(sb, format!("this is {}", b.shape()))
                .with_help("a matrix product needs the left operand's columns to equal the right one's rows"),
            );
        };
        match op {
            BinOp::Add | BinOp::Sub => {
                if a.shape() != b.shape() {
                    mismatch(self, if op == BinOp::Add { "add" } else { "subtract" }, &a, &b);
                    return None;
                }
                let data = a
                    .elems()
                    .iter()
                    .zip(b.elems())
                    .map(|(&x, &y)| if op == BinOp::Add { self.ctx.add2(x, y) } else { self.ctx.sub(x, y) })
                    .collect();
                Some(Value::with_shape(a.shape(), data))
            }
            BinOp::Mul => match (&a, &b) {
                (Scalar(x), _) => {
                    let x = *x;
                    Some(b.map(|y| self.ctx.mul2(x, y)))
                }
                (_, Scalar(y)) => {
                    let y = *y;
                    Some(a.map(|x| self.ctx.mul2(x, y)))
                }
                (Matrix { rows, cols, data }, Vector(v)) => {
                    if *cols != v.len() {
                        inner_mismatch(self, &a, &b);
                        return None;
                    }
                    let out = (0..*rows).map(|i| self.ctx.dot(&data[i * cols..(i + 1) * cols], v)).collect();
                    Some(Vector(out))
                }
                (Matrix { rows: r1, cols: c1, data: d1 }, Matrix { rows: r2, cols: c2, data: d2 }) => {
                    if c1 != r2 {
                        inner_mismatch(self, &a, &b);
                        return None;
                    }
                    let mut out = Vec::with_capacity(r1 * c2);
                    for i in 0..*r1 {
                        for j in 0..*c2 {
                            let col: Vec<ExprId> = (0..*r2).map(|k| d2[k * c2 + j]).collect();
                            out.push(self.ctx.dot(&d1[i * c1..(i + 1) * c1], &col));
                        }
                    }
                    Some(Matrix { rows: *r1, cols: *c2, data: out })
                }
                _ => {
                    self.error(
                        Diagnostic::error(
                            format!("cannot multiply {} and {}", a.shape(), b.shape()),
                            span,
                            "no product of these shapes",
                        )
                        .with_help("use dot(a, b) for the inner product of two vectors")
                        .with_note(sa, format!("this is {}", a.shape()))
                        .with_note(sb, format!("this is {}", b.shape())),
                    );
                    None
                }
            },
            BinOp::Div => {
                let Scalar(y) = b else {
                    self.error(
                        Diagnostic::error(format!("cannot divide by {}", b.shape()), sb, "divisor must be a scalar")
                            .with_help("to solve a linear system, write the equations for each element"),
                    );
                    return None;
                };
                if self.ctx.is_zero(y) {
                    self.error(
                        Diagnostic::error("division by zero", sb, "this is 0")
                            .with_help("a quotient with a zero divisor has no value (∞ or NaN)"),
                    );
                    return None;
                }
                Some(a.map(|x| self.ctx.div(x, y)))
            }
            BinOp::Pow => {
                let (Scalar(x), Scalar(y)) = (&a, &b) else {
                    let (bad, s) = if a.shape() != Shape::Scalar { (&a, sa) } else { (&b, sb) };
                    self.error(
                        Diagnostic::error(format!("`^` needs scalars, found {}", bad.shape()), s, "not a scalar")
                            .with_help("use |v|^2 for the squared norm of a vector, or quad(v, W)"),
                    );
                    return None;
                };
                if self.ctx.is_zero(*x) && self.ctx.as_num(*y).is_some_and(|n| n.is_negative() || n.is_zero()) {
                    self.error(
                        Diagnostic::error("0 to a power ≤ 0", span, "has no value")
                            .with_note(sb, "this exponent is not positive")
                            .with_help("0^0 and 0 to a negative power are ∞ or undefined"),
                    );
                    return None;
                }
                Some(Scalar(self.ctx.pow(*x, *y)))
            }
            BinOp::Eq | BinOp::Ne | BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge | BinOp::And | BinOp::Or => {
                let (Scalar(x), Scalar(y)) = (&a, &b) else {
                    let (bad, s) = if a.shape() != Shape::Scalar { (&a, sa) } else { (&b, sb) };
                    self.error(Diagnostic::error(
                        format!("`{}` needs scalars, found {}", op.symbol(), bad.shape()),
                        s,
                        "not a scalar",
                    ));
                    return None;
                };
                let (x, y) = (*x, *y);
                let z = self.ctx.zero();
                let one = self.ctx.one();
                Some(Scalar(match op {
                    BinOp::Eq => self.ctx.cmp(CmpOp::Eq, x, y),
                    BinOp::Ne => self.ctx.cmp(CmpOp::Ne, x, y),
                    BinOp::Lt => self.ctx.cmp(CmpOp::Lt, x, y),
                    BinOp::Le => self.ctx.cmp(CmpOp::Le, x, y),
                    BinOp::Gt => self.ctx.cmp(CmpOp::Gt, x, y),
                    BinOp::Ge => self.ctx.cmp(CmpOp::Ge, x, y),
                    BinOp::And => {
                        let ny = self.ctx.cmp(CmpOp::Ne, y, z);
                        self.ctx.select(x, ny, z)
                    }
                    _ => {
                        let ny = self.ctx.cmp(CmpOp::Ne, y, z);
                        self.ctx.select(x, one, ny)
                    }
                }))
            }
        }
    }

    fn call(&mut self, name: &str, name_span: Span, args: &'a [Expr], span: Span, mode: Mode) -> Option<Value> {
        let Some(f) = builtin_function(name) else {
            let known: Vec<&str> = BUILTIN_FUNCTIONS.iter().map(|b| b.name).collect();
            let id = crate::ast::Ident { name: name.to_string(), span: name_span };
            self.error(unknown("function", &id, &known));
            return None;
        };
        if let Builtin::Prev = f.builtin {
            return self.prev_call(f, args, span, mode);
        }
        if !self.check_arity(f, args, span) {
            return None;
        }
        // Size arguments are constants.
        if let Builtin::Zeros | Builtin::Ones | Builtin::Eye = f.builtin {
            let eye = matches!(f.builtin, Builtin::Eye);
            let max = if eye { 1000 } else { MAX_COUNT };
            let n = self.const_count_in(&args[0], "a size", 1, max)?;
            let fill = if matches!(f.builtin, Builtin::Ones) { self.ctx.one() } else { self.ctx.zero() };
            return Some(if eye {
                let (z, o) = (self.ctx.zero(), self.ctx.one());
                Value::Matrix {
                    rows: n,
                    cols: n,
                    data: (0..n * n).map(|k| if k / n == k % n { o } else { z }).collect(),
                }
            } else {
                Value::Vector(vec![fill; n])
            });
        }
        if let Builtin::Stumpff = f.builtin {
            let n = self.const_count(&args[0], "the order of `stumpff`", 0)?;
            if n > ocp_cas::arc::STUMPFF_MAX_ORDER as usize {
                self.error(Diagnostic::error(
                    format!("`stumpff` order {n} is above the supported {}", ocp_cas::arc::STUMPFF_MAX_ORDER),
                    args[0].span,
                    "too large",
                ));
                return None;
            }
            let s = self.eval(&args[1], mode)?;
            return Some(s.map(|x| self.ctx.stumpff(n as u32, x)));
        }
        let mut vals = Vec::with_capacity(args.len());
        let mut failed = false;
        for a in args {
            match self.eval(a, mode) {
                Some(v) => vals.push(v),
                None => failed = true,
            }
        }
        if failed {
            return None;
        }
        Some(match f.builtin {
            Builtin::Elementwise(g) => vals[0].map(|x| g(&mut self.ctx, x)),
            Builtin::Atan2 => {
                let y = self.scalar_of(vals[0].clone(), args[0].span, "`atan2`")?;
                let x = self.scalar_of(vals[1].clone(), args[1].span, "`atan2`")?;
                Value::Scalar(self.ctx.atan2(y, x))
            }
            Builtin::Min | Builtin::Max => {
                let mut acc = self.scalar_of(vals[0].clone(), args[0].span, &format!("`{name}`"))?;
                for (v, a) in vals.iter().zip(args).skip(1) {
                    let x = self.scalar_of(v.clone(), a.span, &format!("`{name}`"))?;
                    acc = if matches!(f.builtin, Builtin::Min) { self.ctx.min(acc, x) } else { self.ctx.max(acc, x) };
                }
                Value::Scalar(acc)
            }
            Builtin::Sum => {
                let xs = vals[0].elems().to_vec();
                Value::Scalar(self.ctx.add(&xs))
            }
            Builtin::Dot => {
                let (a, b) = (&vals[0], &vals[1]);
                match (a.shape(), b.shape()) {
                    (Shape::Vector(n), Shape::Vector(m)) if n == m => {
                        let (x, y) = (a.elems().to_vec(), b.elems().to_vec());
                        Value::Scalar(self.ctx.dot(&x, &y))
                    }
                    _ => {
                        self.error(Diagnostic::error(
                            format!("`dot` needs two vectors of one length, found {} and {}", a.shape(), b.shape()),
                            span,
                            "shape mismatch",
                        ));
                        return None;
                    }
                }
            }
            Builtin::Quad => self.quad(&vals[0], &vals[1], args, span)?,
            Builtin::Diag => {
                let elems: Vec<ExprId> = if vals.len() == 1 {
                    match &vals[0] {
                        Value::Vector(v) => v.clone(),
                        Value::Scalar(x) => vec![*x],
                        Value::Matrix { .. } => {
                            self.error(Diagnostic::error(
                                "`diag` of a matrix is not supported",
                                args[0].span,
                                "a matrix",
                            ));
                            return None;
                        }
                    }
                } else {
                    let mut v = Vec::new();
                    for (val, a) in vals.iter().zip(args) {
                        v.push(self.scalar_of(val.clone(), a.span, "`diag`")?);
                    }
                    v
                };
                let n = elems.len();
                let z = self.ctx.zero();
                Value::Matrix {
                    rows: n,
                    cols: n,
                    data: (0..n * n).map(|k| if k / n == k % n { elems[k / n] } else { z }).collect(),
                }
            }
            Builtin::Transpose => match &vals[0] {
                Value::Matrix { rows, cols, data } => Value::Matrix {
                    rows: *cols,
                    cols: *rows,
                    data: (0..rows * cols).map(|k| data[(k % rows) * cols + k / rows]).collect(),
                },
                Value::Vector(v) => Value::Matrix { rows: v.len(), cols: 1, data: v.clone() },
                s => s.clone(),
            },
            // Handled above.
            Builtin::Zeros | Builtin::Ones | Builtin::Eye | Builtin::Stumpff | Builtin::Prev => return None,
        })
    }

    /// Reports a call of `f` with a number of arguments it does not take.
    fn check_arity(&mut self, f: &BuiltinFunction, args: &[Expr], span: Span) -> bool {
        let (lo, hi) = (f.min_args, f.max_args);
        if args.len() < lo || args.len() > hi {
            let want = if lo == hi {
                format!("{lo}")
            } else if hi == usize::MAX {
                format!("at least {lo}")
            } else {
                format!("{lo} to {hi}")
            };
            self.error(Diagnostic::error(
                format!(
                    "`{}` takes {want} argument{}, found {}",
                    f.name,
                    if lo == 1 && hi == 1 { "" } else { "s" },
                    args.len()
                ),
                span,
                "wrong number of arguments",
            ));
            return false;
        }
        true
    }

    /// `quad(v, W)` = vᵀ W v with W a scalar, a vector (diagonal) or a matrix.
    fn quad(&mut self, v: &Value, w: &Value, args: &'a [Expr], span: Span) -> Option<Value> {
        let xs: Vec<ExprId> = match v {
            Value::Scalar(x) => vec![*x],
            Value::Vector(x) => x.clone(),
            Value::Matrix { .. } => {
                self.error(Diagnostic::error("`quad` needs a vector, found a matrix", args[0].span, "a matrix"));
                return None;
            }
        };
        let n = xs.len();
        let terms: Vec<ExprId> = match w {
            Value::Scalar(c) => {
                let sq: Vec<ExprId> = xs.iter().map(|&x| self.ctx.powi(x, 2)).collect();
                let s = self.ctx.add(&sq);
                vec![self.ctx.mul2(*c, s)]
            }
            Value::Vector(ws) if ws.len() == n => xs
                .iter()
                .zip(ws)
                .map(|(&x, &c)| {
                    let x2 = self.ctx.powi(x, 2);
                    self.ctx.mul2(c, x2)
                })
                .collect(),
            Value::Matrix { rows, cols, data } if *rows == n && *cols == n => {
                let mut t = Vec::new();
                for i in 0..n {
                    for j in 0..n {
                        if self.ctx.is_zero(data[i * n + j]) {
                            continue;
                        }
                        t.push(self.ctx.mul(&[xs[i], data[i * n + j], xs[j]]));
                    }
                }
                t
            }
            _ => {
                self.error(
                    Diagnostic::error(
                        format!("`quad` weight {} does not fit a vector of length {n}", w.shape()),
                        span,
                        "shape mismatch",
                    )
                    .with_help("the weight is a scalar, a vector of weights, or an n×n matrix"),
                );
                return None;
            }
        };
        Some(Value::Scalar(self.ctx.add(&terms)))
    }

    /// `prev(u)`: the previous step's value of an input (for Δu penalties, eq. 4.19).
    fn prev_call(&mut self, f: &BuiltinFunction, args: &'a [Expr], span: Span, mode: Mode) -> Option<Value> {
        if mode != Mode::Stage {
            self.error(
                Diagnostic::error(
                    "`prev` can only be used in a problem's stage cost or constraints",
                    span,
                    "not allowed here",
                )
                .with_help("prev(u) is the input applied at the previous step, for Δu penalties"),
            );
            return None;
        }
        if !self.check_arity(f, args, span) {
            return None;
        }
        let v = self.eval(&args[0], mode)?;
        let mut out = Vec::new();
        for &x in v.elems() {
            match self.ctx.as_sym(x).and_then(|s| self.prev.get(&s).copied()) {
                Some(p) => out.push(p),
                None => {
                    self.error(
                        Diagnostic::error("`prev` needs an input of the model", args[0].span, "not an input")
                            .with_help("write prev(u) or prev(u[i]) for an input u"),
                    );
                    return None;
                }
            }
        }
        Some(Value::with_shape(v.shape(), out))
    }
}
