//! Closed-form definite integration against Gauss–Legendre quadrature.
//!
//! The acceptance check: for random polynomial × trig integrands (sums of up to four terms
//! `c · x^k · [(x + c')²] · [T₁(a₁x + b₁) [· T₂(a₂x + b₂)]]` with symbolic `c`, `a`, `b` and
//! limits), the closed form of [`Context::integrate_definite`] agrees with 64-point
//! Gauss–Legendre to `1e-12 · (1 + ∫|f|)`.
//!
//! Why the generator looks the way it does:
//! * Every frequency the closed form divides by is at least 2 in magnitude, or exactly zero
//!   (structurally, so the term is a polynomial). The closed form carries `a^{−(j+1)}` with
//!   alternating terms whose cancellation loses about `k!/|a|^{k+1}` in floating point (a removable
//!   singularity at `a = 0`), so frequencies near zero would measure that, not integration
//!   errors. Product-to-sum turns `T₁ T₂` into frequencies `a₁ ± a₂`, so the second factor's
//!   frequency is built from the first (`a₁`, `−a₁`, `2a₁`, `a₁ + q`) to keep `a₁ ± a₂` either
//!   exactly 0 or at least 2.
//! * Frequencies are at most 27 and intervals at most 1 long, so the oscillation over the interval
//!   stays below ~27 rad, where 64-point Gauss–Legendre is converged to rounding (its error for
//!   `sin(ωx)` decays like `(e ω L / (8·64))^{128}`); the polynomial degree is at most 7 ≤ 127.

use ocp_cas::quadrature::{integrate_numeric, GaussLegendre};
use ocp_cas::{Context, ExprId, Num, Rational, SymId};
use proptest::prelude::*;

/// Symbols, created in this order so that `SymId::index` matches `Syms::values` positions.
struct Syms {
    x: SymId,
    p: ExprId,
    q: ExprId,
    r: ExprId,
    s: ExprId,
    lo: ExprId,
    hi: ExprId,
}

fn syms(c: &mut Context) -> Syms {
    let x = c.symbol("x");
    let x = c.as_sym(x).unwrap();
    Syms {
        x,
        p: c.symbol("p"),
        q: c.symbol("q"),
        r: c.symbol("r"),
        s: c.symbol("s"),
        lo: c.symbol("lo"),
        hi: c.symbol("hi"),
    }
}

#[derive(Clone, Debug)]
enum Coef {
    Rat(i64, i64),
    Float(f64),
}

/// A frequency of magnitude ≥ 2 given the symbol ranges (`p, q ∈ [2, 3]`).
#[derive(Clone, Debug)]
enum Freq {
    Int(i64),
    Float(f64),
    P,
    PQ,
    TwoP,
    PPlusQ,
    HalfPQ,
}

#[derive(Clone, Debug)]
enum Phase {
    Zero,
    Num(f64),
    Q,
    RMinusOne,
}

/// The second trig factor's frequency, relative to the first one's `a₁`.
#[derive(Clone, Debug)]
enum Rel {
    Same,
    Neg,
    Double,
    PlusQ,
}

#[derive(Clone, Debug)]
struct Trig {
    sin: bool,
    negate: bool,
    freq: Freq,
    phase: Phase,
    second: Option<(bool, Rel, Phase)>,
}

#[derive(Clone, Debug)]
struct Term {
    coef: Coef,
    times_s: bool,
    k: u32,
    shift: Option<Phase>,
    trig: Option<Trig>,
}

#[derive(Clone, Debug)]
struct Case {
    terms: Vec<Term>,
    p: f64,
    q: f64,
    r: f64,
    s: f64,
    lo: f64,
    len: f64,
    symbolic_limits: bool,
}

fn coef() -> impl Strategy<Value = Coef> {
    prop_oneof![
        ((-9i64..=9).prop_filter("nonzero", |n| *n != 0), 1i64..=6).prop_map(|(n, d)| Coef::Rat(n, d)),
        (-3.0f64..3.0).prop_map(Coef::Float),
    ]
}

