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
//! * Latin hypercube ([`NoiseRng::fill_latin_hypercube`], the initial noise
//!   `x_T` of a control step's N samples): for each component in turn,
//!   write the strata `0..N` into that component in sample order, then shuffle
//!   the samples (whole points) by Fisher-Yates: for `i` from `N - 1` down to
//!   1, swap sample `i` with sample `j = ((z >> 32) * (i + 1)) >> 32` of the
//!   next draw `z`. Then, in sample order and component order, a stratum
//!   `s` becomes `Phi^-1((s + w) / N)` with `w = (k + 0.5) / 2^24` from the
//!   next draw's top 24 bits `k`, and `Phi^-1` the standard normal quantile of
//!   [`standard_normal_quantile`].
//!
//! Each sample of the hypercube is a standard normal point, so a value (the
//! mean reward over the N futures) stays unbiased; stratifying every
//! component shrinks its error where the reward varies smoothly with the
//! noise, and its variance is never more than `N / (N - 1)` times that of N
//! independent points (Owen 1997). A control step uses the same N points for
//! every action (common random numbers), as the trainer's DVF controller
//! does, and the trainer draws its DDIM noise with this generator too, so
//! both sample the same futures from the same seed.
//!
//! ```
//! use microvalue_runtime::control::NoiseRng;
//! let mut rng = NoiseRng::new(7);
//! let first = rng.gaussian();
//! assert_eq!(NoiseRng::new(7).gaussian(), first); // a pure function of the seed
//! assert!(first.is_finite());
//! ```

use core::f32::consts::{FRAC_1_SQRT_2, TAU};

use crate::point::Point;

/// `sqrt(2 pi)`.
const SQRT_TAU: f32 = 2.506_628_3;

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
        let radius = crate::kernels::sqrtf(-2.0 * libm::logf(u));
        let angle = TAU * v;
        self.spare = Some(radius * libm::sinf(angle));
        radius * libm::cosf(angle)
    }

    /// Fills `point` with standard normal values, in component order.
    pub fn fill_gaussian(&mut self, point: &mut [f32]) {
        for v in point {
            *v = self.gaussian();
        }
    }

    /// A uniform integer in `0..bound` (`bound >= 1`) by multiply-shift of
    /// the next draw's top 32 bits (the bias, below `bound / 2^32`, is far
    /// below anything a few samples could show).
    fn below(&mut self, bound: usize) -> usize {
        (((self.next_u64() >> 32) * bound as u64) >> 32) as usize
    }

    /// Fills `points` with a Latin hypercube of standard normal points (the
    /// module docs give the exact draws): along each component, every one of
    /// the `points.len()` equal-probability strata holds exactly one point.
    pub fn fill_latin_hypercube(&mut self, points: &mut [Point]) {
        let n = points.len();
        let dim = points.iter().map(|p| p.len()).max().unwrap_or(0);
        for component in 0..dim {
            for (stratum, point) in points.iter_mut().enumerate() {
                if let Some(v) = point.get_mut(component) {
                    *v = stratum as f32;
                }
            }
            // Shuffling whole points keeps every earlier component's strata a
            // permutation, and the composed permutations stay independent.
            for i in (1..n).rev() {
                let j = self.below(i + 1);
                points.swap(i, j);
            }
        }
        for point in points.iter_mut() {
            for v in point.iter_mut() {
                let w = (self.next_24_bits() + 0.5) / TWO_TO_24;
                *v = standard_normal_quantile((*v + w) / n as f32);
            }
        }
    }
}

