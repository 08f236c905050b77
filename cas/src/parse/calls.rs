//! Names and calls: the constants a bare name stands for, the functions (`sin(x)`, `Min(a, b, c)`,
//! `Rational(1, 3)`, `Piecewise(...)`) and the numbers their arguments are read as.

use super::error::ParseError;
use super::parser::{Operand, Parser, Val};
use crate::expr::{CmpOp, Context, ExprId, Fn1, Fn2, Node};
use crate::num::{Num, Rational};
use std::ops::Mul as _;

/// Largest Stumpff order `n` that [`parse_sympy`](super::parse_sympy) reads in `stumpff(n, s)`:
/// a bound that keeps constant folding of absurd orders from taking long; far beyond any order
/// of practical use.
pub const STUMPFF_ORDER_LIMIT: u32 = 1000;

/// Functions known to the reader (a bare use of one of these names is an error).
#[rustfmt::skip]
const FUNCTIONS: &[&str] = &[
    "Abs", "Add", "Eq", "Float", "Ge", "Gt", "Integer", "Le", "Lt", "Max", "Min", "Mul", "Ne",
    "Piecewise", "Pow", "Rational", "Symbol", "abs", "atan2", "cos", "exp", "ln", "log", "sign",
    "sin", "sqrt", "stumpff", "tan",
];

impl Parser<'_, '_> {
    /// A bare name: a constant (`pi`, `oo`, `True`), else a symbol.
    pub(super) fn identifier(&mut self, name: &str, pos: usize) -> Result<Val, ParseError> {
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

    /// The call `name(args)`.
    pub(super) fn call(&mut self, name: &str, pos: usize, args: Vec<Operand>) -> Result<Val, ParseError> {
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
}
