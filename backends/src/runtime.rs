//! The scalar runtime that generated Rust calls: a [`Real`] trait over `f64`, `f32` and SIMD
//! lanes ([`crate::lanes::Lanes`]) and the
//! few operations whose semantics the CAS fixes (sign and NaN-propagating min/max, integer and
//! general powers, Stumpff functions, comparisons and `select`).
//!
//! Every function here reproduces `ocp_cas::numeric` exactly for `f64`, so generated code and the
//! Tape interpreter round identically. The `f32` Stumpff functions evaluate in `f64` and round
//! once (their series/closed-form switch is tuned for `f64`).

use crate::model::ModelError;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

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
    + std::fmt::Debug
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
        if ef == ef.trunc() && ef.abs() <= 64.0 {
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
    std::array::from_fn(|i| x[i].lane_f64(l))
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
        f64::sqrt(self)
    }
    #[inline(always)]
    fn sin(self) -> f64 {
        f64::sin(self)
    }
    #[inline(always)]
    fn cos(self) -> f64 {
        f64::cos(self)
    }
    #[inline(always)]
    fn tan(self) -> f64 {
        f64::tan(self)
    }
    #[inline(always)]
    fn exp(self) -> f64 {
        f64::exp(self)
    }
    #[inline(always)]
    fn ln(self) -> f64 {
        f64::ln(self)
    }
    #[inline(always)]
    fn abs(self) -> f64 {
        f64::abs(self)
    }
    #[inline(always)]
    fn atan2(self, x: f64) -> f64 {
        f64::atan2(self, x)
    }
    #[inline(always)]
    fn wrap_angle(self) -> f64 {
        wrap_angle_f64(self)
    }
    #[inline(always)]
    fn powi(self, n: i32) -> f64 {
        f64::powi(self, n)
    }
    #[inline(always)]
    fn powf(self, e: f64) -> f64 {
        f64::powf(self, e)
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
        ocp_cas::arc::stumpff(n, s)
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
        f32::sqrt(self)
    }
    #[inline(always)]
    fn sin(self) -> f32 {
        f32::sin(self)
    }
    #[inline(always)]
    fn cos(self) -> f32 {
        f32::cos(self)
    }
    #[inline(always)]
    fn tan(self) -> f32 {
        f32::tan(self)
    }
    #[inline(always)]
    fn exp(self) -> f32 {
        f32::exp(self)
    }
    #[inline(always)]
    fn ln(self) -> f32 {
        f32::ln(self)
    }
    #[inline(always)]
    fn abs(self) -> f32 {
        f32::abs(self)
    }
    #[inline(always)]
    fn atan2(self, x: f32) -> f32 {
        f32::atan2(self, x)
    }
    #[inline(always)]
    fn powi(self, n: i32) -> f32 {
        f32::powi(self, n)
    }
    #[inline(always)]
    fn powf(self, e: f32) -> f32 {
        f32::powf(self, e)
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
        ocp_cas::arc::stumpff(n, f64::from(s)) as f32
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
    if !(a.abs() <= WRAP_LIMIT) {
        return a.sin().atan2(a.cos());
    }
    wrap_angle_reduced(a)
}

/// [`wrap_angle_f64`] for |a| ≤ 2²⁰ (branch-free, so lanes vectorize it).
#[inline(always)]
pub(crate) fn wrap_angle_reduced(a: f64) -> f64 {
    let reduce = |k: f64| (a - k * TAU_HI) - k * TAU_LO;
    let k = (a * (1.0 / std::f64::consts::TAU)).round();
    // k is off by one when a/2π rounds across a half: redo with the neighbour (not r ± 2π,
    // which would round again)
    let r = reduce(k);
    let k = if r > std::f64::consts::PI {
        k + 1.0
    } else if r <= -std::f64::consts::PI {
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

/// `ẋ = [q̇, M⁻¹ b, ṙ]` from the outputs of a `dynamics_terms` kernel (M is overwritten by its
/// Cholesky factor, b by q̈): the assembly generated mechanical models use, with the one Cholesky
/// of [`crate::linalg`].
#[inline(always)]
pub fn assemble_xdot<R: Real>(
    x: &[R],
    m: &mut [R],
    b: &mut [R],
    rates: &[R],
    xdot: &mut [R],
) -> Result<(), ModelError> {
    let n = b.len();
    crate::linalg::cholesky_in_place(m, n).map_err(|e| ModelError::MassMatrixNotPositiveDefinite { pivot: e.pivot })?;
    crate::linalg::cholesky_solve(m, n, b);
    if x.len() != xdot.len() || xdot.len() != 2 * n + rates.len() {
        return Err(ModelError::Dimension { what: "xdot".into(), expected: 2 * n + rates.len(), got: xdot.len() });
    }
    let (qd, rest) = xdot.split_at_mut(n);
    let (qdd, rdot) = rest.split_at_mut(n);
    qd.copy_from_slice(&x[n..2 * n]);
    qdd.copy_from_slice(b);
    rdot.copy_from_slice(rates);
    Ok(())
}

/// Owned copies of static names (for `ModelInfo` of generated models).
pub fn strings(names: &[&str]) -> Vec<String> {
    names.iter().map(|s| s.to_string()).collect()
}

/// `s` as a fixed-size array, or a dimension error naming `what`.
#[inline]
pub fn array<'a, R: Real, const N: usize>(what: &str, s: &'a [R]) -> Result<&'a [R; N], ModelError> {
    s.try_into().map_err(|_| ModelError::Dimension { what: what.to_string(), expected: N, got: s.len() })
}

