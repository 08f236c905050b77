//! Reader of SymPy syntax: [`parse_sympy`] turns text such as `sin(x)**2 + Rational(1, 3)*y`
//! into an expression, built through the canonicalizing builders of [`Context`].
//!
//! It reads everything [`crate::print::sympy`] prints, and ordinary SymPy input:
//!
//! * integers of any size (beyond `i128` they become the nearest float), decimals and exponents
//!   (`1.5`, `.5`, `2.`, `1e-3`, `1_000`) as floats;
//! * `+ - * / **` (and `^`, which `sympify` also reads as a power), unary `+`/`-`, parentheses,
//!   with Python's precedence: `-x**2` is `-(x**2)` and `2**-x` is `2**(-x)`;
//! * relations `<`, `<=`, `>`, `>=`, and `Eq(a, b)`, `Ne(a, b)`, `Lt`, `Le`, `Gt`, `Ge`; a bare
//!   `==` / `!=` is read as `Eq` / `Ne` (Python itself would compare structure instead);
//!   chained relations (`a < b < c`) are rejected;
//! * functions `sin`, `cos`, `tan`, `exp`, `log` (also `log(x, b)` = `log(x)/log(b)`), `ln`,
//!   `sqrt`, `Abs` (and `abs`), `sign`, `atan2(y, x)`, `Min`/`Max` with one or more arguments,
//!   `stumpff(n, s)` for an integer `0 ≤ n ≤` [`STUMPFF_ORDER_LIMIT`], `Add(..)`,
//!   `Mul(..)`, `Pow(a, b)`;
//! * numbers `Rational(p, q)` (exact: float arguments are converted exactly, as SymPy does;
//!   also `Rational('p/q')`), `Integer(n)` (truncating), `Float(x)` / `Float('1.5')` (a second,
//!   precision argument is ignored: floats are `f64`);
//! * `Piecewise((v1, c1), (v2, c2), …, (vn, True))` as nested selects; a missing final `True`
//!   pair leaves NaN where no condition holds, `False` pairs are dropped. Two forms are read as
//!   [`crate::print::sympy`] writes them: `Piecewise((1, rel), (0, True))` for a relation `rel`
//!   is the relation itself (a comparison is already 1 or 0; this rule comes first), and a
//!   condition `Ne(c, 0)` is the condition `c` (the CAS's select tests `c ≠ 0`);
//! * constants `pi` and `E` as the floats `π` and `e` (the CAS has no exact transcendental
//!   constants), `oo` as +∞, `nan` as NaN, `True`/`False` as 1/0; `I` and `zoo` are errors;
//! * `Symbol('name')` (any name, with Python string escapes) and bare identifiers (Unicode
//!   letters allowed) as symbols via [`Context::symbol`]. A known function name used without a
//!   call is an error.
//!
//! Sums and products are canonicalized once over all their operands as written (`2*(x + y)*z`
//! keeps `x + y` as a factor), and a parenthesized product used as a divisor is inverted factor
//! by factor (`x/(2*(y + z))` is `x·(1/2)·(y + z)^-1`, not `x/(2y + 2z)`), so that printed
//! products read back as the same nodes.
//!
//! Keyword arguments, `S(...)`, attribute access and other Python syntax are rejected. The
//! reader is iterative (an operator-precedence parser with explicit stacks), so nesting depth is
//! limited only by memory, and it returns an error, never panics, on any input.

use crate::expr::{CmpOp, Context, ExprId, Fn1, Fn2, Node};
use crate::num::{Num, Rational};
use std::fmt;
use std::ops::Mul as _;

/// Largest Stumpff order `n` that [`parse_sympy`] reads in `stumpff(n, s)`: a bound that keeps
/// constant folding of absurd orders from taking long; far beyond any order of practical use.
pub const STUMPFF_ORDER_LIMIT: u32 = 1000;

/// Why [`parse_sympy`] rejected its input.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParseError {
    /// Byte offset into the input where the problem was found.
    pub offset: usize,
    /// 1-based line of `offset`.
    pub line: usize,
    /// 1-based column of `offset`, in characters.
    pub column: usize,
    /// What went wrong.
    pub message: String,
}

impl ParseError {
    fn new(text: &str, offset: usize, message: impl Into<String>) -> ParseError {
        let offset = offset.min(text.len());
        let mut start = offset;
        while !text.is_char_boundary(start) {
            start -= 1;
        }
        let before = &text[..start];
        let line = before.matches('\n').count() + 1;
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        let column = before[line_start..].chars().count() + 1;
        ParseError { offset, line, column, message: message.into() }
    }
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}: {}", self.line, self.column, self.message)
    }
}

impl std::error::Error for ParseError {}

