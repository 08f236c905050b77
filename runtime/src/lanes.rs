//! SIMD lanes for generated code: [`Lanes`] holds [`LANES`] `f64` values, one per individual of a
//! population, and implements [`Real`], so one call of a generated kernel evaluates [`LANES`]
//! states at once (the CPU rollout engine's batched path, `crate::sampling::CpuEngine`).
//!
//! Arithmetic is lane-wise, written as plain loops over the array that LLVM turns into vector
//! instructions. `sin`, `cos` and `atan2` — the functions of rigid-body dynamics and of wrapped
//! angle costs — have branch-free implementations here that vectorize: Cody–Waite reduction by
//! π/2 with a three-part constant and polynomials on [−π/4, π/4] for sin and cos; for atan2 the
//! reduction to |t| ≤ tan(π/8) and a polynomial there (fits of our own, noted in the source). They agree with
//! the platform's `f64` functions to a few ulp (tested below); a vector with a lane outside their
//! range (|x| > 2²⁰ for sin/cos, a non-finite lane) is computed by the platform per lane. The other
//! transcendental functions call `f64`'s per lane.
//!
//! Comparisons between lane vectors hold only where they hold in every lane: `PartialOrd` gives an
//! ordering only when all lanes agree, `is_finite` is true when every lane is finite and `is_nan`
//! when any lane is NaN. A Cholesky pivot check (`d > 0`) therefore fails the whole vector when one
//! lane fails, and callers redo those individuals one by one. The runtime's value-level branches
//! (`sign`, NaN-propagating min/max, comparisons as 0/1, `select`, general powers) are lane-wise
//! through [`Real`]'s methods.

#![allow(clippy::needless_range_loop)] // lane loops index several arrays at once
#![allow(clippy::assign_op_pattern)] // the lane operators are defined by the scalar ones

use crate::real::{wrap_angle_f64, wrap_angle_reduced, Real, WRAP_LIMIT};
use core::cmp::Ordering;
use core::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// Number of lanes of [`Lanes`].
pub const LANES: usize = 4;

/// [`LANES`] `f64` values evaluated together (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(32))]
pub struct Lanes(pub [f64; LANES]);

impl Lanes {
    /// Every lane `v`.
    #[inline(always)]
    pub const fn splat(v: f64) -> Lanes {
        Lanes([v; LANES])
    }

    /// `f` applied to every lane.
    #[inline(always)]
    pub fn map(self, f: impl Fn(f64) -> f64) -> Lanes {
        let mut o = self.0;
        for v in o.iter_mut() {
            *v = f(*v);
        }
        Lanes(o)
    }

    /// `f` applied lane by lane to `self` and `b`.
    #[inline(always)]
    pub fn zip(self, b: Lanes, f: impl Fn(f64, f64) -> f64) -> Lanes {
        let mut o = self.0;
        for (v, w) in o.iter_mut().zip(b.0) {
            *v = f(*v, w);
        }
        Lanes(o)
    }

    /// Lane `i`.
    #[inline(always)]
    pub fn lane(self, i: usize) -> f64 {
        self.0[i]
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt, $tra:ident, $fa:ident) => {
        impl $tr for Lanes {
            type Output = Lanes;
            #[inline(always)]
            fn $f(self, b: Lanes) -> Lanes {
                let mut o = self.0;
                for (v, w) in o.iter_mut().zip(b.0) {
                    *v = *v $op w;
                }
                Lanes(o)
            }
        }
        impl $tra for Lanes {
            #[inline(always)]
            fn $fa(&mut self, b: Lanes) {
                *self = *self $op b;
            }
        }
    };
}

lane_op!(Add, add, +, AddAssign, add_assign);
lane_op!(Sub, sub, -, SubAssign, sub_assign);
lane_op!(Mul, mul, *, MulAssign, mul_assign);

impl Div for Lanes {
    type Output = Lanes;
    #[inline(always)]
    fn div(self, b: Lanes) -> Lanes {
        self.zip(b, |a, b| a / b)
    }
}

impl Neg for Lanes {
    type Output = Lanes;
    #[inline(always)]
    fn neg(self) -> Lanes {
        self.map(|a| -a)
    }
}

impl PartialOrd for Lanes {
    /// An ordering only when every lane has the same one.
    fn partial_cmp(&self, other: &Lanes) -> Option<Ordering> {
        let first = self.0[0].partial_cmp(&other.0[0])?;
        for i in 1..LANES {
            if self.0[i].partial_cmp(&other.0[i])? != first {
                return None;
            }
        }
        Some(first)
    }
}

