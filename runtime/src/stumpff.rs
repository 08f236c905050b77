//! Smooth arc primitives: the Stumpff functions
//!
//! ```text
//! c_n(s) = Σ_{k≥0} (−s)^k / (2k+n)!          (n = 0, 1, 2, …; s real)
//! ```
//!
//! With `s = φ²` these are the building blocks of constant-curvature (continuum robot)
//! kinematics, written so that nothing is singular at `φ = 0`:
//! `c_0(φ²) = cos φ`, `c_1(φ²) = sin φ / φ`, `c_2(φ²) = (1 − cos φ)/φ²`,
//! `c_3(φ²) = (φ − sin φ)/φ³`. For `s < 0` the same series gives the hyperbolic
//! versions, `c_0(−t) = cosh √t`, `c_1(−t) = sinh √t / √t`. Every `c_n` is entire in `s`,
//! `c_n(0) = 1/n!`, and
//!
//! * recurrence: `s·c_{n+2}(s) = 1/n! − c_n(s)`;
//! * derivative: `c_n'(s) = (n·c_{n+2}(s) − c_{n+1}(s)) / 2`, so derivatives of every order
//!   are finite combinations of Stumpff functions, finite at `s = 0`
//!   (`c_n^{(k)}(0) = (−1)^k k! / (n+2k)!`);
//! * `c_n(s) > 0` for `n ≥ 2`, except for the double zeros of `c_2 = 2 sin²(√s/2)/s` at
//!   `√s = 2kπ`; `c_0` and `c_1` have simple zeros at `√s = π/2 + kπ` and `√s = kπ`.
//!
//! # Evaluation
//!
//! [`stumpff`] switches between two methods at `|s| = T_n`, the same for both signs
//! ([`stumpff_series_threshold`]):
//!
//! | `n`   | 0 | 1 | 2 | `n ≥ 3`    |
//! |-------|---|---|---|------------|
//! | `T_n` | 1 | 4 | 6 | `(n + 2)²` |
//!
//! * `|s| < T_n` — Taylor series. The number of terms comes from a compile-time table
//!   indexed by `n` and the binary exponent of `|s|`: the first omitted term is below 2⁻⁵⁷
//!   of the leading term `1/n!` (truncation error ≲ 0.05 ulp). The coefficients are a
//!   compile-time table of `1/m!`, `m ≤ 170`, correctly rounded (computed in double-double
//!   arithmetic by a `const fn`), so `c_n(0) = 1/n!` exactly. The last two steps are plain
//!   Horner steps; the rest is a second-order Horner scheme in `s²`, which halves the
//!   dependency chain. Up to about `(n+2)²` the alternating series is well conditioned
//!   (the term ratio `s/((n+2k−1)(n+2k))` drops below 1 after the first term); past it the
//!   cancellation grows fast, which is what fixes `T_n` for `n ≥ 3`. For `n ≤ 2` the closed
//!   forms below are accurate everywhere and `T_n` only keeps the series (the cheaper path)
//!   where it is at least as accurate.
//! * `|s| ≥ T_n` — closed forms with an error-free square root: `√|s| = hi + lo`,
//!   `lo = fma(−hi, hi, |s|) / (2·hi)`, then `sin √s ≈ sin hi + lo·cos hi` and
//!   `cos √s ≈ cos hi − lo·sin hi` (exact sum-of-angles formulas once `hi ≥ 2²⁶`, where
//!   `lo²` would matter). Without `lo` the rounding of `√s` alone costs ~1e-14 relative
//!   error in `c_1` near `s = 10`, and more for larger `s` or near zeros. Odd `n` start from
//!   `c_1`; even `n ≥ 2` from `c_2 = (1 − cos √s)/s`, with `1 − cos x` computed as
//!   `sin²x / (1 + cos x)` where `cos x > 0` (no cancellation anywhere, relative accuracy
//!   even at the double zeros). For `s < 0`, `sinh`, `cosh` and `cosh − 1` all come from one
//!   `expm1` without cancellation. Higher orders then climb the recurrence
//!   `c_{m+2} = (1/m! − c_m)/s`. Above `T_n` this is stable: for `s > 0` each step damps the
//!   inherited relative error by about `m²/s < 1`; for `s < 0` each step amplifies it by a
//!   factor `c_m/(c_m − 1/m!)` slightly above 1, so the error there grows mildly with `n`.
//!
//! Only the error-free square root needs a correctly rounded fused multiply-add and always
//! uses [`f64::mul_add`]. Elsewhere a fused multiply-add is used when the target has one in
//! hardware (`target_feature = "fma"`) and a separate multiply and add otherwise (a
//! software `fma` call would cost more than the rounding it saves); the figures below hold
//! for both builds.
//!
//! # Accuracy
//!
//! Maximum relative error observed against a ≥ 45-digit reference (mpmath), over ~75,000
//! points (log- and linearly spaced, plus a dense band around every switch point `±T_n`
//! for every `n ≤ 64`); one ulp of relative error is 1.1e-16 to 2.2e-16:
//!
//! | `s`                 | `n = 0` | `n = 1` | `n = 2` | `n = 3–12` | `n = 13–32` | `n = 33–64` |
//! |---------------------|---------|---------|---------|------------|-------------|-------------|
//! | `[0, 10]`           | 2.2e-16 | 2.9e-16 | 2.4e-16 | 2.5e-16    | 2.2e-16     | 2.2e-16     |
//! | `(10, 1e4]`         | 2.1e-16 | 2.2e-16 | 4.2e-16 | 8.2e-16    | 5.5e-16     | 6.7e-16     |
//! | `(1e4, 1e30]`       | 2.1e-16 | 2.0e-16 | 3.6e-16 | 3.1e-16    | 2.7e-16     | 2.4e-16     |
//! | `[−100, 0)`         | 2.2e-16 | 2.2e-16 | 3.5e-16 | 3.5e-16    | 2.2e-16     | 2.2e-16     |
//! | `[−1e4, −100)`      | 2.2e-16 | 2.0e-16 | 2.2e-16 | 6.1e-16    | 8.8e-16     | 1.4e-15     |
//! | `[−3e6, −1e4)`      | 1.9e-16 | 2.5e-16 | 2.1e-16 | 3.4e-16    | 5.5e-16     | 1.0e-15     |
//!
//! (The `[0, 10]` row for `n ≤ 8` is re-measured by `tests/arc_precision.rs` against an
//! independent double-double reference on 20,000 points and printed by that test.)
//! Relative accuracy holds right up to the zeros of `c_0`, `c_1` and `c_2` (≤ 4e-16 at the
//! doubles nearest to the first few zeros), because the trigonometric functions are
//! evaluated at the exact `√s = hi + lo`.
//!
//! Beyond `s ≈ 1e31`, `√s` cannot be carried to the absolute precision its sine needs (not
//! even as `hi + lo`), so `c_0`, `c_1` and `c_2` lose accuracy there while staying within
//! their bounds; `c_n` for `n ≥ 3` is dominated by its non-oscillating part and stays
//! accurate.
//!
//! # Special values and limits
//!
//! * `NaN` gives `NaN`.
//! * `s = +∞`: `c_0` has no limit and gives `NaN`; `c_n(+∞) = 0` for `n ≥ 1`.
//! * `s = −∞`: `+∞` (`c_n(−t)` grows like `e^√t / (2·t^{n/2})`).
//! * `√−s > 700`, where `cosh` would overflow: the asymptotic form
//!   `c_n(−t) = e^x / (2xⁿ)·(1 + O(e^−x))`, `x = √t`, evaluated on values scaled by
//!   `e^{−x/2}`, so the result is `+∞` only where the true value exceeds `f64::MAX`
//!   (from `√−s ≈ 710` for `n = 0` to `≈ 1163` for `n = 64`).
//! * No finite `s` gives `NaN`. Results in the subnormal range (huge `s` with large `n`)
//!   lose relative accuracy gradually, as subnormals do.
//! * Orders above [`STUMPFF_MAX_ORDER`] take an untuned fallback (see [`stumpff`]).
//!
//! # Cost
//!
//! No allocation, no per-call setup: two table lookups select the method and the number
//! of terms. Rough figures from a 2-core cloud Xeon (release build, baseline x86-64 target,
//! noisy to ±20%): the series path (`n ≤ 12`, `|s| ≤ 10`) takes 6–17 ns per call in a
//! throughput loop and 21–40 ns as a dependent chain; the closed path costs one `sqrt`,
//! one `sin_cos` or `expm1` (≈ 25 ns alone) and one division per recurrence step, about
//! 25–40 ns (throughput) and 40–75 ns (latency) for `n ≤ 8`.

