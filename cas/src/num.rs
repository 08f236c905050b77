//! Numeric constants of the CAS: exact rationals with `i128` parts and IEEE floats.
//!
//! Arithmetic between two rationals is exact; when a result would overflow `i128` it falls back
//! to the nearest `f64` (a [`Num::Float`]), so construction never fails. Floats are contagious:
//! any operation with a float operand yields a float.

use std::cmp::Ordering;
use std::fmt;
use std::hash::{Hash, Hasher};

/// An exact rational `num/den` in lowest terms with `den > 0`.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
pub struct Rational {
    num: i128,
    den: i128,
}

/// Greatest common divisor of the magnitudes (works for `i128::MIN`, whose magnitude is 2^127).
fn gcd(a: i128, b: i128) -> u128 {
    let (mut a, mut b) = (a.unsigned_abs(), b.unsigned_abs());
    while b != 0 {
        let t = a % b;
        a = b;
        b = t;
    }
    a
}

/// `x / g` for a divisor `g` of `|x|`, `None` when the quotient does not fit.
fn div_exact(x: i128, g: u128) -> Option<i128> {
    match i128::try_from(g) {
        Ok(g) => x.checked_div(g),
        // g = 2^127 divides x only for x = 0 or x = i128::MIN.
        Err(_) => Some(if x == 0 {
            0
        } else if x < 0 {
            -1
        } else {
            1
        }),
    }
}

impl Rational {
    /// Zero.
    pub const ZERO: Rational = Rational { num: 0, den: 1 };
    /// One.
    pub const ONE: Rational = Rational { num: 1, den: 1 };
    /// Minus one.
    pub const MINUS_ONE: Rational = Rational { num: -1, den: 1 };

    /// `num/den` reduced to lowest terms; `None` when `den == 0` or on overflow.
    pub fn new(num: i128, den: i128) -> Option<Rational> {
        if den == 0 {
            return None;
        }
        let g = gcd(num, den);
        let (mut n, mut d) = (div_exact(num, g)?, div_exact(den, g)?);
        if d < 0 {
            n = n.checked_neg()?;
            d = d.checked_neg()?;
        }
        Some(Rational { num: n, den: d })
    }

    /// The integer `n`.
    pub const fn int(n: i128) -> Rational {
        Rational { num: n, den: 1 }
    }

    /// Numerator (carries the sign).
    pub fn numer(&self) -> i128 {
        self.num
    }

    /// Denominator (always positive).
    pub fn denom(&self) -> i128 {
        self.den
    }

    /// True when the denominator is one.
    pub fn is_integer(&self) -> bool {
        self.den == 1
    }

    /// The integer value when this is an integer that fits `i64`.
    pub fn as_i64(&self) -> Option<i64> {
        if self.den == 1 {
            i64::try_from(self.num).ok()
        } else {
            None
        }
    }

    /// Nearest `f64` (correctly rounded when both parts are exactly representable).
    pub fn to_f64(&self) -> f64 {
        self.num as f64 / self.den as f64
    }

    /// Sign: -1, 0 or 1.
    pub fn signum(&self) -> i32 {
        self.num.signum() as i32
    }

    /// Exact sum, `None` on overflow.
    pub fn checked_add(self, o: Rational) -> Option<Rational> {
        let g = gcd(self.den, o.den);
        let (sd, od) = (div_exact(self.den, g)?, div_exact(o.den, g)?);
        let d = sd.checked_mul(o.den)?;
        let n = self.num.checked_mul(od)?.checked_add(o.num.checked_mul(sd)?)?;
        Rational::new(n, d)
    }

    /// Exact product, `None` on overflow.
    pub fn checked_mul(self, o: Rational) -> Option<Rational> {
        let g1 = gcd(self.num, o.den).max(1);
        let g2 = gcd(o.num, self.den).max(1);
        let n = div_exact(self.num, g1)?.checked_mul(div_exact(o.num, g2)?)?;
        let d = div_exact(self.den, g2)?.checked_mul(div_exact(o.den, g1)?)?;
        Rational::new(n, d)
    }

    /// Exact negation, `None` on overflow.
    pub fn checked_neg(self) -> Option<Rational> {
        Some(Rational { num: self.num.checked_neg()?, den: self.den })
    }

    /// Exact reciprocal, `None` for zero.
    pub fn checked_recip(self) -> Option<Rational> {
        Rational::new(self.den, self.num)
    }

