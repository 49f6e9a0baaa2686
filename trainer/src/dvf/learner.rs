//! One DVF optimisation step: the occupancy denoiser's noise-prediction loss and the reward
//! model's regression loss, each with its own Adam optimiser.
use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor, TensorData};
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::dvf::data::OccupancyData;
use crate::dvf::denoiser::{OccupancyDenoiser, RewardModel};
use crate::dvf::distill::Distiller;
use crate::nets::{load_module, load_optimiser, module_bytes, optimiser_bytes, state_blob};
use crate::training::{decayed_learning_rate, step_rng, Learner};
use crate::weight_grid::WeightGrid;
use crate::{Result, TrainerError};
use microvalue_model::checkpoint::{TrainState, Weights};
use microvalue_model::dvf::model::DvfModel;
use microvalue_model::dvf::networks::{
    timestep_embedding, DenoiserShape, DenoiserWidths, DenseDenoiser,
};
use microvalue_model::dvf::sampler::Prediction;
use microvalue_model::dvf::schedule::CosineSchedule;

/// Everything that defines a DVF training run (a resumed run must have the same).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DvfConfig {
    /// Seed of the initialisation and of every batch.
    pub seed: u64,
    /// Optimisation steps.
    pub steps: u64,
    /// Transitions per batch (for both networks).
    pub batch: usize,
    /// Adam learning rate.
    pub lr: f64,
    /// Denoiser and reward training: the learning rate of step `t` is
    /// `lr / (1 + t / lr_decay_steps)` (0, the default and the value of a checkpoint without
    /// the field: constant). Opt-in: it makes the reach device models depend less on the
    /// training seed, but it leaves a noise-predicting regions model trained for a few
    /// thousand steps under-trained (`docs/dvf.md`).
    #[serde(default)]
    pub lr_decay_steps: u64,
    /// Discount of the occupancy (the method's default 0.95).
    pub gamma: f32,
    /// Diffusion training steps `T` (the method's default 100).
    pub diffusion_steps: usize,
    /// Denoiser sizes.
    pub shape: DenoiserShape,
    /// Hidden widths of the reward model.
    pub reward_hidden: Vec<usize>,
    /// Probability that a training condition has its behaviour goal hidden: 0 where acting
    /// always knows the goal (reach), 1 where it never does (regions tasks: no single
    /// behaviour goal), in between for one model that samples both the goal-conditioned and
    /// the goal-marginal occupancy.
    pub goal_dropout: f32,
    /// What the denoiser's output predicts.
    pub prediction: Prediction,
    /// Distillation steps after the `steps` of denoiser training (0: none); see
    /// [`crate::dvf::distill`].
    pub distill_steps: u64,
    /// Sampler steps K the distilled denoiser is made for.
    pub distill_sampling_steps: usize,
    /// Adam learning rate of the distillation steps (1e-3 for a checkpoint without the
    /// field).
    #[serde(default = "default_distill_lr")]
    pub distill_lr: f64,
    /// The last this many steps of the run (training or distillation) compute the denoiser
    /// with its weights on the int8 grid, and its checkpoints hold those weights
    /// ([`crate::weight_grid`]); 0 (the default, also for a checkpoint without the field):
    /// float weights throughout.
    #[serde(default, skip_serializing_if = "crate::weight_grid::no_int8_steps")]
    pub int8_steps: u64,
}

fn default_distill_lr() -> f64 {
    1e-3
}

impl DvfConfig {
    /// Every optimisation step of the run: training, then distillation.
    pub fn total_steps(&self) -> u64 {
        self.steps + self.distill_steps
    }
}

impl Default for DvfConfig {
    fn default() -> Self {
        DvfConfig {
            seed: 0,
            steps: 20_000,
            batch: 256,
            lr: 1e-3,
            lr_decay_steps: 0,
            gamma: 0.95,
            diffusion_steps: microvalue_model::dvf::schedule::DEFAULT_TRAIN_STEPS,
            shape: DenoiserShape::default(),
            reward_hidden: vec![64, 64],
            goal_dropout: 0.0,
            // The velocity rather than the noise: its few-step samples are far closer to the
            // rollouts' futures (`docs/dvf.md`), and distillation needs the well-conditioned
            // first step.
            prediction: Prediction::Velocity,
            distill_steps: 0,
            distill_sampling_steps: 4,
            distill_lr: default_distill_lr(),
            int8_steps: 0,
        }
    }
}

