//! Continuous BCQ for WVFs (`docs/method.md#continuous-bcq`): a conditional VAE generator of
//! the data's actions, a perturbation actor and twin critics, all goal-conditioned except the
//! generator.
//!
//! Every head has its own perturbation (the actor outputs `heads x 3`), because each head is
//! the WVF of a different task and prefers different actions. The critic target of head `h` is
//! the max over `n` generated and perturbed candidates of
//! `lambda min(Q1', Q2') + (1 - lambda) max(Q1', Q2')`. Target networks are copied every
//! `target_every` steps, like the discrete learners'.
use burn::module::Module;
use burn::nn::loss::{HuberLoss, HuberLossConfig, Reduction};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor, TensorData};
use rand::Rng;
use rand_distr::StandardNormal;

use super::data::WvfData;
use super::WvfConfig;
use crate::mlp::{Mlp, MlpShape};
use crate::nets::{
    load_module, load_optimiser, module_bytes, optimiser_bytes, state_blob, tensor2,
};
use crate::training::{step_rng, Learner};
use crate::Result;
use microvalue_model::checkpoint::{TrainState, Weights};
use microvalue_model::wvf::ModelInfo;

/// The conditional VAE generator of data actions.
#[derive(Module, Debug)]
pub struct Generator {
    encoder: Mlp,
    decoder: Mlp,
}

/// The twin critics.
#[derive(Module, Debug)]
pub struct TwinCritics {
    q1: Mlp,
    q2: Mlp,
}

/// The continuous-BCQ learner.
pub struct ContinuousLearner {
    data: WvfData,
    config: WvfConfig,
    info: ModelInfo,
    device: Device,
    generator: Generator,
    actor: Mlp,
    critics: TwinCritics,
    actor_target: Mlp,
    critics_target: TwinCritics,
    generator_opt: ModuleOptimizer,
    actor_opt: ModuleOptimizer,
    critics_opt: ModuleOptimizer,
    huber: HuberLoss,
}

impl ContinuousLearner {
    /// A learner with freshly initialised networks (seeded by `config.seed`).
    pub fn new(data: WvfData, config: WvfConfig, info: ModelInfo) -> Self {
        let (device, _init) = crate::nets::seeded_device(config.seed);
        let heads = data.heads.len();
        let latent = config.cbcq.latent;
        let (obs_dim, state_goal, action_dim) = widths(&data);
        let shape = |input, output| MlpShape {
            input,
            hidden: config.hidden.clone(),
            output,
        };
        let generator = Generator {
            encoder: Mlp::new(&shape(obs_dim + action_dim, 2 * latent), &device),
            decoder: Mlp::new(&shape(obs_dim + latent, action_dim), &device),
        };
        let actor = Mlp::new(&shape(state_goal + action_dim, heads * action_dim), &device);
        let critics = TwinCritics {
            q1: Mlp::new(&shape(state_goal + action_dim, heads), &device),
            q2: Mlp::new(&shape(state_goal + action_dim, heads), &device),
        };
        // In a fixed order (targets, then the generator), so that a seed always gives the same
        // weights.
        crate::nets::initialise(&[
            &actor,
            &critics.q1,
            &critics.q2,
            &generator.encoder,
            &generator.decoder,
        ]);
        ContinuousLearner {
            actor_target: actor.valid(),
            critics_target: critics.valid(),
            generator,
            actor,
            critics,
            generator_opt: AdamConfig::new().init(),
            actor_opt: AdamConfig::new().init(),
            critics_opt: AdamConfig::new().init(),
            huber: HuberLossConfig::new(1.0).init(),
            data,
            info,
            device,
            config,
        }
    }

    /// Latent samples `[rows, latent]`, clipped when `clip` (decoding) and not when drawing the
    /// reparameterisation noise.
    fn normal(
        &self,
        rows: usize,
        width: usize,
        clip: Option<f32>,
        rng: &mut impl Rng,
        device: &Device,
    ) -> Tensor<2> {
        let values = (0..rows * width)
            .map(|_| {
                let z: f32 = rng.sample(StandardNormal);
                clip.map_or(z, |c| z.clamp(-c, c))
            })
            .collect();
        tensor2(values, rows, width, device)
    }

