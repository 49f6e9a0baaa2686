//! The cosine noise schedule and the fixed K-step DDIM timetable
//! (`docs/method.md#few-step-ddim-sampler`).
use serde::{Deserialize, Serialize};

use crate::ModelError;

/// Default number of diffusion training steps.
pub const DEFAULT_TRAIN_STEPS: usize = 100;
/// Largest beta of the schedule: the cosine formula gives beta = 1 at the last step.
pub const MAX_BETA: f64 = 0.999;
/// Offset `s` of the cosine schedule.
const COSINE_OFFSET: f64 = 0.008;
/// Most sampling steps the fixed sampler supports (K in 1..=8).
pub const MAX_SAMPLING_STEPS: usize = 8;

/// The cosine schedule over `T` training steps: `abar[t]` for `t = 0..T` (0-based; `t = T - 1`
/// is the noisiest).
///
/// ```
/// use microvalue_model::dvf::schedule::CosineSchedule;
/// let s = CosineSchedule::new(100);
/// assert!(s.abar(99) > 1e-7 && s.abar(99) < 5e-7); // abar(99) ~ 2e-7
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CosineSchedule {
    betas: Vec<f64>,
    abar: Vec<f64>,
}

impl CosineSchedule {
    /// The schedule with `steps` training steps. `f(t) = cos^2(((t/T) + s)/(1 + s) * pi/2)`,
    /// `beta_t = min(1 - f(t+1)/f(t), 0.999)`, `abar_t = prod_{j <= t} (1 - beta_j)`.
    ///
    /// # Panics
    /// If `steps` is zero.
    pub fn new(steps: usize) -> Self {
        assert!(steps > 0, "a schedule needs at least one step");
        let f = |t: usize| {
            let x = (t as f64 / steps as f64 + COSINE_OFFSET) / (1.0 + COSINE_OFFSET);
            (x * std::f64::consts::FRAC_PI_2).cos().powi(2)
        };
        let betas: Vec<f64> = (0..steps)
            .map(|t| (1.0 - f(t + 1) / f(t)).min(MAX_BETA))
            .collect();
        let abar = betas
            .iter()
            .scan(1.0, |prod, beta| {
                *prod *= 1.0 - beta;
                Some(*prod)
            })
            .collect();
        CosineSchedule { betas, abar }
    }

    /// Number of training steps `T`.
    pub fn steps(&self) -> usize {
        self.betas.len()
    }

    /// `abar_t` (cumulative product of `1 - beta`); `t` must be below `T`.
    pub fn abar(&self, t: usize) -> f64 {
        self.abar[t]
    }

    /// `abar_{t-1}`, with `abar_{-1} = 1` (clean data).
    pub fn abar_prev(&self, t: usize) -> f64 {
        if t == 0 {
            1.0
        } else {
            self.abar[t - 1]
        }
    }

    /// `beta_t`.
    pub fn beta(&self, t: usize) -> f64 {
        self.betas[t]
    }

    /// The K-step DDIM timetable on trailing timesteps.
    pub fn ddim(&self, sampling_steps: usize) -> crate::Result<DdimSchedule> {
        DdimSchedule::trailing(self, sampling_steps)
    }
}

/// One step of the fixed sampler: the network is evaluated at `timestep` and moves the sample
/// from noise level `abar` to `abar_prev`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DdimStep {
    /// Training timestep the denoiser is evaluated at.
    pub timestep: usize,
    /// `abar` of that timestep.
    pub abar: f32,
    /// `abar` the step goes to (1 on the last step: the result is `x0_hat`).
    pub abar_prev: f32,
}