fn freq() -> impl Strategy<Value = Freq> {
    prop_oneof![
        (2i64..=6).prop_map(Freq::Int),
        (2.0f64..6.0).prop_map(Freq::Float),
        Just(Freq::P),
        Just(Freq::PQ),
        Just(Freq::TwoP),
        Just(Freq::PPlusQ),
        Just(Freq::HalfPQ),
    ]
}

fn phase() -> impl Strategy<Value = Phase> {
    prop_oneof![Just(Phase::Zero), (-3.0f64..3.0).prop_map(Phase::Num), Just(Phase::Q), Just(Phase::RMinusOne),]
}

fn rel() -> impl Strategy<Value = Rel> {
    prop_oneof![Just(Rel::Same), Just(Rel::Neg), Just(Rel::Double), Just(Rel::PlusQ)]
}

fn trig() -> impl Strategy<Value = Trig> {
    (any::<bool>(), any::<bool>(), freq(), phase(), prop::option::of((any::<bool>(), rel(), phase())))
        .prop_map(|(sin, negate, freq, phase, second)| Trig { sin, negate, freq, phase, second })
}

fn term() -> impl Strategy<Value = Term> {
    (coef(), any::<bool>(), 0u32..=5, prop::option::weighted(0.25, phase()), prop::option::weighted(0.8, trig()))
        .prop_map(|(coef, times_s, k, shift, trig)| Term { coef, times_s, k, shift, trig })
}

fn case() -> impl Strategy<Value = Case> {
    (
        prop::collection::vec(term(), 1..=4),
        (2.0f64..3.0, 2.0f64..3.0, -2.0f64..2.0, 0.5f64..1.5),
        (-1.0f64..0.5, 0.1f64..1.0, any::<bool>()),
    )
        .prop_map(|(terms, (p, q, r, s), (lo, len, symbolic_limits))| Case {
            terms,
            p,
            q,
            r,
            s,
            lo,
            len,
            symbolic_limits,
        })
}

fn build_freq(c: &mut Context, y: &Syms, f: &Freq) -> ExprId {
    match f {
        Freq::Int(n) => c.int(*n),
        Freq::Float(v) => c.float(*v),
        Freq::P => y.p,
        Freq::PQ => c.mul2(y.p, y.q),
        Freq::TwoP => {
            let two = c.int(2);
            c.mul2(two, y.p)
        }
        Freq::PPlusQ => c.add2(y.p, y.q),
        Freq::HalfPQ => {
            let h = c.rational(1, 2);
            c.mul(&[h, y.p, y.q])
        }
    }
}

fn build_phase(c: &mut Context, y: &Syms, p: &Phase) -> ExprId {
    match p {
        Phase::Zero => c.zero(),
        Phase::Num(v) => c.float(*v),
        Phase::Q => y.q,
        Phase::RMinusOne => {
            let one = c.one();
            c.sub(y.r, one)
        }
    }
}

/// `T(a·x + b)`, with the product `a·x` deliberately left for expansion when `a` is a sum.
fn build_trig(c: &mut Context, y: &Syms, sin: bool, a: ExprId, b: ExprId) -> ExprId {
    let x = c.sym(y.x);
    let ax = c.mul2(a, x);
    let arg = c.add2(ax, b);
    if sin {
        c.sin(arg)
    } else {
        c.cos(arg)
    }
}