/// Losses of one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepLoss {
    /// Mean squared error of the predicted noise.
    pub denoise: f32,
    /// Mean squared error of the predicted reward (`None` in distillation, which does not
    /// train the reward model).
    pub reward: Option<f32>,
}

/// Denoiser inputs and targets of one batch, row-major.
struct DenoiserBatch {
    e_dim: usize,
    widths: DenoiserWidths,
    x_t: Vec<f32>,
    temb: Vec<f32>,
    cond: Vec<f32>,
    target: Vec<f32>,
}

impl DenoiserBatch {
    fn new(rows: usize, e_dim: usize, widths: DenoiserWidths) -> Self {
        DenoiserBatch {
            e_dim,
            widths,
            x_t: Vec::with_capacity(rows * widths.goal),
            temb: Vec::with_capacity(rows * e_dim),
            cond: Vec::with_capacity(rows * widths.condition),
            target: Vec::with_capacity(rows * widths.goal),
        }
    }

    fn push(&mut self, x_t: &[f32], t: usize, c: &[f32], target: &[f32]) {
        self.x_t.extend_from_slice(x_t);
        self.temb.extend(timestep_embedding(t, self.e_dim));
        self.cond.extend_from_slice(c);
        self.target.extend_from_slice(target);
    }
}

/// A DVF being trained.
pub struct DvfLearner {
    data: OccupancyData,
    config: DvfConfig,
    schedule: CosineSchedule,
    device: Device,
    denoiser: OccupancyDenoiser,
    denoiser_opt: ModuleOptimizer,
    reward: RewardModel,
    reward_opt: ModuleOptimizer,
    /// The frozen denoiser of step `steps`, once distillation has begun.
    teacher: Option<Distiller>,
    /// The weight grid of the step last run; [`DvfLearner::model`] stores the denoiser on it.
    grid: WeightGrid,
}

fn tensor2(values: Vec<f32>, cols: usize, device: &Device) -> Tensor<2> {
    let rows = values.len() / cols;
    Tensor::from_data(TensorData::new(values, [rows, cols]), device)
}

impl DvfLearner {
    /// A learner with freshly initialised networks on `device` (which must have autodiff).
    pub fn new(data: OccupancyData, config: DvfConfig, device: Device) -> Result<Self> {
        if config.batch == 0
            || config.shape.hidden == 0
            || !config.shape.time_embedding.is_multiple_of(2)
        {
            return Err(TrainerError::BadConfig(format!(
                "batch {} and hidden width {} must be positive and the timestep embedding {} even",
                config.batch, config.shape.hidden, config.shape.time_embedding
            )));
        }
        if !(0.0..1.0).contains(&config.gamma)
            || config.diffusion_steps == 0
            || config.diffusion_steps > microvalue_runtime::format::MAX_TIMESTEPS
            || !(0.0..=1.0).contains(&config.goal_dropout)
        {
            return Err(TrainerError::BadConfig(format!(
                "gamma {} must be in [0, 1), the diffusion steps {} in 1..={} and the goal dropout {} in [0, 1]",
                config.gamma,
                config.diffusion_steps,
                microvalue_runtime::format::MAX_TIMESTEPS,
                config.goal_dropout
            )));
        }
        if config.int8_steps > config.total_steps() {
            return Err(TrainerError::BadConfig(format!(
                "{} steps on the int8 grid is more than the run's {} steps",
                config.int8_steps,
                config.total_steps()
            )));
        }
        if config.distill_steps > 0 {
            // Validates K against the schedule.
            CosineSchedule::new(config.diffusion_steps).ddim(config.distill_sampling_steps)?;
        }
        device.seed(config.seed);
        let widths = data.widths();
        Ok(DvfLearner {
            schedule: CosineSchedule::new(config.diffusion_steps),
            denoiser: OccupancyDenoiser::new(&config.shape, widths, &device),
            reward: RewardModel::new(widths.goal, &config.reward_hidden, &device),
            denoiser_opt: AdamConfig::new().init(),
            reward_opt: AdamConfig::new().init(),
            teacher: None,
            grid: WeightGrid::Float,
            data,
            config,
            device,
        })
    }

    /// The run's configuration.
    pub fn config(&self) -> &DvfConfig {
        &self.config
    }