    /// Per-head actions `[heads * rows, action_dim]` (head-major) from candidates
    /// `[rows, action_dim]` and the actor's raw output `[rows, heads * action_dim]`.
    fn perturbed(&self, candidates: Tensor<2>, raw: Tensor<2>) -> Tensor<2> {
        let heads = self.data.heads.len();
        let action_dim = self.data.action_dim;
        let phi = self.config.cbcq.phi;
        let rows = candidates.dims()[0];
        let per_head: Vec<Tensor<2>> = (0..heads)
            .map(|h| {
                let p = raw
                    .clone()
                    .narrow(1, h * action_dim, action_dim)
                    .tanh()
                    .mul_scalar(phi);
                candidates.clone().add(p).clamp(-1.0, 1.0)
            })
            .collect();
        let stacked = Tensor::cat(per_head, 0);
        debug_assert_eq!(stacked.dims(), [heads * rows, action_dim]);
        stacked
    }

    /// Picks, from critic outputs `[heads * rows, heads]` of head-major stacked inputs, the
    /// value of each block's own head: `[heads, rows]`.
    fn own_head(&self, values: Tensor<2>, device: &Device) -> Tensor<2> {
        let heads = self.data.heads.len();
        let rows = values.dims()[0] / heads;
        let eye: Vec<f32> = (0..heads * heads)
            .map(|i| if i / heads == i % heads { 1.0 } else { 0.0 })
            .collect();
        let eye = Tensor::<3>::from_data(TensorData::new(eye, [heads, 1, heads]), device);
        values
            .reshape([heads, rows, heads])
            .mul(eye)
            .sum_dim(2)
            .reshape([heads, rows])
    }
}

/// The widths of the data's observation, state-goal input and action.
fn widths(data: &WvfData) -> (usize, usize, usize) {
    let n = &data.normaliser;
    (n.observation_dim(), n.state_goal_dim(), data.action_dim)
}

impl Learner for ContinuousLearner {
    fn train_step(&mut self, step: u64) -> Result<f32> {
        let mut rng = step_rng(self.config.seed, step);
        let cfg = &self.config.cbcq;
        let (b, h, n, latent) = (
            self.config.batch,
            self.data.heads.len(),
            cfg.candidates,
            cfg.latent,
        );
        let batch = self
            .data
            .sample(b, self.config.goal_sampling, self.config.gamma, &mut rng);
        let device = self.device.clone();
        let plain = device.clone().inner();
        let (obs_dim, state_goal, action_dim) = widths(&self.data);

        // Generator: reconstruct the data's action, KL to N(0, I) with weight 0.5.
        let obs = tensor2(batch.obs.clone(), b, obs_dim, &device);
        let action = tensor2(batch.action.clone(), b, action_dim, &device);
        let stats = self
            .generator
            .encoder
            .forward(Tensor::cat(vec![obs.clone(), action.clone()], 1));
        let mean = stats.clone().narrow(1, 0, latent);
        let log_std = stats.narrow(1, latent, latent).clamp(-4.0, 15.0);
        let std = log_std.clone().exp();
        let z = mean.clone().add(
            std.clone()
                .mul(self.normal(b, latent, None, &mut rng, &device)),
        );
        let reconstruction = self
            .generator
            .decoder
            .forward(Tensor::cat(vec![obs, z], 1))
            .tanh();
        let reconstruction_loss = reconstruction.sub(action.clone()).powi_scalar(2).mean();
        let kl = log_std
            .mul_scalar(2.0)
            .add_scalar(1.0)
            .sub(mean.powi_scalar(2))
            .sub(std.powi_scalar(2))
            .mean()
            .mul_scalar(-0.5);
        let generator_loss = reconstruction_loss.add(kl.mul_scalar(0.5));

        // Critic target over n generated, perturbed candidates per next state.
        let next_obs = tensor2(batch.next_obs, b, obs_dim, &plain)
            .repeat_dim(1, n)
            .reshape([b * n, obs_dim]);
        let next_sg = tensor2(batch.next_state_goal, b, state_goal, &plain)
            .repeat_dim(1, n)
            .reshape([b * n, state_goal]);
        let z = self.normal(b * n, latent, Some(cfg.latent_clip), &mut rng, &plain);
        let decoder = self.generator.decoder.valid();
        let candidates = decoder.forward(Tensor::cat(vec![next_obs, z], 1)).tanh();
        let raw = self
            .actor_target
            .forward(Tensor::cat(vec![next_sg.clone(), candidates.clone()], 1));
        let actions = self.perturbed(candidates, raw);
        let inputs = Tensor::cat(vec![next_sg.repeat_dim(0, h), actions], 1);
        let q1 = self.own_head(self.critics_target.q1.forward(inputs.clone()), &plain);
        let q2 = self.own_head(self.critics_target.q2.forward(inputs), &plain);
        let lambda = cfg.lambda;
        let mixed = q1
            .clone()
            .min_pair(q2.clone())
            .mul_scalar(lambda)
            .add(q1.max_pair(q2).mul_scalar(1.0 - lambda));
        let next_value = mixed
            .reshape([h, b, n])
            .max_dim(2)
            .reshape([h, b])
            .transpose();
        let (low, high) = self.data.rewards.value_range();
        let y = tensor2(batch.reward, b, h, &plain)
            .add(tensor2(batch.discount, b, h, &plain).mul(next_value))
            .clamp(low, high);

        let sg = tensor2(batch.state_goal.clone(), b, state_goal, &device);
        let critic_input = Tensor::cat(vec![sg.clone(), action], 1);
        let critic_loss = self
            .huber
            .forward(
                self.critics.q1.forward(critic_input.clone()),
                y.clone(),
                Reduction::Mean,
            )
            .add(
                self.huber
                    .forward(self.critics.q2.forward(critic_input), y, Reduction::Mean),
            );
        let loss_value = critic_loss.clone().into_scalar::<f32>();

        let mut grads = generator_loss.add(critic_loss).backward();
        let g = GradientsParams::from_module(&mut grads, &self.generator);
        self.generator = self
            .generator_opt
            .step(self.config.lr, self.generator.clone(), g);
        let g = GradientsParams::from_module(&mut grads, &self.critics);
        self.critics = self
            .critics_opt
            .step(self.config.lr, self.critics.clone(), g);

        // Actor: maximise Q1 of each head's perturbation of generated actions.
        let obs_plain = tensor2(batch.obs, b, obs_dim, &plain);
        let z = self.normal(b, latent, Some(cfg.latent_clip), &mut rng, &plain);
        let candidates = self
            .generator
            .decoder
            .valid()
            .forward(Tensor::cat(vec![obs_plain, z], 1))
            .tanh();
        let raw = self
            .actor
            .forward(Tensor::cat(vec![sg.clone(), candidates.clone()], 1));
        let actions = self.perturbed(candidates, raw);
        let q = self
            .critics
            .q1
            .forward(Tensor::cat(vec![sg.repeat_dim(0, h), actions], 1));
        let actor_loss = self.own_head(q, &device).mean().neg();
        let mut grads = actor_loss.backward();
        let g = GradientsParams::from_module(&mut grads, &self.actor);
        self.actor = self.actor_opt.step(self.config.lr, self.actor.clone(), g);

        if (step + 1).is_multiple_of(self.config.target_every) {
            self.actor_target = self.actor.valid();
            self.critics_target = self.critics.valid();
        }
        Ok(loss_value)
    }

