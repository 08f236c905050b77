//! The reader on SymPy vocabulary, malformed and random input.

use super::{close, ctx_xyz, parse};
use ocp_cas::parse::{parse_sympy, ParseError};
use ocp_cas::print;
use ocp_cas::{CmpOp, Context, Num};
use proptest::prelude::*;

#[test]
fn reader_follows_python_precedence() {
    let (mut c, [x, y, _]) = ctx_xyz();
    let val = |c: &mut Context, s: &str| {
        let e = parse(c, s);
        c.eval(e, &[0.5, 2.0, 3.0])
    };
    assert_eq!(val(&mut c, "2**3**2"), 512.0);
    assert_eq!(val(&mut c, "-2**2"), -4.0);
    assert_eq!(val(&mut c, "2**-1"), 0.5);
    assert_eq!(val(&mut c, "(-2)**2"), 4.0);
    assert_eq!(val(&mut c, "2^3"), 8.0);
    assert!(close(val(&mut c, "2**-x*4"), 4.0 * 2f64.powf(-0.5)));
    assert_eq!(val(&mut c, "1 - 2 - 3"), -4.0);
    assert_eq!(val(&mut c, "12/3/2"), 2.0);
    assert_eq!(val(&mut c, "- -x"), 0.5);
    assert_eq!(val(&mut c, "+x"), 0.5);
    assert_eq!(val(&mut c, "x + y*2 < 5"), 1.0);
    let x2 = c.powi(x, 2);
    let neg = c.neg(x2);
    assert_eq!(parse(&mut c, "-x**2"), neg);
    let q = c.div(x, y);
    assert_eq!(parse(&mut c, "x/y"), q);
}

#[test]
fn reader_accepts_sympy_vocabulary() {
    let (mut c, [x, y, z]) = ctx_xyz();
    let third = c.rational(1, 3);
    let half = c.rational(1, 2);
    assert_eq!(parse(&mut c, "Rational(1, 3)"), third);
    assert_eq!(parse(&mut c, "Rational(2, 6)"), third);
    assert_eq!(parse(&mut c, "Rational(0.5)"), half);
    assert_eq!(parse(&mut c, "Rational('2/4')"), half);
    assert_eq!(parse(&mut c, "Rational('0.5')"), half);
    assert_eq!(parse(&mut c, "1/3"), third);
    let seven = c.int(7);
    assert_eq!(parse(&mut c, "Integer(7)"), seven);
    let two = c.int(2);
    assert_eq!(parse(&mut c, "Integer(2.7)"), two);
    assert_eq!(parse(&mut c, "Integer('7')"), seven);
    let f = c.float(0.1);
    assert_eq!(parse(&mut c, "Float('0.1')"), f);
    assert_eq!(parse(&mut c, "Float(0.1, 30)"), f);
    assert_eq!(parse(&mut c, "0.1"), f);
    let f5 = c.float(0.5);
    assert_eq!(parse(&mut c, ".5"), f5);
    assert_eq!(parse(&mut c, "5e-1"), f5);
    let f5b = c.float(5.0);
    assert_eq!(parse(&mut c, "5."), f5b);
    let k = c.int(1000);
    assert_eq!(parse(&mut c, "1_000"), k);
    let huge = c.float(1e50);
    assert_eq!(parse(&mut c, "100000000000000000000000000000000000000000000000000"), huge);
    let pi = c.float(std::f64::consts::PI);
    assert_eq!(parse(&mut c, "pi"), pi);
    let e = c.float(std::f64::consts::E);
    assert_eq!(parse(&mut c, "E"), e);
    let inf = c.float(f64::INFINITY);
    assert_eq!(parse(&mut c, "oo"), inf);
    let ninf = c.float(f64::NEG_INFINITY);
    assert_eq!(parse(&mut c, "-oo"), ninf);
    let nan = parse(&mut c, "nan");
    assert!(c.eval(nan, &[]).is_nan());
    let one = c.one();
    assert_eq!(parse(&mut c, "True"), one);
    let lx = c.log(x);
    assert_eq!(parse(&mut c, "ln(x)"), lx);
    let l2 = c.log(two);
    let lq = c.div(lx, l2);
    assert_eq!(parse(&mut c, "log(x, 2)"), lq);
    let ax = c.abs(x);
    assert_eq!(parse(&mut c, "Abs(-x)"), ax);
    assert_eq!(parse(&mut c, "abs(x)"), ax);
    let m = c.min(x, y);
    let m3 = c.min(m, z);
    assert_eq!(parse(&mut c, "Min(x, y, z)"), m3);
    assert_eq!(parse(&mut c, "Max(x)"), x);
    let eq = c.cmp(CmpOp::Eq, x, y);
    assert_eq!(parse(&mut c, "Eq(x, y)"), eq);
    assert_eq!(parse(&mut c, "x == y"), eq);
    let ne = c.cmp(CmpOp::Ne, x, y);
    assert_eq!(parse(&mut c, "x != y"), ne);
    let lt = c.lt(x, y);
    assert_eq!(parse(&mut c, "Lt(x, y)"), lt);
    assert_eq!(parse(&mut c, "Piecewise((1, x < y), (0, True))"), lt);
    let sel = c.select(x, y, z);
    assert_eq!(parse(&mut c, "Piecewise((y, Ne(x, 0)), (z, True))"), sel);
    let s = c.add(&[x, y, one]);
    assert_eq!(parse(&mut c, "Add(x, y, 1)"), s);
    let p = c.mul2(two, x);
    assert_eq!(parse(&mut c, "Mul(2, x)"), p);
    let sq = c.powi(x, 2);
    assert_eq!(parse(&mut c, "Pow(x, 2)"), sq);
    let sx = c.sin(x);
    assert_eq!(parse(&mut c, "sin(x,)"), sx);
    assert_eq!(parse(&mut c, " sin ( x ) "), sx);
    let st = c.stumpff(3, x);
    assert_eq!(parse(&mut c, "stumpff(3, x)"), st);
    let weird = c.symbol("a b'\\\n");
    assert_eq!(parse(&mut c, "Symbol('a b\\'\\\\\\n')"), weird);
    assert_eq!(parse(&mut c, "Symbol(\"a b'\\\\\\x0a\")"), weird);
    let theta = c.symbol("θ");
    assert_eq!(parse(&mut c, "θ"), theta);
}