/// The fixed K-step deterministic timetable with explicit `(abar_t, abar_prev)` pairs.
///
/// Timesteps are "trailing": `t_i = round(T - i T / K) - 1`, `i = 0..K`, ties rounded away
/// from zero (`T = 100, K = 8`: 99, 87, 74, 62, 49, 37, 24, 12). The previous level of
/// step `i` is the `abar` of `t_{i+1}` (not `t_i - T/K`, which is off by one with trailing
/// spacing), and 1 after the last step.
///
/// ```
/// use microvalue_model::dvf::schedule::CosineSchedule;
/// let ddim = CosineSchedule::new(100).ddim(4)?;
/// let t: Vec<usize> = ddim.steps().iter().map(|s| s.timestep).collect();
/// assert_eq!(t, [99, 74, 49, 24]);
/// # Ok::<(), microvalue_model::ModelError>(())
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DdimSchedule {
    steps: Vec<DdimStep>,
}

impl DdimSchedule {
    /// The trailing timetable of `k` steps over `schedule`.
    pub fn trailing(schedule: &CosineSchedule, k: usize) -> crate::Result<Self> {
        let t_total = schedule.steps();
        if k == 0 || k > MAX_SAMPLING_STEPS.min(t_total) {
            return Err(ModelError::BadSamplingSteps {
                steps: k,
                max: MAX_SAMPLING_STEPS.min(t_total),
            });
        }
        let timesteps: Vec<usize> = (0..k)
            .map(|i| (t_total as f64 - i as f64 * t_total as f64 / k as f64).round() as usize - 1)
            .collect();
        let steps = timesteps
            .iter()
            .enumerate()
            .map(|(i, &t)| DdimStep {
                timestep: t,
                abar: schedule.abar(t) as f32,
                abar_prev: timesteps
                    .get(i + 1)
                    .map_or(1.0, |&next| schedule.abar(next) as f32),
            })
            .collect();
        Ok(DdimSchedule { steps })
    }

    /// The steps, noisiest first.
    pub fn steps(&self) -> &[DdimStep] {
        &self.steps
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cosine_schedule_is_monotone_and_clipped() {
        let s = CosineSchedule::new(100);
        assert_eq!(s.steps(), 100);
        // Nearly clean at t = 0: beta_0 is tiny.
        assert!(s.abar(0) > 0.999 && s.abar(0) < 1.0);
        for t in 1..100 {
            assert!(s.abar(t) < s.abar(t - 1), "abar must decrease at {t}");
            assert!(s.beta(t) <= MAX_BETA);
        }
        // The last beta is the clipped one: 1 - f(T)/f(T-1) = 1 exactly before clipping.
        assert_eq!(s.beta(99), MAX_BETA);
        assert!((s.abar(99) / s.abar(98) - (1.0 - MAX_BETA)).abs() < 1e-12);
    }

    #[test]
    fn trailing_timesteps_match_method_for_every_k() {
        let s = CosineSchedule::new(100);
        let expect: [&[usize]; 8] = [
            &[99],
            &[99, 49],
            &[99, 66, 32],
            &[99, 74, 49, 24],
            &[99, 79, 59, 39, 19],
            &[99, 82, 66, 49, 32, 16],
            &[99, 85, 70, 56, 42, 28, 13],
            &[99, 87, 74, 62, 49, 37, 24, 12],
        ];
        for (k, want) in (1..=8).zip(expect) {
            let ddim = s.ddim(k).unwrap();
            let got: Vec<usize> = ddim.steps().iter().map(|st| st.timestep).collect();
            assert_eq!(got, want, "K = {k}");
            // Each step goes to the next step's level, the last one to clean data.
            for pair in ddim.steps().windows(2) {
                assert_eq!(pair[0].abar_prev, pair[1].abar);
            }
            assert_eq!(ddim.steps().last().unwrap().abar_prev, 1.0);
        }
    }

    #[test]
    fn zero_or_too_many_sampling_steps_are_rejected() {
        let s = CosineSchedule::new(100);
        assert!(matches!(
            s.ddim(0),
            Err(ModelError::BadSamplingSteps { steps: 0, .. })
        ));
        assert!(matches!(
            s.ddim(9),
            Err(ModelError::BadSamplingSteps { steps: 9, max: 8 })
        ));
    }
}