/// `s` as a fixed-size mutable array, or a dimension error naming `what`.
#[inline]
pub fn array_mut<'a, R: Real, const N: usize>(what: &str, s: &'a mut [R]) -> Result<&'a mut [R; N], ModelError> {
    let got = s.len();
    s.try_into().map_err(|_| ModelError::Dimension { what: what.to_string(), expected: N, got })
}

/// The error for a wrong number of argument groups.
pub fn arity(got: usize, expected: usize) -> ModelError {
    ModelError::Dimension { what: "argument groups".to_string(), expected, got }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ocp_cas::expr::{Fn1, Fn2};
    use ocp_cas::numeric;

    /// `IS_F64` and the `f64` views agree: `Some` (the same array) for `f64` only.
    fn views_agree<R: Real>(x: &mut [R; 3]) -> bool {
        let shared = R::as_f64s(x).map(|v| v.as_ptr() as usize);
        let mutable = R::as_f64s_mut(x).map(|v| v.as_ptr() as usize);
        R::IS_F64 == shared.is_some() && shared == mutable && shared.is_none_or(|p| p == x.as_ptr() as usize)
    }

    #[test]
    fn only_f64_has_f64_views() {
        const { assert!(f64::IS_F64 && !f32::IS_F64 && !crate::lanes::Lanes::IS_F64) };
        assert!(views_agree(&mut [1.0f64, 2.0, 3.0]));
        assert!(views_agree(&mut [1.0f32, 2.0, 3.0]));
        assert!(views_agree(&mut [crate::lanes::Lanes::splat(1.0); 3]));
        assert_eq!(f64::as_f64s(&[1.0, 2.0]), Some(&[1.0, 2.0]));
    }

    #[test]
    fn lanes_round_trip_value_by_value() {
        use crate::lanes::Lanes;
        let x = [Lanes([1.0, 2.0, 3.0, 4.0]), Lanes([-1.0, -2.0, -3.0, -4.0])];
        assert_eq!(lane(&x, 2), [3.0, -3.0]);
        assert!(lane(&x, 4).iter().all(|v| v.is_nan()));
        let mut y = [Lanes::ZERO; 2];
        for l in 0..Lanes::WIDTH {
            set_lane(&mut y, l, &lane(&x, l));
        }
        assert_eq!(y.map(|v| v.0), x.map(|v| v.0));
        assert_eq!(lane(&[1.5f32, 2.0], 0), [1.5, 2.0]);
        assert!(lane(&[1.5f32], 1)[0].is_nan());
        let mut z = [0.0f32; 2];
        set_lane(&mut z, 0, &[0.1, 3.0]);
        set_lane(&mut z, 1, &[9.0, 9.0]);
        assert_eq!(z, [0.1f32, 3.0]);
    }

    #[test]
    fn matches_the_cas_semantics_bit_for_bit() {
        let xs = [-2.5, -1.0, -0.0, 0.0, 0.3, 1.0, 7.25, f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
        for &a in &xs {
            assert_eq!(sign(a).to_bits(), numeric::fn1(Fn1::Sign, a).to_bits(), "sign {a}");
            for &b in &xs {
                let same = |x: f64, y: f64| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan());
                assert!(same(min(a, b), numeric::fn2(Fn2::Min, a, b)), "min {a} {b}");
                assert!(same(max(a, b), numeric::fn2(Fn2::Max, a, b)), "max {a} {b}");
                assert!(same(pow(a, b), numeric::pow(a, b)), "pow {a} {b}");
            }
            for n in -5..=5 {
                let same = |x: f64, y: f64| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan());
                assert!(same(powi(a, n), numeric::powi(a, n)), "powi {a} {n}");
            }
        }
    }

    #[test]
    fn wrap_angle_is_atan2_of_sin_and_cos_within_an_ulp_of_pi() {
        use std::f64::consts::{PI, TAU};
        let mut s = 0x2545_F491_4F6C_DD1Du64;
        let mut points = vec![0.0, -0.0, PI, -PI, 3.0 * PI, -3.0 * PI, TAU, 1e-300, 7.0, -1e5, 1e6, -1_048_576.0];
        for i in 0..50_000 {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let u = (s >> 11) as f64 / (1u64 << 53) as f64;
            points.push((2.0 * u - 1.0) * [4.0, 40.0, 1e3, 1e6][i % 4]);
        }
        for a in points {
            let (got, want) = (wrap_angle_f64(a), a.sin().atan2(a.cos()));
            // (−π, π] exactly: the f64 nearest π lies below π, so ±PI are both inside
            assert!((-PI..=PI).contains(&got), "wrap({a}) = {got} outside (−π, π]");
            // a difference of 2π is a tie at ±π read on the other side
            let e = (got - want).abs();
            let d = e.min((e - TAU).abs());
            assert!(d <= 2.0 * f64::EPSILON * PI.max(a.abs() * 1e-6), "wrap({a}) = {got}, atan2 form {want}");
            let lanes = crate::lanes::Lanes::splat(a).wrap_angle();
            assert_eq!(lanes.0[0].to_bits(), got.to_bits());
        }
        assert_eq!(wrap_angle_f64(PI), PI);
        assert_eq!(wrap_angle_f64(-PI), -PI);
        assert_eq!(wrap_angle_f64(3.0 * PI), (3.0 * PI).sin().atan2((3.0 * PI).cos()));
        assert!(wrap_angle_f64(f64::NAN).is_nan() && wrap_angle_f64(f64::INFINITY).is_nan());
        assert_eq!(wrap_angle_f64(1e300), 1e300f64.sin().atan2(1e300f64.cos()));
    }
}