use crate::float;

/// Largest order `n` for which [`stumpff`] uses its tuned tables.
///
/// Larger orders are still accepted (see [`stumpff`]) but are evaluated by a slower,
/// untuned fallback.
pub const STUMPFF_MAX_ORDER: u32 = 64;

const MAX_N: usize = STUMPFF_MAX_ORDER as usize;

/// Entries of the reciprocal-factorial table: `1/m!` for `m = 0 ..= 170` (`1/171!` is
/// subnormal).
const FACT_LEN: usize = 171;

/// Dekker's split of `a` into two 26-bit halves (usable in `const fn`, unlike `mul_add`).
const fn split(a: f64) -> (f64, f64) {
    let c = 134_217_729.0 * a; // 2^27 + 1
    let hi = c - (c - a);
    (hi, a - hi)
}

/// Exact product `a·b = p + e` (Dekker), for compile-time use.
const fn two_prod(a: f64, b: f64) -> (f64, f64) {
    let p = a * b;
    let (ah, al) = split(a);
    let (bh, bl) = split(b);
    let e = ((ah * bh - p) + ah * bl + al * bh) + al * bl;
    (p, e)
}

/// `1/m!` rounded to nearest, computed in double-double arithmetic (relative error of the
/// double-double value below `m·2⁻¹⁰⁴`, far below the rounding to `f64`).
const fn inv_factorials() -> [f64; FACT_LEN] {
    let mut out = [0.0; FACT_LEN];
    let (mut hi, mut lo) = (1.0, 0.0);
    out[0] = 1.0;
    let mut m = 1;
    while m < FACT_LEN {
        let d = m as f64;
        let q1 = hi / d;
        let (ph, pl) = two_prod(q1, d);
        let q2 = (((hi - ph) - pl) + lo) / d;
        hi = q1 + q2;
        lo = q2 - (hi - q1);
        out[m] = hi;
        m += 1;
    }
    out
}