    fn state(&self) -> Result<TrainState> {
        Ok(vec![
            ("generator".into(), module_bytes(&self.generator)?),
            ("actor".into(), module_bytes(&self.actor)?),
            ("critics".into(), module_bytes(&self.critics)?),
            ("actor_target".into(), module_bytes(&self.actor_target)?),
            ("critics_target".into(), module_bytes(&self.critics_target)?),
            (
                "generator_opt".into(),
                optimiser_bytes(&self.generator_opt)?,
            ),
            ("actor_opt".into(), optimiser_bytes(&self.actor_opt)?),
            ("critics_opt".into(), optimiser_bytes(&self.critics_opt)?),
        ])
    }

    fn restore(&mut self, state: TrainState) -> Result<()> {
        self.generator = load_module(self.generator.clone(), state_blob(&state, "generator")?)?;
        self.actor = load_module(self.actor.clone(), state_blob(&state, "actor")?)?;
        self.critics = load_module(self.critics.clone(), state_blob(&state, "critics")?)?;
        self.actor_target = load_module(
            self.actor_target.clone(),
            state_blob(&state, "actor_target")?,
        )?;
        self.critics_target = load_module(
            self.critics_target.clone(),
            state_blob(&state, "critics_target")?,
        )?;
        self.generator_opt = load_optimiser(state_blob(&state, "generator_opt")?)?;
        self.actor_opt = load_optimiser(state_blob(&state, "actor_opt")?)?;
        self.critics_opt = load_optimiser(state_blob(&state, "critics_opt")?)?;
        Ok(())
    }

    fn weights(&self) -> Weights {
        let mut weights = Weights::default();
        weights.insert_network("critic", &self.critics.q1.to_dense());
        weights.insert_network("actor", &self.actor.to_dense());
        weights.insert_network("decoder", &self.generator.decoder.to_dense());
        weights
    }

    fn model_info(&self) -> serde_json::Value {
        serde_json::to_value(&self.info).expect("model info encodes")
    }
}
