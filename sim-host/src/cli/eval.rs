//! `microvalue eval`: success rate, return and length of a controller.
use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::Args;
use microvalue_runtime::task::TaskExpr;
use microvalue_sim::controller::{ControllerKind, TaskSpec};
use microvalue_sim::env::{EnvConfig, ReachEnv};
use microvalue_sim::evaluate::{evaluate, EvalReport};
use microvalue_sim::model_controller::evaluate_blob;
use microvalue_sim::scenario::Scenario;
use microvalue_sim::wvf_controller::WvfController;

use super::ScenarioArgs;

/// Options of `microvalue eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Controller to evaluate.
    #[arg(long, value_enum, default_value = "oracle")]
    controller: ControllerKind,
    /// Evaluate a trained WVF checkpoint directory (`microvalue train wvf --out DIR`) instead.
    #[arg(long, conflicts_with = "controller")]
    checkpoint: Option<PathBuf>,
    /// Evaluate a model blob (`microvalue export --out BLOB`) with the runtime's controller.
    #[arg(long, conflicts_with_all = ["controller", "checkpoint"])]
    model: Option<PathBuf>,
    /// DVF blobs: the reward futures are valued with.
    #[arg(long, value_enum, default_value_t = super::RewardArg::Dense)]
    reward: super::RewardArg,
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Task over region names for multi-goal scenarios, e.g. "A", "A|B", "!(A&B)", "{A,B}&{B,C}".
    #[arg(long)]
    task: Option<TaskExpr>,
    /// Number of episodes.
    #[arg(long, default_value_t = 200)]
    episodes: u64,
    /// Seed of the evaluation (episode i depends on (seed, i) only).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print the report as one JSON object.
    #[arg(long)]
    json: bool,
}

/// The task spec for `scenario` from the `--task` option, checked against its regions.
fn task_spec(scenario: &Scenario, task: Option<&TaskExpr>) -> anyhow::Result<TaskSpec> {
    match (scenario, task) {
        (Scenario::Reach, None) => Ok(TaskSpec::Reach),
        (Scenario::Reach, Some(_)) => {
            bail!("--task applies to multi-goal scenarios; `reach` has one goal per episode")
        }
        (Scenario::Regions(regions), None) => bail!(
            "scenario {} needs --task, an expression over regions A-{}",
            scenario.name(),
            char::from(b'A' + regions.len() as u8 - 1)
        ),
        (Scenario::Regions(regions), Some(task)) => {
            let unknown = task.mentioned().bits() >> regions.len();
            if unknown != 0 {
                let first =
                    char::from(b'A' + (regions.len() as u32 + unknown.trailing_zeros()) as u8);
                bail!(
                    "task {task} names region {first}, but scenario {} has regions A-{}",
                    scenario.name(),
                    char::from(b'A' + regions.len() as u8 - 1)
                );
            }
            Ok(TaskSpec::Regions {
                regions: regions.clone(),
                task: Box::new(task.clone()),
            })
        }
    }
}

/// Runs `microvalue eval`.
pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    let scenario = args.scenario.scenario()?;
    let task = task_spec(&scenario, args.task.as_ref())?;
    let config = EnvConfig::default();
    let (name, outcomes) = match (&args.model, &args.checkpoint) {
        (Some(path), _) => {
            let blob =
                std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
            let outcomes = evaluate_blob(
                &blob,
                args.reward.into(),
                &config,
                &scenario,
                &task,
                args.episodes,
                args.seed,
            )
            .with_context(|| format!("model {}", path.display()))?;
            (format!("blob:{}", path.display()), outcomes)
        }
        (None, Some(dir)) => {
            let mut wvf = WvfController::load(dir)
                .with_context(|| format!("cannot load WVF checkpoint {}", dir.display()))?;
            let mut probe_env = ReachEnv::new(config.clone(), scenario.clone());
            probe_env.set_task(args.task.clone());
            let probe = probe_env.reset(args.seed);
            wvf.check(&task, &probe)
                .with_context(|| format!("checkpoint {} cannot act on this task", dir.display()))?;
            let outcomes = evaluate(
                &config,
                &scenario,
                &task,
                || wvf.clone(),
                args.episodes,
                args.seed,
            );
            (format!("wvf:{}", dir.display()), outcomes)
        }
        (None, None) => {
            let kind = args.controller;
            let outcomes = evaluate(
                &config,
                &scenario,
                &task,
                || kind.build(),
                args.episodes,
                args.seed,
            );
            (kind.name().to_string(), outcomes)
        }
    };
    let report = EvalReport::new(&name, &scenario, &task, args.seed, &outcomes);
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!("{report}");
    }
    Ok(())
}
