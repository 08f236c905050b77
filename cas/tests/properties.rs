//! Property tests of the CAS core against an independent reference: a plain recursive f64
//! evaluator of the same random expression trees (no CAS involved), plus central finite
//! differences of that reference for derivatives.
//!
//! Tolerances are scaled by a first-order rounding-error bound `m` that the reference computes
//! alongside each value (the sum of the magnitudes that flow into it), so cancellation in a random
//! expression does not make a correct result look wrong.

use ocp_cas::{CmpOp, Context, ExprId, SymId, Tape};
use proptest::prelude::*;

const NVARS: usize = 3;

#[derive(Clone, Debug)]
enum E {
    Var(usize),
    Int(i32),
    Rat(i32, i32),
    Float(f64),
    Add(Box<E>, Box<E>),
    Sub(Box<E>, Box<E>),
    Mul(Box<E>, Box<E>),
    Div(Box<E>, Box<E>),
    PowI(Box<E>, i32),
    PowR(Box<E>, i32, i32),
    Neg(Box<E>),
    Sin(Box<E>),
    Cos(Box<E>),
    Tan(Box<E>),
    Exp(Box<E>),
    Log(Box<E>),
    Sqrt(Box<E>),
    Abs(Box<E>),
    Atan2(Box<E>, Box<E>),
    Min(Box<E>, Box<E>),
    Max(Box<E>, Box<E>),
    Stumpff(u32, Box<E>),
    Select(CmpOp, Box<E>, Box<E>, Box<E>, Box<E>),
}

fn leaf() -> impl Strategy<Value = E> {
    prop_oneof![
        4 => (0..NVARS).prop_map(E::Var),
        1 => (-5i32..=5).prop_map(E::Int),
        1 => (-7i32..=7, 1i32..=6).prop_map(|(p, q)| E::Rat(p, q)),
        1 => (-3.0f64..3.0).prop_map(E::Float),
    ]
}

fn cmp_op() -> impl Strategy<Value = CmpOp> {
    prop_oneof![Just(CmpOp::Lt), Just(CmpOp::Le), Just(CmpOp::Gt), Just(CmpOp::Ge)]
}

fn expr() -> impl Strategy<Value = E> {
    expr_of_depth(6)
}

/// Random trees of depth ≤ `depth` that branch with high probability at each level (proptest's
/// `prop_recursive` favours tiny trees; these average a few dozen nodes).
fn expr_of_depth(depth: u32) -> BoxedStrategy<E> {
    if depth == 0 {
        return leaf().boxed();
    }
    let inner = expr_of_depth(depth - 1);
    let b = || inner.clone().prop_map(Box::new);
    prop_oneof![
        3 => leaf(),
        3 => (b(), b()).prop_map(|(a, c)| E::Add(a, c)),
        2 => (b(), b()).prop_map(|(a, c)| E::Sub(a, c)),
        3 => (b(), b()).prop_map(|(a, c)| E::Mul(a, c)),
        1 => (b(), b()).prop_map(|(a, c)| E::Div(a, c)),
        1 => (b(), -3i32..=4).prop_map(|(a, n)| E::PowI(a, n)),
        1 => (b(), -3i32..=5, 2i32..=3).prop_map(|(a, p, q)| E::PowR(a, p, q)),
        1 => b().prop_map(E::Neg),
        1 => b().prop_map(E::Sin),
        1 => b().prop_map(E::Cos),
        1 => b().prop_map(E::Tan),
        1 => b().prop_map(E::Exp),
        1 => b().prop_map(E::Log),
        1 => b().prop_map(E::Sqrt),
        1 => b().prop_map(E::Abs),
        1 => (b(), b()).prop_map(|(a, c)| E::Atan2(a, c)),
        1 => (b(), b()).prop_map(|(a, c)| E::Min(a, c)),
        1 => (b(), b()).prop_map(|(a, c)| E::Max(a, c)),
        1 => (0u32..6, b()).prop_map(|(n, a)| E::Stumpff(n, a)),
        1 => (cmp_op(), b(), b(), b(), b()).prop_map(|(o, p, q, a, c)| E::Select(o, p, q, a, c)),
    ]
    .boxed()
}

/// Reference value, error-magnitude bound, and whether the point is safely inside the smooth,
/// well-conditioned domain (away from kinks, poles and overflow).
#[derive(Clone, Copy, Debug)]
struct R {
    v: f64,
    m: f64,
    ok: bool,
}

