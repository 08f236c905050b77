//! A counter-based random generator: every number is a pure function of
//! `(seed, generation, individual, slot)`, so a population is the same whichever thread or device
//! makes it, in whatever order, and a run is reproducible from its seed.
//!
//! The hash is SplitMix64's finalizer applied to the key words in turn (a bijective 64-bit mixer
//! with full avalanche); uniforms take its top 53 bits, normals are Box–Muller pairs of two
//! uniforms, computed four pairs at a time on SIMD lanes.

use ocp_runtime::lanes::{self, Lanes, LANES};
use ocp_runtime::rt::Real;

/// The SplitMix64 finalizer (a bijection of u64 with good avalanche).
#[inline]
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A stream of random numbers keyed by seed, generation and individual; `slot` picks the number.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Stream {
    key: u64,
}

impl Stream {
    /// The stream of `individual` in `generation` for `seed`.
    pub fn new(seed: u64, generation: u64, individual: u64) -> Stream {
        Stream { key: mix(mix(mix(seed) ^ generation) ^ individual) }
    }

    /// 64 random bits for `slot`.
    #[inline]
    pub fn bits(&self, slot: u64) -> u64 {
        mix(self.key ^ mix(slot))
    }

    /// Uniform in [0, 1) for `slot`.
    #[inline]
    pub fn uniform(&self, slot: u64) -> f64 {
        (self.bits(slot) >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform integer in `0..n` for `slot` (`n ≥ 1`).
    #[inline]
    pub fn below(&self, slot: u64, n: usize) -> usize {
        (((self.bits(slot) >> 32) * n as u64) >> 32) as usize
    }

    /// Standard normal for `slot`: Box–Muller of pair `slot / 2` ([`Stream::normals`]), the
    /// cosine side for even slots and the sine side for odd ones. A derived key keeps normals
    /// apart from [`Stream::uniform`] of the same slot.
    #[inline]
    pub fn normal(&self, slot: u64) -> f64 {
        let (cos_side, sin_side) = self.normal_key().pairs(slot / 2, 1);
        if slot & 1 == 0 {
            cos_side.0[0]
        } else {
            sin_side.0[0]
        }
    }

    /// `out[i] = normal(first + i)`, computed in Box–Muller pairs on SIMD lanes: pair m takes
    /// u₁ = 1 − uniform(2m) ∈ (0, 1] and u₂ = uniform(2m + 1) of the derived key and gives
    /// √(−2 ln u₁) (cos 2πu₂, sin 2πu₂) — one logarithm, root and sine–cosine per two normals,
    /// with the lane `ln` and `sin_cos` of [`crate::lanes`] (a few ulp of the platform's). Each
    /// lane's arithmetic is its own, so every slot has the same value however it is asked for.
    pub fn normals(&self, first: u64, out: &mut [f64]) {
        lanes::accelerated(Normals { key: self.normal_key(), first, out });
    }

    /// The key of the normals.
    #[inline]
    fn normal_key(&self) -> Stream {
        Stream { key: mix(self.key ^ 0xD1B5_4A32_D192_ED03) }
    }

    /// The uniform in [0, 1) of normal-key slot `slot`: SplitMix64's output for counter `slot`
    /// (one mixing per number).
    #[inline(always)]
    fn normal_uniform(&self, slot: u64) -> f64 {
        (mix(self.key.wrapping_add(slot.wrapping_mul(0x9E37_79B9_7F4A_7C15))) >> 11) as f64
            * (1.0 / (1u64 << 53) as f64)
    }

    /// Box–Muller pairs `first..first + count` (`1 ≤ count ≤ LANES`; lanes past `count` repeat
    /// the last pair): the cosine sides and the sine sides.
    #[inline(always)]
    fn pairs(&self, first: u64, count: usize) -> (Lanes, Lanes) {
        let (mut u1, mut u2) = (Lanes::splat(1.0), Lanes::splat(0.0));
        for l in 0..LANES {
            let m = first + l.min(count - 1) as u64;
            u1.0[l] = 1.0 - self.normal_uniform(2 * m);
            u2.0[l] = self.normal_uniform(2 * m + 1);
        }
        let r = (Lanes::splat(-2.0) * lanes::ln(u1)).sqrt();
        let (sin, cos) = lanes::sin_cos(Lanes::splat(std::f64::consts::TAU) * u2);
        (r * cos, r * sin)
    }
}

/// [`Stream::normals`] as work for [`lanes::accelerated`] (AVX2 where the CPU has it).
struct Normals<'a> {
    key: Stream,
    first: u64,
    out: &'a mut [f64],
}

impl lanes::Job for Normals<'_> {
    type Output = ();