/// Parses SymPy syntax into an expression of `ctx` (see the [module docs](self) for what is
/// accepted). Identifiers become symbols of `ctx`; the result is canonical.
///
/// # Errors
///
/// A [`ParseError`] pointing at the first offending token when `text` is not an accepted
/// expression. Nodes built before the error stay in `ctx` (harmless: the arena only grows).
///
/// ```
/// use ocp_cas::{parse::parse_sympy, print, Context};
/// let mut ctx = Context::new();
/// let e = parse_sympy(&mut ctx, "x**2/3 - Piecewise((x, x < 0), (0, True))").unwrap();
/// assert_eq!(print::sympy(&ctx, e), "x**2/3 - Piecewise((x, x < 0), (0, True))");
/// let err = parse_sympy(&mut ctx, "sin(x").unwrap_err();
/// assert_eq!(err.to_string(), "1:1: unclosed '(' of sin(");
/// ```
pub fn parse_sympy(ctx: &mut Context, text: &str) -> Result<ExprId, ParseError> {
    // No catch_unwind: the never-panics property tests must see a panic if one ever happens.
    Parser::new(ctx, text).run()
}

// ---------------------------------------------------------------------------------------------
// Tokens.
// ---------------------------------------------------------------------------------------------

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Bin {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
    Cmp(CmpOp),
}

impl Bin {
    fn prec(self) -> u8 {
        match self {
            Bin::Cmp(_) => 1,
            Bin::Add | Bin::Sub => 2,
            Bin::Mul | Bin::Div => 3,
            Bin::Pow => 5,
        }
    }
}

/// Binding strength of unary `+`/`-`: above `*`, below `**`.
const UNARY_PREC: u8 = 4;

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Num(Num),
    Ident(String),
    Str(String),
    Op(Bin),
    /// `+` or `-` (binary or unary by position).
    Plus,
    Minus,
    LParen,
    RParen,
    Comma,
    End,
}

struct Lexer<'t> {
    text: &'t str,
    pos: usize,
}

impl<'t> Lexer<'t> {
    fn err(&self, at: usize, msg: impl Into<String>) -> ParseError {
        ParseError::new(self.text, at, msg)
    }

    fn peek(&self) -> Option<char> {
        self.text[self.pos..].chars().next()
    }

    fn peek2(&self) -> Option<char> {
        let mut it = self.text[self.pos..].chars();
        it.next();
        it.next()
    }

    /// The next token and its start offset.
    fn next(&mut self) -> Result<(Tok, usize), ParseError> {
        while let Some(c) = self.peek() {
            if c.is_whitespace() {
                self.pos += c.len_utf8();
            } else {
                break;
            }
        }
        let start = self.pos;
        let Some(c) = self.peek() else { return Ok((Tok::End, start)) };
        if c.is_ascii_digit() || (c == '.' && self.peek2().is_some_and(|d| d.is_ascii_digit())) {
            return self.number().map(|t| (t, start));
        }
        if c.is_alphabetic() || c == '_' {
            let len: usize = self.text[start..]
                .chars()
                .take_while(|&ch| ch.is_alphanumeric() || ch == '_')
                .map(char::len_utf8)
                .sum();
            self.pos += len;
            let name = &self.text[start..self.pos];
            if self.peek().is_some_and(|q| q == '\'' || q == '"') {
                return Err(self.err(start, format!("string prefix '{name}' is not supported")));
            }
            return Ok((Tok::Ident(name.to_string()), start));
        }
        if c == '\'' || c == '"' {
            return self.string(c).map(|s| (Tok::Str(s), start));
        }
        let two = |a: char, b: char| c == a && self.peek2() == Some(b);
        let (tok, len) = if two('*', '*') {
            (Tok::Op(Bin::Pow), 2)
        } else if two('<', '=') {
            (Tok::Op(Bin::Cmp(CmpOp::Le)), 2)
        } else if two('>', '=') {
            (Tok::Op(Bin::Cmp(CmpOp::Ge)), 2)
        } else if two('=', '=') {
            (Tok::Op(Bin::Cmp(CmpOp::Eq)), 2)
        } else if two('!', '=') {
            (Tok::Op(Bin::Cmp(CmpOp::Ne)), 2)
        } else if two('/', '/') {
            return Err(self.err(start, "floor division '//' is not supported"));
        } else {
            let t = match c {
                '*' => Tok::Op(Bin::Mul),
                '/' => Tok::Op(Bin::Div),
                '^' => Tok::Op(Bin::Pow),
                '<' => Tok::Op(Bin::Cmp(CmpOp::Lt)),
                '>' => Tok::Op(Bin::Cmp(CmpOp::Gt)),
                '+' => Tok::Plus,
                '-' => Tok::Minus,
                '(' => Tok::LParen,
                ')' => Tok::RParen,
                ',' => Tok::Comma,
                '=' => return Err(self.err(start, "'=' is not supported (keyword arguments or assignment)")),
                _ => return Err(self.err(start, format!("unexpected character {c:?}"))),
            };
            (t, 1)
        };
        self.pos += len;
        Ok((tok, start))
    }

    /// Digits with Python's single `_` separators; returns them without the separators.
    fn digits(&mut self, out: &mut String) {
        let bytes = self.text.as_bytes();
        while self.pos < bytes.len() {
            let b = bytes[self.pos];
            if b.is_ascii_digit() {
                out.push(b as char);
                self.pos += 1;
            } else if b == b'_' && bytes.get(self.pos + 1).is_some_and(u8::is_ascii_digit) && !out.is_empty() {
                self.pos += 1;
            } else {
                break;
            }
        }
    }

