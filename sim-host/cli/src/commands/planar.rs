//! `microvalue planar collect | eval`: the planar puck task (`microvalue_sim::planar`), a
//! second environment of other widths than the Panda's (observation 4, goal 2, 9 actions).
//! `collect` writes its noisy behaviour's data (as a dataset, and as an `.npz` that
//! `microvalue import npz` reads back); `eval` runs a blob trained on such data in it, in
//! process or as Cortex-M4 firmware in qemu over the serial link.
use std::ops::Range;
use std::path::PathBuf;

use anyhow::{bail, Context as _};
use clap::{Args, Subcommand};
use microvalue_export::acting::with_controller;
use microvalue_runtime::control::{Controller, DvfReward, Objective};
use microvalue_runtime::wire::{Request, Status, Target};
use microvalue_runtime::Model;
use microvalue_sim::evaluate::{wilson_interval, EpisodeOutcome};
use microvalue_sim::planar::{self, PlanarController, PlanarEnv};

use super::RewardArg;
use crate::pil::firmware::{build_serial_firmware, check_blob, start_serial};
use crate::pil::link::{Link, LinkSettings, Transport};
use crate::policies::blob::{in_chunks, require_widths, step_seed};

/// The planar task's subcommands.
#[derive(Subcommand, Debug)]
pub enum Planar {
    /// Collect a dataset with the noisy goal-heading behaviour.
    Collect(CollectArgs),
    /// Evaluate a model blob in the planar task.
    Eval(EvalArgs),
}

/// Options of `microvalue planar collect`.
#[derive(Args, Debug)]
pub struct CollectArgs {
    /// Number of episodes (each at most 60 actions).
    #[arg(long, default_value_t = 2000)]
    episodes: u64,
    /// Seed of the collection (episode i depends on (seed, i) only).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Share of uniformly random actions in the behaviour.
    #[arg(long, default_value_t = 0.3)]
    noise: f64,
    /// Dataset file to write (format v2).
    #[arg(long)]
    out: PathBuf,
    /// Also write the transitions as a NumPy .npz with D4RL keys.
    #[arg(long)]
    npz: Option<PathBuf>,
}

/// Options of `microvalue planar eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// The model blob (`microvalue export --out BLOB`), trained on planar data.
    #[arg(long)]
    model: PathBuf,
    /// Number of episodes.
    #[arg(long, default_value_t = 500)]
    episodes: u64,
    /// Seed of the episodes (episode i depends on (seed, i) only); the default is one that
    /// collection's default never uses.
    #[arg(long, default_value_t = 1_000_003)]
    seed: u64,
    /// DVF blobs: the reward futures are valued with (in process and over the link).
    #[arg(long, value_enum, default_value_t = RewardArg::Dense)]
    reward: RewardArg,
    /// Processor in the loop: run the blob as Cortex-M4 firmware in qemu over the serial
    /// link, one episode after another.
    #[arg(long)]
    pil: bool,
    /// Print the report as one JSON object.
    #[arg(long)]
    json: bool,
}

/// Runs `microvalue planar ...`.
pub fn run(command: &Planar) -> anyhow::Result<()> {
    match command {
        Planar::Collect(args) => collect(args),
        Planar::Eval(args) => eval(args),
    }
}

fn collect(args: &CollectArgs) -> anyhow::Result<()> {
    if !(0.0..=1.0).contains(&args.noise) {
        bail!("--noise {} is not a share in [0, 1]", args.noise);
    }
    let dataset = planar::collect(args.episodes, args.seed, args.noise);
    dataset
        .write(&args.out)
        .with_context(|| format!("writing {}", args.out.display()))?;
    if let Some(npz) = &args.npz {
        dataset
            .write_npz(npz)
            .with_context(|| format!("writing {}", npz.display()))?;
    }
    let reached = dataset.episodes.iter().filter(|e| e.terminated).count();
    println!(
        "{} episodes, {} transitions, the behaviour reached {reached} goals ({:.1}%): {}",
        dataset.episodes.len(),
        dataset.transitions(),
        100.0 * reached as f64 / dataset.episodes.len().max(1) as f64,
        args.out.display()
    );
    Ok(())
}

/// A runtime controller acting in the planar task.
struct InProcess<'c> {
    inner: &'c mut dyn Controller,
    seed: u64,
}

impl PlanarController for InProcess<'_> {
    fn reset(&mut self, seed: u64) {
        self.seed = seed;
        self.inner.reset();
    }

    fn act(
        &mut self,
        observation: &[f32; 4],
        goal: [f32; 2],
        step: u32,
    ) -> Result<Vec<f32>, String> {
        let seed = step_seed(self.seed, u64::from(step));
        self.inner
            .act(observation, Objective::Goal(&goal), seed)
            .map(|action| action.vector.to_vec())
            .map_err(|e| e.to_string())
    }
}

