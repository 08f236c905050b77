//! Integration tests of the expression printers (`ocp_cas::print`) and the SymPy reader
//! (`ocp_cas::parse`): exact output per language for hand-picked expressions, printing of very
//! deep expressions, the SymPy print → parse round trip on random expressions, and the reader's
//! behavior on malformed and random input.

use ocp_cas::parse::{parse_sympy, ParseError};
use ocp_cas::print::{self, Lang};
use ocp_cas::{CmpOp, Context, ExprId, Fn1, Fn2, Node, Num};
use proptest::prelude::*;

/// A context with the symbols `x`, `y`, `z` created first (ids 0, 1, 2), so that operand order
/// in the output is fixed.
fn ctx_xyz() -> (Context, [ExprId; 3]) {
    let mut c = Context::new();
    let v = [c.symbol("x"), c.symbol("y"), c.symbol("z")];
    (c, v)
}

fn parse(c: &mut Context, s: &str) -> ExprId {
    parse_sympy(c, s).unwrap_or_else(|e| panic!("{s:?}: {e}"))
}

// ---------------------------------------------------------------------------------------------
// Exact output per language.
// ---------------------------------------------------------------------------------------------

/// (input in SymPy syntax, Rust, C, WGSL, LaTeX, SymPy).
const CASES: &[(&str, &str, &str, &str, &str, &str)] = &[
    ("x - 2*y", "x - 2.0 * y", "x - 2.0 * y", "x - 2.0 * y", "x - 2 y", "x - 2*y"),
    (
        "x*y/(3*z**2)",
        "x * y / (3.0 * z.powi(2))",
        "x * y / (3.0 * pow(z, 2))",
        "0.33333334 * x * y / (z * z)",
        "\\frac{x y}{3 z^{2}}",
        "x*y/(3*z**2)",
    ),
    ("x + 1/3", "x + 1.0 / 3.0", "x + 1.0 / 3.0", "x + 0.33333334", "x + \\frac{1}{3}", "x + 1/3"),
    ("-2*x/3", "-2.0 * x / 3.0", "-2.0 * x / 3.0", "-0.6666667 * x", "-\\frac{2 x}{3}", "-2*x/3"),
    ("2 - x", "-x + 2.0", "-x + 2.0", "-x + 2.0", "-x + 2", "-x + 2"),
    (
        "(x + y)**(1/3)",
        "(x + y).powf(1.0 / 3.0)",
        "pow(x + y, 1.0 / 3.0)",
        "pow(x + y, 0.33333334)",
        "\\sqrt[3]{x + y}",
        "(x + y)**(1/3)",
    ),
    (
        "x/(x + y)**2",
        "x / (x + y).powi(2)",
        "x / pow(x + y, 2)",
        "x / ((x + y) * (x + y))",
        "\\frac{x}{\\left(x + y\\right)^{2}}",
        "x/(x + y)**2",
    ),
    ("x**7", "x.powi(7)", "pow(x, 7)", "sign(x) * pow(abs(x), 7.0)", "x^{7}", "x**7"),
    ("x**3", "x.powi(3)", "pow(x, 3)", "x * x * x", "x^{3}", "x**3"),
    ("x**100", "x.powf(100.0)", "pow(x, 100.0)", "pow(abs(x), 100.0)", "x^{100}", "x**100"),
    ("x**y", "x.powf(y)", "pow(x, y)", "pow(x, y)", "x^{y}", "x**y"),
    ("(-2)**x", "(-2.0_f64).powf(x)", "pow(-2.0, x)", "pow(-2.0, x)", "\\left(-2\\right)^{x}", "(-2)**x"),
    ("1/sqrt(x)", "1.0 / x.sqrt()", "1.0 / sqrt(x)", "1.0 / sqrt(x)", "\\frac{1}{\\sqrt{x}}", "1/sqrt(x)"),
    (
        "sin(sqrt(2))",
        "2.0_f64.sqrt().sin()",
        "sin(sqrt(2.0))",
        "sin(sqrt(2.0))",
        "\\sin\\left(\\sqrt{2}\\right)",
        "sin(sqrt(2))",
    ),
    ("cos(x)**2", "x.cos().powi(2)", "pow(cos(x), 2)", "cos(x) * cos(x)", "\\cos\\left(x\\right)^{2}", "cos(x)**2"),
    ("-exp(x)", "-x.exp()", "-exp(x)", "-exp(x)", "-e^{x}", "-exp(x)"),
    ("2.5*Abs(x)", "2.5 * x.abs()", "2.5 * fabs(x)", "2.5 * abs(x)", "2.5 \\left|x\\right|", "2.5*Abs(x)"),
    ("log(x)", "x.ln()", "log(x)", "log(x)", "\\log\\left(x\\right)", "log(x)"),
    ("2*(x + y)*z", "2.0 * z * (x + y)", "2.0 * z * (x + y)", "2.0 * z * (x + y)", "2 z \\left(x + y\\right)", "2*z*(x + y)"),
    (
        "atan2(y, x) + Min(x, y)",
        "y.atan2(x) + x.min(y)",
        "atan2(y, x) + fmin(x, y)",
        "atan2(y, x) + min(x, y)",
        "\\operatorname{atan2}\\left(y, x\\right) + \\min\\left(x, y\\right)",
        "atan2(y, x) + Min(x, y)",
    ),
    ("Max(x, 1)", "x.max(1.0)", "fmax(x, 1.0)", "max(x, 1.0)", "\\max\\left(x, 1\\right)", "Max(x, 1)"),
    (
        "sign(x + y)",
        "{ let v: f64 = x + y; if v == 0.0 { 0.0 } else { v.signum() } }",
        "x + y > 0.0 ? 1.0 : x + y < 0.0 ? -1.0 : x + y",
        "sign(x + y)",
        "\\operatorname{sign}\\left(x + y\\right)",
        "sign(x + y)",
    ),
    (
        "stumpff(2, x**2)",
        "ocp_cas::arc::stumpff(2, x.powi(2))",
        "ocp_stumpff(2, pow(x, 2))",
        "ocp_stumpff(2u, x * x)",
        "c_{2}\\left(x^{2}\\right)",
        "stumpff(2, x**2)",
    ),
    ("1e-300*x", "1e-300 * x", "1e-300 * x", "0.0 * x", "\\left(1 \\cdot 10^{-300}\\right) x", "1e-300*x"),
    ("0.1 + x", "x + 0.1", "x + 0.1", "x + 0.1", "x + 0.1", "x + 0.1"),
    ("-oo*x", "-f64::INFINITY * x", "-INFINITY * x", "-bitcast<f32>(0x7f800000u) * x", "-\\infty x", "-oo*x"),
    (
        "x < y",
        "if x < y { 1.0 } else { 0.0 }",
        "x < y ? 1.0 : 0.0",
        "select(0.0, 1.0, x < y)",
        "x < y",
        "x < y",
    ),
    (
        "Eq(x, y)",
        "if x == y { 1.0 } else { 0.0 }",
        "x == y ? 1.0 : 0.0",
        "select(0.0, 1.0, x == y)",
        "x = y",
        "Eq(x, y)",
    ),
    (
        "z*Piecewise((1, x <= y), (0, True))",
        "z * (if x <= y { 1.0 } else { 0.0 })",
        "z * (x <= y ? 1.0 : 0.0)",
        "z * select(0.0, 1.0, x <= y)",
        "z \\left[x \\leq y\\right]",
        "z*Piecewise((1, x <= y), (0, True))",
    ),
    (
        "Piecewise((x, x < y), (y, True))",
        "if x < y { x } else { y }",
        "x < y ? x : y",
        "select(y, x, x < y)",
        "\\begin{cases} x & \\text{if } x < y \\\\ y & \\text{otherwise} \\end{cases}",
        "Piecewise((x, x < y), (y, True))",
    ),
    (
        "Piecewise((x, Ne(x, y)), (y, x >= 2*y), (x**2, True))",
        "if x != y { x } else if x >= 2.0 * y { y } else { x.powi(2) }",
        "x != y ? x : x >= 2.0 * y ? y : pow(x, 2)",
        "select(select(x * x, y, x >= 2.0 * y), x, x != y)",
        "\\begin{cases} x & \\text{if } x \\neq y \\\\ y & \\text{if } x \\geq 2 y \\\\ x^{2} & \\text{otherwise} \\end{cases}",
        "Piecewise((x, Ne(x, y)), (y, x >= 2*y), (x**2, True))",
    ),
    (
        "Piecewise((y, Ne(x, 0)), (z, True))",
        "if x != 0.0 { y } else { z }",
        "x != 0.0 ? y : z",
        "select(z, y, x != 0.0)",
        "\\begin{cases} y & \\text{if } x \\neq 0 \\\\ z & \\text{otherwise} \\end{cases}",
        "Piecewise((y, Ne(x, 0)), (z, True))",
    ),
    (
        "1 + Piecewise((x, x > 0), (-x, True))",
        "(if x > 0.0 { x } else { -x }) + 1.0",
        "(x > 0.0 ? x : -x) + 1.0",
        "select(-x, x, x > 0.0) + 1.0",
        "\\begin{cases} x & \\text{if } x > 0 \\\\ -x & \\text{otherwise} \\end{cases} + 1",
        "Piecewise((x, x > 0), (-x, True)) + 1",
    ),
    (
        "Piecewise((Piecewise((1, x < y), (0, True)), z > 0), (sign(x), True))",
        "if z > 0.0 { if x < y { 1.0 } else { 0.0 } } else { { let v: f64 = x; if v == 0.0 { 0.0 } else { v.signum() } } }",
        "z > 0.0 ? (x < y ? 1.0 : 0.0) : (x > 0.0 ? 1.0 : x < 0.0 ? -1.0 : x)",
        "select(sign(x), select(0.0, 1.0, x < y), z > 0.0)",
        "\\begin{cases} \\left[x < y\\right] & \\text{if } z > 0 \\\\ \\operatorname{sign}\\left(x\\right) & \\text{otherwise} \\end{cases}",
        "Piecewise((Piecewise((1, x < y), (0, True)), z > 0), (sign(x), True))",
    ),
    ("x - 1.0*y", "x - 1.0 * y", "x - 1.0 * y", "x - 1.0 * y", "x - 1.0 y", "x - 1.0*y"),
    ("0**(-2) + x", "x + 0.0_f64.powi(-2)", "x + pow(0.0, -2)", "x + pow(abs(0.0), -2.0)", "x + 0^{-2}", "x + 0**(-2)"),
    (
        "sin(Piecewise((1.0, x < y), (2.0, True)))",
        "(if x < y { 1.0_f64 } else { 2.0_f64 }).sin()",
        "sin(x < y ? 1.0 : 2.0)",
        "sin(select(2.0, 1.0, x < y))",
        "\\sin\\left(\\begin{cases} 1.0 & \\text{if } x < y \\\\ 2.0 & \\text{otherwise} \\end{cases}\\right)",
        "sin(Piecewise((1.0, x < y), (2.0, True)))",
    ),
];

