//! `microvalue import`: logged data of any goal-reaching robot as a dataset (version 2) the
//! learners read: an `.npz` with D4RL-style keys or a Minari dataset. `docs/data.md`
//! describes the input formats and their errors.
use std::ops::Range;
use std::path::PathBuf;

use anyhow::Context as _;
use clap::{Args, Subcommand};
use microvalue_model::import::{self, ActionTable, ImportRequest, LogFormat};

/// Options of `microvalue import`.
#[derive(Args, Debug, Clone)]
pub struct ImportArgs {
    /// The log's format.
    #[command(subcommand)]
    pub format: ImportFormat,
}

/// Formats `microvalue import` reads.
#[derive(Subcommand, Debug, Clone)]
pub enum ImportFormat {
    /// A NumPy .npz with D4RL-style keys, one row per transition: observations,
    /// next_observations, actions, rewards, terminals, timeouts, and achieved_goals /
    /// desired_goals (or --achieved-in-observation / --desired-in-observation).
    Npz(LogArgs),
    /// A Minari dataset (its HDF5 storage: data/main_data.hdf5 and data/metadata.json), with
    /// dict observations (observation, achieved_goal, desired_goal) or flat ones whose goal
    /// columns are named; goal bounds, action bounds and names come from its metadata.
    Minari(LogArgs),
}

/// The log to import and what it does not say.
#[derive(Args, Debug, Clone)]
pub struct LogArgs {
    /// The log: an .npz archive (numpy.savez or savez_compressed); for Minari, the dataset's
    /// directory (e.g. ~/.minari/datasets/NAME), its data directory, or its main_data.hdf5.
    pub input: PathBuf,
    /// Dataset file to write (.mvd); written only when the whole input is good.
    #[arg(long)]
    pub out: PathBuf,
    /// Goal distance that counts as reached, in goal units (neither format records it).
    #[arg(long)]
    pub success_distance: f32,
    /// Discrete action table the actions are mapped onto (nearest entry): `grid:K` (K values
    /// per axis over the action bounds, Minari's action space or else [-1, 1], every
    /// combination; grid:3 over [-1, 1] = {-1, 0, 1}^A) or a text file with one row per line.
    #[arg(long, default_value = "grid:3")]
    pub action_table: String,
    /// Goal-space bounds as MIN,..:MAX,.. (default: Minari's desired_goal space, else the
    /// box of every goal in the data, a flat axis widened by the success distance).
    #[arg(long, value_parser = parse_box)]
    pub goal_range: Option<(Vec<f32>, Vec<f32>)>,
    /// Largest move of the achieved goal along an axis per step and unit of action (default:
    /// estimated from the data, the 99th percentile).
    #[arg(long)]
    pub goal_step: Option<f32>,
    /// Observation indices of the achieved goal, e.g. 0,1 (default: the columns equal to it,
    /// when there are such).
    #[arg(long, value_delimiter = ',')]
    pub goal_in_observation: Option<Vec<u16>>,
    /// When the log holds no achieved goals: they are the observation columns A:B (of the
    /// observation after each action).
    #[arg(long, value_parser = parse_range)]
    pub achieved_in_observation: Option<Range<usize>>,
    /// When the log holds no desired goals: they are the observation columns A:B.
    #[arg(long, value_parser = parse_range)]
    pub desired_in_observation: Option<Range<usize>>,
    /// Scenario name written into the dataset (default: the Minari dataset id, or the input
    /// file's stem).
    #[arg(long)]
    pub scenario: Option<String>,
    /// Behaviour name written into the dataset (default: Minari's algorithm name, or `logged`).
    #[arg(long)]
    pub behaviour: Option<String>,
    /// A logged episode whose desired goal changes (a continuing task, as D4RL's mazes are
    /// logged) becomes one episode per goal, each cut where the next goal begins and marked
    /// truncated (default: such an episode is refused).
    #[arg(long)]
    pub split_goal_changes: bool,
}

fn parse_range(text: &str) -> Result<Range<usize>, String> {
    let (a, b) = text
        .split_once(':')
        .ok_or_else(|| format!("{text:?}: expected A:B"))?;
    match (a.trim().parse(), b.trim().parse()) {
        (Ok(a), Ok(b)) if a < b => Ok(a..b),
        _ => Err(format!("{text:?}: expected A:B with A < B")),
    }
}

fn parse_box(text: &str) -> Result<(Vec<f32>, Vec<f32>), String> {
    let corner = |s: &str| {
        s.split(',')
            .map(|v| v.trim().parse::<f32>().ok().filter(|v| v.is_finite()))
            .collect::<Option<Vec<f32>>>()
    };
    let (lo, hi) = text
        .split_once(':')
        .ok_or_else(|| format!("{text:?}: expected MIN,..:MAX,.."))?;
    match (corner(lo), corner(hi)) {
        (Some(lo), Some(hi)) if lo.len() == hi.len() && lo.iter().zip(&hi).all(|(l, h)| l < h) => {
            Ok((lo, hi))
        }
        _ => Err(format!(
            "{text:?}: expected MIN,..:MAX,.. with MIN < MAX in every coordinate"
        )),
    }
}

/// Runs `microvalue import`.
pub fn run(args: &ImportArgs) -> anyhow::Result<()> {
    let (format, log) = match &args.format {
        ImportFormat::Npz(log) => (LogFormat::Npz, log),
        ImportFormat::Minari(log) => (LogFormat::Minari, log),
    };
    let importing = || format!("importing {}", log.input.display());
    let request = ImportRequest {
        action_table: ActionTable::parse(&log.action_table).with_context(importing)?,
        goal_range: log.goal_range.clone(),
        goal_step: log.goal_step,
        goal_in_observation: log.goal_in_observation.clone(),
        achieved_in_observation: log.achieved_in_observation.clone(),
        desired_in_observation: log.desired_in_observation.clone(),
        scenario: log.scenario.clone(),
        behaviour: log.behaviour.clone(),
        split_goal_changes: log.split_goal_changes,
        ..ImportRequest::new(format, &log.input, log.success_distance)
    };
    let (dataset, summary) = import::import(&request).with_context(importing)?;
    dataset
        .write(&log.out)
        .with_context(|| format!("writing {}", log.out.display()))?;
    println!("read {}", log.input.display());
    println!("{summary}");
    println!("wrote {}", log.out.display());
    Ok(())
}