/// 1 where `c` holds, else 0, lane by lane.
#[inline(always)]
fn truth(a: Lanes, b: Lanes, c: impl Fn(f64, f64) -> bool) -> Lanes {
    a.zip(b, |x, y| if c(x, y) { 1.0 } else { 0.0 })
}

impl Real for Lanes {
    const ZERO: Lanes = Lanes::splat(0.0);
    const ONE: Lanes = Lanes::splat(1.0);
    const WIDTH: usize = LANES;
    #[inline(always)]
    fn lane_f64(self, i: usize) -> f64 {
        self.0.get(i).copied().unwrap_or(f64::NAN)
    }
    #[inline(always)]
    fn with_lane(mut self, i: usize, v: f64) -> Lanes {
        if let Some(x) = self.0.get_mut(i) {
            *x = v;
        }
        self
    }
    #[inline(always)]
    fn lit(x: f64) -> Lanes {
        Lanes::splat(x)
    }
    /// Lane 0 (meaningful for values that are the same in every lane, such as constants).
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self.0[0]
    }
    #[inline(always)]
    fn sqrt(self) -> Lanes {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    fn sin(self) -> Lanes {
        sin_cos(self).0
    }
    #[inline(always)]
    fn cos(self) -> Lanes {
        sin_cos(self).1
    }
    #[inline]
    fn tan(self) -> Lanes {
        self.map(f64::tan)
    }
    #[inline]
    fn exp(self) -> Lanes {
        self.map(f64::exp)
    }
    #[inline]
    fn ln(self) -> Lanes {
        self.map(f64::ln)
    }
    #[inline(always)]
    fn abs(self) -> Lanes {
        self.map(f64::abs)
    }
    #[inline(always)]
    fn atan2(self, x: Lanes) -> Lanes {
        atan2(self, x)
    }
    #[inline(always)]
    fn wrap_angle(self) -> Lanes {
        if !self.0.iter().all(|v| v.abs() <= WRAP_LIMIT) {
            return self.map(wrap_angle_f64);
        }
        self.map(wrap_angle_reduced)
    }
    #[inline]
    fn powi(self, n: i32) -> Lanes {
        self.map(|v| v.powi(n))
    }
    #[inline]
    fn powf(self, e: Lanes) -> Lanes {
        self.zip(e, f64::powf)
    }
    #[inline(always)]
    fn is_nan(self) -> bool {
        self.0.iter().any(|v| v.is_nan())
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        self.0.iter().all(|v| v.is_finite())
    }
    #[inline(always)]
    fn fmin(self, x: Lanes) -> Lanes {
        self.zip(x, f64::min)
    }
    #[inline(always)]
    fn fmax(self, x: Lanes) -> Lanes {
        self.zip(x, f64::max)
    }
    #[inline]
    fn stumpff(n: u32, s: Lanes) -> Lanes {
        s.map(|v| crate::stumpff::stumpff(n, v))
    }
    #[inline(always)]
    fn sign_of(self) -> Lanes {
        self.map(Real::sign_of)
    }
    #[inline(always)]
    fn min_nan(self, b: Lanes) -> Lanes {
        self.zip(b, Real::min_nan)
    }
    #[inline(always)]
    fn max_nan(self, b: Lanes) -> Lanes {
        self.zip(b, Real::max_nan)
    }
    #[inline(always)]
    fn truth_lt(self, b: Lanes) -> Lanes {
        truth(self, b, |x, y| x < y)
    }
    #[inline(always)]
    fn truth_le(self, b: Lanes) -> Lanes {
        truth(self, b, |x, y| x <= y)
    }
    #[inline(always)]
    fn truth_gt(self, b: Lanes) -> Lanes {
        truth(self, b, |x, y| x > y)
    }
    #[inline(always)]
    fn truth_ge(self, b: Lanes) -> Lanes {
        truth(self, b, |x, y| x >= y)
    }
    #[inline(always)]
    fn truth_eq(self, b: Lanes) -> Lanes {
        truth(self, b, |x, y| x == y)
    }
    #[inline(always)]
    fn truth_ne(self, b: Lanes) -> Lanes {
        truth(self, b, |x, y| x != y)
    }
    #[inline(always)]
    fn choose(c: Lanes, a: Lanes, b: Lanes) -> Lanes {
        let mut o = b.0;
        for i in 0..LANES {
            if c.0[i] != 0.0 {
                o[i] = a.0[i];
            }
        }
        Lanes(o)
    }
    #[inline]
    fn pow_general(self, e: Lanes) -> Lanes {
        self.zip(e, Real::pow_general)
    }
}

