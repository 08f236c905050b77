//! The WGSL helper functions of a module (`ocp_stumpff`, `ocp_sign`, …; the `.wgsl` files
//! beside this one), which instructions call where WGSL's built-ins do not have the CAS's
//! semantics, and the set of those a module uses. Shared by straight-line code and the Tape
//! interpreter.

use ocp_cas::{Fn1, Fn2, Op};

/// A helper function of the module.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Helper {
    /// `ocp_stumpff(n: u32, s: f32)`, the Stumpff function `c_n(s)`.
    Stumpff,
    /// `ocp_sign(x)`: NaN for NaN.
    Sign,
    /// `ocp_min(a, b)`: NaN if either is.
    Min,
    /// `ocp_max(a, b)`: NaN if either is.
    Max,
    /// `ocp_powi(x, n)` by binary powering.
    Powi,
    /// `ocp_pow(b, e)`, the CAS's power.
    Pow,
    /// `ocp_f32_bits(b)`, the `f32` of a bit pattern (NaN and infinities).
    Bits,
}

// Each helper with the empty line that follows it in a module.

/// The WGSL of `ocp_f32_bits`.
pub(crate) const BITS: &str = concat!(include_str!("helpers/f32_bits.wgsl"), "\n");
const SIGN: &str = concat!(include_str!("helpers/sign.wgsl"), "\n");
const MIN: &str = concat!(include_str!("helpers/min.wgsl"), "\n");
const MAX: &str = concat!(include_str!("helpers/max.wgsl"), "\n");
const POWI: &str = concat!(include_str!("helpers/powi.wgsl"), "\n");
const POW: &str = concat!(include_str!("helpers/pow.wgsl"), "\n");
const STUMPFF: &str = concat!(include_str!("helpers/stumpff.wgsl"), "\n");

/// The helpers an instruction calls (an integer power calls `ocp_powi` only where it is not
/// written as a product; see the emitters).
pub(crate) fn helpers_of(op: &Op) -> &'static [Helper] {
    match op {
        Op::PowI(..) => &[Helper::Powi],
        Op::PowF(..) => &[Helper::Pow],
        Op::Fn1(Fn1::Sign, _) => &[Helper::Sign],
        Op::Fn2(Fn2::Min, ..) => &[Helper::Min],
        Op::Fn2(Fn2::Max, ..) => &[Helper::Max],
        Op::Stumpff(..) => &[Helper::Stumpff],
        _ => &[],
    }
}

/// The helpers a module uses.
#[derive(Default)]
pub(crate) struct Helpers {
    stumpff: bool,
    sign: bool,
    min: bool,
    max: bool,
    powi: bool,
    pow: bool,
    bits: bool,
}

impl Helpers {
    /// Marks helper `h` as used.
    pub(crate) fn set(&mut self, h: Helper) {
        match h {
            Helper::Stumpff => self.stumpff = true,
            Helper::Sign => self.sign = true,
            Helper::Min => self.min = true,
            Helper::Max => self.max = true,
            Helper::Powi => self.powi = true,
            Helper::Pow => self.pow = true,
            Helper::Bits => self.bits = true,
        }
    }

    /// Writes the used helpers and those they call.
    pub(crate) fn write(&self, s: &mut String) {
        let used = [
            (self.bits || self.pow || self.stumpff, BITS),
            (self.sign, SIGN),
            (self.min, MIN),
            (self.max, MAX),
            (self.powi || self.pow, POWI),
            (self.pow, POW),
            (self.stumpff, STUMPFF),
        ];
        for (_, text) in used.iter().filter(|(u, _)| *u) {
            s.push_str(text);
        }
    }
}
