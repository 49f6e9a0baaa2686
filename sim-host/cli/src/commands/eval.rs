//! `microvalue eval`: success rate, return and length of a controller.
use std::path::{Path, PathBuf};

use crate::pil::firmware::{build_serial_firmware, check_blob, start_serial};
use crate::pil::link::{Link, LinkSettings, LinkStats};
use crate::pil::policy::{evaluate_in_turn, PilPolicy};
use crate::policies::blob::{evaluate_blob, require_widths, EvalSeeds, PANDA_WIDTHS};
use crate::policies::wvf::WvfCheckpointPolicy;
use anyhow::{bail, Context};
use clap::Args;
use microvalue_runtime::control::DvfReward;
use microvalue_runtime::task::TaskExpr;
use microvalue_runtime::Model;
use microvalue_sim::env::EnvConfig;
use microvalue_sim::evaluate::{evaluate, EvalReport};
use microvalue_sim::policy::{BehaviourKind, TaskSpec};
use microvalue_sim::scenario::Scenario;

use super::ScenarioArgs;

/// Options of `microvalue eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Built-in controller to evaluate: oracle (straight line to the goal), random (uniform
    /// continuous actions), noisy (noisy scripted reacher on the 27-action table) or mixed
    /// (noisy or random, drawn per episode).
    #[arg(long, value_parser = super::controller_kind, default_value = "oracle")]
    controller: BehaviourKind,
    /// Evaluate a trained WVF checkpoint directory (`microvalue train wvf --out DIR`) instead.
    #[arg(long, conflicts_with = "controller")]
    checkpoint: Option<PathBuf>,
    /// Evaluate a model blob (`microvalue export --out BLOB`) with the runtime's controller.
    #[arg(long, conflicts_with_all = ["controller", "checkpoint"])]
    model: Option<PathBuf>,
    /// DVF blobs: the reward futures are valued with (in process, and over the --pil link).
    #[arg(long, value_enum, default_value_t = super::RewardArg::Dense)]
    reward: super::RewardArg,
    /// Processor in the loop: run the --model blob as Cortex-M4 firmware in qemu over
    /// the serial link (the one serial firmware build, with the blob in its flash region;
    /// needs qemu-system-arm).
    #[arg(long, requires = "model")]
    pil: bool,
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
    /// --model blobs: re-draws the controller's own noise (a DVF's sampled futures) on the
    /// same episodes, to see how much of a success difference is that noise (0: the draws
    /// of the firmware and of `microvalue act`).
    #[arg(long, default_value_t = 0, requires = "model", conflicts_with = "pil")]
    controller_seed: u64,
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
            scenario.check_task(task).map_err(anyhow::Error::msg)?;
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
    let mut pil_summary = None;
    let (name, outcomes) = match (&args.model, &args.checkpoint) {
        (Some(blob), _) if args.pil => {
            let mut pil = pil_controller(blob, args.reward.into())?;
            let outcomes = evaluate_in_turn(
                &mut pil,
                &config,
                &scenario,
                &task,
                args.episodes,
                args.seed,
            );
            let record = pil.record();
            if let Some(error) = &record.error {
                bail!("processor in the loop failed: {error}");
            }
            pil_summary = Some(PilSummary::new(&record.instructions, pil.link_stats()));
            (format!("pil:{}", blob.display()), outcomes)
        }
        (Some(path), _) => {
            let blob = super::read_blob(path)?;
            let outcomes = evaluate_blob(
                &blob,
                args.reward.into(),
                &config,
                &scenario,
                &task,
                args.episodes,
                EvalSeeds {
                    episodes: args.seed,
                    controller: args.controller_seed,
                },
            )
            .with_context(|| format!("model {}", path.display()))?;
            (format!("blob:{}", path.display()), outcomes)
        }
        (None, Some(dir)) => {
            let mut wvf = WvfCheckpointPolicy::load(dir)
                .with_context(|| format!("cannot load WVF checkpoint {}", dir.display()))?;
            let outcomes = wvf
                .evaluate(&config, &scenario, &task, args.episodes, args.seed)
                .with_context(|| format!("checkpoint {} cannot act on this task", dir.display()))?;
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
        let mut json = serde_json::to_value(&report)?;
        if let (Some(summary), Some(object)) = (&pil_summary, json.as_object_mut()) {
            object.insert("pil".to_owned(), serde_json::to_value(summary)?);
        }
        if let (true, Some(object)) = (args.controller_seed != 0, json.as_object_mut()) {
            object.insert("controller_seed".to_owned(), args.controller_seed.into());
        }
        println!("{json}");
    } else {
        println!("{report}");
        if args.controller_seed != 0 {
            println!("controller seed {}", args.controller_seed);
        }
        if let Some(summary) = &pil_summary {
            println!("{summary}");
        }
    }
    Ok(())
}

/// The serial firmware serving `blob`, in qemu, as a controller asking a DVF for `reward`.
fn pil_controller(blob: &Path, reward: DvfReward) -> anyhow::Result<PilPolicy> {
    check_blob(blob)?;
    let bytes = super::read_blob(blob)?;
    require_widths(
        &Model::from_bytes(&bytes)?,
        "Panda simulation",
        PANDA_WIDTHS,
    )
    .with_context(|| blob.display().to_string())?;
    let elf = build_serial_firmware()?;
    let transport = start_serial(&elf, blob)?;
    Ok(PilPolicy::new(
        Link::new(Box::new(transport), LinkSettings::default()),
        reward,
    ))
}

/// Instructions per step on the device and the link's recoveries.
#[derive(Debug, serde::Serialize)]
struct PilSummary {
    steps: usize,
    mean_instructions: f64,
    max_instructions: u32,
    retries: u64,
    rejected_frames: u64,
}

impl PilSummary {
    fn new(instructions: &[u32], stats: LinkStats) -> Self {
        let total: f64 = instructions.iter().map(|&i| f64::from(i)).sum();
        PilSummary {
            steps: instructions.len(),
            mean_instructions: total / instructions.len().max(1) as f64,
            max_instructions: instructions.iter().copied().max().unwrap_or(0),
            retries: stats.retries,
            rejected_frames: stats.rejected_frames,
        }
    }
}

impl std::fmt::Display for PilSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Cortex-M4 (qemu -icount): {} steps, {:.0} instructions per step on average, {} at most; link: {} retries, {} rejected frames",
            self.steps, self.mean_instructions, self.max_instructions, self.retries, self.rejected_frames
        )
    }
}
