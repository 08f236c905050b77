//! The model files the mutations start from ([`Seed`], [`seeds`]) and the random numbers ([`Rng`]).

/// One model file the mutations start from.
pub struct Seed {
    pub file: &'static str,
    pub text: &'static str,
    /// Relative frequency.
    pub weight: u32,
    /// Random points per program.
    pub points: usize,
    /// Largest integer a count mutation draws (other than horizons and knots).
    pub max_count: u64,
    /// Slow to derive: capped (see [`HEAVY_EVERY`]).
    pub heavy: bool,
}

/// Heavy seeds (all together) are allowed twice per this many programs, and at least twice per
/// run; a heavy case past the cap is skipped (not redrawn, so that every case stays a function
/// of the seed and its number).
pub const HEAVY_EVERY: u64 = 500;

macro_rules! seed {
    ($file:literal, $weight:expr, $points:expr, $max:expr, $heavy:expr) => {
        Seed {
            file: $file,
            text: include_str!(concat!("../../../models/", $file)),
            weight: $weight,
            points: $points,
            max_count: $max,
            heavy: $heavy,
        }
    };
}

/// The seeds and their mix, chosen so that 2,000 programs take well under a minute.
pub fn seeds() -> Vec<Seed> {
    vec![
        // Free-form (well under a millisecond per program) and a 3-link chain (about 8 ms).
        seed!("pendulum.ocp", 300, 50, 10, false),
        seed!("pendulum_nogravity.ocp", 180, 50, 10, false),
        seed!("swingup3.ocp", 160, 50, 6, false),
        // 40–80 ms per program (kernels with Jacobians and regressors, the eval path).
        seed!("nlink_planar.ocp", 50, 50, 10, false),
        seed!("nlink_planar_gplane.ocp", 50, 50, 10, false),
        seed!("continuum_joint.ocp", 45, 50, 6, false),
        seed!("grub.ocp", 35, 50, 6, false),
        seed!("puma560.ocp", 30, 50, 6, false),
        // 7-DoF DH chains: 100–150 ms per program.
        seed!("panda.ocp", 10, 50, 7, false),
        seed!("arm7_impedance.ocp", 10, 50, 7, false),
        // 0.3–0.6 s per program.
        seed!("continuum_chain3.ocp", 1, 20, 3, true),
        seed!("orange_arm.ocp", 1, 20, 3, true),
    ]
}

// ---------------------------------------------------------------------------------------------
// Random numbers

/// SplitMix64: small, seedable, good enough for test inputs.
pub struct Rng(pub u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        let mut r = Rng(seed);
        r.next_u64();
        r
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    /// Uniform in 0..n (n > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
    /// Uniform in lo..=hi.
    pub fn between(&mut self, lo: u64, hi: u64) -> u64 {
        lo + self.next_u64() % (hi - lo + 1)
    }
    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
}