// ---------------------------------------------------------------- sin and cos

/// π/2 in three parts (computed from 60 digits of π): the first two carry 33 significant bits each, so `k · part` is exact for
/// |k| < 2²⁰, and their sum with the third is π/2 to about 120 bits.
#[allow(clippy::approx_constant)] // π/2 truncated to 33 bits on purpose
const PIO2_1: f64 = 1.570_796_326_734_125_6;
const PIO2_2: f64 = 6.077_100_506_303_966e-11;
const PIO2_3: f64 = 2.022_266_248_795_950_6e-21;
/// 2/π.
const TWO_OVER_PI: f64 = core::f64::consts::FRAC_2_PI;
/// Adding and subtracting 1.5 · 2⁵² rounds an `f64` below 2⁵¹ in magnitude to an integer.
const ROUNDER: f64 = 6_755_399_441_055_744.0;
/// Largest |x| the reduction handles (the parts' exactness bound).
const REDUCTION_LIMIT: f64 = 1_048_576.0;

// The polynomials below are Chebyshev fits (mpmath `chebyfit` at 40 digits) of sin(√z)/√z and
// cos(√z) on z ∈ [0, (π/4)²] and of atan(√s)/√s on s ∈ [0, tan²(π/8)]: with the coefficients
// rounded to f64 their largest relative errors are 1.3e-17, 7.2e-18 and 4.0e-18, below half an
// ulp, so the rounding of the evaluation is what remains.

/// sin r / r as a polynomial in z = r² (lowest power first).
const SIN_C: [f64; 7] = [
    1.0,
    -0.166_666_666_666_666_16,
    0.008_333_333_333_320_363,
    -0.000_198_412_698_286_503,
    2.755_731_337_640_013e-6,
    -2.505_071_697_410_274_5e-8,
    1.589_473_665_184_909_4e-10,
];
/// cos r as a polynomial in z = r².
const COS_C: [f64; 8] = [
    1.0,
    -0.5,
    0.041_666_666_666_666_45,
    -0.001_388_888_888_886_109_5,
    2.480_158_728_388_115_2e-5,
    -2.755_731_309_779_008_6e-7,
    2.087_558_238_066_395_2e-9,
    -1.135_337_963_829_757_5e-11,
];

/// Work to run with the CPU's vector features (see [`accelerated`]). Implement [`Job::run`] as
/// `#[inline(always)]`, and everything it calls on [`Lanes`] likewise (or small enough for LLVM
/// to inline): code reached through a call LLVM does not inline is compiled without the features.
/// (A closure cannot carry `#[inline(always)]`, and LLVM declines to inline a large closure body,
/// so the work is a type of its own.)
pub trait Job {
    /// What the work returns.
    type Output;
    /// Does the work.
    fn run(self) -> Self::Output;
}

/// Runs `job` with the CPU's 256-bit vector instructions (AVX2) enabled, where it has them: the
/// generated lane kernels and the batched rollouts run through this, so that LLVM compiles a
/// [`Lanes`] operation inlined into the job to one ymm instruction instead of two SSE2 ones.
/// Elsewhere (no AVX2, not x86_64) it runs `job` directly. The arithmetic is the same either way
/// (no contraction into fused multiply-adds), so results are bit-identical on both paths.
///
/// The feature switch is pulp's safe `V3::vectorize`: a cached CPU check, then one
/// call of a function compiled with the features, into which the job is inlined.
#[inline(always)]
pub fn accelerated<J: Job>(job: J) -> J::Output {
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    if let Some(simd) = pulp::x86::V3::try_new() {
        return simd.vectorize(InFeatures(job));
    }
    job.run()
}

/// A [`Job`] as pulp's operation, inlined into pulp's function with the target features.
#[cfg(all(feature = "std", target_arch = "x86_64"))]
struct InFeatures<J>(J);

#[cfg(all(feature = "std", target_arch = "x86_64"))]
impl<J: Job> pulp::NullaryFnOnce for InFeatures<J> {
    type Output = J::Output;

    #[inline(always)]
    fn call(self) -> J::Output {
        self.0.run()
    }
}

/// `a b + c`, fused where the target has FMA (one instruction), else as two roundings.
#[inline(always)]
fn mul_add(a: f64, b: f64, c: f64) -> f64 {
    #[cfg(target_feature = "fma")]
    {
        crate::float::mul_add(a, b, c)
    }
    #[cfg(not(target_feature = "fma"))]
    {
        a * b + c
    }
}