#[test]
fn piecewise_reads_as_nested_selects() {
    let (mut c, _) = ctx_xyz();
    let e = parse(&mut c, "Piecewise((1, x < 0), (2, x < 1), (3, True))");
    assert_eq!(c.eval(e, &[-1.0]), 1.0);
    assert_eq!(c.eval(e, &[0.5]), 2.0);
    assert_eq!(c.eval(e, &[2.0]), 3.0);
    // No final True: NaN where no condition holds (SymPy's Piecewise is undefined there).
    let e = parse(&mut c, "Piecewise((1, x < 0))");
    assert_eq!(c.eval(e, &[-1.0]), 1.0);
    assert!(c.eval(e, &[1.0]).is_nan());
    // False conditions drop their pair; True ends the chain.
    let e = parse(&mut c, "Piecewise((1, False), (2, True), (3, x < 0))");
    assert_eq!(c.as_num(e), Some(Num::Rat(ocp_cas::Rational::int(2))));
}

/// Malformed inputs, each with the byte offset the error must point at.
const BAD: &[(&str, usize)] = &[
    ("", 0),
    ("   ", 3),
    ("x +", 3),
    ("x + * y", 4),
    ("(x + y", 0),
    ("sin(x", 0),
    ("x + y)", 5),
    ("sin()", 0),
    ("sin(x, y)", 0),
    ("Min()", 0),
    ("atan2(x)", 0),
    ("foo(x)", 0),
    ("2x", 1),
    ("x y", 2),
    ("x // y", 2),
    ("x = 1", 2),
    ("x < y < z", 6),
    ("x < y + 1 <= z", 10),
    ("1 + 2j", 4),
    ("Symbol(x)", 0),
    ("x + Symbol('y", 11),
    ("Piecewise(x)", 10),
    ("Piecewise((x, y, z))", 10),
    ("Piecewise()", 0),
    ("Rational(x, 2)", 9),
    ("Rational(oo)", 9),
    ("stumpff(-1, x)", 8),
    ("stumpff(1.5, x)", 8),
    ("stumpff(100000, x)", 8),
    ("x + I", 4),
    ("zoo", 0),
    ("sin", 0),
    ("x + Piecewise", 4),
    ("x $ y", 2),
    ("x.y", 1),
    ("x,y", 1),
    ("()", 0),
    ("(x, y)", 0),
    ("'abc'", 0),
    ("sin('x')", 4),
    ("x ** ", 5),
    ("(,)", 1),
    ("f(x)(y)", 0),
    ("r'x'", 0),
    ("Symbol('\\xZZ')", 8),
    ("x + None", 4),
];