/// The standard normal quantile `Phi^-1(p)` for `p` in (0, 1), in f32:
/// Acklam's rational approximation, then one Halley step on `Phi(x) - p`
/// (the approximation's central polynomial cancels to about two digits near
/// `p = 0.975`, which in f32 alone leaves errors up to 3.5e-4; after the step
/// they are below 1e-6, the f32 level). `p` outside (0, 1) is clamped to the
/// nearest value inside and NaN reads as 0.5, so the result is always finite.
pub fn standard_normal_quantile(p: f32) -> f32 {
    const A: [f32; 6] = [
        -3.969_683e1,
        2.209_461e2,
        -2.759_285e2,
        1.383_577_5e2,
        -3.066_479_8e1,
        2.506_628_3,
    ];
    const B: [f32; 5] = [
        -5.447_61e1,
        1.615_858_4e2,
        -1.556_989_8e2,
        6.680_131e1,
        -1.328_068_2e1,
    ];
    const C: [f32; 6] = [
        -7.784_894e-3,
        -3.223_964_6e-1,
        -2.400_758_3,
        -2.549_732_5,
        4.374_664,
        2.938_164,
    ];
    const D: [f32; 4] = [7.784_696e-3, 3.224_671_3e-1, 2.445_134_1, 3.754_408_7];
    const LOW: f32 = 0.024_25;
    let p = if p.is_nan() {
        0.5
    } else {
        p.clamp(f32::MIN_POSITIVE, 1.0 - f32::EPSILON / 2.0)
    };
    let tail = |q: f32| {
        let [c0, c1, c2, c3, c4, c5] = C;
        let [d0, d1, d2, d3] = D;
        (((((c0 * q + c1) * q + c2) * q + c3) * q + c4) * q + c5)
            / ((((d0 * q + d1) * q + d2) * q + d3) * q + 1.0)
    };
    let x = if p < LOW {
        tail(crate::kernels::sqrtf(-2.0 * libm::logf(p)))
    } else if p <= 1.0 - LOW {
        let q = p - 0.5;
        let r = q * q;
        let [a0, a1, a2, a3, a4, a5] = A;
        let [b0, b1, b2, b3, b4] = B;
        (((((a0 * r + a1) * r + a2) * r + a3) * r + a4) * r + a5) * q
            / (((((b0 * r + b1) * r + b2) * r + b3) * r + b4) * r + 1.0)
    } else {
        -tail(crate::kernels::sqrtf(-2.0 * libm::logf(1.0 - p)))
    };
    // One Halley step on Phi(x) - p, with Phi from erfc (accurate in f32).
    let e = 0.5 * libm::erfcf(-x * FRAC_1_SQRT_2) - p;
    let u = e * SQRT_TAU * libm::expf(0.5 * x * x);
    let refined = x - u / (1.0 + 0.5 * x * u);
    if refined.is_finite() {
        refined
    } else {
        x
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

    /// `Phi^-1(p)` to 1e-12 by bisection on `Phi(x) = erfc(-x / sqrt 2) / 2` in f64.
    fn reference_quantile(p: f64) -> f64 {
        let (mut lo, mut hi) = (-10.0f64, 10.0f64);
        while hi - lo > 1e-12 {
            let mid = 0.5 * (lo + hi);
            if 0.5 * libm::erfc(-mid / core::f64::consts::SQRT_2) < p {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    #[test]
    fn the_quantile_is_within_its_stated_error_and_always_finite() {
        let mut worst = 0.0f64;
        let mut last = f32::NEG_INFINITY;
        for i in 1..10_000 {
            let p = i as f32 / 10_000.0;
            let q = standard_normal_quantile(p);
            worst = worst.max((f64::from(q) - reference_quantile(f64::from(p))).abs());
            assert!(q >= last, "monotone at {p}");
            last = q;
        }
        assert!(worst < 2e-6, "largest error {worst}");
        assert!(standard_normal_quantile(0.5).abs() < 1e-6);
        for p in [0.0, 1.0, -1.0, 2.0, f32::NAN, 1e-30] {
            assert!(standard_normal_quantile(p).is_finite(), "{p}");
        }
    }

    #[test]
    fn a_latin_hypercube_puts_one_point_in_every_stratum_of_each_component() {
        let phi = |z: f32| 0.5 * (1.0 + libm::erff(z / core::f32::consts::SQRT_2));
        for (seed, n, dim) in [(1u64, 1usize, 3), (2, 2, 3), (3, 8, 2), (4, 16, 5)] {
            let mut points = [Point::zeros(dim).unwrap(); 16];
            let points = &mut points[..n];
            NoiseRng::new(seed).fill_latin_hypercube(points);
            for component in 0..dim {
                let mut seen = [false; 16];
                for p in points.iter() {
                    let stratum = (phi(p[component]) * n as f32) as usize;
                    assert!(!seen[stratum], "seed {seed}: stratum {stratum} twice");
                    seen[stratum] = true;
                }
            }
        }
    }

    #[test]
    fn latin_hypercube_points_are_standard_normal() {
        // 4,000 hypercubes of 8: every point is N(0, 1) in each component, so the pooled mean
        // and variance are 0 and 1 (standard errors 0.006 and 0.009 for 32,000 values).
        let (mut sum, mut sum_sq, mut count) = (0.0f64, 0.0f64, 0.0f64);
        for seed in 0..4000 {
            let mut points = [Point::zeros(3).unwrap(); 8];
            NoiseRng::new(seed).fill_latin_hypercube(&mut points);
            for v in points.iter().flat_map(|p| p.iter()) {
                sum += f64::from(*v);
                sum_sq += f64::from(*v) * f64::from(*v);
                count += 1.0;
            }
        }
        let mean = sum / count;
        assert!(mean.abs() < 0.03, "mean {mean}");
        assert!((sum_sq / count - mean * mean - 1.0).abs() < 0.04);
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
