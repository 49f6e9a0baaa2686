//! `microvalue dvf eval`: success rates of the DVF controller, one occupancy model for every
//! task, on episodes whose seeds were never used in collection.
use std::path::PathBuf;

use clap::Args;
use microvalue_model::dataset::Dataset;
use microvalue_model::dvf::model::ActingConfig;
use microvalue_model::dvf::model::DvfModel;
use microvalue_model::widths::WIDTHS;
use microvalue_runtime::task::TaskExpr;
use microvalue_trainer::dvf::device::DEVICE;

use super::RewardArg;
use crate::policies::dvf::DvfCheckpointPolicy;
use microvalue_sim::env::EnvConfig;
use microvalue_sim::evaluate::{evaluate, EvalReport};
use microvalue_sim::policy::TaskSpec;
use microvalue_sim::scenario::Scenario;

/// Evaluate the DVF controller.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// DVF checkpoint directory.
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// The training dataset (for its scenario and region layout).
    #[arg(long)]
    pub data: PathBuf,
    /// Tasks for a regions scenario, comma separated (reach ignores this).
    #[arg(long, default_value = "A,B,C,D,A|B,{A,B}&{B,C},!A,(A|B)&!C")]
    pub tasks: String,
    /// Episodes per task.
    #[arg(long, default_value_t = 500)]
    pub episodes: u64,
    /// Seed of the evaluation episodes (collection uses small seeds).
    #[arg(long, default_value_t = 1_000_003)]
    pub seed: u64,
    /// Fixed sampler steps K.
    #[arg(long, default_value_t = 4)]
    pub k: usize,
    /// Samples per action N.
    #[arg(long, default_value_t = 8)]
    pub n: usize,
    /// Regions tasks: behaviour goals a task is valued under, its regions nearest the tool
    /// (1: the nearest only; each more adds one sampling pass).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..))]
    pub behaviour_goals: u8,
    /// Reward the controller values futures with.
    #[arg(long, value_enum, default_value_t = RewardArg::Dense)]
    pub reward: RewardArg,
    /// Act with the Cortex-M4 configuration's N, K and behaviour goals (`dvf::device::DEVICE`);
    /// overrides --n, --k and --behaviour-goals.
    #[arg(long)]
    pub device: bool,
    /// Weight of the exploration bonus (0: off).
    #[arg(long, default_value_t = 0.0)]
    pub exploration: f32,
    /// Print each task's report as one JSON object per line (the fields of `microvalue eval
    /// --json`) instead of a summary line.
    #[arg(long)]
    pub json: bool,
}

/// Runs the evaluation and prints one line per task.
pub fn run(args: &EvalArgs) -> anyhow::Result<Vec<EvalReport>> {
    let dataset = Dataset::read(&args.data)?;
    dataset
        .meta
        .require_widths("the Panda simulation", WIDTHS)?;
    let model = DvfModel::load(&args.checkpoint)?;
    let (samples, k, behaviour_goals) = if args.device {
        (
            DEVICE.samples,
            DEVICE.sampling_steps,
            DEVICE.behaviour_goals,
        )
    } else {
        (args.n, args.k, usize::from(args.behaviour_goals))
    };
    let sampler = model.ddim(k)?;
    let regions = dataset.meta.regions.clone();
    let (scenario, tasks): (Scenario, Vec<(String, TaskSpec)>) = if regions.is_empty() {
        (Scenario::Reach, vec![("reach".into(), TaskSpec::Reach)])
    } else {
        let tasks = split_tasks(&args.tasks)
            .into_iter()
            .map(|text| {
                let task =
                    TaskExpr::parse(&text).map_err(|e| anyhow::anyhow!("task {text:?}: {e}"))?;
                Ok((
                    text,
                    TaskSpec::Regions {
                        regions: regions.clone(),
                        task: Box::new(task),
                    },
                ))
            })
            .collect::<anyhow::Result<_>>()?;
        (Scenario::Regions(regions.clone()), tasks)
    };
    let mut results = Vec::new();
    let acting = ActingConfig {
        sampler: sampler.clone(),
        samples,
        behaviour_goals,
        exploration: args.exploration,
        seed: 0,
    };
    let table = model.action_table.clone();
    let policy = DvfCheckpointPolicy::new(model, acting, table, args.reward.into())?;
    for (name, task) in &tasks {
        let make = || policy.clone();
        let outcomes = evaluate(
            &EnvConfig::default(),
            &scenario,
            task,
            make,
            args.episodes,
            args.seed,
        );
        let report = EvalReport::new("dvf", &scenario, task, args.seed, &outcomes);
        let (low, high) = report.success_interval_95;
        if args.json {
            println!("{}", serde_json::to_string(&report)?);
        } else {
            println!(
                "{name}: {}/{} = {:.1}% (95% CI {:.1} to {:.1}), mean length {:.1}",
                report.successes,
                report.episodes,
                100.0 * report.success_rate,
                100.0 * low,
                100.0 * high,
                report.mean_length
            );
        }
        results.push(report);
    }
    Ok(results)
}

/// Splits a comma-separated task list, keeping commas inside `{...}` set literals.
fn split_tasks(text: &str) -> Vec<String> {
    let mut tasks = Vec::new();
    let (mut depth, mut current) = (0i32, String::new());
    for ch in text.chars() {
        match ch {
            '{' => depth += 1,
            '}' => depth -= 1,
            ',' if depth == 0 => {
                tasks.push(std::mem::take(&mut current));
                continue;
            }
            _ => {}
        }
        current.push(ch);
    }
    tasks.push(current);
    tasks
        .into_iter()
        .map(|t| t.trim().to_string())
        .filter(|t| !t.is_empty())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn task_lists_split_outside_set_literals() {
        assert_eq!(
            split_tasks("A, A|B,{A,B}&{B,C},!A"),
            ["A", "A|B", "{A,B}&{B,C}", "!A"]
        );
    }
}