#[test]
fn hand_picked_outputs_per_language() {
    let mut failures = Vec::new();
    for &(src, rust, c_txt, wgsl, latex, sympy) in CASES {
        let (mut c, _) = ctx_xyz();
        let e = parse(&mut c, src);
        for (lang, want) in
            [(Lang::Rust, rust), (Lang::C, c_txt), (Lang::Wgsl, wgsl), (Lang::Latex, latex), (Lang::Sympy, sympy)]
        {
            let got = print::print(&c, e, lang);
            if got != want {
                failures.push(format!("{src:?} in {lang:?}:\n  got  {got}\n  want {want}"));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn language_functions_agree_with_print() {
    let (mut c, _) = ctx_xyz();
    let e = parse(&mut c, "sin(x)/y + Piecewise((z, x < 1), (2, True))");
    assert_eq!(print::rust(&c, e), print::print(&c, e, Lang::Rust));
    assert_eq!(print::c(&c, e), print::print(&c, e, Lang::C));
    assert_eq!(print::wgsl(&c, e), print::print(&c, e, Lang::Wgsl));
    assert_eq!(print::latex(&c, e), print::print(&c, e, Lang::Latex));
    assert_eq!(print::sympy(&c, e), print::print(&c, e, Lang::Sympy));
}

#[test]
fn literals_read_back_exactly() {
    for x in [0.1, 1.0 / 3.0, 1e-300, 5e-324, 1.7976931348623157e308, 123456789.125, 2.5e-8] {
        let mut c = Context::new();
        let e = c.float(x);
        assert_eq!(print::rust(&c, e).parse::<f64>().unwrap(), x);
        assert_eq!(print::c(&c, e).parse::<f64>().unwrap(), x);
        assert_eq!(print::sympy(&c, e).parse::<f64>().unwrap(), x);
        let w = print::wgsl(&c, e);
        if (x as f32).is_finite() {
            assert_eq!(w.parse::<f32>().unwrap(), x as f32, "{w}");
        }
        let n = c.float(-x);
        assert_eq!(print::rust(&c, n), format!("-{:?}", x));
    }
    let mut c = Context::new();
    let big = c.num(Num::Rat(ocp_cas::Rational::int(i128::MAX)));
    assert_eq!(print::sympy(&c, big), i128::MAX.to_string());
    assert_eq!(print::rust(&c, big), format!("{:?}", i128::MAX as f64));
}

#[test]
fn rust_receivers_get_typed_literals_only_when_needed() {
    let (mut c, _) = ctx_xyz();
    let cases = [
        ("sin(2*x)", "(2.0 * x).sin()"),
        ("sin(x + 1)", "(x + 1.0).sin()"),
        ("sin(1/3)", "(1.0_f64 / 3.0_f64).sin()"),
        ("Abs(Piecewise((1, x < y), (0, True)) - 2)", "((if x < y { 1.0_f64 } else { 0.0 }) - 2.0_f64).abs()"),
        ("atan2(1/2, x)", "(1.0_f64 / 2.0_f64).atan2(x)"),
        ("exp(-1/2)", "(-1.0_f64 / 2.0_f64).exp()"),
    ];
    for (src, want) in cases {
        let e = parse(&mut c, src);
        assert_eq!(print::rust(&c, e), want, "{src}");
    }
}

#[test]
fn naming_hooks_and_default_identifiers() {
    let mut c = Context::new();
    let q0 = c.symbol("q.0");
    let f = c.symbol("fn");
    let g = c.symbol("gamma");
    let th = c.symbol("theta_1");
    let s = c.add(&[q0, f, g, th]);
    let e = c.sin(s);
    assert_eq!(print::rust(&c, e), "(q_0 + fn_ + gamma + theta_1).sin()");
    assert_eq!(print::c(&c, e), "sin(q_0 + fn + gamma + theta_1)");
    assert_eq!(print::wgsl(&c, e), "sin(q_0 + fn_ + gamma + theta_1)");
    assert_eq!(print::latex(&c, e), "\\sin\\left(\\mathrm{q.0} + \\mathrm{fn} + \\gamma + \\theta_{1}\\right)");
    assert_eq!(print::sympy(&c, e), "sin(Symbol('q.0') + fn + Symbol('gamma') + theta_1)");
    let hook = |s: ocp_cas::SymId| format!("x[{}]", s.index());
    assert_eq!(print::rust_with(&c, e, &hook), "(x[0] + x[1] + x[2] + x[3]).sin()");
    assert_eq!(print::c_with(&c, e, &hook), "sin(x[0] + x[1] + x[2] + x[3])");
    assert_eq!(print::wgsl_with(&c, e, &hook), "sin(x[0] + x[1] + x[2] + x[3])");
    assert_eq!(
        print::latex_with(&c, e, &|s| format!("x_{{{}}}", s.index())),
        "\\sin\\left(x_{0} + x_{1} + x_{2} + x_{3}\\right)"
    );
    assert_eq!(print::sympy_with(&c, e, &|s| format!("s{}", s.index())), "sin(s0 + s1 + s2 + s3)");
    assert_eq!(print::identifier("x", Lang::Sympy), "x");
    assert_eq!(print::identifier("E", Lang::Sympy), "Symbol('E')");
    assert_eq!(print::identifier("lambda", Lang::Sympy), "Symbol('lambda')");
    assert_eq!(print::identifier("it's", Lang::Sympy), "Symbol('it\\'s')");
}

#[test]
fn shared_subexpressions_print_repeatedly() {
    let (mut c, [x, y, _]) = ctx_xyz();
    let s = c.add2(x, y);
    let t = c.sin(s);
    let e = c.mul2(t, s);
    assert_eq!(print::sympy(&c, e), "(x + y)*sin(x + y)");
}

// ---------------------------------------------------------------------------------------------
// Deep expressions.
// ---------------------------------------------------------------------------------------------

/// Runs `f` on a thread with a small stack, so that any recursion along the expression depth
/// would overflow.
fn on_small_stack(f: impl FnOnce() + Send + 'static) {
    std::thread::Builder::new().stack_size(256 * 1024).spawn(f).unwrap().join().unwrap();
}

const DEPTH: usize = 10_000;

#[test]
fn ten_thousand_nested_sines_print_in_every_language() {
    on_small_stack(|| {
        let (mut c, [x, _, _]) = ctx_xyz();
        let mut e = x;
        for _ in 0..DEPTH {
            e = c.sin(e);
        }
        let rust = print::rust(&c, e);
        assert!(rust.starts_with("x.sin().sin()") && rust.ends_with(".sin()"));
        assert_eq!(rust.len(), 1 + 6 * DEPTH);
        let cc = print::c(&c, e);
        assert_eq!(cc, format!("{}x{}", "sin(".repeat(DEPTH), ")".repeat(DEPTH)));
        assert_eq!(print::wgsl(&c, e), cc);
        let latex = print::latex(&c, e);
        assert_eq!(latex, format!("{}x{}", "\\sin\\left(".repeat(DEPTH), "\\right)".repeat(DEPTH)));
        let sympy = print::sympy(&c, e);
        assert_eq!(sympy, cc);
        // The reader is iterative too.
        assert_eq!(parse_sympy(&mut c, &sympy).unwrap(), e);
    });
}

#[test]
fn deep_mixed_expressions_print_in_every_language() {
    on_small_stack(|| {
        let (mut c, [x, y, _]) = ctx_xyz();
        let third = c.rational(1, 3);
        let mut e = x;
        for i in 0..DEPTH as i64 {
            let k = c.int(i);
            e = match i % 6 {
                0 => c.sin(e),
                1 => {
                    let p = c.mul2(e, y);
                    c.add2(p, k)
                }
                2 => {
                    let cond = c.lt(y, k);
                    c.select(cond, e, x)
                }
                3 => {
                    let one = c.one();
                    let s = c.add2(e, one);
                    c.pow(s, third)
                }
                4 => c.abs(e),
                _ => {
                    let cond = c.lt(e, k);
                    c.mul2(cond, y)
                }
            };
        }
        for lang in [Lang::Rust, Lang::C, Lang::Wgsl, Lang::Latex, Lang::Sympy] {
            let s = print::print(&c, e, lang);
            assert!(s.len() > 5 * DEPTH, "{lang:?}");
        }
        let text = print::sympy(&c, e);
        assert_eq!(parse_sympy(&mut c, &text).unwrap(), e);
    });
}

// ---------------------------------------------------------------------------------------------
// The SymPy round trip.
// ---------------------------------------------------------------------------------------------

/// A random expression, built through the builders by [`build`].
#[derive(Clone, Debug)]
enum G {
    Sym(usize),
    Int(i64),
    Rat(i64, i64),
    Float(f64),
    Add(Vec<G>),
    Mul(Vec<G>),
    Neg(Box<G>),
    Div(Box<G>, Box<G>),
    PowInt(Box<G>, i64),
    PowRat(Box<G>, (i64, i64)),
    PowFloat(Box<G>, f64),
    Pow(Box<G>, Box<G>),
    F1(usize, Box<G>),
    F2(usize, Box<G>, Box<G>),
    Stumpff(u32, Box<G>),
    Cmp(usize, Box<G>, Box<G>),
    Select(Box<G>, Box<G>, Box<G>),
}

const FN2: [Fn2; 3] = [Fn2::Atan2, Fn2::Min, Fn2::Max];
const CMP: [CmpOp; 6] = [CmpOp::Lt, CmpOp::Le, CmpOp::Gt, CmpOp::Ge, CmpOp::Eq, CmpOp::Ne];

fn float_strategy() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<f64>().prop_filter("NaN constants compare by bits", |x| !x.is_nan()),
        prop::sample::select(vec![
            0.5,
            2.5,
            -1.0,
            1.0,
            3.0,
            -0.25,
            0.1,
            1e-300,
            1e300,
            5e-324,
            f64::INFINITY,
            f64::NEG_INFINITY
        ]),
    ]
}

fn gen_expr() -> impl Strategy<Value = G> {
    let leaf = prop_oneof![
        5 => (0usize..3).prop_map(G::Sym),
        2 => (-5i64..=5).prop_map(G::Int),
        1 => (-7i64..=7, 1i64..=6).prop_map(|(p, q)| G::Rat(p, q)),
        1 => float_strategy().prop_map(G::Float),
    ];
    leaf.prop_recursive(5, 40, 3, |inner| {
        let b = move || inner.clone().prop_map(Box::new);
        prop_oneof![
            prop::collection::vec(b().prop_map(|g| *g), 2..4).prop_map(G::Add),
            prop::collection::vec(b().prop_map(|g| *g), 2..4).prop_map(G::Mul),
            b().prop_map(G::Neg),
            (b(), b()).prop_map(|(a, d)| G::Div(a, d)),
            (b(), -3i64..=5).prop_map(|(a, n)| G::PowInt(a, n)),
            (b(), prop::sample::select(vec![(1, 2), (-1, 2), (1, 3), (2, 3), (-3, 2)]))
                .prop_map(|(a, r)| G::PowRat(a, r)),
            (b(), prop::sample::select(vec![0.5, 2.5, -1.0, -0.5, 3.0, -2.0])).prop_map(|(a, f)| G::PowFloat(a, f)),
            (b(), b()).prop_map(|(a, e)| G::Pow(a, e)),
            (0usize..7, b()).prop_map(|(f, a)| G::F1(f, a)),
            (0usize..3, b(), b()).prop_map(|(f, a, d)| G::F2(f, a, d)),
            (0u32..5, b()).prop_map(|(n, a)| G::Stumpff(n, a)),
            (0usize..6, b(), b()).prop_map(|(op, a, d)| G::Cmp(op, a, d)),
            (b(), b(), b()).prop_map(|(k, a, d)| G::Select(k, a, d)),
            (0usize..6, b(), b(), b(), b()).prop_map(|(op, l, r, a, d)| G::Select(Box::new(G::Cmp(op, l, r)), a, d)),
        ]
    })
}

fn build(c: &mut Context, g: &G, v: &[ExprId; 3]) -> ExprId {
    match g {
        G::Sym(i) => v[*i],
        G::Int(n) => c.int(*n),
        G::Rat(p, q) => c.rational(*p, *q),
        G::Float(x) => c.float(*x),
        G::Add(xs) => {
            let ts: Vec<ExprId> = xs.iter().map(|x| build(c, x, v)).collect();
            c.add(&ts)
        }
        G::Mul(xs) => {
            let ts: Vec<ExprId> = xs.iter().map(|x| build(c, x, v)).collect();
            c.mul(&ts)
        }
        G::Neg(a) => {
            let a = build(c, a, v);
            c.neg(a)
        }
        G::Div(a, b) => {
            let a = build(c, a, v);
            let b = build(c, b, v);
            c.div(a, b)
        }
        G::PowInt(a, n) => {
            let a = build(c, a, v);
            c.powi(a, *n)
        }
        G::PowRat(a, (p, q)) => {
            let a = build(c, a, v);
            let r = c.rational(*p, *q);
            c.pow(a, r)
        }
        G::PowFloat(a, f) => {
            let a = build(c, a, v);
            let e = c.float(*f);
            c.pow(a, e)
        }
        G::Pow(a, e) => {
            let a = build(c, a, v);
            let e = build(c, e, v);
            c.pow(a, e)
        }
        G::F1(f, a) => {
            let a = build(c, a, v);
            c.fn1(Fn1::ALL[*f], a)
        }
        G::F2(f, a, b) => {
            let a = build(c, a, v);
            let b = build(c, b, v);
            c.fn2(FN2[*f], a, b)
        }
        G::Stumpff(n, a) => {
            let a = build(c, a, v);
            c.stumpff(*n, a)
        }
        G::Cmp(op, a, b) => {
            let a = build(c, a, v);
            let b = build(c, b, v);
            c.cmp(CMP[*op], a, b)
        }
        G::Select(k, a, b) => {
            let k = build(c, k, v);
            let a = build(c, a, v);
            let b = build(c, b, v);
            c.select(k, a, b)
        }
    }
}

/// Why the parsed expression may be a different (but numerically identical) node than the
/// original, or `None` when canonical form guarantees the same id.
///
/// The printer writes a comparison used as a number as `Piecewise((1, rel), (0, True))` and a
/// select condition `c` that is not a comparison as `Ne(c, 0)`; the reader maps both back (to
/// `rel` and to `c`). So an original `select(rel, 1, 0)` reads back as `rel`, `select(c, 1, 0)`
/// for a non-comparison `c` as `Ne(c, 0)`, and `select(Ne(c, 0), a, b)` as `select(c, a, b)`:
/// equal values, different nodes. NaN constants are compared by bits in the arena, and
/// arithmetic makes NaNs with other bits than the reader's `nan`.
fn why_not_identical(c: &Context, e: ExprId) -> Option<&'static str> {
    for id in c.reachable(&[e]) {
        match c.node(id) {
            Node::Num(Num::Float(x)) if x.is_nan() => return Some("NaN constant"),
            Node::Select(k, a, b) => {
                if let Node::Cmp(CmpOp::Ne, _, z) = c.node(*k) {
                    if c.as_num(*z) == Some(Num::ZERO) {
                        return Some("select on Ne(c, 0)");
                    }
                }
                if c.as_num(*a) == Some(Num::ONE) && c.as_num(*b) == Some(Num::ZERO) {
                    return Some("select(c, 1, 0)");
                }
            }
            _ => {}
        }
    }
    None
}

/// Equal to a relative 1e-12 (or both NaN, or both below 1e-300 apart: subnormal rounding).
fn close(a: f64, b: f64) -> bool {
    (a.is_nan() && b.is_nan()) || a == b || (a - b).abs() <= (1e-12 * a.abs().max(b.abs())).max(1e-300)
}

/// Cases the round-trip property once found, kept as plain tests.
#[test]
fn round_trip_regressions() {
    let (mut c, [x, y, _]) = ctx_xyz();
    let mut cases = Vec::new();
    // 1/0^2 must stay 0^-2 (1/0**2 would read back as 1/0).
    let z0 = c.zero();
    let p = c.powi(z0, -2);
    let s = c.add2(p, x);
    cases.push(c.mul2(s, x));
    // A Ne(c, 0) comparison used as a number.
    let ne = c.cmp(CmpOp::Ne, x, z0);
    cases.push(c.lt(x, ne));
    // A coefficient over a single sum: x/(2*(x + y)), not x/(2*x + 2*y).
    let m2 = c.int(-2);
    let q = c.div(x, m2);
    let xy = c.add2(x, y);
    cases.push(c.div(q, xy));
    // A float coefficient -1.0 inside a sum: x - 1.0*y.
    let mf = c.float(-1.0);
    let t = c.mul2(mf, y);
    cases.push(c.add2(x, t));
    // A float exponent -1.0: x**(-1.0).
    let p = c.pow(x, mf);
    cases.push(c.mul2(p, y));
    for e in cases {
        let text = print::sympy(&c, e);
        assert_eq!(parse(&mut c, &text), e, "{text}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// The acceptance criterion: SymPy output reads back through `parse_sympy` to the same
    /// node, or (for the cases in `why_not_identical`) to one with the same values.
    #[test]
    fn sympy_output_round_trips(g in gen_expr(), pts in prop::collection::vec(prop::array::uniform3(-3.0f64..3.0), 3)) {
        let (mut c, v) = ctx_xyz();
        let e = build(&mut c, &g, &v);
        let text = print::sympy(&c, e);
        let back = parse_sympy(&mut c, &text).map_err(|err| TestCaseError::fail(format!("{text}: {err}")))?;
        match why_not_identical(&c, e) {
            None => prop_assert_eq!(back, e, "printed {}\nread back as {}", text, print::sympy(&c, back)),
            Some(_) => {
                // The new nodes get new ids, which can reorder operands of enclosing sums and
                // products; evaluation order then differs and may underflow or overflow
                // differently. Accept such differences when the text is a fixed point.
                let again = print::sympy(&c, back);
                for p in &pts {
                    let (a, b) = (c.eval(e, p), c.eval(back, p));
                    prop_assert!(close(a, b) || again == text, "{} at {:?}: {} vs {} ({})", text, p, a, b, again);
                }
            }
        }
        // The other printers accept every expression too.
        for lang in [Lang::Rust, Lang::C, Lang::Wgsl, Lang::Latex] {
            prop_assert!(!print::print(&c, e, lang).is_empty());
        }
    }

    /// Any float constant reads back bit for bit (NaN aside).
    #[test]
    fn float_constants_round_trip(x in any::<f64>().prop_filter("not NaN", |x| !x.is_nan())) {
        let mut c = Context::new();
        let e = c.float(x);
        let text = print::sympy(&c, e);
        prop_assert_eq!(parse_sympy(&mut c, &text).unwrap(), e, "{}", text);
    }

    /// Any symbol name survives the round trip, via `Symbol('...')` when it is not plain.
    #[test]
    fn symbol_names_round_trip(name in ".*") {
        let mut c = Context::new();
        let s = c.symbol(&name);
        let e = c.sin(s);
        let text = print::sympy(&c, e);
        let back = parse_sympy(&mut c, &text).map_err(|err| TestCaseError::fail(format!("{text}: {err}")))?;
        prop_assert_eq!(back, e, "{}", text);
    }
}

// ---------------------------------------------------------------------------------------------
// The reader.
// ---------------------------------------------------------------------------------------------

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
