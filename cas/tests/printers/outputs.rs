//! Exact output per language for hand-picked expressions, literals, naming hooks.

use super::{ctx_xyz, parse};
use ocp_cas::print::{self, Lang};
use ocp_cas::{Context, Num};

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
