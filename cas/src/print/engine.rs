//! The engine shared by all printers: an explicit-stack walk that expands each term into text
//! and the terms still to print, with the layout every language shares (signs, sums, products,
//! conditions, parentheses by precedence). A language is a [`Style`]: its [`Spelling`] table
//! and hooks for what the table leaves to it (literals, powers, selects, [`Form::Custom`]
//! functions).

use super::spelling::{Form, Spelling};
use crate::expr::{CmpOp, Context, ExprId, Fn1, Node, SymId};
use crate::num::{Num, Rational};
use std::ops::Neg as _;

/// How a symbol is spelled.
pub(super) enum Names<'a> {
    /// The language's default for the symbol's name.
    Default(fn(&str) -> String),
    /// The caller's hook.
    Custom(&'a dyn Fn(SymId) -> String),
}

/// Symbol spellings, computed once per symbol.
struct NameCache<'a> {
    names: Names<'a>,
    cache: Vec<Option<String>>,
}

impl<'a> NameCache<'a> {
    fn new(names: Names<'a>) -> NameCache<'a> {
        NameCache { names, cache: Vec::new() }
    }

    fn get(&mut self, ctx: &Context, s: SymId) -> &str {
        let i = s.index();
        if i >= self.cache.len() {
            self.cache.resize(i + 1, None);
        }
        let names = &self.names;
        self.cache[i].get_or_insert_with(|| match names {
            Names::Default(f) => f(ctx.symbol_name(s)),
            Names::Custom(f) => f(s),
        })
    }
}

/// Binding strength of printed text, loosest first. A child printed where at least `min` is
/// required gets parentheses when its own precedence is lower.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Debug)]
pub(super) enum Prec {
    /// Rust `if`, C `?:`.
    Lowest,
    /// `a < b`.
    Cmp,
    /// `a + b`, `a - b`.
    Sum,
    /// `a * b`, `a / b`.
    Product,
    /// `-a`.
    Neg,
    /// `a ** b`, `a^{b}`.
    Power,
    /// Calls, symbols, non-negative literals, parenthesized forms.
    Atom,
}

/// What the context of a term expects.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(super) enum Want {
    /// The whole expression: a comparison may print as a relation where the language lets a
    /// relation stand as a value (SymPy, LaTeX).
    Top,
    /// A number.
    Number,
    /// A boolean (a select condition).
    Bool,
}

/// The printing context of a term.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(super) struct Mode {
    pub(super) want: Want,
    /// Rust only: the text must have type `f64` on its own (it is a method receiver), so float
    /// literals need an `_f64` suffix.
    pub(super) typed: bool,
}

impl Mode {
    /// The whole expression.
    pub(super) const TOP: Mode = Mode { want: Want::Top, typed: false };
    /// A function argument: a number whose type the callee fixes.
    pub(super) const ARG: Mode = Mode { want: Want::Number, typed: false };
    /// A select condition.
    pub(super) const COND: Mode = Mode { want: Want::Bool, typed: false };
    /// A Rust method receiver.
    pub(super) const RECV: Mode = Mode { want: Want::Number, typed: true };

    /// An arithmetic operand of a term printed in this mode (keeps `typed`).
    pub(super) fn num(self) -> Mode {
        Mode { want: Want::Number, typed: self.typed }
    }
}

/// Something to print: a node, or a piece of a node that has no id of its own.
#[derive(Clone, Copy, Debug)]
pub(super) enum Term {
    /// An interned expression.
    Node(ExprId),
    /// A number.
    Num(Num),
    /// The `Mul` node `id` with its numeric coefficient replaced by `coeff` (non-negative or NaN;
    /// exact one means none): the magnitude of a negated product.
    MulAbs(ExprId, Num),
    /// `base ^ exp` for a positive numeric exponent (a denominator factor).
    PowNum(ExprId, Num),
}

/// An exponent: numeric or a node.
#[derive(Clone, Copy, Debug)]
pub(super) enum Exp {
    Num(Num),
    Node(ExprId),
}

impl Exp {
    /// The numeric exponent, if it is one.
    pub(super) fn num(self) -> Option<Num> {
        match self {
            Exp::Num(e) => Some(e),
            Exp::Node(_) => None,
        }
    }

    /// The exponent as a term to print.
    pub(super) fn term(self) -> Term {
        match self {
            Exp::Num(e) => Term::Num(e),
            Exp::Node(e) => Term::Node(e),
        }
    }
}

