//! Measurement noise: zero-mean Gaussian white noise on alpha, q and delta, a new sample
//! at every control instant, from a seeded ChaCha8 stream (one stream per run).
//!
//! The stream always draws three standard normals per sample, whatever the standard
//! deviations are, so the same seed gives the same noise sequence to every controller;
//! a controller with a different noise level (the paper's IOL + ESO exception) sees the
//! same draws scaled by its own standard deviation.

use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A seeded stream of standard normal triples.
///
/// ```
/// use rpfc_sim::sensor::NoiseStream;
/// let (mut a, mut b) = (NoiseStream::new(1, 0), NoiseStream::new(1, 0));
/// assert_eq!(a.triple(), b.triple()); // same (seed, run): same draws
/// let mut other_run = NoiseStream::new(1, 1);
/// assert_ne!(a.triple(), other_run.triple());
/// ```
#[derive(Debug, Clone)]
pub struct NoiseStream {
    rng: ChaCha8Rng,
    /// The sine branch of the last Box-Muller pair, not yet used.
    spare: Option<f64>,
    /// `(seed, run)` it was made from.
    id: (u64, u64),
}

/// What a [`NoiseStream::sibling`] is for: each purpose has its own key.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Purpose {
    /// Random sensor dropouts.
    Dropouts = 0xD809_0075_5EED_0001,
    /// The Dryden gust's white noise.
    Gust = 0x6057_0D27_DE11_0002,
    /// The air-data noise (`[sensor.mach]`, `[sensor.altitude]`: [`crate::hardware::flight`]).
    AirData = 0xA1D0_DA7A_5EED_0003,
}

impl NoiseStream {
    /// The stream for run `run` of a scenario with seed `seed`: ChaCha8 keyed by the seed,
    /// stream number `run`. It depends only on `(seed, run)`.
    pub fn new(seed: u64, run: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(run);
        Self { rng, spare: None, id: (seed, run) }
    }

    /// An independent stream for `purpose`, of the same `(seed, run)` (ChaCha8 keyed by
    /// the seed mixed with the purpose, same stream number): whatever this stream has
    /// drawn, the sibling starts from its beginning, and the noise draws are never shifted
    /// by it.
    ///
    /// ```
    /// use rpfc_sim::sensor::{NoiseStream, Purpose};
    /// let mut a = NoiseStream::new(1, 5);
    /// let mut d1 = a.sibling(Purpose::Dropouts);
    /// a.triple();
    /// let mut d2 = a.sibling(Purpose::Dropouts);
    /// assert_eq!(d1.uniform(), d2.uniform());
    /// assert_ne!(NoiseStream::new(1, 5).uniform(), NoiseStream::new(1, 5).sibling(Purpose::Gust).uniform());
    /// ```
    pub fn sibling(&self, purpose: Purpose) -> Self {
        let (seed, run) = self.id;
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ purpose as u64);
        rng.set_stream(run);
        Self { rng, spare: None, id: (seed ^ purpose as u64, run) }
    }

    /// A uniform number in (0, 1].
    pub fn uniform(&mut self) -> f64 {
        ((self.rng.next_u64() >> 11) as f64 + 1.0) * (1.0 / (1u64 << 53) as f64)
    }

    /// A standard normal number (Box-Muller: each pair of uniforms gives two normals,
    /// the cosine branch first, then the sine branch).
    pub fn standard_normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let u1 = self.uniform();
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (2.0 * std::f64::consts::PI * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }

    /// Three standard normals, for `[alpha, q, delta]`.
    pub fn triple(&mut self) -> [f64; 3] {
        [self.standard_normal(), self.standard_normal(), self.standard_normal()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moments_and_determinism() {
        let mut s = NoiseStream::new(7, 3);
        let n = 200_000;
        let (mut m1, mut m2) = (0.0, 0.0);
        for _ in 0..n {
            let z = s.standard_normal();
            m1 += z;
            m2 += z * z;
        }
        m1 /= n as f64;
        m2 /= n as f64;
        assert!(m1.abs() < 0.01, "mean {m1}");
        assert!((m2 - 1.0).abs() < 0.01, "variance {m2}");
        // independence of the two branches: their correlation is ~ 0
        let mut s = NoiseStream::new(9, 0);
        let n = 100_000;
        let mut c = 0.0;
        for _ in 0..n {
            c += s.standard_normal() * s.standard_normal();
        }
        assert!((c / n as f64).abs() < 0.01, "pair correlation {}", c / n as f64);
        let a: Vec<f64> = (0..5).map(|_| NoiseStream::new(1, 2).standard_normal()).collect();
        assert!(a.windows(2).all(|w| w[0].to_bits() == w[1].to_bits()));
        assert_ne!(NoiseStream::new(1, 2).uniform().to_bits(), NoiseStream::new(1, 3).uniform().to_bits());
    }
}
