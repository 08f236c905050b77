//! The scalar runtime that generated Rust calls: a [`Real`] trait over `f64`, `f32` and SIMD
//! lanes ([`crate::lanes::Lanes`]) and the
//! few operations whose semantics the CAS fixes (sign and NaN-propagating min/max, integer and
//! general powers, Stumpff functions, comparisons and `select`).
//!
//! `ocp_cas` evaluates with these functions too (its Tape interpreter is generic over [`Real`]),
//! so generated code, the interpreter and constant folding round identically. The `f32` Stumpff functions evaluate in `f64` and round
//! once (their series/closed-form switch is tuned for `f64`).

use crate::float;
use core::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// A floating-point scalar generated code can run on (`f64`, `f32`, or [`crate::lanes::Lanes`]).
pub trait Real:
    Copy
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + Send
    + Sync
    + core::fmt::Debug
    + 'static
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// True for `f64` only, whose [`Real::as_f64s`] views are then `Some`. Kernels whose parts
    /// are compiled for `f64` in crates of their own (`ocp build`'s part crates) branch on it:
    /// `f64` calls that code directly, any other scalar runs it value by value through
    /// [`lane`] and [`set_lane`] (the branch is decided at compile time).
    const IS_F64: bool = false;
    /// `x` as `f64`s when `Self` is `f64` (`None` otherwise).
    #[inline(always)]
    fn as_f64s<const N: usize>(_x: &[Self; N]) -> Option<&[f64; N]> {
        None
    }
    /// `x` as mutable `f64`s when `Self` is `f64` (`None` otherwise).
    #[inline(always)]
    fn as_f64s_mut<const N: usize>(_x: &mut [Self; N]) -> Option<&mut [f64; N]> {
        None
    }
    /// How many independent values one value holds: 1, or [`crate::lanes::LANES`] for lanes.
    const WIDTH: usize = 1;
    /// Value `i < WIDTH` of `self` as `f64` (NaN for `i` out of range).
    #[inline(always)]
    fn lane_f64(self, i: usize) -> f64 {
        if i == 0 {
            self.to_f64()
        } else {
            f64::NAN
        }
    }
    /// `self` with value `i < WIDTH` set to `v` rounded (`self` for `i` out of range).
    #[inline(always)]
    fn with_lane(self, i: usize, v: f64) -> Self {
        if i == 0 {
            Self::lit(v)
        } else {
            self
        }
    }
    /// Rounds an `f64` constant to this type.
    fn lit(x: f64) -> Self;
    /// Widens to `f64`.
    fn to_f64(self) -> f64;
    /// Square root.
    fn sqrt(self) -> Self;
    /// Sine.
    fn sin(self) -> Self;
    /// Cosine.
    fn cos(self) -> Self;
    /// Tangent.
    fn tan(self) -> Self;
    /// e^x.
    fn exp(self) -> Self;
    /// Natural logarithm.
    fn ln(self) -> Self;
    /// |x|.
    fn abs(self) -> Self;
    /// atan2(self, x).
    fn atan2(self, x: Self) -> Self;
    /// Integer power by the platform's `powi`.
    fn powi(self, n: i32) -> Self;
    /// General power.
    fn powf(self, e: Self) -> Self;
    /// True for NaN.
    fn is_nan(self) -> bool;
    /// True unless NaN or ±∞.
    fn is_finite(self) -> bool;
    /// The platform's `min` (NaN ignored).
    fn fmin(self, x: Self) -> Self;
    /// The platform's `max` (NaN ignored).
    fn fmax(self, x: Self) -> Self;
    /// Stumpff function c_n(self).
    fn stumpff(n: u32, s: Self) -> Self;

    // The operations below branch on values. Their defaults are the semantics the CAS fixes
    // (`ocp_cas::numeric`); SIMD lanes ([`crate::lanes::Lanes`]) override them lane by lane.

    /// Sign: −1, 0, 1, or NaN for NaN.
    #[inline(always)]
    fn sign_of(self) -> Self {
        if self > Self::ZERO {
            Self::ONE
        } else if self < Self::ZERO {
            -Self::ONE
        } else if self == Self::ZERO {
            Self::ZERO
        } else {
            self
        }
    }
    /// Minimum that propagates NaN.
    #[inline(always)]
    fn min_nan(self, b: Self) -> Self {
        if self.is_nan() || b.is_nan() {
            self + b
        } else {
            self.fmin(b)
        }
    }
    /// Maximum that propagates NaN.
    #[inline(always)]
    fn max_nan(self, b: Self) -> Self {
        if self.is_nan() || b.is_nan() {
            self + b
        } else {
            self.fmax(b)
        }
    }
    /// `self < b` as 1 or 0.
    #[inline(always)]
    fn truth_lt(self, b: Self) -> Self {
        truth(self < b)
    }
    /// `self <= b` as 1 or 0.
    #[inline(always)]
    fn truth_le(self, b: Self) -> Self {
        truth(self <= b)
    }
    /// `self > b` as 1 or 0.
    #[inline(always)]
    fn truth_gt(self, b: Self) -> Self {
        truth(self > b)
    }
    /// `self >= b` as 1 or 0.
    #[inline(always)]
    fn truth_ge(self, b: Self) -> Self {
        truth(self >= b)
    }
    /// `self == b` as 1 or 0.
    #[inline(always)]
    fn truth_eq(self, b: Self) -> Self {
        truth(self == b)
    }
    /// `self != b` as 1 or 0.
    #[inline(always)]
    fn truth_ne(self, b: Self) -> Self {
        truth(self != b)
    }
    /// `a` where `c ≠ 0`, else `b`.
    #[inline(always)]
    fn choose(c: Self, a: Self, b: Self) -> Self {
        if c != Self::ZERO {
            a
        } else {
            b
        }
    }
    /// atan2(sin self, cos self): the angle wrapped into (−π, π]. The default is that formula;
    /// `f64` and lanes reduce by 2π instead ([`wrap_angle_f64`]).
    #[inline(always)]
    fn wrap_angle(self) -> Self {
        self.sin().atan2(self.cos())
    }
    /// `self^e` for a general exponent, as `ocp_cas::numeric::pow`.
    #[inline]
    fn pow_general(self, e: Self) -> Self {
        let ef = e.to_f64();
        if ef == float::trunc(ef) && ef.abs() <= 64.0 {
            powi(self, ef as i32)
        } else if ef == 0.5 {
            self.sqrt()
        } else if ef == -0.5 {
            Self::ONE / self.sqrt()
        } else {
            self.powf(e)
        }
    }
}

