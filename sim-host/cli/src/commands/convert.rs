//! `microvalue convert`: an existing dataset in another format, today a NumPy `.npz` with
//! D4RL-style keys (what `collect --npz` writes beside a new dataset).
use std::path::PathBuf;

use anyhow::Context as _;
use clap::Args;
use microvalue_model::dataset::Dataset;

/// Options of `microvalue convert`.
#[derive(Args, Debug, Clone)]
pub struct ConvertArgs {
    /// Dataset file (`.mvd`, written by `microvalue collect`).
    pub data: PathBuf,
    /// Write its transitions to this `.npz` (keys `observations`, `actions`, `rewards`,
    /// `next_observations`, `terminals`, `timeouts`, `achieved_goals`, `desired_goals`,
    /// `action_indices`; trainer/model/src/dataset/FORMAT.md).
    #[arg(long)]
    pub npz: PathBuf,
}

/// Runs `microvalue convert`.
pub fn run(args: &ConvertArgs) -> anyhow::Result<()> {
    let dataset = Dataset::read(&args.data)?;
    dataset
        .write_npz(&args.npz)
        .with_context(|| format!("writing {}", args.npz.display()))?;
    println!(
        "wrote {}: {} episodes, {} transitions of {}",
        args.npz.display(),
        dataset.episodes.len(),
        dataset.transitions(),
        args.data.display()
    );
    Ok(())
}
