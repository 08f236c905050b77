//! The SymPy print → parse round trip on random expressions.

use super::{close, ctx_xyz, parse};
use ocp_cas::parse::parse_sympy;
use ocp_cas::print::{self, Lang};
use ocp_cas::{CmpOp, Context, ExprId, Fn1, Fn2, Node, Num};
use proptest::prelude::*;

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