/// `INV_FACT[m] = 1/m!`, correctly rounded.
const INV_FACT: [f64; FACT_LEN] = inv_factorials();

/// The switch point between series and closed forms (see the module docs).
const fn threshold(n: usize) -> f64 {
    match n {
        0 => 1.0,
        1 => 4.0,
        2 => 6.0,
        _ => ((n + 2) * (n + 2)) as f64,
    }
}

const THRESHOLDS: [f64; MAX_N + 1] = {
    let mut t = [0.0; MAX_N + 1];
    let mut n = 0;
    while n <= MAX_N {
        t[n] = threshold(n);
        n += 1;
    }
    t
};

/// Series truncation tolerance relative to the leading term, 2⁻⁵⁷.
const TRUNCATION: f64 = 1.0 / (1u64 << 57) as f64;

/// Binary exponents of `|s|` that get their own term count; smaller `|s|` share the first
/// row entry, larger ones (only reachable below `T_n`) the last.
const MIN_EXP: i32 = -57;
const MAX_EXP: i32 = 12;
const TIERS: usize = (MAX_EXP - MIN_EXP + 1) as usize;

/// Number of series terms (`k = 0 .. K`) needed for `|s| ≤ a`: the first omitted term is at
/// most 2⁻⁵⁷ of the leading term `1/n!` and the tail after it shrinks at least
/// geometrically (ratio ≤ 1/2), so the truncation error is below 2⁻⁵⁶ of `1/n!`.
/// At least three terms, since [`series`] takes the last two Horner steps explicitly.
const fn terms_needed(n: usize, a: f64) -> u8 {
    let tol = TRUNCATION;
    let mut k = 1;
    let mut t = 1.0;
    loop {
        let m = n + 2 * k;
        let r = a / ((m - 1) * m) as f64;
        t *= r;
        if k >= 3 && t <= tol && r <= 0.5 {
            break;
        }
        k += 1;
    }
    // The coefficients 1/(n + 2j)!, j < K, must exist in the table (checked at compile time).
    assert!(n + 2 * (k - 1) < FACT_LEN);
    k as u8
}