    /// Runs optimisation step `step` (0-based): denoiser training for the first `steps`, then
    /// distillation.
    pub fn step_losses(&mut self, step: u64) -> StepLoss {
        let mut rng = step_rng(self.config.seed, step);
        self.grid = WeightGrid::of_step(step, self.config.total_steps(), self.config.int8_steps);
        if step >= self.config.steps {
            return self.distill_step(&mut rng);
        }
        let b = self.config.batch;
        let widths = self.data.widths();
        let mut batch = DenoiserBatch::new(b, self.config.shape.time_embedding, widths);
        let (mut x_t, mut target) = (vec![0.0; widths.goal], vec![0.0; widths.goal]);
        for _ in 0..b {
            let i = rng.random_range(0..self.data.len());
            let x0 = self.data.sample_future(i, self.config.gamma, &mut rng);
            let t = rng.random_range(0..self.schedule.steps());
            let abar = self.schedule.abar(t) as f32;
            for k in 0..widths.goal {
                let e: f32 = rng.sample(StandardNormal);
                x_t[k] = abar.sqrt() * x0[k] + (1.0 - abar).sqrt() * e;
                target[k] = self.config.prediction.target(x0[k], e, abar);
            }
            let mut c = self.data.condition(i).to_vec();
            if rng.random::<f32>() < self.config.goal_dropout {
                self.data.normaliser.hide_goal(&mut c);
            }
            batch.push(&x_t, t, &c, &target);
        }
        let reward_width = 2 * widths.goal;
        let (mut reward_in, mut reward_target) =
            (Vec::with_capacity(b * reward_width), Vec::with_capacity(b));
        for _ in 0..b {
            let sample = &self.data.rewards[rng.random_range(0..self.data.rewards.len())];
            reward_in.extend(sample.x.iter().chain(&sample.goal));
            reward_target.push(sample.reward);
        }
        let device = &self.device;
        let denoise_loss = self.denoise_loss(batch);
        let reward_loss = (self
            .reward
            .forward(tensor2(reward_in, reward_width, device))
            - tensor2(reward_target, 1, device))
        .powi_scalar(2)
        .mean();
        let losses = StepLoss {
            denoise: denoise_loss.clone().into_scalar::<f32>(),
            reward: Some(reward_loss.clone().into_scalar::<f32>()),
        };
        let lr = decayed_learning_rate(self.config.lr, self.config.lr_decay_steps, step);
        let mut grads = (denoise_loss + reward_loss).backward();
        let g = GradientsParams::from_module(&mut grads, &self.denoiser);
        self.denoiser = self.denoiser_opt.step(lr, self.denoiser.clone(), g);
        let g = GradientsParams::from_module(&mut grads, &self.reward);
        self.reward = self.reward_opt.step(lr, self.reward.clone(), g);
        losses
    }

    /// The denoiser's mean squared error on `batch`.
    fn denoise_loss(&self, batch: DenoiserBatch) -> Tensor<1> {
        let device = &self.device;
        let DenoiserWidths { goal, condition } = batch.widths;
        let predicted = self.denoiser.forward(
            tensor2(batch.x_t, goal, device),
            tensor2(batch.temb, batch.e_dim, device),
            tensor2(batch.cond, condition, device),
            self.grid,
        );
        (predicted - tensor2(batch.target, goal, device))
            .powi_scalar(2)
            .mean()
    }

    /// One distillation step: the student (the denoiser, initialised as the teacher) learns to
    /// take each of its K sampler steps where the teacher's every-timestep DDIM goes.
    fn distill_step(&mut self, rng: &mut impl Rng) -> StepLoss {
        if self.teacher.is_none() {
            // The denoiser of step `steps` as its checkpoint stores it: on the grid only if the
            // int8 phase began during training.
            let trained = WeightGrid::of_step(
                self.config.steps.saturating_sub(1),
                self.config.total_steps(),
                self.config.int8_steps,
            );
            self.teacher = Some(Distiller::new(
                self.denoiser.valid().to_dense(&self.config.shape, trained),
                &self.schedule,
                self.config.distill_sampling_steps,
            ));
        }
        let teacher = self.teacher.as_ref().expect("the teacher was just set");
        let b = self.config.batch;
        let widths = self.data.widths();
        let mut batch = DenoiserBatch::new(b, self.config.shape.time_embedding, widths);
        for _ in 0..b {
            let i = rng.random_range(0..self.data.len());
            let x0 = self.data.sample_future(i, self.config.gamma, rng).to_vec();
            let mut c = self.data.condition(i).to_vec();
            if rng.random::<f32>() < self.config.goal_dropout {
                self.data.normaliser.hide_goal(&mut c);
            }
            let eps: Vec<f32> = (0..widths.goal)
                .map(|_| rng.sample(StandardNormal))
                .collect();
            let span = rng.random_range(0..teacher.spans());
            let (x_t, target, t) = teacher.target(span, &x0, &eps, &c, self.config.prediction);
            batch.push(&x_t, t, &c, &target);
        }
        let loss = self.denoise_loss(batch);
        let denoise = loss.clone().into_scalar::<f32>();
        let mut grads = loss.backward();
        let g = GradientsParams::from_module(&mut grads, &self.denoiser);
        self.denoiser = self
            .denoiser_opt
            .step(self.config.distill_lr, self.denoiser.clone(), g);
        StepLoss {
            denoise,
            reward: None,
        }
    }

