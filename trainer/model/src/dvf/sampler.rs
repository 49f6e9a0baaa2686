//! Sampling future positions from the f32 denoiser: the fixed K-step DDIM sampler (eta = 0,
//! trailing timesteps) and full ancestral (DDPM) sampling, both seeded so that a sample is a
//! pure function of (model, condition, seed). Both start from the same initial noise, a Latin
//! hypercube; the ancestral sampler's later noise is independent (ChaCha8 from the seed).
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use microvalue_runtime::control::NoiseRng;
use microvalue_runtime::Point;

use crate::dvf::networks::DenseDenoiser;
use crate::dvf::schedule::{CosineSchedule, DdimSchedule};

/// What the denoiser's output `o` is trained to predict, at noise level `abar` of
/// `x_t = sqrt(abar) x_0 + sqrt(1 - abar) eps`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Prediction {
    /// The noise: `o = eps` (the method's loss).
    Noise,
    /// The velocity `o = v = sqrt(abar) eps - sqrt(1 - abar) x_0`: then
    /// `x_0 = sqrt(abar) x_t - sqrt(1 - abar) v` and `eps = sqrt(1 - abar) x_t + sqrt(abar) v`,
    /// both well conditioned at every level, where the noise parametrisation divides by
    /// `sqrt(abar(99)) ~ 5e-4` at the first sampler step.
    Velocity,
}

impl Prediction {
    /// The training target for clean point `x0` and noise `eps` at level `abar`.
    pub fn target(self, x0: f32, eps: f32, abar: f32) -> f32 {
        match self {
            Prediction::Noise => eps,
            Prediction::Velocity => abar.sqrt() * eps - (1.0 - abar).sqrt() * x0,
        }
    }

    /// `(x0_hat, eps_hat)` from output `o` at `x_t` and level `abar`, with `x0_hat` clipped to
    /// the unit box.
    pub fn split(self, x: &[f32], o: &[f32], abar: f32) -> (Vec<f32>, Vec<f32>) {
        let (a, s) = (abar.sqrt(), (1.0 - abar).sqrt());
        match self {
            Prediction::Noise => (predict_clean(x, o, abar), o.to_vec()),
            Prediction::Velocity => (
                x.iter()
                    .zip(o)
                    .map(|(x, o)| (a * x - s * o).clamp(-1.0, 1.0))
                    .collect(),
                x.iter().zip(o).map(|(x, o)| s * x + a * o).collect(),
            ),
        }
    }
}

/// How to turn noise into a sample.
#[derive(Clone, Debug, PartialEq)]
pub enum Sampler {
    /// The deterministic K-step DDIM sampler.
    Ddim(DdimSchedule),
    /// Ancestral sampling through every training step (`T` denoiser passes).
    Ancestral(CosineSchedule),
}

impl Sampler {
    /// Denoiser passes per sample.
    pub fn passes(&self) -> usize {
        match self {
            Sampler::Ddim(d) => d.steps().len(),
            Sampler::Ancestral(s) => s.steps(),
        }
    }

    /// A short name for tables: `K=4` or `ancestral-100`.
    pub fn label(&self) -> String {
        match self {
            Sampler::Ddim(d) => format!("K={}", d.steps().len()),
            Sampler::Ancestral(s) => format!("ancestral-{}", s.steps()),
        }
    }

    /// `n` samples (network units) of the occupancy of condition `c`, from `seed`, with a
    /// denoiser whose output is a `prediction`.
    pub fn sample(
        &self,
        model: &DenseDenoiser,
        prediction: Prediction,
        c: &[f32],
        n: usize,
        seed: u64,
    ) -> Vec<Vec<f32>> {
        let c_proj = model.condition_projection(c);
        let dim = model.goal_dim();
        match self {
            Sampler::Ddim(ddim) => {
                let t_proj: Vec<Vec<f32>> = ddim
                    .steps()
                    .iter()
                    .map(|s| model.timestep_projection(s.timestep))
                    .collect();
                initial_noise(seed, n, dim)
                    .into_iter()
                    .map(|mut x| {
                        for (step, tp) in ddim.steps().iter().zip(&t_proj) {
                            let o = model.predict_noise(&x, tp, &c_proj);
                            let (x0, e) = prediction.split(&x, &o, step.abar);
                            x = ddim_step(&x0, &e, step.abar_prev);
                        }
                        x
                    })
                    .collect()
            }
            Sampler::Ancestral(schedule) => {
                let t_proj: Vec<Vec<f32>> = (0..schedule.steps())
                    .map(|t| model.timestep_projection(t))
                    .collect();
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                initial_noise(seed, n, dim)
                    .into_iter()
                    .map(|mut x| {
                        for t in (0..schedule.steps()).rev() {
                            let o = model.predict_noise(&x, &t_proj[t], &c_proj);
                            let (x0, _) = prediction.split(&x, &o, schedule.abar(t) as f32);
                            x = ancestral_step(schedule, t, &x, x0, &mut rng);
                        }
                        x
                    })
                    .collect()
            }
        }
    }
}

