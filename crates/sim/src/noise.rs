//! The simulator's random numbers: a seeded ChaCha20 stream per purpose, and the few
//! distributions the bench needs, computed with `libm` so that the same seed gives the same
//! bits on every machine.

use rand_chacha::ChaCha20Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

/// Independent streams of one seed: drawing more or fewer numbers from one (e.g. rendering
/// images, or switching a noise off) never changes the others.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    /// The true sensor parameters (mounting misalignment, spot placement).
    Setup = 0,
    /// The random verification positions.
    Positions = 1,
    /// The instruments' reading noise.
    Readings = 2,
    /// The rendered frames' shot and read noise.
    Frames = 3,
    /// The virtual instruments' reading noise, keyed by table position and instrument
    /// ([`Noise::keyed`]).
    VirtualReadings = 4,
    /// The virtual total station's injected repeat codes (TMC_BUSY, TMC_DIST_ERROR).
    StationRepeats = 5,
    /// The N-theodolite stations' table-angle noise ([`crate::ntheo`]).
    NtheoAngles = 6,
}

/// A seeded source of uniform, Gaussian and Poisson deviates.
#[derive(Debug, Clone)]
pub struct Noise {
    rng: ChaCha20Rng,
}

impl Noise {
    /// The stream `stream` of `seed`.
    pub fn new(seed: u64, stream: Stream) -> Self {
        let mut rng = ChaCha20Rng::seed_from_u64(seed);
        rng.set_stream(stream as u64);
        Self { rng }
    }

    /// The stream `stream` of `seed` for one `key` (for instance one instrument at one table
    /// position): the ChaCha20 key is `seed` and `key` side by side, so every (seed, key) pair
    /// is its own stream, independent of the others and of [`Noise::new`]'s streams (whose
    /// ChaCha20 key is `seed` expanded through PCG32, equal to one of these only by chance).
    pub fn keyed(seed: u64, stream: Stream, key: [u64; 2]) -> Self {
        let mut bytes = [0u8; 32];
        bytes[..8].copy_from_slice(&seed.to_le_bytes());
        bytes[8..16].copy_from_slice(&key[0].to_le_bytes());
        bytes[16..24].copy_from_slice(&key[1].to_le_bytes());
        let mut rng = ChaCha20Rng::from_seed(bytes);
        rng.set_stream(stream as u64);
        Self { rng }
    }

    /// Uniform in [0, 1), with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [−half_width, half_width).
    pub fn symmetric(&mut self, half_width: f64) -> f64 {
        half_width * (2.0 * self.uniform() - 1.0)
    }

    /// A zero-mean Gaussian deviate of standard deviation `sigma` (Box–Muller, one value per
    /// pair of uniforms). Always consumes two uniforms, even for `sigma` = 0.
    pub fn gaussian(&mut self, sigma: f64) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]: the logarithm stays finite.
        let u2 = self.uniform();
        sigma * libm::sqrt(-2.0 * libm::log(u1)) * libm::cos(core::f64::consts::TAU * u2)
    }

    /// A Poisson deviate of mean `lambda` ≥ 0: Knuth's product of uniforms below a mean of 30,
    /// the normal approximation N(λ, λ) rounded and clipped at 0 above (its error in the
    /// variance is below 1/λ, negligible for shot noise).
    pub fn poisson(&mut self, lambda: f64) -> f64 {
        if lambda <= 0.0 {
            return 0.0;
        }
        if lambda < 30.0 {
            let limit = libm::exp(-lambda);
            let mut count = 0.0;
            let mut product = self.uniform();
            while product > limit {
                count += 1.0;
                product *= self.uniform();
            }
            count
        } else {
            libm::round(lambda + self.gaussian(libm::sqrt(lambda))).max(0.0)
        }
    }
}
