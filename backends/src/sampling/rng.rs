//! A counter-based random generator: every number is a pure function of
//! `(seed, generation, individual, slot)`, so a population is the same whichever thread or device
//! makes it, in whatever order, and a run is reproducible from its seed.
//!
//! The hash is SplitMix64's finalizer applied to the key words in turn (a bijective 64-bit mixer
//! with full avalanche); uniforms take its top 53 bits, normals are Box–Muller of two uniforms.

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

    /// Standard normal for `slot` (Box–Muller of slots `2 slot` and `2 slot + 1` of a derived
    /// key, so it never collides with [`Stream::uniform`] of the same slot).
    #[inline]
    pub fn normal(&self, slot: u64) -> f64 {
        let s = Stream { key: mix(self.key ^ 0xD1B5_4A32_D192_ED03) };
        let u1 = 1.0 - s.uniform(2 * slot); // (0, 1]
        let u2 = s.uniform(2 * slot + 1);
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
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
}