/// The initial noise `x_T` of `n` samples from `seed`: the runtime's Latin hypercube
/// (`NoiseRng::fill_latin_hypercube`), so that trainer and runtime sample the same futures
/// from the same seed. Each point is a standard normal draw, so a value stays an unbiased mean;
/// stratifying each component shrinks its error (`docs/method.md#initial-noise`).
fn initial_noise(seed: u64, n: usize, dim: usize) -> Vec<Vec<f32>> {
    // The trainer checks goal widths against the runtime's capacity before training.
    let zero =
        Point::zeros(dim).unwrap_or_else(|| panic!("a {dim}-D goal exceeds a runtime point"));
    let mut points = vec![zero; n];
    NoiseRng::new(seed).fill_latin_hypercube(&mut points);
    points.iter().map(|p| p.to_vec()).collect()
}

/// The clean-data estimate `clip((x_t - sqrt(1 - abar) e) / sqrt(abar), -1, 1)`; the clip
/// matters at the first step, where `abar(99) ~ 2e-7` amplifies any error in `e`.
pub fn predict_clean(x: &[f32], e: &[f32], abar: f32) -> Vec<f32> {
    let (a, s) = (abar.sqrt(), (1.0 - abar).sqrt());
    x.iter()
        .zip(e)
        .map(|(x, e)| ((x - s * e) / a).clamp(-1.0, 1.0))
        .collect()
}

/// One DDIM (eta = 0) step to level `abar_prev` from the estimates `x0_hat` and `e` at the
/// current level: `x_prev = sqrt(abar_prev) x0_hat + sqrt(1 - abar_prev) e` (just `x0_hat` when
/// `abar_prev = 1`).
pub fn ddim_step(x0: &[f32], e: &[f32], abar_prev: f32) -> Vec<f32> {
    let (a, s) = (abar_prev.sqrt(), (1.0 - abar_prev).max(0.0).sqrt());
    x0.iter().zip(e).map(|(x0, e)| a * x0 + s * e).collect()
}

/// One ancestral step `t -> t - 1`: a draw from the posterior `q(x_{t-1} | x_t, x0_hat)`
/// (mean `(sqrt(abar_{t-1}) beta_t x0_hat + sqrt(alpha_t) (1 - abar_{t-1}) x_t) / (1 - abar_t)`,
/// variance `beta_t (1 - abar_{t-1}) / (1 - abar_t)`); at `t = 0` it is `x0_hat`.
fn ancestral_step(
    schedule: &CosineSchedule,
    t: usize,
    x: &[f32],
    x0: Vec<f32>,
    rng: &mut ChaCha8Rng,
) -> Vec<f32> {
    let abar = schedule.abar(t);
    if t == 0 {
        return x0;
    }
    let abar_prev = schedule.abar_prev(t);
    let beta = schedule.beta(t);
    let c0 = (abar_prev.sqrt() * beta / (1.0 - abar)) as f32;
    let ct = ((1.0 - beta).sqrt() * (1.0 - abar_prev) / (1.0 - abar)) as f32;
    let sigma = (beta * (1.0 - abar_prev) / (1.0 - abar)).sqrt() as f32;
    x0.iter()
        .zip(x)
        .map(|(x0, x)| {
            let noise: f32 = StandardNormal.sample(rng);
            c0 * x0 + ct * x + sigma * noise
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ddim_step_with_the_true_noise_recovers_the_clean_point() {
        let x0 = [0.3, -0.7, 0.1];
        let eps = [1.2, -0.4, 0.8];
        for (abar, abar_prev) in [(0.01f32, 0.5f32), (0.5, 1.0), (0.9, 0.99)] {
            let x_t: [f32; 3] =
                std::array::from_fn(|i| abar.sqrt() * x0[i] + (1.0 - abar).sqrt() * eps[i]);
            let x_prev = ddim_step(&predict_clean(&x_t, &eps, abar), &eps, abar_prev);
            for i in 0..3 {
                let want = abar_prev.sqrt() * x0[i] + (1.0 - abar_prev).sqrt() * eps[i];
                assert!(
                    (x_prev[i] - want).abs() < 1e-5,
                    "abar {abar}: {} vs {want}",
                    x_prev[i]
                );
            }
        }
    }

    #[test]
    fn both_parametrisations_recover_the_clean_point_and_the_noise() {
        let (x0, eps) = ([0.3f32, -0.7, 0.1], [1.2f32, -0.4, 0.8]);
        for abar in [2.4e-7f32, 0.2, 0.9] {
            let x_t: [f32; 3] =
                std::array::from_fn(|i| abar.sqrt() * x0[i] + (1.0 - abar).sqrt() * eps[i]);
            for p in [Prediction::Noise, Prediction::Velocity] {
                let o: [f32; 3] = std::array::from_fn(|i| p.target(x0[i], eps[i], abar));
                let (x0_hat, e_hat) = p.split(&x_t, &o, abar);
                for i in 0..3 {
                    assert!((e_hat[i] - eps[i]).abs() < 1e-5, "{p:?} abar {abar}");
                    // The noise parametrisation loses x0 in f32 at abar ~ 2e-7 (the clip's reason).
                    if p == Prediction::Velocity || abar > 1e-3 {
                        assert!((x0_hat[i] - x0[i]).abs() < 1e-5, "{p:?} abar {abar}");
                    }
                }
            }
        }
    }

    #[test]
    fn the_first_step_clips_the_badly_conditioned_estimate() {
        // abar ~ 2e-7: an error of 0.01 in e is amplified ~ 2000x; the clip keeps x0_hat in the box.
        let x0 = predict_clean(&[0.5, -0.5, 0.0], &[0.49, -0.49, 0.0], 2.4e-7);
        assert_eq!(x0, [1.0, -1.0, 0.0]);
    }
}