fn r(v: f64, m: f64, ok: bool) -> R {
    // m: magnitudes propagated from the operands, plus the rounding of this result itself.
    let m = m.abs() + v.abs();
    R { v, m, ok: ok && v.is_finite() && v.abs() < 1e6 && m.is_finite() }
}

/// Stumpff c_n(s) by its series summed naively in f64 (|s| is kept small by the domain rules).
fn stumpff_ref(n: u32, s: f64) -> f64 {
    let mut f = 1.0;
    for k in 2..=n {
        f *= k as f64;
    }
    let (mut term, mut sum) = (1.0 / f, 0.0);
    for k in 1..200u32 {
        sum += term;
        term *= -s / (((2 * k + n - 1) * (2 * k + n)) as f64);
        if term.abs() < 1e-30 * sum.abs().max(1e-300) {
            break;
        }
    }
    sum
}

fn reference(e: &E, x: &[f64]) -> R {
    use E::*;
    const KINK: f64 = 1e-3;
    match e {
        Var(i) => r(x[*i], 0.0, true),
        Int(n) => r(*n as f64, 0.0, true),
        Rat(p, q) => r(*p as f64 / *q as f64, 0.0, true),
        Float(v) => r(*v, 0.0, true),
        Add(a, b) | Sub(a, b) => {
            let (a, b) = (reference(a, x), reference(b, x));
            let v = if matches!(e, Add(..)) { a.v + b.v } else { a.v - b.v };
            r(v, a.m + b.m, a.ok && b.ok)
        }
        Mul(a, b) => {
            let (a, b) = (reference(a, x), reference(b, x));
            r(a.v * b.v, a.m * b.v.abs() + a.v.abs() * b.m, a.ok && b.ok)
        }
        Div(a, b) => {
            let (a, b) = (reference(a, x), reference(b, x));
            let v = a.v / b.v;
            r(v, (a.m + v.abs() * b.m) / b.v.abs(), a.ok && b.ok && b.v.abs() > 0.1)
        }
        PowI(a, n) => {
            let a = reference(a, x);
            let v = a.v.powi(*n);
            let d = *n as f64 * a.v.powi(*n - 1);
            r(v, d.abs() * a.m, a.ok && (*n >= 0 || a.v.abs() > 0.1))
        }
        PowR(a, p, q) => {
            let a = reference(a, x);
            let ex = *p as f64 / *q as f64;
            let v = a.v.powf(ex);
            let d = ex * a.v.powf(ex - 1.0);
            r(v, d.abs() * a.m, a.ok && a.v > 0.05)
        }
        Neg(a) => {
            let a = reference(a, x);
            r(-a.v, a.m, a.ok)
        }
        Sin(a) | Cos(a) | Exp(a) => {
            let a = reference(a, x);
            let (v, d) = match e {
                Sin(_) => (a.v.sin(), a.v.cos()),
                Cos(_) => (a.v.cos(), a.v.sin()),
                _ => (a.v.exp(), a.v.exp()),
            };
            r(v, d.abs() * a.m, a.ok && a.v.abs() < 50.0)
        }
        Tan(a) => {
            let a = reference(a, x);
            let c = a.v.cos();
            r(a.v.tan(), a.m / (c * c), a.ok && c.abs() > 0.1)
        }
        Log(a) => {
            let a = reference(a, x);
            r(a.v.ln(), a.m / a.v.abs(), a.ok && a.v > 0.1)
        }
        Sqrt(a) => {
            let a = reference(a, x);
            r(a.v.sqrt(), a.m / (2.0 * a.v.sqrt()), a.ok && a.v > 0.05)
        }
        Abs(a) => {
            let a = reference(a, x);
            r(a.v.abs(), a.m, a.ok && a.v.abs() > KINK)
        }
        Atan2(a, b) => {
            let (a, b) = (reference(a, x), reference(b, x));
            let n2 = a.v * a.v + b.v * b.v;
            let v = a.v.atan2(b.v);
            // Away from the origin and from the branch cut (negative x axis).
            let cut = b.v < 0.0 && a.v.abs() < 0.05;
            r(v, (b.v.abs() * a.m + a.v.abs() * b.m) / n2, a.ok && b.ok && n2 > 0.01 && !cut)
        }
        Min(a, b) | Max(a, b) => {
            let (a, b) = (reference(a, x), reference(b, x));
            let v = if matches!(e, Min(..)) { a.v.min(b.v) } else { a.v.max(b.v) };
            r(v, a.m.max(b.m), a.ok && b.ok && (a.v - b.v).abs() > KINK)
        }
        Stumpff(n, a) => {
            let a = reference(a, x);
            let v = stumpff_ref(*n, a.v);
            let d = (*n as f64 * stumpff_ref(n + 2, a.v) - stumpff_ref(n + 1, a.v)) / 2.0;
            r(v, d.abs() * a.m, a.ok && a.v.abs() < 30.0)
        }
        Select(op, p, q, a, b) => {
            let (p, q) = (reference(p, x), reference(q, x));
            let (a, b) = (reference(a, x), reference(b, x));
            let take_a = op.apply(p.v, q.v);
            let pick = if take_a { a } else { b };
            r(pick.v, pick.m, p.ok && q.ok && pick.ok && (p.v - q.v).abs() > KINK)
        }
    }
}