    #[inline(always)]
    fn run(self) {
        let Normals { key, first, out } = self;
        let mut slot = first;
        let mut done = 0;
        while done < out.len() {
            let pair = slot / 2;
            let count = ((first + out.len() as u64).div_ceil(2) - pair).min(LANES as u64) as usize;
            let (cos_side, sin_side) = key.pairs(pair, count);
            for l in 0..count {
                for (side, v) in [(0u64, cos_side.0[l]), (1, sin_side.0[l])] {
                    let s = 2 * (pair + l as u64) + side;
                    if s >= slot && done < out.len() {
                        out[done] = v;
                        done += 1;
                        slot = s + 1;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Stream;

    #[test]
    fn uniforms_and_normals_have_the_right_moments() {
        let s = Stream::new(7, 3, 11);
        let n = 200_000u64;
        let (mut m1, mut m2, mut g1, mut g2, mut g4) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for i in 0..n {
            let u = s.uniform(i);
            assert!((0.0..1.0).contains(&u));
            m1 += u;
            m2 += u * u;
            let g = s.normal(i);
            g1 += g;
            g2 += g * g;
            g4 += g * g * g * g;
        }
        let n = n as f64;
        assert!((m1 / n - 0.5).abs() < 3e-3 && (m2 / n - 1.0 / 3.0).abs() < 3e-3);
        assert!((g1 / n).abs() < 1e-2 && (g2 / n - 1.0).abs() < 1.5e-2 && (g4 / n - 3.0).abs() < 0.1);
    }

    #[test]
    fn streams_differ_by_every_key_word_and_repeat_exactly() {
        let a = Stream::new(1, 2, 3);
        assert_eq!(a.bits(5), Stream::new(1, 2, 3).bits(5));
        for b in [Stream::new(0, 2, 3), Stream::new(1, 0, 3), Stream::new(1, 2, 0)] {
            assert_ne!(a.bits(5), b.bits(5));
        }
        let counts = (0..10_000).fold([0usize; 7], |mut c, i| {
            c[a.below(i, 7)] += 1;
            c
        });
        assert!(counts.iter().all(|&c| (1300..1560).contains(&c)), "{counts:?}");
    }

    #[test]
    fn normals_in_blocks_equal_normals_one_by_one() {
        let s = Stream::new(3, 1, 4);
        for first in [0u64, 1, 2, 7, 100] {
            for len in [0usize, 1, 2, 3, 8, 9, 17] {
                let mut v = vec![0.0; len];
                s.normals(first, &mut v);
                for (i, &g) in v.iter().enumerate() {
                    assert_eq!(g.to_bits(), s.normal(first + i as u64).to_bits(), "first {first} len {len} i {i}");
                }
            }
        }
        // the two sides of a pair are uncorrelated and each is standard normal
        let n = 100_000u64;
        let (mut ce, mut co, mut cc) = (0.0, 0.0, 0.0);
        for m in 0..n {
            let (a, b) = (s.normal(2 * m), s.normal(2 * m + 1));
            ce += a * a;
            co += b * b;
            cc += a * b;
        }
        let n = n as f64;
        assert!((ce / n - 1.0).abs() < 2e-2 && (co / n - 1.0).abs() < 2e-2 && (cc / n).abs() < 1e-2);
    }
}
