//! `microvalue train wvf`: learn a World Value Function offline from a dataset, and (with
//! `--eval-episodes`) measure it in the simulator on evaluation seeds the data never used.
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use microvalue_model::checkpoint::Checkpoint;
use microvalue_model::dataset::Dataset;
use microvalue_model::wvf::{Algo, ModelInfo};
use microvalue_runtime::task::TaskExpr;
use microvalue_trainer::training::RunSpec;
use microvalue_trainer::wvf::{self, WvfConfig};

use crate::policies::wvf::WvfCheckpointPolicy;
use microvalue_sim::env::EnvConfig;
use microvalue_sim::policy::TaskSpec;
use microvalue_sim::scenario::Scenario;

/// The regions tasks evaluated by default: the four base tasks, then compositions of each
/// operator (OR, AND of ORs, NOT, and a mix).
pub const DEFAULT_REGION_TASKS: &str = "A;B;C;D;A|B;{A,B}&{B,C};!A;(A|B)&!C";

/// Options of `microvalue train wvf`.
#[derive(Args, Debug, Clone)]
pub struct TrainWvfArgs {
    /// Learner: offline DQN, discrete BCQ, or continuous BCQ.
    #[arg(long, value_parser = parse_algo)]
    pub algo: Algo,
    /// Dataset file (format v2, trainer/model/src/dataset/FORMAT.md).
    #[arg(long)]
    pub data: PathBuf,
    /// Checkpoint directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Optimisation steps.
    #[arg(long, default_value_t = 20_000)]
    pub steps: u64,
    /// Seed of weights, batches and goals.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Continue the run whose checkpoint is in --out (after a kill, or with more --steps).
    #[arg(long)]
    pub resume: bool,
    /// Transitions per step.
    #[arg(long, default_value_t = 256)]
    pub batch: usize,
    /// Adam learning rate at step 0.
    #[arg(long, default_value_t = 1e-3)]
    pub lr: f64,
    /// DQN and BCQ: the learning rate of step t is lr / (1 + t / N) (0: constant).
    #[arg(long, default_value_t = 10_000)]
    pub lr_decay_steps: u64,
    /// Hidden widths of every network, comma separated.
    #[arg(long, default_value = "64,64", value_delimiter = ',')]
    pub hidden: Vec<usize>,
    /// Discrete BCQ threshold tau.
    #[arg(long, default_value_t = TrainWvfArgs::DEFAULT_BCQ_TAU)]
    pub bcq_tau: f32,
    /// Goals per region in the acting goal set of a regions model (one pass of the networks per
    /// goal and control step).
    #[arg(long, default_value_t = 1)]
    pub goals_per_region: usize,
    /// DQN and BCQ: train the last N steps with every weight matrix rounded to the int8 grid
    /// that `microvalue export` stores (straight-through gradients; biases stay float), and keep
    /// those weights in the checkpoint, so an int8 blob's weights are exactly the checkpoint's
    /// (0: float throughout).
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub int8_steps: u64,
    /// Write a checkpoint every this many steps.
    #[arg(long, default_value_t = 1000)]
    pub checkpoint_every: u64,
    /// After training, evaluate this many episodes per task in the simulator (0: skip).
    #[arg(long, default_value_t = 0)]
    pub eval_episodes: u64,
    /// Seed of the evaluation episodes; keep it apart from the collection seeds.
    #[arg(long, default_value_t = 1_000_003)]
    pub eval_seed: u64,
    /// Tasks to evaluate a regions model on, separated by `;`.
    #[arg(long, default_value = DEFAULT_REGION_TASKS)]
    pub eval_tasks: String,
    /// Hide the progress bar.
    #[arg(long)]
    pub quiet: bool,
}

fn parse_algo(s: &str) -> Result<Algo, String> {
    s.parse()
        .map_err(|e: microvalue_model::ModelError| e.to_string())
}

/// The command line of `train wvf` alone, to build [`TrainWvfArgs`] with its defaults.
#[derive(clap::Parser)]
struct TrainWvfCommand {
    #[command(flatten)]
    args: TrainWvfArgs,
}

impl TrainWvfArgs {
    /// Discrete BCQ's default threshold (`docs/method.md`).
    pub const DEFAULT_BCQ_TAU: f32 = 0.3;

    /// The options `microvalue train wvf --algo ALGO --data DATA --out OUT` gets: every other
    /// option at its command-line default.
    pub fn defaults(algo: Algo, data: PathBuf, out: PathBuf) -> Self {
        use clap::Parser;
        let mut args = TrainWvfCommand::parse_from([
            "train-wvf",
            "--algo",
            "dqn",
            "--data",
            "-",
            "--out",
            "-",
        ])
        .args;
        (args.algo, args.data, args.out) = (algo, data, out);
        args
    }