/// One element of printed output: fixed text, computed text, a symbol, or a term still to
/// expand.
enum Item {
    S(&'static str),
    T(String),
    Sym(SymId),
    E(Term, Prec, Mode),
}

/// The items a term expands to, in output order.
#[derive(Default)]
pub(super) struct Out {
    items: Vec<Item>,
}

impl Out {
    /// Fixed text.
    pub(super) fn s(&mut self, s: &'static str) {
        self.items.push(Item::S(s));
    }
    /// Computed text.
    pub(super) fn t(&mut self, s: String) {
        self.items.push(Item::T(s));
    }
    /// A term, parenthesized when its precedence is below `min`.
    pub(super) fn e(&mut self, t: Term, min: Prec, mode: Mode) {
        self.items.push(Item::E(t, min, mode));
    }
    /// A node, parenthesized when its precedence is below `min`.
    pub(super) fn node(&mut self, id: ExprId, min: Prec, mode: Mode) {
        self.e(Term::Node(id), min, mode);
    }
    /// The arguments of a call, separated by `, `, then `close`.
    fn args(&mut self, args: &[Term], close: &'static str) -> Prec {
        for (i, &a) in args.iter().enumerate() {
            if i > 0 {
                self.s(", ");
            }
            self.e(a, Prec::Lowest, Mode::ARG);
        }
        self.s(close);
        Prec::Atom
    }
}

/// `form` applied to `args` in the language `sp`: a call `name(args…)` (the language's
/// parentheses), a method `args[0].name(rest…)`, or a relation `a op b` (operands at sum
/// precedence). A [`Form::Template`] or [`Form::Custom`] is not a printer's form: written as
/// a call of its text.
pub(super) fn apply(sp: &Spelling, form: Form, args: &[Term], out: &mut Out) -> Prec {
    let (open, close) = sp.parens;
    match form {
        Form::Method(name) => {
            out.e(args[0], Prec::Atom, Mode::RECV);
            out.s(".");
            out.s(name);
            out.s("(");
            out.args(&args[1..], ")")
        }
        Form::Infix(op) => {
            out.e(args[0], Prec::Sum, Mode::ARG);
            out.s(op);
            out.e(args[1], Prec::Sum, Mode::ARG);
            Prec::Cmp
        }
        Form::Call(name) | Form::Template(name) => {
            out.s(name);
            out.s(open);
            out.args(args, close)
        }
        Form::Custom => {
            out.s(open);
            out.args(args, close)
        }
    }
}

/// The comparison `a op b` as a boolean, as the language's table spells it.
pub(super) fn relation(sp: &Spelling, op: CmpOp, a: ExprId, b: ExprId, out: &mut Out) -> Prec {
    apply(sp, sp.builtin.comparison(op), &[Term::Node(a), Term::Node(b)], out)
}

/// Numerator and denominator factors of a product (all with positive exponents).
pub(super) struct Parts {
    pub(super) num: Vec<Term>,
    pub(super) den: Vec<Term>,
}

/// A language: its [`Spelling`] table, and how the kinds of term the table does not spell
/// expand. The shared skeleton ([`expand`]) handles signs, sums, product decomposition,
/// symbols, conditions and the functions and relations of the table, and calls these hooks for
/// the rest.
pub(super) trait Style {
    /// The language's spelling table.
    fn spelling(&self) -> &'static Spelling;
    /// Split a rational coefficient `p/q` into numerator `p` and denominator `q`.
    fn split_rational(&self) -> bool {
        true
    }
    /// Whether a top-level comparison prints as a relation rather than as a number.
    fn relation_at_top(&self) -> bool {
        false
    }
    /// Whether a factor `b^e` with numeric `e` goes to the denominator (as `b^-e`). Never
    /// asked for a zero base: `0^-2` stays a power (`1/0^2` would fold to `1/0`).
    fn in_denominator(&self, e: Num) -> bool {
        e.is_negative()
    }
    /// The mode for the operands of a sum or product printed in `mode`.
    fn operand_mode(&self, _ctx: &Context, _operands: &[Term], mode: Mode) -> Mode {
        mode.num()
    }
    /// A number that is not negative (or NaN); for [`Style::split_rational`] styles an integer
    /// or a float.
    fn literal(&mut self, n: Num, mode: Mode, out: &mut Out) -> Prec;
    /// `a / b` style product; the default joins factors with the table's `times` and
    /// `divide`.
    fn product(&mut self, ctx: &Context, parts: Parts, mode: Mode, out: &mut Out) -> Prec
    where
        Self: Sized,
    {
        generic_product(self, ctx, parts, mode, out)
    }
    /// `base ^ exp`. A numeric `exp` is positive or NaN here (negative ones print as divisions)
    /// unless `base` is zero. The default (for the code languages) writes an exponent of value
    /// 1 as the base itself and one of value 1/2 with the table's square root, and leaves the
    /// rest to [`Style::general_power`].
    fn power(&mut self, ctx: &Context, base: ExprId, exp: Exp, mode: Mode, out: &mut Out) -> Prec
    where
        Self: Sized,
    {
        match exp {
            Exp::Num(e) if e.to_f64() == 1.0 => expand(self, ctx, Term::Node(base), mode, out),
            Exp::Num(e) if e.to_f64() == 0.5 => {
                let sp = self.spelling();
                apply(sp, sp.builtin.sqrt, &[Term::Node(base)], out)
            }
            _ => self.general_power(ctx, base, exp, mode, out),
        }
    }
    /// `base ^ exp` where the default [`Style::power`] has no shortcut (by default the table's
    /// general power as a call or method).
    fn general_power(&mut self, _ctx: &Context, base: ExprId, exp: Exp, _mode: Mode, out: &mut Out) -> Prec {
        let sp = self.spelling();
        apply(sp, sp.builtin.pow, &[Term::Node(base), exp.term()], out)
    }
    /// A unary function the table spells [`Form::Custom`] (by default the call `name(a)`).
    fn custom_fn1(&mut self, _ctx: &Context, f: Fn1, a: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        apply(self.spelling(), Form::Call(f.name()), &[Term::Node(a)], out)
    }
    /// The Stumpff function `c_n(s)` where the table spells it [`Form::Custom`] (by default
    /// `stumpff(n, s)`).
    fn custom_stumpff(&mut self, _ctx: &Context, n: u32, s: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        stumpff_call(self.spelling(), "stumpff", n, s, out)
    }
    /// A comparison as a number (1 or 0).
    fn cmp_number(&mut self, ctx: &Context, op: CmpOp, a: ExprId, b: ExprId, mode: Mode, out: &mut Out) -> Prec;
    /// `select(c, a, b)` (the node `id`).
    fn select(&mut self, ctx: &Context, id: ExprId, mode: Mode, out: &mut Out) -> Prec;
}

/// A float that is not negative (or NaN) as `sp` writes it: the table's NaN or infinity, else
/// `digits(x)`.
pub(super) fn float_text(sp: &Spelling, x: f64, digits: impl FnOnce(f64) -> String) -> String {
    if x.is_nan() {
        sp.nan.to_string()
    } else if x.is_infinite() {
        sp.infinity.to_string()
    } else {
        digits(x)
    }
}

/// `name(n, s)` with the table's order suffix: the Stumpff function as a call.
fn stumpff_call(sp: &Spelling, name: &str, n: u32, s: ExprId, out: &mut Out) -> Prec {
    let (open, close) = sp.parens;
    out.t(format!("{name}{open}{n}{}, ", sp.order_suffix));
    out.args(&[Term::Node(s)], close)
}

/// Prints `root` with style `s`: an explicit-stack walk, so depth is bounded only by memory.
pub(super) fn render<S: Style>(s: &mut S, ctx: &Context, root: ExprId, names: Names<'_>) -> String {
    let (open, close) = s.spelling().parens;
    let mut names = NameCache::new(names);
    let mut text = String::new();
    let mut stack: Vec<Item> = vec![Item::E(Term::Node(root), Prec::Lowest, Mode::TOP)];
    let mut out = Out::default();
    while let Some(item) = stack.pop() {
        match item {
            Item::S(x) => text.push_str(x),
            Item::T(x) => text.push_str(&x),
            Item::Sym(sym) => text.push_str(names.get(ctx, sym)),
            Item::E(term, min, mode) => {
                out.items.clear();
                let prec = expand(s, ctx, term, mode, &mut out);
                let paren = prec < min;
                if paren {
                    stack.push(Item::S(close));
                }
                stack.extend(out.items.drain(..).rev());
                if paren {
                    stack.push(Item::S(open));
                }
            }
        }
    }
    text
}

/// Expands one term into `out` and returns the precedence of its text. Recurses at most a
/// couple of levels (a one-factor product expands as its factor), never along the expression.
pub(super) fn expand<S: Style>(s: &mut S, ctx: &Context, term: Term, mode: Mode, out: &mut Out) -> Prec {
    let id = match term {
        Term::Num(n) => return number(s, ctx, n, mode, out),
        Term::MulAbs(id, c) => {
            let parts = mul_parts(s, ctx, id, c);
            return s.product(ctx, parts, mode, out);
        }
        Term::PowNum(b, e) => return s.power(ctx, b, Exp::Num(e), mode, out),
        Term::Node(id) => id,
    };
    let node = ctx.node(id);
    let sp = s.spelling();
    if mode.want == Want::Bool && !matches!(node, Node::Cmp(..)) {
        // `c ≠ 0` for a condition that is not a comparison.
        return apply(sp, sp.builtin.comparison(CmpOp::Ne), &[Term::Node(id), Term::Num(Num::ZERO)], out);
    }
    match node {
        Node::Num(n) => number(s, ctx, *n, mode, out),
        Node::Sym(sym) => {
            out.items.push(Item::Sym(*sym));
            Prec::Atom
        }
        Node::Add(xs) => sum(s, ctx, xs, mode, out),
        Node::Mul(xs) => {
            let c = ctx.as_num(xs[0]).unwrap_or(Num::ONE);
            if c.is_negative() {
                let t = Term::MulAbs(id, c.neg());
                let m = s.operand_mode(ctx, &[t], mode);
                out.s("-");
                out.e(t, Prec::Product, m);
                Prec::Neg
            } else {
                let parts = mul_parts(s, ctx, id, c);
                s.product(ctx, parts, mode, out)
            }
        }
        Node::Pow(b, e) => match ctx.as_num(*e) {
            Some(en) if s.in_denominator(en) && !ctx.is_zero(*b) => {
                let parts = Parts { num: Vec::new(), den: vec![pow_term(*b, en.neg())] };
                s.product(ctx, parts, mode, out)
            }
            Some(en) => s.power(ctx, *b, Exp::Num(en), mode, out),
            None => s.power(ctx, *b, Exp::Node(*e), mode, out),
        },
        Node::Fn1(f, a) => match sp.builtin.fn1(*f) {
            Form::Custom => s.custom_fn1(ctx, *f, *a, mode, out),
            form => apply(sp, form, &[Term::Node(*a)], out),
        },
        Node::Fn2(f, a, b) => apply(sp, sp.builtin.fn2(*f), &[Term::Node(*a), Term::Node(*b)], out),
        Node::Stumpff(n, a) => match sp.builtin.stumpff {
            Form::Custom => s.custom_stumpff(ctx, *n, *a, mode, out),
            form => stumpff_call(sp, form.text(), *n, *a, out),
        },
        Node::Cmp(op, a, b) => {
            if mode.want == Want::Bool || (mode.want == Want::Top && s.relation_at_top()) {
                relation(sp, *op, *a, *b, out)
            } else {
                s.cmp_number(ctx, *op, *a, *b, mode, out)
            }
        }
        Node::Select(..) => s.select(ctx, id, mode, out),
    }
}

/// A number: sign, then a fraction or a literal.
fn number<S: Style>(s: &mut S, ctx: &Context, n: Num, mode: Mode, out: &mut Out) -> Prec {
    if n.is_negative() {
        let t = Term::Num(n.neg());
        out.s("-");
        out.e(t, Prec::Product, mode.num());
        return Prec::Neg;
    }
    if let Num::Rat(r) = n {
        if s.split_rational() && !r.is_integer() {
            let mut parts = Parts { num: Vec::new(), den: vec![Term::Num(int(r.denom()))] };
            if r.numer() != 1 {
                parts.num.push(Term::Num(int(r.numer())));
            }
            return s.product(ctx, parts, mode, out);
        }
    }
    s.literal(n, mode, out)
}

/// The integer `n` as a number.
pub(super) fn int(n: i128) -> Num {
    Num::Rat(Rational::int(n))
}

/// A sum: non-numeric terms in order, the numeric term last, negative terms subtracted.
fn sum<S: Style>(s: &mut S, ctx: &Context, xs: &[ExprId], mode: Mode, out: &mut Out) -> Prec {
    let mut terms: Vec<(bool, Term)> = Vec::with_capacity(xs.len());
    let mut constant = None;
    for &t in xs {
        let signed = signed_term(ctx, t);
        if ctx.as_num(t).is_some() {
            constant = Some(signed);
        } else {
            terms.push(signed);
        }
    }
    terms.extend(constant);
    let plain: Vec<Term> = terms.iter().map(|t| t.1).collect();
    let m = s.operand_mode(ctx, &plain, mode);
    for (i, &(neg, t)) in terms.iter().enumerate() {
        match (i, neg) {
            (0, false) => out.e(t, Prec::Sum, m),
            (0, true) => {
                out.s("-");
                out.e(t, Prec::Product, m);
            }
            (_, false) => {
                out.s(" + ");
                out.e(t, Prec::Product, m);
            }
            (_, true) => {
                out.s(" - ");
                out.e(t, Prec::Product, m);
            }
        }
    }
    Prec::Sum
}

/// A term as (negated?, magnitude).
fn signed_term(ctx: &Context, t: ExprId) -> (bool, Term) {
    match ctx.node(t) {
        Node::Num(n) if n.is_negative() => (true, Term::Num(n.neg())),
        Node::Mul(xs) => match ctx.as_num(xs[0]) {
            Some(c) if c.is_negative() => (true, Term::MulAbs(t, c.neg())),
            _ => (false, Term::Node(t)),
        },
        _ => (false, Term::Node(t)),
    }
}

/// `base ^ e` for a positive numeric `e`, as a term (`base` itself for exact 1).
fn pow_term(base: ExprId, e: Num) -> Term {
    if e == Num::ONE {
        Term::Node(base)
    } else {
        Term::PowNum(base, e)
    }
}

/// Numerator and denominator of the `Mul` node `id` with coefficient `coeff`.
fn mul_parts<S: Style>(s: &S, ctx: &Context, id: ExprId, coeff: Num) -> Parts {
    let mut parts = Parts { num: Vec::new(), den: Vec::new() };
    match coeff {
        Num::Rat(r) if s.split_rational() => {
            if r.numer() != 1 {
                parts.num.push(Term::Num(int(r.numer())));
            }
            if r.denom() != 1 {
                parts.den.push(Term::Num(int(r.denom())));
            }
        }
        c if c == Num::ONE => {}
        c => parts.num.push(Term::Num(c)),
    }
    let Node::Mul(xs) = ctx.node(id) else {
        parts.num.push(Term::Node(id));
        return parts;
    };
    for &f in xs.iter() {
        match ctx.node(f) {
            Node::Num(_) => {}
            Node::Pow(b, e) => match ctx.as_num(*e) {
                Some(en) if s.in_denominator(en) && !ctx.is_zero(*b) => parts.den.push(pow_term(*b, en.neg())),
                _ => parts.num.push(Term::Node(f)),
            },
            _ => parts.num.push(Term::Node(f)),
        }
    }
    parts
}

/// The default product layout: `a * b / (c * d)`.
fn generic_product<S: Style>(s: &mut S, ctx: &Context, mut parts: Parts, mode: Mode, out: &mut Out) -> Prec {
    if parts.den.is_empty() && parts.num.len() == 1 {
        let t = parts.num[0];
        return expand(s, ctx, t, mode, out);
    }
    if parts.num.is_empty() {
        parts.num.push(Term::Num(Num::ONE));
    }
    let all: Vec<Term> = parts.num.iter().chain(parts.den.iter()).copied().collect();
    let m = s.operand_mode(ctx, &all, mode);
    let sp = s.spelling();
    let times = sp.times.text();
    let (open, close) = sp.parens;
    for (i, &t) in parts.num.iter().enumerate() {
        if i > 0 {
            out.s(times);
        }
        out.e(t, Prec::Power, m);
    }
    if !parts.den.is_empty() {
        out.s(sp.divide.text());
        let many = parts.den.len() > 1;
        if many {
            out.s(open);
        }
        for (i, &t) in parts.den.iter().enumerate() {
            if i > 0 {
                out.s(times);
            }
            out.e(t, Prec::Power, m);
        }
        if many {
            out.s(close);
        }
    }
    Prec::Product
}

/// The integer value of a numeric exponent when [`crate::numeric::pow`] treats it as an integer
/// power (integral, magnitude at most 64).
pub(super) fn small_int_exponent(e: Num) -> Option<i32> {
    let v = e.to_f64();
    (v == v.trunc() && v.abs() <= 64.0).then_some(v as i32)
}

/// True for the exact rational 1/2 (a square root).
pub(super) fn is_half(e: Num) -> bool {
    matches!(e, Num::Rat(r) if r.numer() == 1 && r.denom() == 2)
}

/// The pairs `(condition, value)` of a chain of selects nested in else branches, and the final
/// else value.
pub(super) fn select_chain(ctx: &Context, id: ExprId) -> (Vec<(ExprId, ExprId)>, ExprId) {
    let mut pairs = Vec::new();
    let mut cur = id;
    while let Node::Select(c, a, b) = ctx.node(cur) {
        pairs.push((*c, *a));
        cur = *b;
    }
    (pairs, cur)
}
