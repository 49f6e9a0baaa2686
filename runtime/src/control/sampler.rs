//! One step of the fixed K-step DDIM sampler (eta = 0, METHOD.md section 3),
//! in the same f32 operations as the trainer's `dvf::sampler`.

use crate::format::SchedulePair;

/// From `x_t` with predicted noise `e`: `x0_hat = clip((x_t - sqrt(1 - abar_t) e) / sqrt(abar_t), -1, 1)`,
/// then `x_prev = sqrt(abar_prev) x0_hat + sqrt(1 - abar_prev) e` (just `x0_hat`
/// on the last step, where `abar_prev` is 1). The clip matters at the first
/// step, where `abar_t` ~ 2e-7 amplifies any error in `e`.
pub(crate) fn ddim_step(x: [f32; 3], e: [f32; 3], step: &SchedulePair) -> [f32; 3] {
    let (a, s) = (libm::sqrtf(step.abar_t), libm::sqrtf(1.0 - step.abar_t));
    let (a_prev, s_prev) = (
        libm::sqrtf(step.abar_prev),
        libm::sqrtf((1.0 - step.abar_prev).max(0.0)),
    );
    let clean = |x: f32, e: f32| ((x - s * e) / a).clamp(-1.0, 1.0);
    let next = |x: f32, e: f32| a_prev * clean(x, e) + s_prev * e;
    let [x0, x1, x2] = x;
    let [e0, e1, e2] = e;
    [next(x0, e0), next(x1, e1), next(x2, e2)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_with_the_true_noise_recovers_the_next_level() {
        let x0 = [0.3f32, -0.7, 0.1];
        let eps = [1.2f32, -0.4, 0.8];
        for (abar_t, abar_prev) in [(0.01f32, 0.5f32), (0.5, 1.0), (0.9, 0.99)] {
            let x_t =
                core::array::from_fn(|i| abar_t.sqrt() * x0[i] + (1.0 - abar_t).sqrt() * eps[i]);
            let step = SchedulePair {
                timestep: 1,
                abar_t,
                abar_prev,
            };
            let x_prev = ddim_step(x_t, eps, &step);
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
        let x = ddim_step([0.5, -0.5, 0.0], [0.49, -0.49, 0.0], &first);
        assert_eq!(x, [1.0, -1.0, 0.0]);
    }
}
