//! Offline DQN and discrete BCQ over the action table (`docs/method.md#offline-dqn`,
//! `docs/method.md#discrete-bcq`).
//!
//! Both learn `Q_bar(s, g, .)` for every head at once: the network maps a state-goal input to
//! `heads x actions` values. Targets come from a target network copied every
//! `target_every` steps:
//!
//! * DQN: `y = r_bar + gamma (1 - done) max_a' Q_target(s', g, a')`;
//! * BCQ: `a' = argmax over A(s') of Q(s', g, .)` with `A(s') = { a : G(a|s') / max G(.|s') >= tau }`
//!   and `y = r_bar + gamma (1 - done) Q_target(s', g, a')`, where the behaviour model
//!   `G(a | s, g)` is trained by cross-entropy on the data's actions alongside.
//!
//! The behaviour model is conditioned on the goal the behaviour was heading for (its episode's
//! desired goal), and queried at the training or acting goal. The behaviour heads for a different
//! goal in every episode, so a state-only `G(a | s)` is the mixture over goals, and at a state
//! the action towards a goal in a rarely visited direction falls below tau of the most common
//! one: BCQ would forbid the very actions the data shows for that goal.
//!
//! The Q loss is Huber (delta 1) averaged over the batch and the heads.
use burn::module::Module;
use burn::nn::loss::{
    CrossEntropyLoss, CrossEntropyLossConfig, HuberLoss, HuberLossConfig, Reduction,
};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::activation::softmax;
use burn::tensor::{Device, Int, Tensor, TensorData};

use super::data::WvfData;
use super::WvfConfig;
use crate::mlp::{Mlp, MlpShape};
use crate::training::{step_rng, Learner};
use crate::weight_grid::WeightGrid;
use crate::Result;
use microvalue_model::checkpoint::{TrainState, Weights};
use microvalue_model::wvf::Algo;
use microvalue_model::wvf::ModelInfo;

use crate::nets::{
    initialise, load_module, load_optimiser, module_bytes, optimiser_bytes, state_blob, tensor2,
};

/// Offline DQN (`behaviour` absent) or discrete BCQ (`behaviour` present).
pub struct DiscreteLearner {
    data: WvfData,
    config: WvfConfig,
    info: ModelInfo,
    device: Device,
    q: Mlp,
    target: Mlp,
    q_opt: ModuleOptimizer,
    behaviour: Option<(Mlp, ModuleOptimizer)>,
    huber: HuberLoss,
    cross_entropy: CrossEntropyLoss,
    /// Steps of the whole run, which `config.int8_steps` counts back from.
    total_steps: u64,
    /// The weight grid of the step last run; [`Learner::weights`] stores the networks on it.
    grid: WeightGrid,
}

impl DiscreteLearner {
    /// A learner with freshly initialised networks (seeded by `config.seed`) for a run of
    /// `total_steps`.
    pub fn new(data: WvfData, config: WvfConfig, info: ModelInfo, total_steps: u64) -> Self {
        let (device, _init) = crate::nets::seeded_device(config.seed);
        let state_goal = data.normaliser.state_goal_dim();
        let q_shape = MlpShape {
            input: state_goal,
            hidden: config.hidden.clone(),
            output: data.heads.len() * data.actions,
        };
        let q = Mlp::new(&q_shape, &device);
        initialise(&[&q]);
        let target = q.valid();
        let behaviour = (config.algo == Algo::Bcq).then(|| {
            let shape = MlpShape {
                input: state_goal,
                hidden: config.hidden.clone(),
                output: data.actions,
            };
            let model = Mlp::new(&shape, &device);
            initialise(&[&model]);
            (model, AdamConfig::new().init())
        });
        DiscreteLearner {
            data,
            info,
            q,
            target,
            q_opt: AdamConfig::new().init(),
            behaviour,
            huber: HuberLossConfig::new(1.0).init(),
            cross_entropy: CrossEntropyLossConfig::new().init(&device),
            total_steps,
            grid: WeightGrid::Float,
            device,
            config,
        }
    }
}