    fn number(&mut self) -> Result<Tok, ParseError> {
        let start = self.pos;
        let bytes = self.text.as_bytes();
        let mut s = String::new();
        self.digits(&mut s);
        let mut float = false;
        if bytes.get(self.pos) == Some(&b'.') {
            float = true;
            s.push('.');
            self.pos += 1;
            let mut frac = String::new();
            self.digits(&mut frac);
            s.push_str(&frac);
        }
        if matches!(bytes.get(self.pos), Some(b'e' | b'E')) {
            let sign = matches!(bytes.get(self.pos + 1), Some(b'+' | b'-'));
            let d = self.pos + 1 + usize::from(sign);
            if bytes.get(d).is_some_and(u8::is_ascii_digit) {
                float = true;
                s.push('e');
                if sign {
                    s.push(bytes[self.pos + 1] as char);
                }
                self.pos = d;
                let mut exp = String::new();
                self.digits(&mut exp);
                s.push_str(&exp);
            }
        }
        if matches!(bytes.get(self.pos), Some(b'j' | b'J')) {
            return Err(self.err(start, "imaginary numbers are not supported"));
        }
        if !float {
            if let Ok(n) = s.parse::<i128>() {
                return Ok(Tok::Num(Num::Rat(Rational::int(n))));
            }
        }
        // Decimal text (or an integer beyond i128): the correctly rounded double.
        let text = if s.starts_with('.') { format!("0{s}") } else { s };
        match text.parse::<f64>() {
            Ok(x) => Ok(Tok::Num(Num::float(x))),
            Err(_) => Err(self.err(start, "malformed number")),
        }
    }

