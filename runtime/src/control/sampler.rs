//! One step of the fixed K-step DDIM sampler (eta = 0, `docs/method.md#few-step-ddim-sampler`),
//! in the same f32 operations as the trainer's `dvf::sampler`.

use crate::format::{Prediction, SchedulePair};

/// In place, from `x_t` and the denoiser's output `o` (per component), the clean estimate `x0_hat` and
/// the noise estimate `e` (as the trainer's `Prediction::split`), then
/// `x_prev = sqrt(abar_prev) x0_hat + sqrt(1 - abar_prev) e` (just `x0_hat`
/// on the last step, where `abar_prev` is 1).
///
/// Noise: `x0_hat = clip((x_t - sqrt(1 - abar_t) o) / sqrt(abar_t), -1, 1)`,
/// `e = o`; the clip matters at the first step, where `abar_t` ~ 2e-7
/// amplifies any error in `o`. Velocity: `x0_hat = clip(sqrt(abar_t) x_t -
/// sqrt(1 - abar_t) o, -1, 1)`, `e = sqrt(1 - abar_t) x_t + sqrt(abar_t) o`.
pub(crate) fn ddim_step(x: &mut [f32], o: &[f32], step: &SchedulePair, prediction: Prediction) {
    let (a, s) = (
        crate::kernels::sqrtf(step.abar_t),
        crate::kernels::sqrtf(1.0 - step.abar_t),
    );
    let (a_prev, s_prev) = (
        crate::kernels::sqrtf(step.abar_prev),
        crate::kernels::sqrtf((1.0 - step.abar_prev).max(0.0)),
    );
    let split = |x: f32, o: f32| match prediction {
        Prediction::Noise => (((x - s * o) / a).clamp(-1.0, 1.0), o),
        Prediction::Velocity => ((a * x - s * o).clamp(-1.0, 1.0), s * x + a * o),
    };
    for (x, &o) in x.iter_mut().zip(o) {
        let (clean, e) = split(*x, o);
        *x = a_prev * clean + s_prev * e;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_with_the_true_noise_recovers_the_next_level() {
        let x0 = [0.3f32, -0.7, 0.1];
        let eps = [1.2f32, -0.4, 0.8];
        for (abar_t, abar_prev) in [(0.01f32, 0.5f32), (0.5, 1.0), (0.9, 0.99)] {
            let mut x_prev: [f32; 3] =
                core::array::from_fn(|i| abar_t.sqrt() * x0[i] + (1.0 - abar_t).sqrt() * eps[i]);
            let step = SchedulePair {
                timestep: 1,
                abar_t,
                abar_prev,
            };
            ddim_step(&mut x_prev, &eps, &step, Prediction::Noise);
            for i in 0..3 {
                let want = abar_prev.sqrt() * x0[i] + (1.0 - abar_prev).sqrt() * eps[i];
                assert!((x_prev[i] - want).abs() < 1e-5, "{} vs {want}", x_prev[i]);
            }
        }
    }

    #[test]
    fn a_velocity_step_with_the_true_velocity_recovers_the_next_level() {
        let x0 = [0.3f32, -0.7, 0.1];
        let eps = [1.2f32, -0.4, 0.8];
        for (abar_t, abar_prev) in [(2.4e-7f32, 0.2f32), (0.5, 1.0), (0.9, 0.99)] {
            let (a, s) = (abar_t.sqrt(), (1.0 - abar_t).sqrt());
            let mut x_prev: [f32; 3] = core::array::from_fn(|i| a * x0[i] + s * eps[i]);
            let v: [f32; 3] = core::array::from_fn(|i| a * eps[i] - s * x0[i]);
            let step = SchedulePair {
                timestep: 1,
                abar_t,
                abar_prev,
            };
            ddim_step(&mut x_prev, &v, &step, Prediction::Velocity);
            for i in 0..3 {
                let want = abar_prev.sqrt() * x0[i] + (1.0 - abar_prev).sqrt() * eps[i];
                assert!((x_prev[i] - want).abs() < 1e-5, "{} vs {want}", x_prev[i]);
            }
        }
    }

    #[test]
    fn the_badly_conditioned_first_step_is_clipped_and_the_last_is_clean() {
        let first = SchedulePair {
            timestep: 99,
            abar_t: 2.4e-7,
            abar_prev: 1.0,
        };
        let mut x = [0.5, -0.5, 0.0];
        ddim_step(&mut x, &[0.49, -0.49, 0.0], &first, Prediction::Noise);
        assert_eq!(x, [1.0, -1.0, 0.0]);
    }
}