#[test]
fn malformed_inputs_give_errors_at_the_right_offset() {
    let mut failures = Vec::new();
    for &(src, at) in BAD {
        let mut c = Context::new();
        match parse_sympy(&mut c, src) {
            Ok(e) => failures.push(format!("{src:?} parsed as {}", print::sympy(&c, e))),
            Err(err) => {
                if err.offset != at || err.message.is_empty() {
                    failures.push(format!("{src:?}: offset {} (want {at}): {err}", err.offset));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn errors_display_line_and_column() {
    let mut c = Context::new();
    let err: ParseError = parse_sympy(&mut c, "x +\n  * y").unwrap_err();
    assert_eq!((err.offset, err.line, err.column), (6, 2, 3));
    assert!(err.to_string().starts_with("2:3: "), "{err}");
    let err = parse_sympy(&mut c, "θ + $").unwrap_err();
    assert_eq!((err.offset, err.line, err.column), (5, 1, 5));
}

/// Fragments of SymPy syntax, glued at random by `token_soup`.
const TOKENS: &[&str] = &[
    "x",
    "y",
    "1",
    "0",
    "2.5",
    "1e3",
    "1e-400",
    "123456789012345678901234567890",
    "(",
    ")",
    ",",
    "+",
    "-",
    "*",
    "/",
    "**",
    "^",
    "<",
    "<=",
    ">",
    "==",
    "!=",
    "sin",
    "cos",
    "exp",
    "log",
    "sqrt",
    "Abs",
    "sign",
    "atan2",
    "Min",
    "Max",
    "Piecewise",
    "Rational",
    "Integer",
    "Float",
    "Symbol",
    "stumpff",
    "Eq",
    "Ne",
    "True",
    "False",
    "pi",
    "E",
    "oo",
    "nan",
    "'s'",
    "\"t\"",
    "'",
    "\\",
    "_",
    ".",
    "é",
    " ",
    "\n",
    "Add",
    "Mul",
    "Pow",
    "ln",
    "I",
    "zoo",
];

fn check_never_panics(src: &str) -> Result<(), TestCaseError> {
    let mut c = Context::new();
    if let Err(err) = parse_sympy(&mut c, src) {
        prop_assert!(err.offset <= src.len(), "{:?}: offset {} past the end", src, err.offset);
        prop_assert!(!err.message.is_empty());
        prop_assert!(!err.message.starts_with("internal error"), "{:?}: {}", src, err);
        let _ = err.to_string();
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn reader_never_panics_on_arbitrary_text(src in ".*") {
        check_never_panics(&src)?;
    }

    #[test]
    fn reader_never_panics_on_grammar_characters(src in "[0-9a-zE()+*/^<>=!,.'\" _-]{0,40}") {
        check_never_panics(&src)?;
    }

    #[test]
    fn reader_never_panics_on_token_soup(toks in prop::collection::vec(prop::sample::select(TOKENS), 0..30)) {
        check_never_panics(&toks.concat())?;
        check_never_panics(&toks.join(" "))?;
    }
}

/// Exact arithmetic that lands on `i128::MIN` (a regression: `gcd` once took `i128::abs`).
#[test]
fn arithmetic_reaching_i128_min_reads() {
    for s in [
        "-85070591730234615865843651857942052864*2",
        "-170141183460469231731687303715884105727 - 1",
        "Rational(-170141183460469231731687303715884105727, 3) - Rational(1, 3)",
    ] {
        let mut c = Context::new();
        assert!(parse_sympy(&mut c, s).is_ok(), "{s}");
    }
}