    /// The trained model in f32, ready to sample and act.
    pub fn model(&self) -> DvfModel {
        DvfModel {
            normaliser: self.data.normaliser.clone(),
            gamma: self.config.gamma,
            diffusion_steps: self.config.diffusion_steps,
            uses_goal: self.config.goal_dropout < 1.0,
            prediction: self.config.prediction,
            denoiser: self
                .denoiser
                .valid()
                .to_dense(&self.config.shape, self.grid),
            reward: self.reward.valid().to_dense(),
            action_table: self.data.action_table.clone(),
        }
    }
}

impl Learner for DvfLearner {
    fn train_step(&mut self, step: u64) -> Result<f32> {
        let loss = self.step_losses(step);
        if let Some(value) = loss.reward.filter(|v| !v.is_finite()) {
            return Err(TrainerError::Diverged {
                step: step + 1,
                what: "the reward loss".into(),
                value,
            });
        }
        // The denoiser's loss: the one the progress bar shows and divergence is judged by.
        Ok(loss.denoise)
    }

    /// Both networks, both optimiser states and the distillation teacher.
    fn state(&self) -> Result<TrainState> {
        Ok(vec![
            ("denoiser".into(), module_bytes(&self.denoiser)?),
            ("denoiser_opt".into(), optimiser_bytes(&self.denoiser_opt)?),
            ("reward".into(), module_bytes(&self.reward)?),
            ("reward_opt".into(), optimiser_bytes(&self.reward_opt)?),
            (
                "teacher".into(),
                serde_json::to_vec(&self.teacher.as_ref().map(|t| &t.teacher))
                    .expect("a dense denoiser always encodes"),
            ),
        ])
    }

    fn restore(&mut self, state: TrainState) -> Result<()> {
        self.denoiser = load_module(self.denoiser.clone(), state_blob(&state, "denoiser")?)?;
        self.reward = load_module(self.reward.clone(), state_blob(&state, "reward")?)?;
        self.denoiser_opt = load_optimiser(state_blob(&state, "denoiser_opt")?)?;
        self.reward_opt = load_optimiser(state_blob(&state, "reward_opt")?)?;
        let teacher: Option<DenseDenoiser> = serde_json::from_slice(state_blob(&state, "teacher")?)
            .map_err(|e| TrainerError::Record(e.to_string()))?;
        self.teacher =
            teacher.map(|t| Distiller::new(t, &self.schedule, self.config.distill_sampling_steps));
        Ok(())
    }

    fn weights(&self) -> Weights {
        self.model().weights()
    }