/// Horner's rule in `z` over `c` (lowest power first).
#[inline(always)]
fn horner<const N: usize>(z: f64, c: &[f64; N]) -> f64 {
    let mut acc = c[N - 1];
    for i in (0..N - 1).rev() {
        acc = mul_add(acc, z, c[i]);
    }
    acc
}

/// sin and cos of every lane (see the module docs).
#[inline(always)]
pub fn sin_cos(x: Lanes) -> (Lanes, Lanes) {
    if !x.0.iter().all(|v| v.abs() <= REDUCTION_LIMIT) {
        return (x.map(f64::sin), x.map(f64::cos));
    }
    let (mut s, mut c) = ([0.0; LANES], [0.0; LANES]);
    for i in 0..LANES {
        let v = x.0[i];
        // k = round(2x/π); the low mantissa bits of the shifted sum hold k in two's complement
        let shifted = v * TWO_OVER_PI + ROUNDER;
        let k = shifted - ROUNDER;
        let r = ((v - k * PIO2_1) - k * PIO2_2) - k * PIO2_3;
        let z = r * r;
        let sr = r * horner(z, &SIN_C);
        let cr = horner(z, &COS_C);
        // quadrant q = k mod 4: sin x = [s, c, −s, −c][q], cos x = [c, −s, −c, s][q]
        let q = shifted.to_bits() & 3;
        let swap = q & 1 == 1;
        let (a, b) = if swap { (cr, sr) } else { (sr, cr) };
        s[i] = if q & 2 == 2 { -a } else { a };
        c[i] = if (q + 1) & 2 == 2 { -b } else { b };
    }
    (Lanes(s), Lanes(c))
}

// ---------------------------------------------------------------- ln

/// ln 2 in two parts: the first with its low 32 bits zero, so `e · LN2_HI` is exact for the
/// exponents of finite `f64`s; their sum is ln 2 to about 100 bits.
const LN2_HI: f64 = f64::from_bits(0x3FE6_2E42_FEE0_0000);
const LN2_LO: f64 = core::f64::consts::LN_2 - LN2_HI;
/// atanh s / s = Σ s²ᵏ / (2k + 1), k = 0..10: on |s| ≤ 3 − 2√2 (= 0.1716) the first omitted
/// term is below 2⁻⁵⁸ of the sum.
const ATANH_C: [f64; 11] = [
    1.0,
    1.0 / 3.0,
    1.0 / 5.0,
    1.0 / 7.0,
    1.0 / 9.0,
    1.0 / 11.0,
    1.0 / 13.0,
    1.0 / 15.0,
    1.0 / 17.0,
    1.0 / 19.0,
    1.0 / 21.0,
];

/// ln of every lane, branch-free: x = 2ᵉ m with m ∈ [√½, √2), ln m = 2 atanh((m − 1)/(m + 1)).
/// Within a few ulp of the platform's `ln` (tested below); a vector with a lane that is not a
/// positive normal finite number is computed by the platform per lane.
#[inline(always)]
pub fn ln(x: Lanes) -> Lanes {
    if !x.0.iter().all(|v| v.is_normal() && *v > 0.0) {
        return x.map(f64::ln);
    }
    let mut o = [0.0; LANES];
    for i in 0..LANES {
        let bits = x.0[i].to_bits();
        // the mantissa as m ∈ [1, 2), halved above √2 (its top mantissa bits 0x6a09e…)
        let high = (bits & 0x000F_FFFF_FFFF_FFFF) >= 0x0006_A09E_667F_3BCD;
        let m = f64::from_bits((bits & 0x000F_FFFF_FFFF_FFFF) | 0x3FF0_0000_0000_0000);
        let m = if high { 0.5 * m } else { m };
        let e = ((bits >> 52) as i64 - 1023 + high as i64) as f64;
        let s = (m - 1.0) / (m + 1.0);
        let lm = 2.0 * s * horner(s * s, &ATANH_C);
        o[i] = e * LN2_HI + (lm + e * LN2_LO);
    }
    Lanes(o)
}

// ---------------------------------------------------------------- atan2