    /// The learner configuration these options describe.
    pub fn config(&self) -> WvfConfig {
        WvfConfig {
            seed: self.seed,
            batch: self.batch,
            lr: self.lr,
            lr_decay_steps: self.lr_decay_steps,
            hidden: self.hidden.clone(),
            bcq_tau: self.bcq_tau,
            goals_per_region: self.goals_per_region,
            int8_steps: self.int8_steps,
            ..WvfConfig::new(self.algo)
        }
    }
}

/// Runs `microvalue train wvf`.
pub fn run(args: &TrainWvfArgs) -> anyhow::Result<()> {
    let dataset = Dataset::read(&args.data)?;
    let report = train(&dataset, args)?;
    println!(
        "wrote {}: {} {} steps on {} transitions in {:.1} s ({:.2} ms per step this run)",
        args.out.display(),
        args.algo,
        report.manifest.step,
        report.manifest.dataset.transitions,
        report.manifest.train_seconds,
        report.ms_per_step()
    );
    if args.eval_episodes > 0 {
        for (task, successes) in evaluate_checkpoint(
            &args.out,
            &args.eval_tasks,
            args.eval_episodes,
            args.eval_seed,
        )? {
            println!(
                "{task:>14}: success {:.1}% ({successes} of {})",
                100.0 * successes as f64 / args.eval_episodes as f64,
                args.eval_episodes
            );
        }
    }
    Ok(())
}

/// Trains on `dataset` as `args` say.
pub fn train(
    dataset: &Dataset,
    args: &TrainWvfArgs,
) -> anyhow::Result<microvalue_trainer::training::RunReport> {
    if args.resume {
        say_if_nothing_to_resume(&args.out, microvalue_model::checkpoint::MANIFEST_FILE);
    }
    let spec = RunSpec {
        kind: String::new(),
        config: serde_json::Value::Null,
        dataset: microvalue_model::checkpoint::DatasetInfo::of(dataset),
        steps: args.steps,
        checkpoint_every: args.checkpoint_every,
        out: args.out.clone(),
        resume: args.resume,
        progress: !args.quiet,
        stop_after: None,
    };
    Ok(wvf::train(dataset, &args.config(), spec)?)
}

/// Says, on stderr, that `--resume` found no checkpoint (no `manifest` file in `out`), so the
/// run starts from step 0 rather than silently ignoring the flag.
pub fn say_if_nothing_to_resume(out: &std::path::Path, manifest: &str) {
    if !out.join(manifest).exists() {
        eprintln!(
            "--resume: {} holds no checkpoint; starting from step 0",
            out.display()
        );
    }
}

/// The simulator scenario a WVF model was trained in.
pub fn scenario_of(info: &ModelInfo) -> Scenario {
    if info.regions.is_empty() {
        Scenario::Reach
    } else {
        Scenario::Regions(info.regions.clone())
    }
}

/// Successes of the checkpoint in `dir` over `episodes` evaluation episodes: one entry for
/// reach, or one per task of `tasks` (`;`-separated expressions) for a regions model.
pub fn evaluate_checkpoint(
    dir: &Path,
    tasks: &str,
    episodes: u64,
    seed: u64,
) -> anyhow::Result<Vec<(String, u64)>> {
    let manifest = Checkpoint::read_manifest(dir)?;
    let info: ModelInfo =
        serde_json::from_value(manifest.model).context("checkpoint model description")?;
    let scenario = scenario_of(&info);
    let specs: Vec<(String, TaskSpec)> = match &scenario {
        Scenario::Reach => vec![("reach".into(), TaskSpec::Reach)],
        Scenario::Regions(regions) => tasks
            .split(';')
            .map(|text| {
                let task: TaskExpr = text
                    .trim()
                    .parse()
                    .map_err(|e| anyhow::anyhow!("task {text:?}: {e}"))?;
                Ok((
                    text.trim().to_string(),
                    TaskSpec::Regions {
                        regions: regions.clone(),
                        task: task.into(),
                    },
                ))
            })
            .collect::<anyhow::Result<_>>()?,
    };
    let mut controller = WvfCheckpointPolicy::load(dir)?;
    let config = EnvConfig::default();
    let mut out = Vec::new();
    for (name, spec) in specs {
        let outcomes = controller.evaluate(&config, &scenario, &spec, episodes, seed)?;
        out.push((name, outcomes.iter().filter(|o| o.success).count() as u64));
    }
    Ok(out)
}