const TERMS: [[u8; TIERS]; MAX_N + 1] = {
    let mut tab = [[0u8; TIERS]; MAX_N + 1];
    let mut n = 0;
    while n <= MAX_N {
        let mut i = 0;
        while i < TIERS {
            // Tier i holds |s| < 2^(MIN_EXP + i + 1).
            let e = MIN_EXP + i as i32 + 1;
            let top = if e >= 0 { (1u64 << e) as f64 } else { 1.0 / (1u64 << -e) as f64 };
            let a = if top < THRESHOLDS[n] { top } else { THRESHOLDS[n] };
            tab[n][i] = terms_needed(n, a);
            i += 1;
        }
        n += 1;
    }
    tab
};

/// `a·b + c`, fused when the target has hardware FMA (a libm `fma` call would cost more
/// than the rounding it saves here).
#[inline]
fn madd(a: f64, b: f64, c: f64) -> f64 {
    #[cfg(target_feature = "fma")]
    {
        float::mul_add(a, b, c)
    }
    #[cfg(not(target_feature = "fma"))]
    {
        a * b + c
    }
}

/// Taylor series for `|s| = a < T_n`, `n ≤ MAX_N`.
#[inline]
fn series(n: usize, s: f64, a: f64) -> f64 {
    // Binary exponent of a (subnormals and zero land in the lowest tier).
    let e = ((a.to_bits() >> 52) as i32 - 1023).clamp(MIN_EXP, MAX_EXP);
    let k = usize::from(TERMS[n][(e - MIN_EXP) as usize]);
    let ms = -s;
    let s2 = s * s;
    // c_n = f_0 − s·(f_1 − s·P), f_j = 1/(n+2j)!, P = Σ_{j=2}^{K−1} (−s)^{j−2} f_j. P is
    // summed in pairs, (f_j − s·f_{j+1}) + s²·(…), over the table slice f_2, _, f_3, _, ….
    let mut p = 0.0;
    for ch in INV_FACT[n + 4..=n + 2 * (k - 1)].chunks(4).rev() {
        let q = if ch.len() > 2 { madd(ms, ch[2], ch[0]) } else { ch[0] };
        p = madd(s2, p, q);
    }
    madd(ms, madd(ms, p, INV_FACT[n + 2]), INV_FACT[n])
}

/// `√a = hi + lo` to about twice working precision (`a > 0` finite).
#[inline]
fn sqrt2(a: f64) -> (f64, f64) {
    let hi = float::sqrt(a);
    let lo = float::mul_add(-hi, hi, a) / (2.0 * hi);
    (hi, lo)
}

/// Below this `hi` the first-order correction in `lo` is enough: the neglected `lo²/2`
/// is at most `hi²·2⁻¹⁰⁷ ≤ 2⁻⁵⁵`.
const FIRST_ORDER_LIMIT: f64 = (1u64 << 26) as f64;

/// `(sin x, cos x)` at `x = hi + lo`.
#[inline]
fn sin_cos2(hi: f64, lo: f64) -> (f64, f64) {
    let (sn, cs) = float::sin_cos(hi);
    if hi < FIRST_ORDER_LIMIT {
        (madd(lo, cs, sn), madd(-lo, sn, cs))
    } else {
        let (sl, cl) = float::sin_cos(lo);
        (sn * cl + cs * sl, cs * cl - sn * sl)
    }
}

/// `sin x / x` at `x = hi + lo`.
#[inline]
fn sinc(hi: f64, lo: f64) -> f64 {
    let (sn, cs) = float::sin_cos(hi);
    if hi < FIRST_ORDER_LIMIT {
        let q = sn / hi;
        // d/dx (sin x / x) = (cos x − sin x / x) / x
        madd(lo / hi, cs - q, q)
    } else {
        // |lo/hi| ≤ 2⁻⁵³: dividing by hi instead of x costs at most half an ulp.
        let (sl, cl) = float::sin_cos(lo);
        (sn * cl + cs * sl) / hi
    }
}