fn build(c: &mut Context, e: &E, vars: &[ExprId]) -> ExprId {
    use E::*;
    match e {
        Var(i) => vars[*i],
        Int(n) => c.int(*n as i64),
        Rat(p, q) => c.rational(*p as i64, *q as i64),
        Float(v) => c.float(*v),
        Add(a, b) => {
            let (a, b) = (build(c, a, vars), build(c, b, vars));
            c.add2(a, b)
        }
        Sub(a, b) => {
            let (a, b) = (build(c, a, vars), build(c, b, vars));
            c.sub(a, b)
        }
        Mul(a, b) => {
            let (a, b) = (build(c, a, vars), build(c, b, vars));
            c.mul2(a, b)
        }
        Div(a, b) => {
            let (a, b) = (build(c, a, vars), build(c, b, vars));
            c.div(a, b)
        }
        PowI(a, n) => {
            let a = build(c, a, vars);
            c.powi(a, *n as i64)
        }
        PowR(a, p, q) => {
            let a = build(c, a, vars);
            let ex = c.rational(*p as i64, *q as i64);
            c.pow(a, ex)
        }
        Neg(a) => {
            let a = build(c, a, vars);
            c.neg(a)
        }
        Sin(a) => {
            let a = build(c, a, vars);
            c.sin(a)
        }
        Cos(a) => {
            let a = build(c, a, vars);
            c.cos(a)
        }
        Tan(a) => {
            let a = build(c, a, vars);
            c.tan(a)
        }
        Exp(a) => {
            let a = build(c, a, vars);
            c.exp(a)
        }
        Log(a) => {
            let a = build(c, a, vars);
            c.log(a)
        }
        Sqrt(a) => {
            let a = build(c, a, vars);
            c.sqrt(a)
        }
        Abs(a) => {
            let a = build(c, a, vars);
            c.abs(a)
        }
        Atan2(a, b) => {
            let (a, b) = (build(c, a, vars), build(c, b, vars));
            c.atan2(a, b)
        }
        Min(a, b) => {
            let (a, b) = (build(c, a, vars), build(c, b, vars));
            c.min(a, b)
        }
        Max(a, b) => {
            let (a, b) = (build(c, a, vars), build(c, b, vars));
            c.max(a, b)
        }
        Stumpff(n, a) => {
            let a = build(c, a, vars);
            c.stumpff(*n, a)
        }
        Select(op, p, q, a, b) => {
            let (p, q) = (build(c, p, vars), build(c, q, vars));
            let cond = c.cmp(*op, p, q);
            let (a, b) = (build(c, a, vars), build(c, b, vars));
            c.select(cond, a, b)
        }
    }
}

fn setup(e: &E) -> (Context, Vec<SymId>, ExprId) {
    let mut c = Context::new();
    let vars: Vec<ExprId> = (0..NVARS).map(|i| c.symbol(&format!("x{i}"))).collect();
    let syms: Vec<SymId> = vars.iter().map(|&v| c.as_sym(v).unwrap()).collect();
    let f = build(&mut c, e, &vars);
    (c, syms, f)
}

fn point() -> impl Strategy<Value = Vec<f64>> {
    proptest::collection::vec(-2.0f64..2.0, NVARS)
}

fn cases(n: u32) -> ProptestConfig {
    ProptestConfig { cases: n, max_global_rejects: 1_000_000, ..ProptestConfig::default() }
}

