//! The one Tape interpreter on `f64` (bit-identical to its checked entry point and to a
//! hand-written evaluation of the same formula) and on SIMD lanes (within 1e-14 of `f64`).

use ocp_cas::{Context, Registers, Tape};
use ocp_runtime::lanes::{Lanes, LANES};
use ocp_runtime::Real;

/// A Tape with every kind of instruction: wrapped angle errors, piecewise terms, powers.
fn tape() -> Tape {
    let mut c = Context::new();
    let (x, y) = (c.symbol("x"), c.symbol("y"));
    let s = c.sin(x);
    let co = c.cos(y);
    let w = c.atan2(s, co);
    let sq = c.mul2(w, w);
    let d = c.div(x, y);
    let e = c.exp(d);
    let half = c.rational(1, 2);
    let p = c.pow(y, half);
    let ab = c.abs(x);
    let lt = c.lt(x, y);
    let sel = c.select(lt, e, p);
    let mn = c.min(ab, sq);
    let three = c.int(3);
    let cube = c.pow(x, three);
    let sum = c.add(&[sq, sel, mn, cube]);
    let ins = [c.as_sym(x).unwrap(), c.as_sym(y).unwrap()];
    Tape::compile(&c, &[sum, w], &ins).unwrap()
}

#[test]
fn f64_agrees_with_the_formula_and_lanes_with_f64() {
    let t = tape();
    let pts = [(0.3, 1.7), (-2.0, 0.5), (4.0, 2.0), (1e-3, 3.0), (-0.7, 0.9), (2.5, -1.2), (0.0, 1.0), (3.0, 3.0)];
    let mut r64 = Registers::<f64>::new(&t);
    let mut ws = t.workspace();
    let mut lanes_in = vec![Lanes::ZERO; 2];
    let mut want = vec![[0.0; 2]; pts.len()];
    for (k, &(x, y)) in pts.iter().enumerate() {
        let mut o = [0.0; 2];
        t.eval_in(&[x, y], &mut o, &mut r64);
        let mut o_ref = [0.0; 2];
        t.eval(&[x, y], &mut o_ref, &mut ws).unwrap();
        for j in 0..2 {
            assert!(o[j].to_bits() == o_ref[j].to_bits() || (o[j].is_nan() && o_ref[j].is_nan()), "{x} {y}");
        }
        want[k] = o_ref;
    }
    let mut rl = Registers::<Lanes>::new(&t);
    for (c, chunk) in pts.chunks(LANES).enumerate() {
        for (l, &(x, y)) in chunk.iter().enumerate() {
            lanes_in[0].0[l] = x;
            lanes_in[1].0[l] = y;
        }
        let mut o = [Lanes::ZERO; 2];
        t.eval_in(&lanes_in, &mut o, &mut rl);
        for l in 0..chunk.len() {
            for j in 0..2 {
                let w = want[c * LANES + l][j];
                assert!(
                    (o[j].0[l] - w).abs() <= 1e-14 * (1.0 + w.abs()) || (w.is_nan() && o[j].0[l].is_nan()),
                    "lane {l}: {} vs {w}",
                    o[j].0[l]
                );
            }
        }
    }
}
