//! The elementary functions of `f64` and `f32` the runtime calls, from the platform's `std`
//! (feature `std`, default) or from `libm` (`no_std`). One place decides, so `no_std` builds
//! differ from `std` builds only here.

macro_rules! unary {
    ($($(#[$doc:meta])* $name:ident, $name32:ident, $libm:ident, $libm32:ident;)*) => {$(
        $(#[$doc])*
        #[inline(always)]
        pub fn $name(x: f64) -> f64 {
            #[cfg(feature = "std")]
            return f64::$name(x);
            #[cfg(not(feature = "std"))]
            return libm::$libm(x);
        }
        $(#[$doc])*
        #[inline(always)]
        pub fn $name32(x: f32) -> f32 {
            #[cfg(feature = "std")]
            return f32::$name(x);
            #[cfg(not(feature = "std"))]
            return libm::$libm32(x);
        }
    )*};
}

unary! {
    /// Square root.
    sqrt, sqrt32, sqrt, sqrtf;
    /// Sine.
    sin, sin32, sin, sinf;
    /// Cosine.
    cos, cos32, cos, cosf;
    /// Tangent.
    tan, tan32, tan, tanf;
    /// e^x.
    exp, exp32, exp, expf;
    /// e^x − 1.
    exp_m1, exp_m1_32, expm1, expm1f;
    /// Natural logarithm.
    ln, ln32, log, logf;
    /// Base-2 logarithm.
    log2, log2_32, log2, log2f;
    /// Cube root.
    cbrt, cbrt32, cbrt, cbrtf;
    /// Rounds half away from zero.
    round, round32, round, roundf;
    /// Rounds toward zero.
    trunc, trunc32, trunc, truncf;
    /// Rounds toward −∞.
    floor, floor32, floor, floorf;
}

/// |x|.
#[inline(always)]
pub fn abs(x: f64) -> f64 {
    f64::from_bits(x.to_bits() & !(1 << 63))
}

/// |x|.
#[inline(always)]
pub fn abs32(x: f32) -> f32 {
    f32::from_bits(x.to_bits() & !(1 << 31))
}

/// atan2(y, x).
#[inline(always)]
pub fn atan2(y: f64, x: f64) -> f64 {
    #[cfg(feature = "std")]
    return f64::atan2(y, x);
    #[cfg(not(feature = "std"))]
    return libm::atan2(y, x);
}

/// atan2(y, x).
#[inline(always)]
pub fn atan2_32(y: f32, x: f32) -> f32 {
    #[cfg(feature = "std")]
    return f32::atan2(y, x);
    #[cfg(not(feature = "std"))]
    return libm::atan2f(y, x);
}

/// x^e.
#[inline(always)]
pub fn powf(x: f64, e: f64) -> f64 {
    #[cfg(feature = "std")]
    return f64::powf(x, e);
    #[cfg(not(feature = "std"))]
    return libm::pow(x, e);
}

/// x^e.
#[inline(always)]
pub fn powf32(x: f32, e: f32) -> f32 {
    #[cfg(feature = "std")]
    return f32::powf(x, e);
    #[cfg(not(feature = "std"))]
    return libm::powf(x, e);
}

/// x^n by the platform's `powi` (with `std`), or by the same square-and-multiply loop
/// (`no_std`).
#[inline(always)]
pub fn powi(x: f64, n: i32) -> f64 {
    #[cfg(feature = "std")]
    return f64::powi(x, n);
    #[cfg(not(feature = "std"))]
    return powi_loop(x, n);
}

/// x^n (see [`powi`]).
#[inline(always)]
pub fn powi32(x: f32, n: i32) -> f32 {
    #[cfg(feature = "std")]
    return f32::powi(x, n);
    #[cfg(not(feature = "std"))]
    return powi_loop(f64::from(x), n) as f32;
}

/// Square-and-multiply, as compiler-rt's `__powidf2`.
#[cfg(not(feature = "std"))]
fn powi_loop(mut a: f64, b: i32) -> f64 {
    let recip = b < 0;
    let mut m = b.unsigned_abs();
    let mut r = 1.0;
    loop {
        if m & 1 == 1 {
            r *= a;
        }
        m >>= 1;
        if m == 0 {
            break;
        }
        a *= a;
    }
    if recip {
        1.0 / r
    } else {
        r
    }
}

/// x·y + z with one rounding.
#[inline(always)]
pub fn mul_add(x: f64, y: f64, z: f64) -> f64 {
    #[cfg(feature = "std")]
    return f64::mul_add(x, y, z);
    #[cfg(not(feature = "std"))]
    return libm::fma(x, y, z);
}

/// (sin x, cos x).
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    #[cfg(feature = "std")]
    return f64::sin_cos(x);
    #[cfg(not(feature = "std"))]
    return libm::sincos(x);
}