/// `(sinh h, cosh h, cosh h − 1)` for `0 < h ≤ 709`, all from one `expm1` and all free of
/// cancellation.
#[inline]
fn sinh_cosh(h: f64) -> (f64, f64, f64) {
    let em1 = float::exp_m1(h);
    let e = 1.0 + em1;
    let r = em1 / e; // 1 − e^−h
    (0.5 * (em1 + r), 0.5 * (e + 1.0 / e), 0.5 * em1 * r)
}

/// `sinh x / x` at `x = hi + lo`, `hi ≤ 709`.
#[inline]
fn sinhc(hi: f64, lo: f64) -> f64 {
    let (sh, ch, _) = sinh_cosh(hi);
    let q = sh / hi;
    madd(lo / hi, ch - q, q)
}

/// Climbs `c_{m+2} = (1/m! − c_m)/s` from `c = c_m` up to order `n` (same parity).
#[inline]
fn climb(mut c: f64, mut m: usize, n: usize, s: f64) -> f64 {
    while m < n {
        c = (INV_FACT[m] - c) / s;
        m += 2;
    }
    c
}

/// Closed forms plus recurrence, for `n ≤ MAX_N` and `|s| ≥ T_n` (or non-finite `s`).
fn closed(n: usize, s: f64) -> f64 {
    if !s.is_finite() {
        return if s.is_nan() || (n == 0 && s > 0.0) {
            f64::NAN
        } else if s > 0.0 {
            0.0
        } else {
            f64::INFINITY
        };
    }
    let (hi, lo) = sqrt2(s.abs());
    let odd = n % 2 == 1;
    if s > 0.0 {
        if n == 0 {
            sin_cos2(hi, lo).1
        } else if odd {
            climb(sinc(hi, lo), 1, n, s)
        } else {
            // 1 − cos x without cancellation: directly where cos x ≤ 0, else as
            // sin²x / (1 + cos x).
            let (sn, cs) = sin_cos2(hi, lo);
            let vers = if cs <= 0.0 { 1.0 - cs } else { sn * sn / (1.0 + cs) };
            climb(vers / s, 2, n, s)
        }
    } else if hi <= 700.0 {
        if odd {
            climb(sinhc(hi, lo), 1, n, s)
        } else {
            let (sh, ch, chm1) = sinh_cosh(hi);
            if n == 0 {
                madd(lo, sh, ch)
            } else {
                // c_2(−t) = (cosh x − 1)/t; d/dx cosh = sinh.
                climb(madd(lo, sh, chm1) / -s, 2, n, s)
            }
        }
    } else if hi < 1419.0 {
        // c_n(−t) = e^x/(2xⁿ)·(1 + O(e^−x)): cosh, sinh/x and the recurrence (whose 1/m!
        // terms are negligible here) carried out on values scaled by 1/E, E = e^{x/2}.
        let e = float::exp(0.5 * hi);
        let half = 0.5 * e;
        let mut v = madd(half, lo, half); // e^{lo} ≈ 1 + lo
        if odd {
            let w = v / hi;
            v = madd(-w, lo / hi, w); // 1/x ≈ (1 − lo/hi)/hi
        }
        let t = -s;
        for _ in 0..n / 2 {
            v /= t;
        }
        v * e
    } else {
        // e^x / (2 x^64) > f64::MAX once x ≥ 1419, for every n ≤ 64.
        f64::INFINITY
    }
}

/// `1/m!` for any `m` (zero once it underflows).
fn inv_factorial(m: u32) -> f64 {
    match INV_FACT.get(m as usize) {
        Some(&f) => f,
        None if m < 180 => (FACT_LEN as u32..=m).fold(INV_FACT[FACT_LEN - 1], |f, j| f / f64::from(j)),
        None => 0.0,
    }
}