fn build(c: &mut Context, y: &Syms, case: &Case) -> ExprId {
    let x = c.sym(y.x);
    let mut terms = Vec::new();
    for t in &case.terms {
        let mut fs = Vec::new();
        fs.push(match t.coef {
            Coef::Rat(n, d) => c.rational(n, d),
            Coef::Float(v) => c.float(v),
        });
        if t.times_s {
            fs.push(y.s);
        }
        fs.push(c.powi(x, i64::from(t.k)));
        if let Some(sh) = &t.shift {
            let b = build_phase(c, y, sh);
            let xb = c.add2(x, b);
            fs.push(c.powi(xb, 2));
        }
        if let Some(tr) = &t.trig {
            let mut a1 = build_freq(c, y, &tr.freq);
            if tr.negate {
                a1 = c.neg(a1);
            }
            let b1 = build_phase(c, y, &tr.phase);
            fs.push(build_trig(c, y, tr.sin, a1, b1));
            if let Some((sin2, rel, ph2)) = &tr.second {
                let a2 = match rel {
                    Rel::Same => a1,
                    Rel::Neg => c.neg(a1),
                    Rel::Double => {
                        let two = c.int(2);
                        c.mul2(two, a1)
                    }
                    Rel::PlusQ => c.add2(a1, y.q),
                };
                let b2 = build_phase(c, y, ph2);
                fs.push(build_trig(c, y, *sin2, a2, b2));
            }
        }
        terms.push(c.mul(&fs));
    }
    c.add(&terms)
}

fn values(case: &Case) -> Vec<f64> {
    // x, p, q, r, s, lo, hi
    vec![f64::NAN, case.p, case.q, case.r, case.s, case.lo, case.lo + case.len]
}

/// `(∫ f, ∫ |f|)` over `[lo, hi]` by 64-point Gauss–Legendre, evaluating `f` on the DAG.
fn quadrature(c: &Context, f: ExprId, x: SymId, vals: &[f64], lo: f64, hi: f64) -> (f64, f64) {
    let gl = GaussLegendre::new(64);
    let at = |t: f64| c.eval_with(&[f], |s| if s == x { t } else { vals[s.index()] })[0];
    (gl.integrate(at, lo, hi), gl.integrate(|t| at(t).abs(), lo, hi))
}

