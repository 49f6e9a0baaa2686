//! `microvalue collect`: run a behaviour policy into a dataset file.
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context as _;
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use microvalue_sim::collect::collect;
use microvalue_sim::env::EnvConfig;
use microvalue_sim::policy::BehaviourKind;

use super::ScenarioArgs;

/// Behaviour policies that collect data.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Policy {
    /// Noisy scripted reacher on the 27-action table.
    Noisy,
    /// Uniform random continuous actions.
    Random,
    /// Noisy or random, drawn per episode.
    Mixed,
}

impl Policy {
    fn kind(self) -> BehaviourKind {
        match self {
            Self::Noisy => BehaviourKind::Noisy,
            Self::Random => BehaviourKind::Random,
            Self::Mixed => BehaviourKind::Mixed,
        }
    }
}

/// Options of `microvalue collect`.
#[derive(Args, Debug)]
pub struct CollectArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Behaviour policy.
    #[arg(long, value_enum, default_value = "noisy")]
    policy: Policy,
    /// Number of episodes.
    #[arg(long, default_value_t = 1000)]
    episodes: u64,
    /// Seed of the collection (episode i depends on (seed, i) only).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Dataset file to write (format v2, see trainer/model/src/dataset/FORMAT.md).
    #[arg(long)]
    out: PathBuf,
    /// Also write the transitions as a NumPy .npz with D4RL keys.
    #[arg(long)]
    npz: Option<PathBuf>,
    /// Worker threads (default: one per core). The output does not depend on it.
    #[arg(long)]
    threads: Option<usize>,
}

/// Runs `microvalue collect`.
pub fn run(args: &CollectArgs) -> anyhow::Result<()> {
    let scenario = args.scenario.scenario()?;
    let config = EnvConfig::default();
    let kind = args.policy.kind();
    let bar = ProgressBar::new(args.episodes).with_style(
        ProgressStyle::with_template(
            "{spinner} collecting [{bar:40}] {pos}/{len} episodes, {per_sec}, eta {eta}",
        )
        .context("progress bar template")?
        .progress_chars("=> "),
    );
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(threads) = args.threads {
        pool = pool.num_threads(threads);
    }
    let pool = pool.build().context("starting worker threads")?;
    let start = Instant::now();
    let dataset = pool.install(|| {
        collect(
            &config,
            &scenario,
            kind.name(),
            || kind.build(),
            args.episodes,
            args.seed,
            &|| bar.inc(1),
        )
    });
    bar.finish_and_clear();
    let elapsed = start.elapsed().as_secs_f64();
    dataset
        .write(&args.out)
        .with_context(|| format!("writing the dataset to {}", args.out.display()))?;
    if let Some(npz) = &args.npz {
        dataset
            .write_npz(npz)
            .with_context(|| format!("writing {}", npz.display()))?;
    }
    let transitions = dataset.transitions();
    let terminated = dataset.episodes.iter().filter(|e| e.terminated).count();
    println!(
        "wrote {}: {} episodes, {} transitions ({} terminated episodes) in {:.1} s ({:.0} transitions/s on {} threads)",
        args.out.display(),
        dataset.episodes.len(),
        transitions,
        terminated,
        elapsed,
        transitions as f64 / elapsed,
        pool.current_num_threads(),
    );
    Ok(())
}
