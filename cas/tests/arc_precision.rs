//! Precision tests for `ocp_cas::arc` against an independent reference: the defining
//! series `c_n(s) = Σ (−s)^k / (2k+n)!` summed to convergence in double-double arithmetic
//! (about 106 bits), with the reciprocal factorials also computed in double-double here.

use ocp_cas::arc::{stumpff, stumpff_series_threshold, STUMPFF_MAX_ORDER};
use std::f64::consts::PI;

// ---------------------------------------------------------------------------------------
// Double-double arithmetic (unevaluated sums hi + lo, |lo| ≤ ulp(hi)/2).
// ---------------------------------------------------------------------------------------

#[derive(Clone, Copy, Debug)]
struct Dd {
    hi: f64,
    lo: f64,
}

/// `a + b` exactly (Knuth).
fn two_sum(a: f64, b: f64) -> Dd {
    let s = a + b;
    let bb = s - a;
    Dd { hi: s, lo: (a - (s - bb)) + (b - bb) }
}

/// `a + b` exactly, for `|a| ≥ |b|` (Dekker).
fn fast_two_sum(a: f64, b: f64) -> Dd {
    let s = a + b;
    Dd { hi: s, lo: b - (s - a) }
}

/// `a · b` exactly, with a fused multiply-add.
fn two_prod(a: f64, b: f64) -> Dd {
    let p = a * b;
    Dd { hi: p, lo: a.mul_add(b, -p) }
}

impl Dd {
    const ONE: Dd = Dd { hi: 1.0, lo: 0.0 };

    fn from_f64(x: f64) -> Dd {
        Dd { hi: x, lo: 0.0 }
    }

    fn neg(self) -> Dd {
        Dd { hi: -self.hi, lo: -self.lo }
    }

    fn add(self, o: Dd) -> Dd {
        let s = two_sum(self.hi, o.hi);
        let t = two_sum(self.lo, o.lo);
        let u = fast_two_sum(s.hi, s.lo + t.hi);
        fast_two_sum(u.hi, u.lo + t.lo)
    }

    fn mul(self, o: Dd) -> Dd {
        let p = two_prod(self.hi, o.hi);
        fast_two_sum(p.hi, p.lo + (self.hi * o.lo + self.lo * o.hi))
    }

    fn mul_f64(self, b: f64) -> Dd {
        let p = two_prod(self.hi, b);
        fast_two_sum(p.hi, p.lo + self.lo * b)
    }

    fn div_f64(self, b: f64) -> Dd {
        let q1 = self.hi / b;
        let p = two_prod(q1, b);
        let q2 = (((self.hi - p.hi) - p.lo) + self.lo) / b;
        fast_two_sum(q1, q2)
    }

    /// Rounded to the nearest `f64`.
    fn to_f64(self) -> f64 {
        self.hi + self.lo
    }
}

/// `1/m!` in double-double.
fn inv_factorial_dd(m: u32) -> Dd {
    (1..=m).fold(Dd::ONE, |f, j| f.div_f64(f64::from(j)))
}

/// `c_n(s)` in double-double: the Taylor series with term ratio `−s/((m−1)m)`, summed until
/// the terms are decreasing and negligible (well below 2⁻¹⁰⁶ of the leading term).
fn reference(n: u32, s: f64) -> Dd {
    let lead = inv_factorial_dd(n);
    let mut term = lead;
    let mut sum = lead;
    let mut k = 0u32;
    loop {
        k += 1;
        let m = f64::from(n + 2 * k);
        term = term.mul_f64(-s).div_f64((m - 1.0) * m);
        sum = sum.add(term);
        let decreasing = m * m > s.abs();
        if decreasing && (term.hi.abs() <= 1e-36 * lead.hi || term.hi == 0.0) {
            return sum;
        }
        assert!(k < 100_000, "reference series did not converge (n={n}, s={s})");
    }
}

/// `|v − r| / |r|`, with the difference formed in double-double.
fn rel_err(v: f64, r: Dd) -> f64 {
    abs_err(v, r) / r.to_f64().abs()
}

fn abs_err(v: f64, r: Dd) -> f64 {
    Dd::from_f64(v).add(r.neg()).to_f64().abs()
}

fn next_up(x: f64) -> f64 {
    // Only used for finite, positive x here.
    f64::from_bits(x.to_bits() + 1)
}

fn next_down(x: f64) -> f64 {
    f64::from_bits(x.to_bits() - 1)
}

// ---------------------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------------------

#[test]
fn reference_is_sane() {
    // Cross-check the reference itself against closed forms at a few points.
    for &s in &[0.25f64, 1.0, 2.0, 7.0] {
        let x = s.sqrt();
        assert!((reference(0, s).to_f64() - x.cos()).abs() < 1e-15);
        assert!((reference(1, s).to_f64() - x.sin() / x).abs() < 1e-15);
        assert!((reference(0, -s).to_f64() - x.cosh()).abs() < 1e-14 * x.cosh());
    }
    // 1/5! = 1/120 with an exact double-double product check.
    let f5 = inv_factorial_dd(5);
    let back = f5.mul(Dd::from_f64(120.0));
    assert!((back.hi - 1.0).abs() + back.lo.abs() < 1e-30);
}

