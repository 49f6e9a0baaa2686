//! The sampler's noise: a seeded generator of standard normal `f32`s, specified
//! here so that any implementation (the trainer's included) can reproduce it.
//!
//! * Uniform bits: SplitMix64. The state starts at the seed; each draw adds
//!   `0x9E37_79B9_7F4A_7C15` (wrapping) and returns
//!   `z = s; z = (z ^ (z >> 30)) * 0xBF58_476D_1CE4_E5B9; z = (z ^ (z >> 27)) * 0x94D0_49BB_1331_11EB; z ^ (z >> 31)`
//!   (wrapping products).
//! * Uniforms: the top 24 bits `k = z >> 40` give `u = (k + 1) / 2^24` in
//!   (0, 1] for the radius and `v = k / 2^24` in [0, 1) for the angle.
//! * Normals (Box-Muller, in f32 with `libm`): two draws `u`, `v` give
//!   `r = sqrtf(-2 logf(u))`, then `r cosf(2 pi v)` and `r sinf(2 pi v)`, in
//!   that order.
//!
//! A control step draws the initial noise `x_T` of its N samples once, in
//! sample order, components x, y, z, and uses the same noise for every action
//! (common random numbers, as the trainer's DVF controller does).
//!
//! ```
//! use microvalue_runtime::control::NoiseRng;
//! let mut rng = NoiseRng::new(7);
//! let first = rng.gaussian();
//! assert_eq!(NoiseRng::new(7).gaussian(), first); // a pure function of the seed
//! assert!(first.is_finite());
//! ```

use core::f32::consts::TAU;

/// SplitMix64 bits turned into standard normal `f32`s by Box-Muller.
#[derive(Debug, Clone)]
pub struct NoiseRng {
    state: u64,
    spare: Option<f32>,
}

/// 2^24 as f32: 24-bit integers divided by it are exact.
const TWO_TO_24: f32 = 16_777_216.0;

impl NoiseRng {
    /// A generator whose state starts at `seed`.
    pub fn new(seed: u64) -> Self {
        NoiseRng {
            state: seed,
            spare: None,
        }
    }

    /// The next 64 uniform bits (SplitMix64).
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// The next top 24 bits as an f32 integer.
    fn next_24_bits(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32
    }

    /// The next standard normal value.
    pub fn gaussian(&mut self) -> f32 {
        if let Some(spare) = self.spare.take() {
            return spare;
        }
        let u = (self.next_24_bits() + 1.0) / TWO_TO_24;
        let v = self.next_24_bits() / TWO_TO_24;
        let radius = libm::sqrtf(-2.0 * libm::logf(u));
        let angle = TAU * v;
        self.spare = Some(radius * libm::sinf(angle));
        radius * libm::cosf(angle)
    }

    /// The next point of three standard normal values.
    pub fn gaussian3(&mut self) -> [f32; 3] {
        [self.gaussian(), self.gaussian(), self.gaussian()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix_matches_its_reference_values() {
        // SplitMix64 from seed 0: the published first outputs.
        let mut rng = NoiseRng::new(0);
        assert_eq!(rng.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(rng.next_u64(), 0x6E78_9E6A_A1B9_65F4);
    }

    #[test]
    fn gaussians_have_zero_mean_and_unit_variance() {
        let mut rng = NoiseRng::new(42);
        let n = 200_000;
        let (mut sum, mut sum_sq) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let g = f64::from(rng.gaussian());
            assert!(g.is_finite());
            sum += g;
            sum_sq += g * g;
        }
        let mean = sum / f64::from(n);
        let variance = sum_sq / f64::from(n) - mean * mean;
        // Standard errors: 1 / sqrt(n) ~ 0.0022 for the mean, sqrt(2 / n) ~ 0.0032 for the variance.
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((variance - 1.0).abs() < 0.015, "variance {variance}");
    }
}