    fn model_info(&self) -> serde_json::Value {
        self.model().info()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dvf::testdata::point_reach_dataset;

    fn small_config(steps: u64) -> DvfConfig {
        DvfConfig {
            steps,
            batch: 128,
            shape: DenoiserShape {
                hidden: 32,
                blocks: 1,
                time_embedding: 16,
            },
            reward_hidden: vec![16],
            ..DvfConfig::default()
        }
    }

    #[test]
    fn a_short_run_learns_the_occupancy_of_the_data() {
        let dataset = point_reach_dataset(150, 0.3, 5);
        let data = OccupancyData::new(&dataset).unwrap();
        let config = small_config(800);
        let mut learner = DvfLearner::new(
            data.clone(),
            config,
            crate::dvf::testdata::training_device(),
        )
        .unwrap();
        let first = learner.step_losses(0);
        let mut last = first;
        for step in 1..800 {
            last = learner.step_losses(step);
        }
        assert!(
            last.denoise < 0.6 * first.denoise,
            "denoise loss {} -> {}",
            first.denoise,
            last.denoise
        );
        assert!(
            last.reward < first.reward,
            "reward loss {:?} -> {:?}",
            first.reward,
            last.reward
        );

        // The mean of the model's samples of a transition's occupancy is closer to the mean of
        // its Monte Carlo futures than the futures of an unrelated transition are.
        let mean = |v: &[Vec<f32>]| -> [f64; 3] {
            std::array::from_fn(|k| v.iter().map(|p| f64::from(p[k])).sum::<f64>() / v.len() as f64)
        };
        let gap = |a: &[Vec<f32>], b: &[Vec<f32>]| {
            let (a, b) = (mean(a), mean(b));
            (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
        };
        let model = learner.model();
        let sampler = model.ddim(4).unwrap();
        let mut rng = step_rng(99, 0);
        let (mut own, mut other) = (0.0, 0.0);
        let n = data.len();
        let probes = [0, n / 4, n / 2, 3 * n / 4];
        for (j, &i) in probes.iter().enumerate() {
            let samples = sampler.sample(
                &model.denoiser,
                model.prediction,
                data.condition(i),
                64,
                j as u64,
            );
            let truth: Vec<Vec<f32>> = (0..256)
                .map(|_| data.sample_future(i, 0.95, &mut rng).to_vec())
                .collect();
            let unrelated = probes[(j + 2) % probes.len()];
            let far: Vec<Vec<f32>> = (0..256)
                .map(|_| data.sample_future(unrelated, 0.95, &mut rng).to_vec())
                .collect();
            own += gap(&samples, &truth);
            other += gap(&far, &truth);
        }
        assert!(
            own < 0.5 * other,
            "model {own} vs unrelated transition {other}"
        );
    }

    fn off_grid_weights(model: &DvfModel) -> usize {
        let d = &model.denoiser;
        let mut layers = vec![&d.x_in, &d.t_in, &d.c_in, &d.out];
        layers.extend(d.blocks.iter().flat_map(|b| [&b.first, &b.second]));
        layers
            .iter()
            .map(|l| crate::weight_grid::off_grid(&l.weight, l.inputs))
            .sum()
    }

    #[test]
    fn int8_steps_put_the_denoiser_on_the_grid_through_distillation() {
        let data = OccupancyData::new(&point_reach_dataset(20, 0.3, 6)).unwrap();
        let learner = |distill_steps: u64, int8_steps| {
            let config = DvfConfig {
                distill_steps,
                distill_sampling_steps: 2,
                int8_steps,
                ..small_config(8)
            };
            let mut learner = DvfLearner::new(
                data.clone(),
                config,
                crate::dvf::testdata::training_device(),
            )
            .unwrap();
            for step in 0..8 + distill_steps {
                learner.step_losses(step);
            }
            learner
        };
        let teacher_off_grid = |l: &DvfLearner| {
            off_grid_weights(&DvfModel {
                denoiser: l.teacher.as_ref().unwrap().teacher.clone(),
                ..l.model()
            })
        };
        assert!(off_grid_weights(&learner(4, 0).model()) > 500);
        // The int8 phase begins in training (step 6) and goes on through distillation: the
        // teacher (the denoiser of step 8) is on the grid too.
        let int8 = learner(4, 6);
        assert_eq!(off_grid_weights(&int8.model()), 0);
        assert_eq!(teacher_off_grid(&int8), 0);
        // Only distillation on the grid: the teacher is the float denoiser its checkpoint holds.
        let distilled = learner(4, 4);
        assert_eq!(off_grid_weights(&distilled.model()), 0);
        assert!(teacher_off_grid(&distilled) > 500);
        // Trained on the grid, not the float model rounded at the end.
        let float = learner(0, 0).model().denoiser.out;
        let rounded = microvalue_model::int8_grid::round_to_grid(&float.weight, float.inputs, 8);
        assert_ne!(rounded, learner(0, 2).model().denoiser.out.weight);
        let err = DvfLearner::new(
            data,
            DvfConfig {
                int8_steps: 9,
                ..small_config(8)
            },
            crate::dvf::testdata::training_device(),
        )
        .err()
        .unwrap();
        assert!(
            err.to_string().contains("more than the run's 8 steps"),
            "{err}"
        );
    }
}