#[test]
fn spot_values_within_1e14() {
    let points = [0.0, 1e-300, 1e-16, 1e-8, 1e-4, 1.0, 10.0, -1e-8, -1.0, -10.0, -100.0, 5e-324, 0.5, 3.0];
    for n in 0..=12 {
        for &s in &points {
            let v = stumpff(n, s);
            let r = reference(n, s);
            let e = rel_err(v, r);
            assert!(e <= 1e-14, "c_{n}({s:e}) = {v:e}, reference {:e}, relative error {e:e}", r.to_f64());
        }
    }
}

/// The s grid of the dense sweep: log-spaced in [1e-12, 10] plus uniform in [0, 10].
fn dense_grid() -> Vec<f64> {
    let mut pts = Vec::with_capacity(20_000);
    let (a, b) = (-12.0f64, 1.0f64);
    for i in 0..10_000 {
        pts.push(10f64.powf(a + (b - a) * f64::from(i) / 9_999.0));
    }
    for i in 0..10_000 {
        pts.push(10.0 * f64::from(i) / 9_999.0);
    }
    pts
}

#[test]
fn dense_sweep_0_to_10() {
    // Zeros of c_0 (√s = π/2) and c_1 (√s = π) inside [0, 10]: relative error is
    // meaningless right at a zero, so an absolute bound is asserted in a small window.
    let zeros: [&[f64]; 2] = [&[(PI / 2.0) * (PI / 2.0)], &[PI * PI]];
    let window = 1e-2;
    let grid = dense_grid();
    for n in 0..=8u32 {
        let near = zeros.get(n as usize).copied().unwrap_or(&[]);
        let (mut max_rel, mut at, mut max_abs_near) = (0.0f64, 0.0f64, 0.0f64);
        for &s in &grid {
            let v = stumpff(n, s);
            let r = reference(n, s);
            if near.iter().any(|z| (s - z).abs() < window) {
                let e = abs_err(v, r);
                max_abs_near = max_abs_near.max(e);
                assert!(e <= 1e-15, "c_{n}({s}) absolute error {e:e} near a zero");
            } else {
                let e = rel_err(v, r);
                if e > max_rel {
                    max_rel = e;
                    at = s;
                }
                assert!(e <= 1e-14, "c_{n}({s}) = {v:e}: relative error {e:e}");
            }
        }
        eprintln!(
            "stumpff n={n}: max relative error on [0,10] = {max_rel:.2e} (= {:.2} x 2^-52, at s = {at:.6}){}",
            max_rel / f64::EPSILON,
            if near.is_empty() {
                String::new()
            } else {
                format!("; max absolute error within {window} of the zero = {max_abs_near:.1e}")
            }
        );
    }
}

#[test]
fn exact_at_zero() {
    for n in 0..=20 {
        let exact = inv_factorial_dd(n).to_f64();
        assert_eq!(stumpff(n, 0.0).to_bits(), exact.to_bits(), "c_{n}(0) != 1/{n}!");
        assert_eq!(stumpff(n, -0.0).to_bits(), exact.to_bits(), "c_{n}(-0) != 1/{n}!");
    }
}

/// `d^k/ds^k c_n(s)` through the identity `c_n' = (n c_{n+2} − c_{n+1}) / 2`, applied `k`
/// times.
fn derivative(n: u32, k: u32, s: f64) -> f64 {
    if k == 0 {
        stumpff(n, s)
    } else {
        0.5 * (f64::from(n) * derivative(n + 2, k - 1, s) - derivative(n + 1, k - 1, s))
    }
}

#[test]
fn derivative_identity_matches_finite_differences() {
    for n in 0..=8 {
        for &s in &[0.3f64, 1.7, 4.9, 9.0, 25.0, -2.0, -40.0] {
            let h = 1e-5 * s.abs().max(1.0);
            let fd = (stumpff(n, s + h) - stumpff(n, s - h)) / (2.0 * h);
            let id = derivative(n, 1, s);
            let scale = stumpff(n, s).abs() + id.abs();
            assert!((fd - id).abs() <= 1e-8 * scale, "c_{n}'({s}): identity {id:e} vs finite difference {fd:e}");
        }
    }
}

#[test]
fn derivatives_finite_at_zero() {
    // c_n^{(k)}(0) = (−1)^k k! / (n+2k)!.
    for n in 0..=12 {
        for k in 0..=3u32 {
            let d = derivative(n, k, 0.0);
            assert!(d.is_finite(), "d^{k}/ds^{k} c_{n} at 0 is not finite");
            let kfact = f64::from((1..=k).product::<u32>());
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            let exact = inv_factorial_dd(n + 2 * k).mul_f64(sign * kfact);
            let e = rel_err(d, exact);
            assert!(e <= 1e-12, "d^{k}/ds^{k} c_{n}(0) = {d:e}, relative error {e:e}");
        }
    }
}