impl Learner for DiscreteLearner {
    fn train_step(&mut self, step: u64) -> Result<f32> {
        let mut rng = step_rng(self.config.seed, step);
        self.grid = WeightGrid::of_step(step, self.total_steps, self.config.int8_steps);
        let grid = self.grid;
        let (b, h, a) = (self.config.batch, self.data.heads.len(), self.data.actions);
        let batch = self
            .data
            .sample(b, self.config.goal_sampling, self.config.gamma, &mut rng);
        let device = &self.device;
        let plain = device.clone().inner();
        let state_goal = self.data.normaliser.state_goal_dim();

        let x = tensor2(batch.state_goal, b, state_goal, device);
        let x_next = tensor2(batch.next_state_goal.clone(), b, state_goal, device);
        let q_both = self.q.forward_on(Tensor::cat(vec![x, x_next], 0), grid);
        let q_now = q_both.clone().narrow(0, 0, b).reshape([b, h, a]);
        let q_next_online = q_both.narrow(0, b, b).inner().reshape([b, h, a]);
        let taken =
            Tensor::<1, Int>::from_data(TensorData::new(batch.action_index.clone(), [b]), device)
                .reshape([b, 1, 1])
                .repeat_dim(1, h);
        let q_taken = q_now.gather(2, taken).reshape([b, h]);

        let q_next_target = self
            .target
            .forward_on(
                tensor2(batch.next_state_goal.clone(), b, state_goal, &plain),
                grid,
            )
            .reshape([b, h, a]);
        let next_value = match &self.behaviour {
            None => q_next_target.max_dim(2),
            Some((model, _)) => {
                let logits = model
                    .valid()
                    .forward_on(tensor2(batch.next_state_goal, b, state_goal, &plain), grid);
                let p = softmax(logits, 1);
                let ratio = p.clone().div(p.max_dim(1));
                let excluded = ratio
                    .greater_equal_elem(self.config.bcq_tau)
                    .bool_not()
                    .reshape([b, 1, a])
                    .repeat_dim(1, h);
                let best = q_next_online.mask_fill(excluded, -1.0e9).argmax(2);
                q_next_target.gather(2, best)
            }
        }
        .reshape([b, h]);
        let reward = tensor2(batch.reward, b, h, &plain);
        let discount = tensor2(batch.discount, b, h, &plain);
        let (low, high) = self.data.rewards.value_range();
        let y = reward.add(discount.mul(next_value)).clamp(low, high);
        let q_loss = self.huber.forward(q_taken, y, Reduction::Mean);

        let loss_value = q_loss.clone().into_scalar::<f32>();
        let loss = match &self.behaviour {
            None => q_loss,
            Some((model, _)) => {
                let logits = model.forward_on(
                    tensor2(batch.behaviour_state_goal, b, state_goal, device),
                    grid,
                );
                let targets =
                    Tensor::<1, Int>::from_data(TensorData::new(batch.action_index, [b]), device);
                q_loss.add(self.cross_entropy.forward(logits, targets))
            }
        };
        let lr = self.config.learning_rate(step);
        let mut grads = loss.backward();
        let q_grads = GradientsParams::from_module(&mut grads, &self.q);
        self.q = self.q_opt.step(lr, self.q.clone(), q_grads);
        if let Some((model, opt)) = &mut self.behaviour {
            let g = GradientsParams::from_module(&mut grads, model);
            *model = opt.step(lr, model.clone(), g);
        }
        if (step + 1).is_multiple_of(self.config.target_every) {
            self.target = self.q.valid();
        }
        Ok(loss_value)
    }

    fn state(&self) -> Result<TrainState> {
        let mut state = vec![
            ("q".to_string(), module_bytes(&self.q)?),
            ("target".to_string(), module_bytes(&self.target)?),
            ("q_opt".to_string(), optimiser_bytes(&self.q_opt)?),
        ];
        if let Some((model, opt)) = &self.behaviour {
            state.push(("behaviour".into(), module_bytes(model)?));
            state.push(("behaviour_opt".into(), optimiser_bytes(opt)?));
        }
        Ok(state)
    }

    fn restore(&mut self, state: TrainState) -> Result<()> {
        self.q = load_module(self.q.clone(), state_blob(&state, "q")?)?;
        self.target = load_module(self.target.clone(), state_blob(&state, "target")?)?;
        self.q_opt = load_optimiser(state_blob(&state, "q_opt")?)?;
        if let Some((model, opt)) = &mut self.behaviour {
            *model = load_module(model.clone(), state_blob(&state, "behaviour")?)?;
            *opt = load_optimiser(state_blob(&state, "behaviour_opt")?)?;
        }
        Ok(())
    }

    fn weights(&self) -> Weights {
        let mut weights = Weights::default();
        weights.insert_network("q", &self.q.to_dense_on(self.grid));
        if let Some((model, _)) = &self.behaviour {
            weights.insert_network("behaviour", &model.to_dense_on(self.grid));
        }
        weights
    }

    fn model_info(&self) -> serde_json::Value {
        serde_json::to_value(&self.info).expect("model info encodes")
    }
}