    /// Exact integer power, `None` on overflow or `0^negative`.
    pub fn checked_powi(self, e: i64) -> Option<Rational> {
        let base = if e < 0 { self.checked_recip()? } else { self };
        let mut e = e.unsigned_abs();
        let mut acc = Rational::ONE;
        let mut b = base;
        while e > 0 {
            if e & 1 == 1 {
                acc = acc.checked_mul(b)?;
            }
            e >>= 1;
            if e > 0 {
                b = b.checked_mul(b)?;
            }
        }
        Some(acc)
    }

    /// The exact `q`-th root when it is rational (e.g. `4/9 -> 2/3` for `q = 2`).
    pub fn exact_root(self, q: u32) -> Option<Rational> {
        if self.num < 0 && q.is_multiple_of(2) {
            return None;
        }
        let rn = int_root(self.num.checked_abs()?, q)?;
        let rd = int_root(self.den, q)?;
        let rn = if self.num < 0 { -rn } else { rn };
        Rational::new(rn, rd)
    }
}

fn int_root(x: i128, q: u32) -> Option<i128> {
    if x < 2 || q == 1 {
        return Some(x);
    }
    let guess = (x as f64).powf(1.0 / q as f64).round() as i128;
    for r in (guess - 1).max(0)..=guess + 1 {
        if let Some(p) = r.checked_pow(q) {
            if p == x {
                return Some(r);
            }
        }
    }
    None
}

impl PartialOrd for Rational {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Rational {
    fn cmp(&self, other: &Self) -> Ordering {
        match (self.num.checked_mul(other.den), other.num.checked_mul(self.den)) {
            (Some(a), Some(b)) => a.cmp(&b),
            _ => self.to_f64().total_cmp(&other.to_f64()),
        }
    }
}

impl fmt::Display for Rational {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.den == 1 {
            write!(f, "{}", self.num)
        } else {
            write!(f, "{}/{}", self.num, self.den)
        }
    }
}

/// A numeric constant: exact rational or float.
#[derive(Clone, Copy, Debug)]
pub enum Num {
    /// Exact rational.
    Rat(Rational),
    /// IEEE double. `-0.0` is stored as `0.0`.
    Float(f64),
}

impl PartialEq for Num {
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (Num::Rat(a), Num::Rat(b)) => a == b,
            (Num::Float(a), Num::Float(b)) => a.to_bits() == b.to_bits(),
            _ => false,
        }
    }
}
impl Eq for Num {}

impl Hash for Num {
    fn hash<H: Hasher>(&self, state: &mut H) {
        match self {
            Num::Rat(r) => {
                0u8.hash(state);
                r.hash(state)
            }
            Num::Float(x) => {
                1u8.hash(state);
                x.to_bits().hash(state)
            }
        }
    }
}

impl Num {
    /// Exact zero.
    pub const ZERO: Num = Num::Rat(Rational::ZERO);
    /// Exact one.
    pub const ONE: Num = Num::Rat(Rational::ONE);
    /// Exact minus one.
    pub const MINUS_ONE: Num = Num::Rat(Rational::MINUS_ONE);

    /// A float constant, normalizing `-0.0` to `0.0` and every NaN to one bit pattern.
    pub fn float(x: f64) -> Num {
        Num::Float(if x == 0.0 {
            0.0
        } else if x.is_nan() {
            f64::NAN
        } else {
            x
        })
    }

    /// Value as `f64`.
    pub fn to_f64(&self) -> f64 {
        match self {
            Num::Rat(r) => r.to_f64(),
            Num::Float(x) => *x,
        }
    }

    /// True for exact or float zero.
    pub fn is_zero(&self) -> bool {
        self.to_f64() == 0.0 && !matches!(self, Num::Float(x) if x.is_nan())
    }

    /// True for exact or float one.
    pub fn is_one(&self) -> bool {
        self.to_f64() == 1.0
    }

    /// True for a value `< 0`.
    pub fn is_negative(&self) -> bool {
        match self {
            Num::Rat(r) => r.signum() < 0,
            Num::Float(x) => *x < 0.0,
        }
    }

    /// The rational, when exact.
    pub fn as_rational(&self) -> Option<Rational> {
        match self {
            Num::Rat(r) => Some(*r),
            Num::Float(_) => None,
        }
    }

    /// The exact integer value, when this is an exact integer fitting `i64`.
    pub fn as_i64(&self) -> Option<i64> {
        self.as_rational().and_then(|r| r.as_i64())
    }

    /// Sum (exact when both are rational and no overflow occurs).
    fn sum(self, o: Num) -> Num {
        match (self, o) {
            (Num::Rat(a), Num::Rat(b)) => {
                a.checked_add(b).map(Num::Rat).unwrap_or_else(|| Num::float(a.to_f64() + b.to_f64()))
            }
            _ => Num::float(self.to_f64() + o.to_f64()),
        }
    }