#[test]
fn no_nan_wide_sweep() {
    let mut pts: Vec<f64> = (0..=4_000).map(|i| -100.0 + 10_100.0 * f64::from(i) / 4_000.0).collect();
    for i in 0..=600 {
        let e = -12.0 + 16.0 * f64::from(i) / 600.0; // 1e-12 .. 1e4
        let v = 10f64.powf(e);
        if v <= 1e4 {
            pts.push(v);
        }
        if v <= 100.0 {
            pts.push(-v);
        }
    }
    for n in 0..=STUMPFF_MAX_ORDER + 4 {
        for &s in &pts {
            let v = stumpff(n, s);
            assert!(v.is_finite(), "c_{n}({s}) = {v}");
        }
    }
    // Far outside the tuned range: still never NaN for finite s.
    let extreme = [
        1e6,
        1e12,
        1e30,
        1e100,
        1e300,
        f64::MAX,
        -1e4,
        -1e6,
        -2.1e6,
        -1e12,
        -1e300,
        -f64::MAX,
        f64::MIN_POSITIVE,
        -f64::MIN_POSITIVE,
    ];
    for n in (0..=STUMPFF_MAX_ORDER + 4).chain([100, 177, 200, 1_000, u32::MAX]) {
        for &s in &extreme {
            assert!(!stumpff(n, s).is_nan(), "c_{n}({s:e}) is NaN");
        }
    }
}

#[test]
fn accurate_across_the_series_threshold() {
    for n in 0..=STUMPFF_MAX_ORDER {
        let t = stumpff_series_threshold(n);
        assert!(t.is_finite() && t > 0.0, "threshold for n={n}: {t}");
        for s in [next_down(t), t, next_up(t), -next_down(t), -t, -next_up(t)] {
            let v = stumpff(n, s);
            let r = reference(n, s);
            // n = 0, 1 thresholds lie well away from the zeros of c_0, c_1.
            let e = rel_err(v, r);
            assert!(e <= 1e-14, "c_{n}({s}) relative error {e:e} at the switch");
        }
    }
}

#[test]
fn moderate_s_all_orders() {
    // Both methods over a spread of s for every tabulated order, within |s| ≤ max(2(n+2)², 100)
    // where the double-double series is still an adequate reference.
    for n in 0..=STUMPFF_MAX_ORDER {
        let lim = (2.0 * f64::from(n + 2).powi(2)).max(100.0);
        for i in 0..=200 {
            let s = -lim + 2.0 * lim * f64::from(i) / 200.0;
            let r = reference(n, s);
            if n <= 1 && r.to_f64().abs() < 1e-2 {
                continue; // next to a zero of c_0 / c_1
            }
            let e = rel_err(stumpff(n, s), r);
            assert!(e <= 1e-14, "c_{n}({s}) relative error {e:e}");
        }
    }
}

#[test]
fn special_values() {
    for n in [0, 1, 2, 3, 7, 64, 65, 1000] {
        assert!(stumpff(n, f64::NAN).is_nan());
        assert_eq!(stumpff(n, f64::NEG_INFINITY), f64::INFINITY);
        if n == 0 {
            assert!(stumpff(n, f64::INFINITY).is_nan());
        } else {
            assert_eq!(stumpff(n, f64::INFINITY), 0.0);
        }
    }
    // Past the overflow of cosh (√−s > 710) the result is still finite where the true value
    // is: c_64(−x²) = e^x / (2 x^64) (1 + O(e^−x)) ≈ 1e161 for x = 800.
    let x = 800.0f64;
    let v = stumpff(64, -x * x);
    let expected = (x - 64.0 * x.ln() - std::f64::consts::LN_2).exp();
    assert!(((v - expected) / expected).abs() < 1e-11, "{v:e} vs {expected:e}");
    // ... and +∞ where it is not: c_0(−1e6) = cosh(1000), c_64(−1500²) ≈ e^1032.
    assert_eq!(stumpff(0, -1e6), f64::INFINITY);
    assert_eq!(stumpff(64, -1500.0 * 1500.0), f64::INFINITY);
}

#[test]
fn beyond_max_order_best_effort() {
    let n0 = STUMPFF_MAX_ORDER + 1;
    let mut worst = 0.0f64;
    for n in [n0, n0 + 1, 80, 100] {
        for &s in &[0.0, 1.0, -1.0, 100.0, -100.0, 3000.0, -3000.0, 1e4, -1e4] {
            let v = stumpff(n, s);
            let r = reference(n, s);
            let e = rel_err(v, r);
            worst = worst.max(e);
            assert!(e <= 1e-12, "c_{n}({s}) = {v:e}, reference {:e}", r.to_f64());
        }
    }
    // Above (n+2)² the recurrence from order 63/64 takes over.
    for n in [n0, n0 + 1, 70] {
        for &s in &[6_000.0, -6_000.0, 20_000.0, -20_000.0] {
            let e = rel_err(stumpff(n, s), reference(n, s));
            worst = worst.max(e);
            assert!(e <= 1e-12, "c_{n}({s}) relative error {e:e}");
        }
    }
    eprintln!("orders above STUMPFF_MAX_ORDER: max relative error at the spot checks = {worst:.1e}");
    assert_eq!(stumpff(500, 1.0), 0.0); // 1/500! underflows
}
