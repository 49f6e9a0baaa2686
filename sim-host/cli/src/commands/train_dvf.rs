//! `microvalue train dvf`: trains the occupancy denoiser and reward model on a dataset file.
use std::path::PathBuf;

use clap::Args;
use microvalue_model::checkpoint::DatasetInfo;
use microvalue_model::dataset::Dataset;
use microvalue_model::dvf::networks::DenoiserShape;
use microvalue_model::dvf::sampler::Prediction;
use microvalue_trainer::dvf;
use microvalue_trainer::dvf::data::OccupancyData;
use microvalue_trainer::dvf::device::DEVICE;
use microvalue_trainer::dvf::learner::{DvfConfig, DvfLearner};
use microvalue_trainer::training::RunSpec;

/// What the denoiser's output predicts (see `Prediction`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum PredictionArg {
    /// The noise eps.
    Noise,
    /// The velocity v = sqrt(abar) eps - sqrt(1 - abar) x_0.
    Velocity,
}

/// Train a Diffusion Value Function: a diffusion model of the data's discounted occupancy of
/// future tool positions and a reward model; one model serves every task.
#[derive(Args, Debug)]
pub struct TrainDvfArgs {
    /// Dataset file written by `microvalue collect`.
    #[arg(long)]
    pub data: PathBuf,
    /// Checkpoint directory to write (or, with --resume, to continue).
    #[arg(long)]
    pub out: PathBuf,
    /// Continue the run whose checkpoint is in --out.
    #[arg(long)]
    pub resume: bool,
    /// Optimisation steps.
    #[arg(long, default_value_t = DvfConfig::default().steps)]
    pub steps: u64,
    /// Seed of initialisation and batches (same seed and thread count: same weights).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Transitions per batch.
    #[arg(long, default_value_t = DvfConfig::default().batch)]
    pub batch: usize,
    /// Adam learning rate.
    #[arg(long, default_value_t = DvfConfig::default().lr)]
    pub lr: f64,
    /// The learning rate of step t is lr / (1 + t / N) (0: constant).
    #[arg(long, default_value_t = DvfConfig::default().lr_decay_steps)]
    pub lr_decay_steps: u64,
    /// Discount of the occupancy.
    #[arg(long, default_value_t = DvfConfig::default().gamma)]
    pub gamma: f32,
    /// Hidden width of the denoiser (small: the runtime runs 864 passes per action choice).
    #[arg(long, default_value_t = DenoiserShape::default().hidden)]
    pub hidden: usize,
    /// Residual blocks of the denoiser.
    #[arg(long, default_value_t = DenoiserShape::default().blocks)]
    pub blocks: usize,
    /// Probability of hiding the behaviour's goal from a training condition (0: always given,
    /// 1: never, a goal-free model).
    #[arg(long, default_value_t = DvfConfig::default().goal_dropout)]
    pub goal_dropout: f32,
    /// What the denoiser predicts: the noise (the method's loss) or the velocity v.
    #[arg(long, value_enum, default_value_t = PredictionArg::Velocity)]
    pub prediction: PredictionArg,
    /// Distillation steps after training (0: none): the denoiser is distilled into one made
    /// for the K-step sampler of --distill-k.
    #[arg(long, default_value_t = DvfConfig::default().distill_steps)]
    pub distill_steps: u64,
    /// Sampler steps K the distilled denoiser is made for [default: 4, or with --device the
    /// device configuration's K]. K = 1 distils a one-step sampler.
    #[arg(long)]
    pub distill_k: Option<usize>,
    /// Adam learning rate of the distillation steps.
    #[arg(long, default_value_t = DvfConfig::default().distill_lr)]
    pub distill_lr: f64,
    /// Train the last N steps (of training and distillation together) with the denoiser's
    /// weight matrices rounded to the int8 grid that `microvalue export` stores
    /// (straight-through gradients; biases stay float), and keep those weights in the
    /// checkpoint, so an int8 blob's weights are exactly the checkpoint's (0: float throughout).
    #[arg(long, default_value_t = DvfConfig::default().int8_steps, value_name = "N")]
    pub int8_steps: u64,
    /// Train the Cortex-M4 configuration (`dvf::device::DEVICE`: its denoiser shape, and its
    /// K for --distill-steps unless --distill-k is given); overrides --hidden and --blocks.
    #[arg(long)]
    pub device: bool,
    /// Write a checkpoint every this many steps.
    #[arg(long, default_value_t = 1000)]
    pub checkpoint_every: u64,
    /// Hide the progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl TrainDvfArgs {
    /// The learner configuration these arguments ask for.
    pub fn config(&self) -> DvfConfig {
        let (shape, default_k) = if self.device {
            (DEVICE.shape, DEVICE.sampling_steps)
        } else {
            (
                DenoiserShape {
                    hidden: self.hidden,
                    blocks: self.blocks,
                    ..DenoiserShape::default()
                },
                DvfConfig::default().distill_sampling_steps,
            )
        };
        let distill_sampling_steps = self.distill_k.unwrap_or(default_k);
        DvfConfig {
            seed: self.seed,
            steps: self.steps,
            batch: self.batch,
            lr: self.lr,
            lr_decay_steps: self.lr_decay_steps,
            gamma: self.gamma,
            shape,
            goal_dropout: self.goal_dropout,
            distill_steps: self.distill_steps,
            distill_sampling_steps,
            distill_lr: self.distill_lr,
            int8_steps: self.int8_steps,
            prediction: match self.prediction {
                PredictionArg::Noise => Prediction::Noise,
                PredictionArg::Velocity => Prediction::Velocity,
            },
            ..DvfConfig::default()
        }
    }
}

/// Runs `microvalue train dvf`.
pub fn run(args: &TrainDvfArgs) -> anyhow::Result<()> {
    let dataset = Dataset::read(&args.data)?;
    let data = OccupancyData::new(&dataset)?;
    let config = args.config();
    let device = microvalue_trainer::backend::training_device();
    let mut learner = DvfLearner::new(data, config, device)?;
    if args.resume {
        super::train_wvf::say_if_nothing_to_resume(
            &args.out,
            microvalue_model::checkpoint::MANIFEST_FILE,
        );
    }
    let run = RunSpec {
        kind: String::new(),
        config: serde_json::Value::Null,
        dataset: DatasetInfo::of(&dataset),
        steps: 0,
        checkpoint_every: args.checkpoint_every,
        out: args.out.clone(),
        resume: args.resume,
        progress: !args.quiet,
        stop_after: None,
    };
    let manifest = dvf::train(&mut learner, &dataset, run)?.manifest;
    println!(
        "dvf: {} steps on {} transitions in {:.1} s ({:.2} ms/step); checkpoint {}",
        manifest.step,
        manifest.dataset.transitions,
        manifest.train_seconds,
        manifest.train_seconds * 1000.0 / manifest.step.max(1) as f64,
        args.out.display()
    );
    Ok(())
}