/// The serial firmware in qemu acting in the planar task.
struct OverTheLink {
    link: Link<Box<dyn Transport + Send>>,
    reward: DvfReward,
    seed: u64,
    instructions: Vec<u32>,
}

impl PlanarController for OverTheLink {
    fn reset(&mut self, seed: u64) {
        self.seed = seed;
    }

    fn act(
        &mut self,
        observation: &[f32; 4],
        goal: [f32; 2],
        step: u32,
    ) -> Result<Vec<f32>, String> {
        let seed = step_seed(self.seed, u64::from(step));
        let target = Target::goal(&goal).map_err(|e| e.to_string())?;
        let mut request = Request::new(0, seed, observation, target)
            .map_err(|e| e.to_string())?
            .valuing(self.reward);
        if step == 0 {
            request = request.starting_episode();
        }
        let response = self.link.exchange(&request).map_err(|e| e.to_string())?;
        if response.status != Status::Ok {
            return Err(format!(
                "the device answered {:?} (detail {}; runtime/src/WIRE.md)",
                response.status, response.detail
            ));
        }
        self.instructions.push(response.instructions);
        Ok(response.action.to_vec())
    }
}

fn eval(args: &EvalArgs) -> anyhow::Result<()> {
    let blob = super::read_blob(&args.model)?;
    let model = Model::from_bytes(&blob)
        .map_err(|e| anyhow::anyhow!("{}: not a valid model blob: {e}", args.model.display()))?;
    require_widths(&model, "planar task", (4, 2, 2))
        .with_context(|| args.model.display().to_string())?;
    let (controller, outcomes, instructions) = if args.pil {
        check_blob(&args.model)?;
        let elf = build_serial_firmware()?;
        let transport: Box<dyn Transport + Send> = Box::new(start_serial(&elf, &args.model)?);
        let mut device = OverTheLink {
            link: Link::new(transport, LinkSettings::default()),
            reward: args.reward.into(),
            seed: 0,
            instructions: Vec::new(),
        };
        let mut env = PlanarEnv::new();
        let outcomes = (0..args.episodes)
            .map(|i| planar::run_episode(&mut env, &mut device, args.seed, i))
            .collect::<Result<Vec<_>, String>>()
            .map_err(|e| anyhow::anyhow!("the device failed: {e}"))?;
        let label = format!("pil:{}", args.model.display());
        (label, outcomes, Some(device.instructions))
    } else {
        let reward: DvfReward = args.reward.into();
        let outcomes = in_chunks(args.episodes, |range: Range<u64>| {
            let played = with_controller(&model, reward, |inner| {
                let mut env = PlanarEnv::new();
                let mut controller = InProcess { inner, seed: 0 };
                Ok(range
                    .map(|i| planar::run_episode(&mut env, &mut controller, args.seed, i))
                    .collect::<Result<Vec<_>, String>>())
            })?;
            played.map_err(|e| anyhow::anyhow!("the runtime controller failed: {e}"))
        })?;
        (args.model.display().to_string(), outcomes, None)
    };
    report(args, &controller, &outcomes, instructions.as_deref())
}

/// Prints the success rate with its 95% interval (and the device's instructions).
fn report(
    args: &EvalArgs,
    controller: &str,
    outcomes: &[EpisodeOutcome],
    instructions: Option<&[u32]>,
) -> anyhow::Result<()> {
    let n = outcomes.len() as u64;
    let successes = outcomes.iter().filter(|o| o.success).count() as u64;
    let rate = successes as f64 / n.max(1) as f64;
    let interval = wilson_interval(successes, n, 1.96);
    let mean_length = outcomes.iter().map(|o| f64::from(o.length)).sum::<f64>() / n.max(1) as f64;
    let mean_instructions =
        instructions.map(|i| i.iter().map(|&v| f64::from(v)).sum::<f64>() / i.len().max(1) as f64);
    if args.json {
        let json = serde_json::json!({
            "controller": controller,
            "scenario": "planar",
            "episodes": n,
            "seed": args.seed,
            "successes": successes,
            "success_rate": rate,
            "success_interval_95": [interval.0, interval.1],
            "mean_length": mean_length,
            "mean_instructions": mean_instructions,
        });
        println!("{json}");
    } else {
        print!(
            "{controller}: planar, {successes}/{n} episodes reached the goal ({:.1}%, 95% interval {:.1}-{:.1}%), {mean_length:.1} actions on average",
            100.0 * rate,
            100.0 * interval.0,
            100.0 * interval.1
        );
        match mean_instructions {
            Some(mean) => {
                println!("; Cortex-M4 (qemu -icount): {mean:.0} instructions per step on average")
            }
            None => println!(),
        }
    }
    Ok(())
}