    /// Product.
    fn product(self, o: Num) -> Num {
        match (self, o) {
            (Num::Rat(a), Num::Rat(b)) => {
                a.checked_mul(b).map(Num::Rat).unwrap_or_else(|| Num::float(a.to_f64() * b.to_f64()))
            }
            _ => Num::float(self.to_f64() * o.to_f64()),
        }
    }

    /// Negation.
    fn negated(self) -> Num {
        match self {
            Num::Rat(a) => a.checked_neg().map(Num::Rat).unwrap_or_else(|| Num::float(-a.to_f64())),
            Num::Float(x) => Num::float(-x),
        }
    }

    /// Power with a numeric exponent; `None` when the result is not representable exactly and
    /// both operands are exact (e.g. `2^(1/2)`), so that the caller keeps the symbolic power.
    pub fn pow(self, e: Num) -> Option<Num> {
        match (self, e) {
            (Num::Rat(b), Num::Rat(er)) => {
                if let Some(n) = er.as_i64() {
                    if b == Rational::ZERO && n < 0 {
                        return None;
                    }
                    return Some(
                        b.checked_powi(n)
                            .map(Num::Rat)
                            .unwrap_or_else(|| Num::float(crate::numeric::pow(b.to_f64(), n as f64))),
                    );
                }
                let q = u32::try_from(er.denom()).ok()?;
                let root = b.exact_root(q)?;
                let p = i64::try_from(er.numer()).ok()?;
                if root == Rational::ZERO && p < 0 {
                    return None;
                }
                root.checked_powi(p).map(Num::Rat)
            }
            _ => Some(Num::float(crate::numeric::pow(self.to_f64(), e.to_f64()))),
        }
    }
}

impl std::ops::Add for Num {
    type Output = Num;
    /// Exact when both are rational and the result fits; a float otherwise.
    fn add(self, o: Num) -> Num {
        self.sum(o)
    }
}

impl std::ops::Mul for Num {
    type Output = Num;
    /// Exact when both are rational and the result fits; a float otherwise.
    fn mul(self, o: Num) -> Num {
        self.product(o)
    }
}

impl std::ops::Neg for Num {
    type Output = Num;
    fn neg(self) -> Num {
        self.negated()
    }
}

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Num::Rat(r) => write!(f, "{r}"),
            Num::Float(x) => write!(f, "{x:?}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ops::{Add as _, Mul as _};

    #[test]
    fn rational_arithmetic_is_exact_and_reduced() {
        let a = Rational::new(2, 4).unwrap();
        assert_eq!(a, Rational::new(1, 2).unwrap());
        let b = Rational::new(-1, 3).unwrap();
        assert_eq!(a.checked_add(b).unwrap(), Rational::new(1, 6).unwrap());
        assert_eq!(a.checked_mul(b).unwrap(), Rational::new(-1, 6).unwrap());
        assert_eq!(Rational::new(1, -2).unwrap().denom(), 2);
        assert_eq!(Rational::new(4, 9).unwrap().exact_root(2), Rational::new(2, 3));
        assert_eq!(Rational::new(2, 1).unwrap().exact_root(2), None);
    }

    #[test]
    fn overflow_falls_back_to_float() {
        let big = Num::Rat(Rational::int(i128::MAX / 2));
        let r = big.mul(Num::Rat(Rational::int(4)));
        assert!(matches!(r, Num::Float(_)));
        assert!((r.to_f64() / (2.0 * i128::MAX as f64) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn extreme_integers_do_not_panic() {
        let min = Rational::int(i128::MIN);
        assert_eq!(Rational::new(i128::MIN, i128::MIN), Some(Rational::ONE));
        assert_eq!(min.checked_neg(), None);
        let r = Num::Rat(min).add(Num::MINUS_ONE);
        assert!(matches!(r, Num::Float(_)));
        assert_eq!(Num::Rat(min).mul(Num::Rat(Rational::int(2))).to_f64(), -(2f64.powi(128)));
        assert_eq!(min.exact_root(3), None);
        let big = Num::Rat(Rational::int(2)).pow(Num::Rat(Rational::int((1i128 << 32) + 1)));
        assert_eq!(big.map(|n| n.to_f64()), Some(f64::INFINITY));
    }

    #[test]
    fn exact_powers() {
        let half = Num::Rat(Rational::new(1, 2).unwrap());
        assert_eq!(Num::Rat(Rational::int(9)).pow(half), Some(Num::Rat(Rational::int(3))));
        assert_eq!(Num::Rat(Rational::int(2)).pow(half), None);
        assert_eq!(Num::Rat(Rational::int(0)).pow(Num::MINUS_ONE), None);
    }
}