fn limits(c: &mut Context, y: &Syms, case: &Case) -> (ExprId, ExprId) {
    if case.symbolic_limits {
        (y.lo, y.hi)
    } else {
        (c.float(case.lo), c.float(case.lo + case.len))
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// The acceptance criterion: closed form vs 64-point Gauss–Legendre, 1e-12.
    #[test]
    fn closed_form_matches_gauss_legendre(case in case()) {
        let mut c = Context::new();
        let y = syms(&mut c);
        let f = build(&mut c, &y, &case);
        let (lo, hi) = limits(&mut c, &y, &case);
        let closed = c.integrate_definite(f, y.x, lo, hi).expect("supported integrand");
        prop_assert!(!c.depends_on(closed, y.x));
        let vals = values(&case);
        let exact = c.eval(closed, &vals);
        let (gl, gl_abs) = quadrature(&c, f, y.x, &vals, case.lo, case.lo + case.len);
        let tol = 1e-12 * (1.0 + gl_abs);
        prop_assert!((exact - gl).abs() <= tol, "closed {exact} vs GL {gl} (∫|f| = {gl_abs}), diff {}", (exact - gl).abs());
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// The symbolic quadrature expression evaluates to the numeric quadrature, and the
    /// antiderivative is independent of the order of the limits (∫_a^b = −∫_b^a).
    #[test]
    fn symbolic_gauss_legendre_and_reversed_limits(case in case()) {
        let mut c = Context::new();
        let y = syms(&mut c);
        let f = build(&mut c, &y, &case);
        let (lo, hi) = limits(&mut c, &y, &case);
        let vals = values(&case);
        let sym_gl = c.integrate_gauss_legendre(f, y.x, lo, hi, 64);
        let v_sym = c.eval(sym_gl, &vals);
        let (gl, gl_abs) = quadrature(&c, f, y.x, &vals, case.lo, case.lo + case.len);
        prop_assert!((v_sym - gl).abs() <= 1e-13 * (1.0 + gl_abs), "{v_sym} vs {gl}");
        let fwd = c.integrate_definite(f, y.x, lo, hi).unwrap();
        let rev = c.integrate_definite(f, y.x, hi, lo).unwrap();
        let sum = c.add2(fwd, rev);
        prop_assert!(c.is_zero(sum));
    }
}

#[test]
fn sine_over_half_period() {
    let mut c = Context::new();
    let x = c.symbol("x");
    let xs = c.as_sym(x).unwrap();
    let s = c.sin(x);
    let zero = c.zero();
    let pi = c.float(std::f64::consts::PI);
    let r = c.integrate_definite(s, xs, zero, pi).unwrap();
    let v = c.as_num(r).expect("numeric").to_f64();
    assert!((v - 2.0).abs() < 1e-15, "{v}");
    // With a symbolic upper limit: 1 − cos(π_sym).
    let pis = c.symbol("pi");
    let r = c.integrate_definite(s, xs, zero, pis).unwrap();
    let one = c.one();
    let cp = c.cos(pis);
    assert_eq!(r, c.sub(one, cp));
    let pid = c.as_sym(pis).unwrap();
    assert!((c.eval_pairs(r, &[(pid, std::f64::consts::PI)]) - 2.0).abs() < 1e-15);
}

#[test]
fn cubic_is_exact_rational() {
    let mut c = Context::new();
    let x = c.symbol("x");
    let xs = c.as_sym(x).unwrap();
    let x3 = c.powi(x, 3);
    let zero = c.zero();
    let one = c.one();
    let r = c.integrate_definite(x3, xs, zero, one).unwrap();
    assert_eq!(c.as_num(r), Some(Num::Rat(Rational::new(1, 4).unwrap())));
    // Symbolic limits: (b⁴ − a⁴)/4.
    let a = c.symbol("a");
    let b = c.symbol("b");
    let r = c.integrate_definite(x3, xs, a, b).unwrap();
    let q = c.rational(1, 4);
    let a4 = c.powi(a, 4);
    let b4 = c.powi(b, 4);
    let d = c.sub(b4, a4);
    assert_eq!(r, c.mul2(q, d));
}

/// `∫_0^h l² cos(l φ / h) dl = h³ (sin φ/φ + 2 cos φ/φ² − 2 sin φ/φ³)` (two integrations by parts
/// by hand: `∫ l² cos(wl) = l² sin(wl)/w + 2l cos(wl)/w² − 2 sin(wl)/w³`, `w = φ/h`, zero at 0).
#[test]
fn curvature_moment_against_hand_derivation() {
    let mut c = Context::new();
    let l = c.symbol("l");
    let ls = c.as_sym(l).unwrap();
    let phi = c.symbol("phi");
    let h = c.symbol("h");
    let (phis, hs) = (c.as_sym(phi).unwrap(), c.as_sym(h).unwrap());
    let l2 = c.powi(l, 2);
    let lp = c.mul2(l, phi);
    let arg = c.div(lp, h);
    let co = c.cos(arg);
    let f = c.mul2(l2, co);
    let zero = c.zero();
    let closed = c.integrate_definite(f, ls, zero, h).unwrap();
    // Hand-derived form.
    let sp = c.sin(phi);
    let cp = c.cos(phi);
    let t1 = c.div(sp, phi);
    let two = c.int(2);
    let phi2 = c.powi(phi, 2);
    let phi3 = c.powi(phi, 3);
    let n2 = c.mul2(two, cp);
    let t2 = c.div(n2, phi2);
    let n3 = c.mul2(two, sp);
    let t3 = c.div(n3, phi3);
    let s12 = c.add2(t1, t2);
    let inner = c.sub(s12, t3);
    let h3 = c.powi(h, 3);
    let hand = c.mul2(h3, inner);
    // Structurally equal after expansion.
    let diff = c.sub(closed, hand);
    let diff = c.expand(diff);
    assert!(c.is_zero(diff));
    for &phv in &[0.3, 1.0, 2.5, 7.0, -4.0, 15.0] {
        for &hv in &[0.1, 1.0, 2.7] {
            let pairs = [(phis, phv), (hs, hv)];
            let a = c.eval_pairs(closed, &pairs);
            let b = c.eval_pairs(hand, &pairs);
            let g = integrate_numeric(|t| t * t * (t * phv / hv).cos(), 0.0, hv, 64);
            let scale = hv * hv * hv;
            assert!((a - b).abs() <= 1e-13 * scale, "φ = {phv}, h = {hv}: {a} vs {b}");
            assert!((a - g).abs() <= 1e-12 * scale, "φ = {phv}, h = {hv}: {a} vs GL {g}");
        }
    }
}

#[test]
fn trig_identities_integrate_exactly() {
    let mut c = Context::new();
    let x = c.symbol("x");
    let xs = c.as_sym(x).unwrap();
    let a = c.symbol("a");
    let b = c.symbol("b");
    // sin² + cos² = 1, so the integral is b − a exactly.
    let s = c.sin(x);
    let co = c.cos(x);
    let s2 = c.powi(s, 2);
    let c2 = c.powi(co, 2);
    let one = c.add2(s2, c2);
    let r = c.integrate_definite(one, xs, a, b).unwrap();
    assert_eq!(r, c.sub(b, a));
    // ∫_0^{2π} sin(3x) sin(5x) = 0 and ∫_0^{2π} sin²(3x) = π, numerically.
    let three = c.int(3);
    let five = c.int(5);
    let x3 = c.mul2(three, x);
    let x5 = c.mul2(five, x);
    let s3 = c.sin(x3);
    let s5 = c.sin(x5);
    let p = c.mul2(s3, s5);
    let zero = c.zero();
    let tau = c.float(std::f64::consts::TAU);
    let r = c.integrate_definite(p, xs, zero, tau).unwrap();
    assert!(c.as_num(r).unwrap().to_f64().abs() < 1e-14);
    let sq = c.powi(s3, 2);
    let r = c.integrate_definite(sq, xs, zero, tau).unwrap();
    assert!((c.as_num(r).unwrap().to_f64() - std::f64::consts::PI).abs() < 1e-14);
}

#[test]
fn unsupported_integrands_are_errors() {
    let mut c = Context::new();
    let x = c.symbol("x");
    let xs = c.as_sym(x).unwrap();
    let zero = c.zero();
    let one = c.one();
    let x2 = c.powi(x, 2);
    let e = c.exp(x2);
    match c.integrate_definite(e, xs, zero, one) {
        Err(ocp_cas::integrate::IntegrateError::Unsupported { term }) => assert!(term.contains("exp")),
        other => panic!("expected Unsupported, got {other:?}"),
    }
    let inv = c.recip(x);
    assert!(c.integrate_definite(inv, xs, one, e).is_err());
    // Supported and unsupported terms mixed: still an error, naming the bad term.
    let s = c.sin(x);
    let ex = c.exp(x);
    let m = c.mul2(s, ex);
    let f = c.add2(x2, m);
    let err = c.integrate_definite(f, xs, zero, one).unwrap_err();
    assert!(err.to_string().contains("exp(x)"), "{err}");
    // The quadrature alternative handles it: ∫_0^1 exp(x²) = 1.4626517459071816…
    let q = c.integrate_gauss_legendre(e, xs, zero, one, 20);
    let v = c.as_num(q).expect("numeric").to_f64();
    assert!((v - 1.462_651_745_907_181_6).abs() < 1e-14, "{v}");
}

#[test]
fn trig_of_symbolic_slope_removable_singularity_is_documented_behaviour() {
    // ∫_0^1 cos(a x) = sin(a)/a: finite for a ≠ 0, singular expression at a = 0.
    let mut c = Context::new();
    let x = c.symbol("x");
    let xs = c.as_sym(x).unwrap();
    let a = c.symbol("a");
    let asym = c.as_sym(a).unwrap();
    let ax = c.mul2(a, x);
    let co = c.cos(ax);
    let zero = c.zero();
    let one = c.one();
    let r = c.integrate_definite(co, xs, zero, one).unwrap();
    let sa = c.sin(a);
    assert_eq!(r, c.div(sa, a));
    assert!(c.eval_pairs(r, &[(asym, 0.0)]).is_nan());
    // A literally zero slope is a constant factor instead.
    let zx = c.mul2(zero, x);
    let b = c.symbol("b");
    let arg = c.add2(zx, b);
    let cb = c.cos(arg);
    let r = c.integrate_definite(cb, xs, zero, one).unwrap();
    assert_eq!(r, c.cos(b));
}
