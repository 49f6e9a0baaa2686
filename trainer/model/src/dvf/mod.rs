//! A trained Diffusion Value Function in f32 (`docs/dvf.md`): a conditional diffusion model of
//! the behaviour's discounted occupancy over future tool positions, a reward model, and the
//! value read-out `Q(s, a) = mean r(x) / (1 - gamma)` that one model serves for every task.
//!
//! * [`condition`]: the condition `c = (s, a, last L = 4 states, behaviour goal)` and the
//!   normaliser to network units;
//! * [`networks`]: the denoiser and reward model in f32, with their shape and cost;
//! * [`dense`]: LayerNorm and Mish;
//! * [`schedule`]: the cosine schedule (`T = 100`, betas clipped at 0.999) and the K-step
//!   DDIM timetable on trailing timesteps with explicit `(abar_t, abar_prev)` pairs;
//! * [`sampler`]: the deterministic K-step DDIM sampler and 100-step ancestral sampling;
//! * [`reward`]: analytic rewards (goal distance, region indicators) and the learned one;
//! * [`model`]: the trained model: sampling futures, Q, the arg-max action choice, and the
//!   model as its checkpoint holds it.
pub mod condition;
pub mod dense;
pub mod model;
pub mod networks;
pub mod reward;
pub mod sampler;
pub mod schedule;