/// tan(π/8) = √2 − 1.
const TAN_PI_8: f64 = 0.414_213_562_373_095_03;
/// atan t / t as a polynomial in s = t² on |t| ≤ tan(π/8) (see the note above `SIN_C`).
const ATAN_C: [f64; 12] = [
    1.0,
    -0.333_333_333_333_331_2,
    0.199_999_999_999_408_93,
    -0.142_857_142_792_502_45,
    0.111_111_107_449_196_58,
    -0.090_908_968_090_640_27,
    0.076_920_453_309_022_25,
    -0.066_629_518_136_291_91,
    0.058_468_782_973_308_72,
    -0.050_351_024_566_015_52,
    0.037_965_257_453_865_93,
    -0.017_805_397_205_419_446,
];

/// atan2(y, x) of every lane, with the platform's results at the signed zeros (±0, ±π) and the
/// platform itself for non-finite lanes.
#[inline(always)]
pub fn atan2(y: Lanes, x: Lanes) -> Lanes {
    if !(y.is_finite() && x.is_finite()) {
        return y.zip(x, f64::atan2);
    }
    let mut o = [0.0; LANES];
    for i in 0..LANES {
        let (yv, xv) = (y.0[i], x.0[i]);
        let (ay, ax) = (yv.abs(), xv.abs());
        let (num, den) = if ay > ax { (ax, ay) } else { (ay, ax) };
        // t = num / den ∈ [0, 1]; above tan(π/8), atan t = π/4 + atan((t − 1) / (t + 1)), whose
        // argument is (num − den) / (num + den): one division either way
        let big = num > TAN_PI_8 * den;
        let (a, b) = if big { (num - den, num + den) } else { (num, den) };
        let tr = if den == 0.0 { 0.0 } else { a / b };
        let base = if big { core::f64::consts::FRAC_PI_4 } else { 0.0 };
        let a0 = base + tr * horner(tr * tr, &ATAN_C);
        let a1 = if ay > ax { core::f64::consts::FRAC_PI_2 - a0 } else { a0 };
        let a2 = if xv.is_sign_negative() { core::f64::consts::PI - a1 } else { a1 };
        o[i] = if yv.is_sign_negative() { -a2 } else { a2 };
    }
    Lanes(o)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units of the last place of `want`'s binade (0 for equal values).
    fn ulps(got: f64, want: f64) -> f64 {
        if got == want {
            return 0.0;
        }
        let ulp =
            if want == 0.0 { f64::MIN_POSITIVE } else { f64::EPSILON * 2f64.powi(want.abs().log2().floor() as i32) };
        (got - want).abs() / ulp
    }

    fn points() -> Vec<f64> {
        let mut v = vec![
            0.0,
            -0.0,
            1e-300,
            -1e-20,
            1e-8,
            0.5,
            -core::f64::consts::FRAC_PI_4,
            core::f64::consts::FRAC_PI_4.next_up(),
            1.0,
            3.0,
        ];
        v.extend([core::f64::consts::PI, -core::f64::consts::PI, 1e3, -12345.678, 1e6, 7.0e5]);
        let mut s = 0x9E37_79B9_7F4A_7C15u64;
        for i in 0..20_000 {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let u = (s >> 11) as f64 / (1u64 << 53) as f64;
            let scale = [1.0, 4.0, 40.0, 1000.0][i % 4];
            v.push((2.0 * u - 1.0) * scale);
        }
        v
    }

    #[test]
    fn sin_and_cos_agree_with_the_platform_to_a_few_ulp() {
        let pts = points();
        let (mut worst_s, mut worst_c) = (0.0f64, 0.0f64);
        for chunk in pts.chunks_exact(LANES) {
            let x = Lanes(chunk.try_into().unwrap());
            let (s, c) = sin_cos(x);
            for i in 0..LANES {
                // near zeros of sin/cos compare absolutely (relative ulps of a tiny value are
                // meaningless there); elsewhere in ulps
                let (ws, wc) = (x.0[i].sin(), x.0[i].cos());
                worst_s =
                    worst_s.max(if ws.abs() < 1e-3 { (s.0[i] - ws).abs() / f64::EPSILON } else { ulps(s.0[i], ws) });
                worst_c =
                    worst_c.max(if wc.abs() < 1e-3 { (c.0[i] - wc).abs() / f64::EPSILON } else { ulps(c.0[i], wc) });
            }
        }
        eprintln!("lane sin: worst {worst_s} ulp, cos {worst_c} ulp");
        assert!(worst_s <= 4.0 && worst_c <= 4.0, "sin {worst_s} ulp, cos {worst_c} ulp");
        // signed zero and lanes out of the reduction's range
        assert_eq!(sin_cos(Lanes::splat(-0.0)).0 .0[0].to_bits(), (-0.0f64).to_bits());
        let big = Lanes([1e7, 1e300, f64::NAN, f64::INFINITY]);
        let (s, _) = sin_cos(big);
        assert_eq!(s.0[0], 1e7f64.sin());
        assert!(s.0[2].is_nan() && s.0[3].is_nan());
    }

    #[test]
    fn ln_agrees_with_the_platform_to_a_few_ulp() {
        let mut worst = 0.0f64;
        let mut v: Vec<f64> = points().into_iter().map(f64::abs).filter(|v| v.is_normal()).collect();
        v.extend([1.0, 2.0, 0.5, f64::MIN_POSITIVE, f64::MAX, 1.0 - f64::EPSILON, 1.0 + f64::EPSILON]);
        v.extend((0..2000).map(|i| 2f64.powf(-53.0 + 53.0 * i as f64 / 2000.0)));
        v.extend([
            core::f64::consts::SQRT_2,
            core::f64::consts::SQRT_2.next_up(),
            core::f64::consts::SQRT_2.next_down(),
        ]);
        for c in v.chunks(LANES) {
            let mut x = Lanes::splat(c[0]);
            x.0[..c.len()].copy_from_slice(c);
            let got = ln(x);
            for i in 0..LANES {
                worst = worst.max(ulps(got.0[i], x.0[i].ln()));
            }
        }
        assert!(worst <= 2.0, "worst {worst} ulp");
        // lanes outside the polynomial's domain go to the platform
        let odd = ln(Lanes([0.0, -1.0, f64::INFINITY, 1e-310]));
        assert_eq!(odd.0[0], f64::NEG_INFINITY);
        assert!(odd.0[1].is_nan());
        assert_eq!(odd.0[2], f64::INFINITY);
        assert_eq!(odd.0[3], 1e-310f64.ln());
    }

    #[test]
    fn atan2_agrees_with_the_platform_to_a_few_ulp_and_at_the_signed_zeros() {
        let pts = points();
        let mut worst = 0.0f64;
        for (a, b) in pts.chunks_exact(LANES).zip(pts.chunks_exact(LANES).skip(7)) {
            let (y, x) = (Lanes(a.try_into().unwrap()), Lanes(b.try_into().unwrap()));
            let got = atan2(y, x);
            for i in 0..LANES {
                worst = worst.max(ulps(got.0[i], y.0[i].atan2(x.0[i])));
            }
        }
        eprintln!("lane atan2: worst {worst} ulp");
        assert!(worst <= 4.0, "atan2 {worst} ulp");
        for (y, x) in
            [(0.0, 0.0), (-0.0, 0.0), (0.0, -0.0), (-0.0, -0.0), (0.0, -2.0), (-0.0, -2.0), (3.0, 0.0), (-3.0, -0.0)]
        {
            let got = atan2(Lanes::splat(y), Lanes::splat(x)).0[0];
            assert_eq!(got.to_bits(), y.atan2(x).to_bits(), "atan2({y}, {x})");
        }
        let odd = atan2(Lanes([1.0, f64::INFINITY, f64::NAN, 2.0]), Lanes([f64::NEG_INFINITY, 1.0, 1.0, 2.0]));
        assert_eq!(odd.0[0], 1.0f64.atan2(f64::NEG_INFINITY));
        assert!(odd.0[2].is_nan());
    }

    #[test]
    fn comparisons_hold_only_in_every_lane_and_branches_are_lane_wise() {
        let a = Lanes([1.0, 2.0, 3.0, 4.0]);
        assert!(a > Lanes::splat(0.5));
        assert!(!(a > Lanes::splat(2.5)) && !(a < Lanes::splat(2.5)));
        assert!(!Lanes([1.0, f64::NAN, 0.0, 0.0]).is_finite());
        let c = a.truth_gt(Lanes::splat(2.5));
        assert_eq!(c, Lanes([0.0, 0.0, 1.0, 1.0]));
        assert_eq!(Real::choose(c, a, -a), Lanes([-1.0, -2.0, 3.0, 4.0]));
        assert_eq!(Lanes([-2.0, 0.0, 5.0, -0.5]).sign_of(), Lanes([-1.0, 0.0, 1.0, -1.0]));
        let m = Lanes([1.0, f64::NAN, 3.0, -1.0]).min_nan(Lanes::splat(2.0));
        assert_eq!((m.0[0], m.0[2], m.0[3]), (1.0, 2.0, -1.0));
        assert!(m.0[1].is_nan());
        assert_eq!(a.pow_general(Lanes::splat(0.5)), a.map(f64::sqrt));
    }
}