/// Value `l` of every entry of `x`, as `f64` (see [`Real::WIDTH`]).
#[inline]
pub fn lane<R: Real, const N: usize>(x: &[R; N], l: usize) -> [f64; N] {
    core::array::from_fn(|i| x[i].lane_f64(l))
}

/// Sets value `l` of every entry of `out` to `v`'s, rounded.
#[inline]
pub fn set_lane<R: Real, const N: usize>(out: &mut [R; N], l: usize, v: &[f64; N]) {
    for (o, &x) in out.iter_mut().zip(v) {
        *o = o.with_lane(l, x);
    }
}

impl Real for f64 {
    const ZERO: f64 = 0.0;
    const ONE: f64 = 1.0;
    const IS_F64: bool = true;
    #[inline(always)]
    fn as_f64s<const N: usize>(x: &[f64; N]) -> Option<&[f64; N]> {
        Some(x)
    }
    #[inline(always)]
    fn as_f64s_mut<const N: usize>(x: &mut [f64; N]) -> Option<&mut [f64; N]> {
        Some(x)
    }
    #[inline(always)]
    fn lit(x: f64) -> f64 {
        x
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline(always)]
    fn sqrt(self) -> f64 {
        float::sqrt(self)
    }
    #[inline(always)]
    fn sin(self) -> f64 {
        float::sin(self)
    }
    #[inline(always)]
    fn cos(self) -> f64 {
        float::cos(self)
    }
    #[inline(always)]
    fn tan(self) -> f64 {
        float::tan(self)
    }
    #[inline(always)]
    fn exp(self) -> f64 {
        float::exp(self)
    }
    #[inline(always)]
    fn ln(self) -> f64 {
        float::ln(self)
    }
    #[inline(always)]
    fn abs(self) -> f64 {
        float::abs(self)
    }
    #[inline(always)]
    fn atan2(self, x: f64) -> f64 {
        float::atan2(self, x)
    }
    #[inline(always)]
    fn wrap_angle(self) -> f64 {
        wrap_angle_f64(self)
    }
    #[inline(always)]
    fn powi(self, n: i32) -> f64 {
        float::powi(self, n)
    }
    #[inline(always)]
    fn powf(self, e: f64) -> f64 {
        float::powf(self, e)
    }
    #[inline(always)]
    fn is_nan(self) -> bool {
        f64::is_nan(self)
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    #[inline(always)]
    fn fmin(self, x: f64) -> f64 {
        f64::min(self, x)
    }
    #[inline(always)]
    fn fmax(self, x: f64) -> f64 {
        f64::max(self, x)
    }
    #[inline]
    fn stumpff(n: u32, s: f64) -> f64 {
        crate::stumpff::stumpff(n, s)
    }
}

impl Real for f32 {
    const ZERO: f32 = 0.0;
    const ONE: f32 = 1.0;
    #[inline(always)]
    fn lit(x: f64) -> f32 {
        x as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    #[inline(always)]
    fn sqrt(self) -> f32 {
        float::sqrt32(self)
    }
    #[inline(always)]
    fn sin(self) -> f32 {
        float::sin32(self)
    }
    #[inline(always)]
    fn cos(self) -> f32 {
        float::cos32(self)
    }
    #[inline(always)]
    fn tan(self) -> f32 {
        float::tan32(self)
    }
    #[inline(always)]
    fn exp(self) -> f32 {
        float::exp32(self)
    }
    #[inline(always)]
    fn ln(self) -> f32 {
        float::ln32(self)
    }
    #[inline(always)]
    fn abs(self) -> f32 {
        float::abs32(self)
    }
    #[inline(always)]
    fn atan2(self, x: f32) -> f32 {
        float::atan2_32(self, x)
    }
    #[inline(always)]
    fn powi(self, n: i32) -> f32 {
        float::powi32(self, n)
    }
    #[inline(always)]
    fn powf(self, e: f32) -> f32 {
        float::powf32(self, e)
    }
    #[inline(always)]
    fn is_nan(self) -> bool {
        f32::is_nan(self)
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
    #[inline(always)]
    fn fmin(self, x: f32) -> f32 {
        f32::min(self, x)
    }
    #[inline(always)]
    fn fmax(self, x: f32) -> f32 {
        f32::max(self, x)
    }
    #[inline]
    fn stumpff(n: u32, s: f32) -> f32 {
        crate::stumpff::stumpff(n, f64::from(s)) as f32
    }
}

/// `a^n` for an integer `n`, as `ocp_cas::numeric::powi`.
#[inline(always)]
pub fn powi<R: Real>(b: R, n: i32) -> R {
    match n {
        0 => R::ONE,
        1 => b,
        2 => b * b,
        -1 => R::ONE / b,
        -2 => R::ONE / (b * b),
        _ => b.powi(n),
    }
}

/// `b^e` for a general exponent, as `ocp_cas::numeric::pow`.
#[inline(always)]
pub fn pow<R: Real>(b: R, e: R) -> R {
    b.pow_general(e)
}

/// Sign: −1, 0, 1, or NaN for NaN.
#[inline(always)]
pub fn sign<R: Real>(x: R) -> R {
    x.sign_of()
}

/// atan2(sin a, cos a), the angle wrapped into (−π, π] (what generated code emits for that
/// formula).
#[inline(always)]
pub fn wrap_angle<R: Real>(a: R) -> R {
    a.wrap_angle()
}

/// 2π in two parts: the first with 33 significant bits (so `k · TAU_HI` is exact for
/// |k| < 2²⁰), their sum 2π to about 90 bits.
const TAU_HI: f64 = f64::from_bits(0x4019_21FB_5440_0000);
const TAU_LO: f64 = 2.430_840_202_602_477e-10;
/// Largest |a| that [`wrap_angle_f64`] reduces itself.
pub(crate) const WRAP_LIMIT: f64 = 1_048_576.0;

/// atan2(sin a, cos a) without transcendental functions: a − 2πk, the k that puts it in
/// (−π, π] (±`PI`, which lie inside, stay as they are), with 2π in two parts so the result is
/// within about an ulp of π of the exact remainder; it agrees with the formula to a couple of
/// ulp. |a| > 2²⁰ and non-finite `a` use the formula itself.
#[inline(always)]
pub fn wrap_angle_f64(a: f64) -> f64 {
    if !(float::abs(a) <= WRAP_LIMIT) {
        return float::atan2(float::sin(a), float::cos(a));
    }
    wrap_angle_reduced(a)
}

/// [`wrap_angle_f64`] for |a| ≤ 2²⁰ (branch-free, so lanes vectorize it).
#[inline(always)]
pub(crate) fn wrap_angle_reduced(a: f64) -> f64 {
    let reduce = |k: f64| (a - k * TAU_HI) - k * TAU_LO;
    let k = float::round(a * (1.0 / core::f64::consts::TAU));
    // k is off by one when a/2π rounds across a half: redo with the neighbour (not r ± 2π,
    // which would round again)
    let r = reduce(k);
    let k = if r > core::f64::consts::PI {
        k + 1.0
    } else if r <= -core::f64::consts::PI {
        k - 1.0
    } else {
        k
    };
    reduce(k)
}

/// Minimum that propagates NaN.
#[inline(always)]
pub fn min<R: Real>(a: R, b: R) -> R {
    a.min_nan(b)
}

/// Maximum that propagates NaN.
#[inline(always)]
pub fn max<R: Real>(a: R, b: R) -> R {
    a.max_nan(b)
}

/// Stumpff function `c_n(s)` (see `ocp_cas::arc`).
#[inline(always)]
pub fn stumpff<R: Real>(n: u32, s: R) -> R {
    R::stumpff(n, s)
}

/// 1 if `c`, else 0.
#[inline(always)]
fn truth<R: Real>(c: bool) -> R {
    if c {
        R::ONE
    } else {
        R::ZERO
    }
}

/// `a < b` as 1 or 0.
#[inline(always)]
pub fn lt<R: Real>(a: R, b: R) -> R {
    a.truth_lt(b)
}

/// `a <= b` as 1 or 0.
#[inline(always)]
pub fn le<R: Real>(a: R, b: R) -> R {
    a.truth_le(b)
}

/// `a > b` as 1 or 0.
#[inline(always)]
pub fn gt<R: Real>(a: R, b: R) -> R {
    a.truth_gt(b)
}

/// `a >= b` as 1 or 0.
#[inline(always)]
pub fn ge<R: Real>(a: R, b: R) -> R {
    a.truth_ge(b)
}

/// `a == b` as 1 or 0.
#[inline(always)]
pub fn eq<R: Real>(a: R, b: R) -> R {
    a.truth_eq(b)
}

/// `a != b` as 1 or 0.
#[inline(always)]
pub fn ne<R: Real>(a: R, b: R) -> R {
    a.truth_ne(b)
}

/// `a` where `c ≠ 0`, else `b`.
#[inline(always)]
pub fn select<R: Real>(c: R, a: R, b: R) -> R {
    R::choose(c, a, b)
}