    /// A Python string literal (no prefixes), with the usual escapes.
    fn string(&mut self, quote: char) -> Result<String, ParseError> {
        let start = self.pos;
        self.pos += 1;
        let mut out = String::new();
        loop {
            let Some(c) = self.peek() else { return Err(self.err(start, "unterminated string")) };
            self.pos += c.len_utf8();
            match c {
                '\n' => return Err(self.err(start, "unterminated string")),
                c if c == quote => return Ok(out),
                '\\' => {
                    let esc_at = self.pos - 1;
                    let Some(e) = self.peek() else { return Err(self.err(start, "unterminated string")) };
                    self.pos += e.len_utf8();
                    match e {
                        '\\' | '\'' | '"' => out.push(e),
                        'n' => out.push('\n'),
                        't' => out.push('\t'),
                        'r' => out.push('\r'),
                        '0' => out.push('\0'),
                        'a' => out.push('\u{7}'),
                        'b' => out.push('\u{8}'),
                        'f' => out.push('\u{c}'),
                        'v' => out.push('\u{b}'),
                        '\n' => {}
                        'x' | 'u' | 'U' => {
                            let n = match e {
                                'x' => 2,
                                'u' => 4,
                                _ => 8,
                            };
                            let hex = self.text.get(self.pos..self.pos + n);
                            let code = hex
                                .filter(|h| h.bytes().all(|b| b.is_ascii_hexdigit()))
                                .and_then(|h| u32::from_str_radix(h, 16).ok())
                                .and_then(char::from_u32);
                            match code {
                                Some(ch) => {
                                    out.push(ch);
                                    self.pos += n;
                                }
                                None => return Err(self.err(esc_at, "malformed escape in string")),
                            }
                        }
                        other => {
                            // Python keeps unknown escapes as written.
                            out.push('\\');
                            out.push(other);
                        }
                    }
                }
                c => out.push(c),
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The operator-precedence parser.
// ---------------------------------------------------------------------------------------------

/// A parsed value. Sums and products stay open (as lists of operands) until something other
/// than another `+` / `*` uses them, so that `a*b*c/d` is built by one call to [`Context::mul`]
/// (one canonicalization over all factors, as the printer laid them out).
enum Val {
    E(ExprId),
    Sum(Vec<ExprId>),
    Prod(Vec<ExprId>),
    /// A parenthesized product. As a divisor each factor is inverted on its own, so that
    /// `x/(2*(y + z))` keeps `1/2` as a coefficient instead of distributing it over `y + z`
    /// (what `2*(y + z)` alone canonicalizes to); anywhere else it is the product.
    Group(Vec<ExprId>),
    Bool(bool),
    Str(String),
    Tuple(Vec<Operand>),
}

struct Operand {
    val: Val,
    pos: usize,
}

enum Frame {
    Bin(Bin, usize),
    Neg(usize),
    Plus(usize),
    /// A parenthesis: grouping, or a tuple once it has seen a comma.
    Paren {
        pos: usize,
        base: usize,
        commas: usize,
    },
    Call {
        name: String,
        pos: usize,
        base: usize,
    },
}

struct Parser<'c, 't> {
    ctx: &'c mut Context,
    text: &'t str,
    lex: Lexer<'t>,
    operands: Vec<Operand>,
    frames: Vec<Frame>,
}

/// Functions known to the reader (a bare use of one of these names is an error).
#[rustfmt::skip]
const FUNCTIONS: &[&str] = &[
    "Abs", "Add", "Eq", "Float", "Ge", "Gt", "Integer", "Le", "Lt", "Max", "Min", "Mul", "Ne",
    "Piecewise", "Pow", "Rational", "Symbol", "abs", "atan2", "cos", "exp", "ln", "log", "sign",
    "sin", "sqrt", "stumpff", "tan",
];

impl<'c, 't> Parser<'c, 't> {
    fn new(ctx: &'c mut Context, text: &'t str) -> Parser<'c, 't> {
        Parser { ctx, text, lex: Lexer { text, pos: 0 }, operands: Vec::new(), frames: Vec::new() }
    }

    fn err(&self, at: usize, msg: impl Into<String>) -> ParseError {
        ParseError::new(self.text, at, msg)
    }

    fn run(mut self) -> Result<ExprId, ParseError> {
        let mut expect_operand = true;
        let mut after_comma = false;
        let mut pending: Option<(Tok, usize)> = None;
        loop {
            let (tok, pos) = match pending.take() {
                Some(t) => t,
                None => self.lex.next()?,
            };
            if expect_operand {
                match tok {
                    Tok::Num(n) => {
                        let e = self.ctx.num(n);
                        self.push(Val::E(e), pos);
                        expect_operand = false;
                    }
                    Tok::Str(s) => {
                        self.push(Val::Str(s), pos);
                        expect_operand = false;
                    }
                    Tok::Ident(name) => {
                        let (next, npos) = self.lex.next()?;
                        if next == Tok::LParen {
                            let base = self.operands.len();
                            self.frames.push(Frame::Call { name, pos, base });
                            after_comma = false;
                            continue;
                        }
                        pending = Some((next, npos));
                        let v = self.identifier(&name, pos)?;
                        self.push(v, pos);
                        expect_operand = false;
                    }
                    Tok::LParen => {
                        let base = self.operands.len();
                        self.frames.push(Frame::Paren { pos, base, commas: 0 });
                        after_comma = false;
                        continue;
                    }
                    Tok::Minus => self.frames.push(Frame::Neg(pos)),
                    Tok::Plus => self.frames.push(Frame::Plus(pos)),
                    Tok::RParen => {
                        // `f()`, or a trailing comma as in `(a, b,)`.
                        let opens = matches!(self.frames.last(),
                            Some(Frame::Call { base, .. } | Frame::Paren { base, .. })
                                if *base == self.operands.len() || after_comma);
                        if !opens {
                            return Err(self.err(pos, "expected an expression before ')'"));
                        }
                        self.close(pos)?;
                        expect_operand = false;
                    }
                    Tok::End if self.frames.is_empty() && self.operands.is_empty() => {
                        return Err(self.err(pos, "empty input"));
                    }
                    Tok::End => return Err(self.err(pos, "unexpected end of input: expected an expression")),
                    Tok::Op(_) | Tok::Comma => {
                        return Err(self.err(pos, "expected an expression"));
                    }
                }
                after_comma = false;
            } else {
                match tok {
                    Tok::Op(b) => self.binary(b, pos)?,
                    Tok::Plus => self.binary(Bin::Add, pos)?,
                    Tok::Minus => self.binary(Bin::Sub, pos)?,
                    Tok::Comma => {
                        self.reduce_to_marker()?;
                        match self.frames.last_mut() {
                            Some(Frame::Paren { commas, .. }) => *commas += 1,
                            Some(Frame::Call { .. }) => {}
                            _ => return Err(self.err(pos, "unexpected ','")),
                        }
                        after_comma = true;
                        expect_operand = true;
                        continue;
                    }
                    Tok::RParen => {
                        self.reduce_to_marker()?;
                        if !matches!(self.frames.last(), Some(Frame::Paren { .. } | Frame::Call { .. })) {
                            return Err(self.err(pos, "unmatched ')'"));
                        }
                        self.close(pos)?;
                        continue;
                    }
                    Tok::End => {
                        self.reduce_to_marker()?;
                        match self.frames.last() {
                            Some(Frame::Paren { pos, .. }) => return Err(self.err(*pos, "unclosed '('")),
                            Some(Frame::Call { pos, name, .. }) => {
                                return Err(self.err(*pos, format!("unclosed '(' of {name}(")));
                            }
                            _ => {}
                        }
                        let Some(top) = self.operands.pop() else {
                            return Err(self.err(0, "empty input"));
                        };
                        if !self.operands.is_empty() {
                            return Err(self.err(top.pos, "expected an operator"));
                        }
                        return self.finish(top);
                    }
                    Tok::Num(_) | Tok::Ident(_) | Tok::Str(_) | Tok::LParen => {
                        return Err(self.err(pos, "expected an operator (implicit multiplication is not supported)"));
                    }
                }
                expect_operand = true;
            }
        }
    }

    fn push(&mut self, val: Val, pos: usize) {
        self.operands.push(Operand { val, pos });
    }

    fn pop(&mut self, at: usize) -> Result<Operand, ParseError> {
        self.operands.pop().ok_or_else(|| self.err(at, "expected an expression"))
    }

    /// Applies an incoming binary operator after reducing what binds at least as tightly.
    fn binary(&mut self, b: Bin, pos: usize) -> Result<(), ParseError> {
        let p = b.prec();
        let right_assoc = b == Bin::Pow;
        while let Some(top) = self.frames.last() {
            let tp = match top {
                Frame::Bin(t, _) => t.prec(),
                Frame::Neg(_) | Frame::Plus(_) => UNARY_PREC,
                _ => break,
            };
            if tp > p || (tp == p && !right_assoc) {
                if matches!((top, b), (Frame::Bin(Bin::Cmp(_), _), Bin::Cmp(_))) {
                    return Err(self.err(pos, "chained comparisons are not supported"));
                }
                self.reduce_top()?;
            } else {
                break;
            }
        }
        self.frames.push(Frame::Bin(b, pos));
        Ok(())
    }

    /// Reduces operators down to the innermost parenthesis or call.
    fn reduce_to_marker(&mut self) -> Result<(), ParseError> {
        while matches!(self.frames.last(), Some(Frame::Bin(..) | Frame::Neg(_) | Frame::Plus(_))) {
            self.reduce_top()?;
        }
        Ok(())
    }

    fn reduce_top(&mut self) -> Result<(), ParseError> {
        let Some(frame) = self.frames.pop() else { return Ok(()) };
        match frame {
            Frame::Neg(pos) => {
                let v = self.pop(pos)?;
                let m = self.ctx.num(Num::MINUS_ONE);
                let factors = match v.val {
                    Val::Prod(mut fs) => {
                        fs.insert(0, m);
                        fs
                    }
                    other => vec![m, self.finish(Operand { val: other, pos: v.pos })?],
                };
                self.push(Val::Prod(factors), pos);
            }
            Frame::Plus(pos) => {
                let v = self.pop(pos)?;
                let e = self.finish(v)?;
                self.push(Val::E(e), pos);
            }
            Frame::Bin(b, pos) => {
                let r = self.pop(pos)?;
                let l = self.pop(pos)?;
                let lpos = l.pos;
                let val = match b {
                    Bin::Add | Bin::Sub => {
                        let mut terms = match l.val {
                            Val::Sum(ts) => ts,
                            other => vec![self.finish(Operand { val: other, pos: lpos })?],
                        };
                        // `a - 1.0*x` must give the coefficient -1.0 (a float), not -1 times
                        // `1.0*x` (which is `x`): negate an open product inside it.
                        let t = match (b, r.val) {
                            (Bin::Sub, Val::Prod(mut fs)) => {
                                fs.insert(0, self.ctx.num(Num::MINUS_ONE));
                                self.ctx.mul(&fs)
                            }
                            (_, other) => {
                                let t = self.finish(Operand { val: other, pos: r.pos })?;
                                if b == Bin::Sub {
                                    self.ctx.neg(t)
                                } else {
                                    t
                                }
                            }
                        };
                        terms.push(t);
                        Val::Sum(terms)
                    }
                    Bin::Mul | Bin::Div => {
                        let mut fs = match l.val {
                            Val::Prod(fs) => fs,
                            other => vec![self.finish(Operand { val: other, pos: lpos })?],
                        };
                        match (b, r.val) {
                            (Bin::Mul, Val::Prod(more)) => fs.extend(more),
                            (Bin::Div, Val::Group(den)) => {
                                for d in den {
                                    fs.push(self.ctx.recip(d));
                                }
                            }
                            (_, other) => {
                                let f = self.finish(Operand { val: other, pos: r.pos })?;
                                fs.push(if b == Bin::Div { self.ctx.recip(f) } else { f });
                            }
                        }
                        Val::Prod(fs)
                    }
                    Bin::Pow => {
                        let base = self.finish(Operand { val: l.val, pos: lpos })?;
                        let exp = self.finish(r)?;
                        Val::E(self.ctx.pow(base, exp))
                    }
                    Bin::Cmp(op) => {
                        let a = self.finish(Operand { val: l.val, pos: lpos })?;
                        let c = self.finish(r)?;
                        Val::E(self.ctx.cmp(op, a, c))
                    }
                };
                self.push(val, lpos);
            }
            Frame::Paren { pos, .. } | Frame::Call { pos, .. } => {
                return Err(self.err(pos, "unclosed '('"));
            }
        }
        Ok(())
    }

    /// Closes the innermost parenthesis or call at `)` (operators already reduced).
    fn close(&mut self, at: usize) -> Result<(), ParseError> {
        match self.frames.pop() {
            Some(Frame::Paren { pos, base, commas }) => {
                let items: Vec<Operand> = self.operands.drain(base.min(self.operands.len())..).collect();
                if items.is_empty() {
                    return Err(self.err(pos, "empty parentheses"));
                }
                if commas == 0 && items.len() == 1 {
                    let Some(item) = items.into_iter().next() else {
                        return Err(self.err(pos, "empty parentheses"));
                    };
                    let val = match item.val {
                        Val::Sum(_) => Val::E(self.finish(item)?),
                        Val::Prod(fs) => Val::Group(fs),
                        other => other,
                    };
                    self.push(val, pos);
                } else {
                    self.push(Val::Tuple(items), pos);
                }
                Ok(())
            }
            Some(Frame::Call { name, pos, base }) => {
                let args: Vec<Operand> = self.operands.drain(base.min(self.operands.len())..).collect();
                let val = self.call(&name, pos, args)?;
                self.push(val, pos);
                Ok(())
            }
            _ => Err(self.err(at, "unmatched ')'")),
        }
    }

    /// The expression of a value used as a number.
    fn finish(&mut self, op: Operand) -> Result<ExprId, ParseError> {
        match op.val {
            Val::E(e) => Ok(e),
            Val::Sum(ts) => Ok(self.ctx.add(&ts)),
            Val::Prod(fs) | Val::Group(fs) => Ok(self.ctx.mul(&fs)),
            Val::Bool(b) => Ok(self.ctx.int(i64::from(b))),
            Val::Str(_) => {
                Err(self.err(op.pos, "a string is only allowed as the argument of Symbol, Float, Rational or Integer"))
            }
            Val::Tuple(_) => Err(self.err(op.pos, "a tuple is only allowed as an argument of Piecewise")),
        }
    }

    fn identifier(&mut self, name: &str, pos: usize) -> Result<Val, ParseError> {
        Ok(match name {
            "pi" => Val::E(self.ctx.float(std::f64::consts::PI)),
            "E" => Val::E(self.ctx.float(std::f64::consts::E)),
            "oo" => Val::E(self.ctx.float(f64::INFINITY)),
            "nan" => Val::E(self.ctx.float(f64::NAN)),
            "True" => Val::Bool(true),
            "False" => Val::Bool(false),
            "I" => return Err(self.err(pos, "the imaginary unit I is not supported")),
            "zoo" => return Err(self.err(pos, "complex infinity zoo is not supported")),
            "None" => return Err(self.err(pos, "None is not an expression")),
            _ if FUNCTIONS.binary_search(&name).is_ok() => {
                return Err(self.err(pos, format!("'{name}' is a function: call it as {name}(...)")));
            }
            _ => Val::E(self.ctx.symbol(name)),
        })
    }

    /// Checks an argument count.
    fn arity(&self, name: &str, pos: usize, n: usize, min: usize, max: usize) -> Result<(), ParseError> {
        if n < min || n > max {
            let want = match (min, max) {
                (a, b) if a == b => format!("{a}"),
                (a, usize::MAX) => format!("at least {a}"),
                (a, b) => format!("{a} to {b}"),
            };
            let s = if want == "1" { "" } else { "s" };
            return Err(self.err(pos, format!("{name}() takes {want} argument{s}, got {n}")));
        }
        Ok(())
    }

    /// A numeric constant argument.
    fn constant(&mut self, arg: Operand, what: &str) -> Result<Num, ParseError> {
        let pos = arg.pos;
        let e = self.finish(arg)?;
        self.ctx.as_num(e).ok_or_else(|| self.err(pos, format!("{what} needs a number here")))
    }

    fn call(&mut self, name: &str, pos: usize, args: Vec<Operand>) -> Result<Val, ParseError> {
        let n = args.len();
        let fn1 = match name {
            "sin" => Some(Fn1::Sin),
            "cos" => Some(Fn1::Cos),
            "tan" => Some(Fn1::Tan),
            "exp" => Some(Fn1::Exp),
            "ln" => Some(Fn1::Log),
            "Abs" | "abs" => Some(Fn1::Abs),
            "sign" => Some(Fn1::Sign),
            _ => None,
        };
        if let Some(f) = fn1 {
            self.arity(name, pos, n, 1, 1)?;
            let a = self.finish_all(args)?;
            return Ok(Val::E(self.ctx.fn1(f, a[0])));
        }
        match name {
            "sqrt" => {
                self.arity(name, pos, n, 1, 1)?;
                let a = self.finish_all(args)?;
                Ok(Val::E(self.ctx.sqrt(a[0])))
            }
            "log" => {
                self.arity(name, pos, n, 1, 2)?;
                let a = self.finish_all(args)?;
                let l = self.ctx.log(a[0]);
                Ok(Val::E(match a.get(1) {
                    Some(&b) => {
                        let lb = self.ctx.log(b);
                        self.ctx.div(l, lb)
                    }
                    None => l,
                }))
            }
            "atan2" => {
                self.arity(name, pos, n, 2, 2)?;
                let a = self.finish_all(args)?;
                Ok(Val::E(self.ctx.atan2(a[0], a[1])))
            }
            "Min" | "Max" => {
                self.arity(name, pos, n, 1, usize::MAX)?;
                let a = self.finish_all(args)?;
                let f = if name == "Min" { Fn2::Min } else { Fn2::Max };
                let mut acc = a[0];
                for &x in &a[1..] {
                    acc = self.ctx.fn2(f, acc, x);
                }
                Ok(Val::E(acc))
            }
            "Pow" => {
                self.arity(name, pos, n, 2, 2)?;
                let a = self.finish_all(args)?;
                Ok(Val::E(self.ctx.pow(a[0], a[1])))
            }
            "Add" => {
                let a = self.finish_all(args)?;
                Ok(Val::E(self.ctx.add(&a)))
            }
            "Mul" => {
                let a = self.finish_all(args)?;
                Ok(Val::E(self.ctx.mul(&a)))
            }
            "Eq" | "Ne" | "Lt" | "Le" | "Gt" | "Ge" => {
                self.arity(name, pos, n, 2, 2)?;
                let a = self.finish_all(args)?;
                let op = match name {
                    "Eq" => CmpOp::Eq,
                    "Ne" => CmpOp::Ne,
                    "Lt" => CmpOp::Lt,
                    "Le" => CmpOp::Le,
                    "Gt" => CmpOp::Gt,
                    _ => CmpOp::Ge,
                };
                Ok(Val::E(self.ctx.cmp(op, a[0], a[1])))
            }
            "stumpff" => {
                self.arity(name, pos, n, 2, 2)?;
                let mut it = args.into_iter();
                let (Some(order), Some(s)) = (it.next(), it.next()) else {
                    return Err(self.err(pos, "stumpff() takes 2 arguments"));
                };
                let opos = order.pos;
                let k = self.constant(order, "stumpff()")?;
                let max = STUMPFF_ORDER_LIMIT;
                let k = k
                    .as_i64()
                    .filter(|&k| (0..=i64::from(max)).contains(&k))
                    .ok_or_else(|| self.err(opos, format!("stumpff() order must be an integer from 0 to {max}")))?;
                let s = self.finish(s)?;
                Ok(Val::E(self.ctx.stumpff(k as u32, s)))
            }
            "Symbol" => {
                self.arity(name, pos, n, 1, 1)?;
                match args.into_iter().next().map(|a| a.val) {
                    Some(Val::Str(s)) => Ok(Val::E(self.ctx.symbol(&s))),
                    _ => Err(self.err(pos, "Symbol() needs a string argument")),
                }
            }
            "Float" => {
                self.arity(name, pos, n, 1, 2)?;
                let mut it = args.into_iter();
                let Some(first) = it.next() else { return Err(self.err(pos, "Float() needs an argument")) };
                if let Some(prec) = it.next() {
                    self.constant(prec, "Float() precision")?;
                }
                let fpos = first.pos;
                let x = match first.val {
                    Val::Str(s) => {
                        let t: String = s.trim().chars().filter(|&c| c != '_').collect();
                        t.parse::<f64>().map_err(|_| self.err(fpos, "Float() cannot read this string"))?
                    }
                    other => self.constant(Operand { val: other, pos: fpos }, "Float()")?.to_f64(),
                };
                Ok(Val::E(self.ctx.float(x)))
            }
            "Integer" => {
                self.arity(name, pos, n, 1, 1)?;
                let Some(arg) = args.into_iter().next() else {
                    return Err(self.err(pos, "Integer() needs an argument"));
                };
                let apos = arg.pos;
                let v = match arg.val {
                    Val::Str(s) => {
                        parse_int_text(s.trim()).ok_or_else(|| self.err(apos, "Integer() cannot read this string"))?
                    }
                    other => self.constant(Operand { val: other, pos: apos }, "Integer()")?,
                };
                let v = truncate(v).ok_or_else(|| self.err(apos, "Integer() needs a finite number"))?;
                Ok(Val::E(self.ctx.num(v)))
            }
            "Rational" => {
                self.arity(name, pos, n, 1, 2)?;
                let mut nums = Vec::with_capacity(2);
                for a in args {
                    let apos = a.pos;
                    let v = match a.val {
                        Val::Str(s) => parse_rational_text(s.trim())
                            .ok_or_else(|| self.err(apos, "Rational() cannot read this string"))?,
                        other => {
                            let v = self.constant(Operand { val: other, pos: apos }, "Rational()")?;
                            exact(v).ok_or_else(|| self.err(apos, "Rational() needs a finite number"))?
                        }
                    };
                    nums.push(v);
                }
                let p = nums[0];
                let q = nums.get(1).copied().unwrap_or(Rational::ONE);
                let v = if q == Rational::ZERO {
                    Num::float(p.to_f64() / 0.0)
                } else {
                    match q.checked_recip() {
                        Some(r) => Num::Rat(p).mul(Num::Rat(r)),
                        None => Num::float(p.to_f64() / q.to_f64()),
                    }
                };
                Ok(Val::E(self.ctx.num(v)))
            }
            "Piecewise" => self.piecewise(pos, args),
            _ => Err(self.err(pos, format!("unknown function '{name}'"))),
        }
    }

    fn finish_all(&mut self, args: Vec<Operand>) -> Result<Vec<ExprId>, ParseError> {
        args.into_iter().map(|a| self.finish(a)).collect()
    }

    fn piecewise(&mut self, pos: usize, args: Vec<Operand>) -> Result<Val, ParseError> {
        if args.is_empty() {
            return Err(self.err(pos, "Piecewise() needs at least one (value, condition) pair"));
        }
        enum Cond {
            Const(bool),
            E(ExprId),
        }
        let mut pairs = Vec::with_capacity(args.len());
        for a in args {
            let apos = a.pos;
            let Val::Tuple(items) = a.val else {
                return Err(self.err(apos, "Piecewise() arguments must be (value, condition) pairs"));
            };
            if items.len() != 2 {
                return Err(self.err(apos, "Piecewise() arguments must be (value, condition) pairs"));
            }
            let mut it = items.into_iter();
            let (Some(v), Some(c)) = (it.next(), it.next()) else {
                return Err(self.err(apos, "Piecewise() arguments must be (value, condition) pairs"));
            };
            let v = self.finish(v)?;
            let c = match c.val {
                Val::Bool(b) => Cond::Const(b),
                other => Cond::E(self.finish(Operand { val: other, pos: c.pos })?),
            };
            pairs.push((v, c));
        }
        // Piecewise((1, rel), (0, True)) is the comparison itself (a comparison is 1 or 0).
        if let [(one, Cond::E(rel)), (zero, Cond::Const(true))] = pairs[..] {
            let is_cmp = matches!(self.ctx.node(rel), Node::Cmp(..));
            if is_cmp && self.ctx.as_num(one) == Some(Num::ONE) && is_exact_zero(self.ctx, zero) {
                return Ok(Val::E(rel));
            }
        }
        let mut acc: Option<ExprId> = None;
        for (v, c) in pairs.into_iter().rev() {
            let rest = match acc {
                Some(r) => r,
                None => self.ctx.float(f64::NAN),
            };
            acc = Some(match c {
                Cond::Const(true) => v,
                Cond::Const(false) => rest,
                Cond::E(c) => {
                    // select(c, ..) already tests c ≠ 0: the condition Ne(c, 0) is c.
                    let c = match self.ctx.node(c) {
                        Node::Cmp(CmpOp::Ne, x, z) if is_exact_zero(self.ctx, *z) => *x,
                        _ => c,
                    };
                    self.ctx.select(c, v, rest)
                }
            });
        }
        match acc {
            Some(e) => Ok(Val::E(e)),
            None => Err(self.err(pos, "Piecewise() needs at least one pair")),
        }
    }
}

fn is_exact_zero(ctx: &Context, e: ExprId) -> bool {
    ctx.as_num(e) == Some(Num::ZERO)
}

/// A decimal integer string (optional sign, `_` separators).
fn parse_int_text(s: &str) -> Option<Num> {
    let t: String = s.chars().filter(|&c| c != '_').collect();
    let digits = t.strip_prefix(['+', '-']).unwrap_or(&t);
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    Some(match t.parse::<i128>() {
        Ok(n) => Num::Rat(Rational::int(n)),
        Err(_) => Num::float(t.parse::<f64>().ok()?),
    })
}

/// `p`, `p/q` or a decimal `a.b` as an exact rational.
fn parse_rational_text(s: &str) -> Option<Rational> {
    if let Some((p, q)) = s.split_once('/') {
        let p = p.trim().parse::<i128>().ok()?;
        let q = q.trim().parse::<i128>().ok()?;
        return Rational::new(p, q);
    }
    if let Some((int_part, frac)) = s.split_once('.') {
        let neg = int_part.starts_with('-');
        let digits = format!("{}{}", int_part.trim_start_matches(['+', '-']), frac);
        if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        let n = digits.parse::<i128>().ok()?;
        let d = 10i128.checked_pow(u32::try_from(frac.len()).ok()?)?;
        return Rational::new(if neg { -n } else { n }, d);
    }
    s.parse::<i128>().ok().map(Rational::int)
}

/// The exact rational value of a finite number (floats are dyadic rationals; `None` when the
/// value does not fit `i128` parts).
fn exact(v: Num) -> Option<Rational> {
    match v {
        Num::Rat(r) => Some(r),
        Num::Float(x) => {
            if !x.is_finite() {
                return None;
            }
            if x == 0.0 {
                return Some(Rational::ZERO);
            }
            let bits = x.to_bits();
            let neg = bits >> 63 == 1;
            let exp = ((bits >> 52) & 0x7ff) as i32;
            let frac = bits & ((1u64 << 52) - 1);
            let (mut m, mut e) = if exp == 0 { (frac, -1074) } else { (frac | (1u64 << 52), exp - 1075) };
            while m & 1 == 0 && e < 0 {
                m >>= 1;
                e += 1;
            }
            let m = i128::from(m);
            let m = if neg { -m } else { m };
            if e >= 0 {
                let scale = 1i128.checked_shl(u32::try_from(e).ok()?).filter(|s| s.leading_zeros() > 1)?;
                Rational::new(m.checked_mul(scale)?, 1)
            } else {
                let shift = u32::try_from(-e).ok()?;
                if shift > 126 {
                    return None;
                }
                Rational::new(m, 1i128 << shift)
            }
        }
    }
}

/// A number truncated toward zero (SymPy's `Integer(x)`); `None` for infinities and NaN.
fn truncate(v: Num) -> Option<Num> {
    match v {
        Num::Rat(r) => Some(Num::Rat(Rational::int(r.numer() / r.denom()))),
        Num::Float(x) if x.is_finite() => {
            let t = x.trunc();
            if t.abs() < 1.7e38 {
                Some(Num::Rat(Rational::int(t as i128)))
            } else {
                Some(Num::float(t))
            }
        }
        Num::Float(_) => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn function_table_is_sorted() {
        assert!(FUNCTIONS.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn exact_float_conversion() {
        assert_eq!(exact(Num::float(0.5)), Rational::new(1, 2));
        assert_eq!(exact(Num::float(-3.0)), Some(Rational::int(-3)));
        assert_eq!(exact(Num::float(0.1)), Rational::new(3602879701896397, 36028797018963968));
        assert_eq!(exact(Num::float(1e300)), None);
        assert_eq!(exact(Num::float(5e-324)), None);
    }

    #[test]
    fn error_positions() {
        let mut c = Context::new();
        let e = parse_sympy(&mut c, "x +\n  * y").unwrap_err();
        assert_eq!((e.offset, e.line, e.column), (6, 2, 3));
        assert_eq!(e.to_string(), format!("2:3: {}", e.message));
    }
}
