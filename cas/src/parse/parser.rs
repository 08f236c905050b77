//! The operator-precedence parser: operands and pending operators on explicit stacks, reduced
//! by precedence, so that nesting depth is bounded only by memory.

use super::error::ParseError;
use super::lex::{Bin, Lexer, Tok, UNARY_PREC};
use crate::expr::{Context, ExprId};
use crate::num::Num;

/// A parsed value. Sums and products stay open (as lists of operands) until something other
/// than another `+` / `*` uses them, so that `a*b*c/d` is built by one call to [`Context::mul`]
/// (one canonicalization over all factors, as the printer laid them out).
pub(super) enum Val {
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

/// A value with where it starts.
pub(super) struct Operand {
    /// The value.
    pub(super) val: Val,
    /// Byte offset where it starts.
    pub(super) pos: usize,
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

/// The parser's state: the lexer and the two stacks.
pub(super) struct Parser<'c, 't> {
    /// Where expressions are built.
    pub(super) ctx: &'c mut Context,
    text: &'t str,
    lex: Lexer<'t>,
    operands: Vec<Operand>,
    frames: Vec<Frame>,
}

impl<'c, 't> Parser<'c, 't> {
    /// A parser of `text` building into `ctx`.
    pub(super) fn new(ctx: &'c mut Context, text: &'t str) -> Parser<'c, 't> {
        Parser { ctx, text, lex: Lexer::new(text), operands: Vec::new(), frames: Vec::new() }
    }

    /// The error `msg` at byte `at`.
    pub(super) fn err(&self, at: usize, msg: impl Into<String>) -> ParseError {
        ParseError::new(self.text, at, msg)
    }

    /// Parses the whole text.
    pub(super) fn run(mut self) -> Result<ExprId, ParseError> {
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

    /// Pushes an operand.
    pub(super) fn push(&mut self, val: Val, pos: usize) {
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
    pub(super) fn finish(&mut self, op: Operand) -> Result<ExprId, ParseError> {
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
}