proptest! {
    #![proptest_config(cases(3000))]

    /// Construction-time simplification never changes a value; the DAG evaluator and the Tape
    /// interpreter (lowering, CSE, dead-code removal) agree with the independent reference.
    #[test]
    fn simplification_and_tape_preserve_values(e in expr(), x in point()) {
        let rf = reference(&e, &x);
        prop_assume!(rf.ok);
        let (c, syms, f) = setup(&e);
        let tol = 1e-12 * (rf.m + 1e-300);
        let direct = c.eval(f, &x);
        prop_assert!((direct - rf.v).abs() <= tol, "eval {} vs reference {} (tol {})", direct, rf.v, tol);
        let tape = Tape::compile(&c, &[f], &syms).unwrap();
        let t = tape.eval_vec(&x).unwrap()[0];
        prop_assert!((t - rf.v).abs() <= tol, "tape {} vs reference {} (tol {})", t, rf.v, tol);
    }

    /// Symbolic derivatives agree with central finite differences of the reference.
    #[test]
    fn derivatives_match_finite_differences(e in expr(), x in point(), k in 0..NVARS) {
        let rf = reference(&e, &x);
        prop_assume!(rf.ok);
        let fd_at = |h: f64| {
            let mut xp = x.clone();
            let mut xm = x.clone();
            xp[k] += h;
            xm[k] -= h;
            let (p, m) = (reference(&e, &xp), reference(&e, &xm));
            (p.ok && m.ok).then(|| (p.v - m.v) / (2.0 * h))
        };
        let h = 1e-4;
        let (Some(fd1), Some(fd2)) = (fd_at(h), fd_at(h / 2.0)) else { return Err(TestCaseError::reject("kink within step")) };
        // Richardson extrapolation; the difference between the two estimates bounds the error.
        let fd = (4.0 * fd2 - fd1) / 3.0;
        prop_assume!((fd1 - fd2).abs() <= 1e-4 * (1.0 + fd.abs()));
        let (mut c, syms, f) = setup(&e);
        let d = c.diff(f, syms[k]);
        let dv = c.eval(d, &x);
        prop_assert!((dv - fd).abs() <= 1e-6 * (1.0 + fd.abs()), "d/dx{} = {} vs fd {}", k, dv, fd);
    }
}

proptest! {
    #![proptest_config(cases(500))]

    /// Jacobian and Hessian entries are the derivatives of the right entries (checked by finite
    /// differences of the symbolic gradient, an independent path through `eval`).
    #[test]
    fn hessian_is_jacobian_of_gradient(e in expr(), x in point()) {
        let rf = reference(&e, &x);
        prop_assume!(rf.ok);
        let (mut c, syms, f) = setup(&e);
        let g = c.gradient(f, &syms);
        let h = c.hessian(f, &syms);
        let jac = c.jacobian(&g, &syms);
        for i in 0..NVARS {
            for j in 0..NVARS {
                let a = c.eval(h[i][j], &x);
                let b = c.eval(jac[i][j], &x);
                prop_assert!((a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs())) || (a.is_nan() && b.is_nan()),
                    "H[{}][{}] = {} vs J(grad) = {}", i, j, a, b);
            }
        }
    }
}

#[test]
fn deep_expressions_do_not_overflow_the_stack() {
    let mut c = Context::new();
    let x = c.symbol("x");
    let xs = c.as_sym(x).unwrap();
    let mut e = x;
    for _ in 0..20_000 {
        let s = c.sin(e);
        e = c.add2(s, x);
    }
    let d = c.diff(e, xs);
    let tape = Tape::compile(&c, &[e, d], &[xs]).unwrap();
    let v = tape.eval_vec(&[0.1]).unwrap();
    assert!(v.iter().all(|v| v.is_finite()));
    assert!((c.eval(e, &[0.1]) - v[0]).abs() < 1e-12);
}

