//! `microvalue train dvf`: trains the occupancy denoiser and reward model on a dataset file.
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use microvalue_trainer::dataset::Dataset;
use microvalue_trainer::dvf::data::OccupancyData;
use microvalue_trainer::dvf::denoiser::DenoiserShape;
use microvalue_trainer::dvf::learner::{DvfConfig, DvfLearner};
use microvalue_trainer::dvf::run::{self, RunOptions};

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
    /// Discount of the occupancy.
    #[arg(long, default_value_t = DvfConfig::default().gamma)]
    pub gamma: f32,
    /// Hidden width of the denoiser (small: the runtime runs 864 passes per action choice).
    #[arg(long, default_value_t = DenoiserShape::default().hidden)]
    pub hidden: usize,
    /// Residual blocks of the denoiser.
    #[arg(long, default_value_t = DenoiserShape::default().blocks)]
    pub blocks: usize,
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
        DvfConfig {
            seed: self.seed,
            steps: self.steps,
            batch: self.batch,
            lr: self.lr,
            gamma: self.gamma,
            shape: DenoiserShape {
                hidden: self.hidden,
                blocks: self.blocks,
                ..DenoiserShape::default()
            },
            ..DvfConfig::default()
        }
    }
}

/// Runs `microvalue train dvf`.
pub fn run(args: &TrainDvfArgs) -> anyhow::Result<()> {
    let dataset =
        Dataset::read(&args.data).with_context(|| format!("reading {}", args.data.display()))?;
    let data = OccupancyData::new(&dataset)?;
    let config = args.config();
    let device = microvalue_trainer::backend::training_device();
    let mut learner = DvfLearner::new(data, config, device)?;
    let options = RunOptions {
        out: args.out.clone(),
        resume: args.resume,
        progress: !args.quiet,
        checkpoint_every: args.checkpoint_every,
        stop_after: None,
    };
    let manifest = run::train(&mut learner, &dataset, &options)?;
    println!(
        "dvf: {} steps on {} transitions in {:.1} s ({:.2} ms/step); checkpoint {}",
        manifest.step,
        manifest.transitions,
        manifest.train_seconds,
        manifest.train_seconds * 1000.0 / manifest.step.max(1) as f64,
        args.out.display()
    );
    Ok(())
}