/// Best-effort evaluation for `n > STUMPFF_MAX_ORDER`.
fn beyond_max_order(n: u32, s: f64) -> f64 {
    if s.is_nan() {
        return s;
    }
    let nf = f64::from(n);
    if s.abs() < (nf + 2.0) * (nf + 2.0) {
        // Forward Taylor sum; after the first step the terms shrink monotonically.
        let mut term = inv_factorial(n);
        let mut sum = term;
        let mut m = nf;
        for _ in 0..1024 {
            m += 2.0;
            term *= -s / ((m - 1.0) * m);
            sum += term;
            if term.abs() <= sum.abs() * TRUNCATION {
                break;
            }
        }
        return sum;
    }
    if s == f64::INFINITY {
        return 0.0;
    }
    if s == f64::NEG_INFINITY {
        return f64::INFINITY;
    }
    let x = float::sqrt(s.abs());
    if s < 0.0 && x > 700.0 {
        // Asymptotic form e^x / (2 xⁿ) in logarithms (overflows / underflows cleanly).
        return float::exp(x - nf * float::ln(x) - core::f64::consts::LN_2);
    }
    // Upward recurrence from the largest tabulated order of the same parity. Above
    // (n+2)² it is stable for s > 0; for s < 0 here n < x ≤ 700 bounds the loop, and for
    // s > 0 the values underflow to zero within a few dozen steps.
    let mut m = MAX_N - (MAX_N + n as usize) % 2;
    let mut c = closed(m, s);
    while m < n as usize {
        let f = INV_FACT.get(m).copied().unwrap_or(0.0);
        if f == 0.0 && (c == 0.0 || c.is_infinite()) {
            return c;
        }
        c = (f - c) / s;
        m += 2;
    }
    c
}

/// The `|s|` below which [`stumpff`] sums the Taylor series of `c_n`; at and above it (and
/// for non-finite `s`) it uses closed forms and the recurrence.
///
/// `T_0 = 1`, `T_1 = 4`, `T_2 = 6` and `T_n = (n+2)²` for `n ≥ 3` (also beyond
/// [`STUMPFF_MAX_ORDER`]), chosen where the two methods' measured errors cross; see the
/// [module docs](self). The same switch applies to both signs of `s`.
pub fn stumpff_series_threshold(n: u32) -> f64 {
    match THRESHOLDS.get(n as usize) {
        Some(&t) => t,
        None => {
            let m = f64::from(n) + 2.0;
            m * m
        }
    }
}

/// The Stumpff function `c_n(s) = Σ_{k≥0} (−s)^k / (2k+n)!`.
///
/// Exact at `s = 0` (`c_n(0) = 1/n!`, correctly rounded), never `NaN` for finite `s`, and
/// within a few ulp of the true value for `n ≤` [`STUMPFF_MAX_ORDER`] (figures per range
/// in the [module docs](self)). `NaN` gives `NaN`; `c_0(+∞) = NaN`, `c_n(+∞) = 0` for
/// `n ≥ 1`, and `c_n(−∞) = +∞`.
///
/// For `n > STUMPFF_MAX_ORDER` the function falls back to an untuned evaluation: the
/// Taylor series summed forward for `|s| < (n+2)²`, the upward recurrence from order 63/64
/// above it (the asymptotic form `e^x/(2xⁿ)` when `√−s > 700`). It still never panics and
/// never returns `NaN` for finite `s`. Its accuracy is not characterized beyond a few spot
/// checks (relative error below 1e-15 for `n ≤ 100`, `|s| ≤ 2e4`), and for `|s| < (n+2)²` the
/// result underflows to zero once `1/n!` does (`n ≥ 178`).
///
/// ```
/// use ocp_runtime::stumpff::stumpff;
/// let phi: f64 = 0.3;
/// assert!((stumpff(1, phi * phi) - phi.sin() / phi).abs() < 1e-15);
/// assert_eq!(stumpff(3, 0.0), 1.0 / 6.0);
/// ```
pub fn stumpff(n: u32, s: f64) -> f64 {
    if n > STUMPFF_MAX_ORDER {
        return beyond_max_order(n, s);
    }
    let n = n as usize;
    let a = s.abs();
    if a < THRESHOLDS[n] {
        series(n, s, a)
    } else {
        closed(n, s)
    }
}