proptest! {
    #![proptest_config(cases(600))]

    /// The Taylor polynomial of order 8 about 0 in x0 matches the reference value at x0 = t.
    /// t = 1e-3 keeps the remainder below the tolerance even for generated expressions whose
    /// complex singularities are as close as 0.02 (products of frequencies like tan(cos(23 x))
    /// bring them that close); the exact higher coefficients are checked in
    /// `known_taylor_coefficients`.
    #[test]
    fn taylor_polynomial_matches_function_near_zero(e in expr(), y in point()) {
        let t = 1e-3;
        let mut at0 = y.clone();
        at0[0] = 0.0;
        let mut at_t = y.clone();
        at_t[0] = t;
        let (r0, rt) = (reference(&e, &at0), reference(&e, &at_t));
        // Large magnitudes (e.g. tan(exp(5 + …))) signal a radius of convergence comparable to
        // t, where a degree-8 polynomial is not expected to match.
        prop_assume!(r0.ok && rt.ok && r0.m < 100.0 && rt.m < 100.0);
        let (mut c, syms, f) = setup(&e);
        let Ok(poly) = c.taylor(f, syms[0], 8) else { return Err(TestCaseError::reject("not analytic")) };
        let v = c.eval(poly, &at_t);
        // A pole (of tan, log, a reciprocal) within a few t of 0 leaves a degree-8 polynomial
        // far from f(t) however right its coefficients are: a miss counts only where the terms
        // of degree 9 to 12 at t are negligible (computed only then: they are costly).
        if (v - rt.v).abs() > 1e-8 * (1.0 + rt.m) {
            let Ok(longer) = c.taylor(f, syms[0], 12) else { return Err(TestCaseError::reject("not analytic")) };
            let tail = (c.eval(longer, &at_t) - v).abs();
            prop_assume!(tail <= 1e-10 * (1.0 + rt.m), "the series has not converged at t (tail {})", tail);
        }
        prop_assert!((v - rt.v).abs() <= 1e-8 * (1.0 + rt.m), "taylor {} vs f(t) {}", v, rt.v);
    }
}

#[test]
fn known_taylor_coefficients() {
    use ocp_cas::Rational;
    let mut c = Context::new();
    let x = c.symbol("x");
    let xs = c.as_sym(x).unwrap();
    let rat = |c: &Context, e: ExprId| c.as_num(e).and_then(|n| n.as_rational());
    let q = |p: i128, d: i128| Rational::new(p, d);
    let check = |c: &mut Context, e: ExprId, want: &[Option<Rational>]| {
        let cs = c.taylor_coeffs(e, xs, want.len() - 1).unwrap();
        let got: Vec<Option<Rational>> = cs.iter().map(|&k| rat(c, k)).collect();
        assert_eq!(got, want);
    };
    // tan x = x + x³/3 + 2x⁵/15 + 17x⁷/315
    let e = c.tan(x);
    check(&mut c, e, &[q(0, 1), q(1, 1), q(0, 1), q(1, 3), q(0, 1), q(2, 15), q(0, 1), q(17, 315)]);
    // log(1 + x) = x − x²/2 + x³/3 − x⁴/4
    let one = c.one();
    let opx = c.add2(one, x);
    let e = c.log(opx);
    check(&mut c, e, &[q(0, 1), q(1, 1), q(-1, 2), q(1, 3), q(-1, 4)]);
    // √(1 + x) = 1 + x/2 − x²/8 + x³/16 − 5x⁴/128
    let e = c.sqrt(opx);
    check(&mut c, e, &[q(1, 1), q(1, 2), q(-1, 8), q(1, 16), q(-5, 128)]);
    // (1 − cos x)/x² = c₂(x²) = 1/2 − x²/24 + x⁴/720
    let cx = c.cos(x);
    let n = c.sub(one, cx);
    let x2 = c.powi(x, 2);
    let e = c.div(n, x2);
    let want = [q(1, 2), q(0, 1), q(-1, 24), q(0, 1), q(1, 720)];
    check(&mut c, e, &want);
    let e = c.arc_versine(x2);
    check(&mut c, e, &want);
    // c₃(x²)·x³ = x − sin x
    let e = c.arc_sine_remainder(x2);
    let x3 = c.powi(x, 3);
    let e = c.mul2(e, x3);
    check(&mut c, e, &[q(0, 1), q(0, 1), q(0, 1), q(1, 6), q(0, 1), q(-1, 120)]);
    // exp(sin x) = 1 + x + x²/2 − x⁴/8
    let s = c.sin(x);
    let e = c.exp(s);
    check(&mut c, e, &[q(1, 1), q(1, 1), q(1, 2), q(0, 1), q(-1, 8)]);
    // Symbolic coefficients: exp(a x) = Σ aᵏ xᵏ / k!
    let a = c.symbol("a");
    let ax = c.mul2(a, x);
    let e = c.exp(ax);
    let cs = c.taylor_coeffs(e, xs, 3).unwrap();
    let a3 = c.powi(a, 3);
    let sixth = c.rational(1, 6);
    assert_eq!(cs[3], c.mul2(sixth, a3));
}
