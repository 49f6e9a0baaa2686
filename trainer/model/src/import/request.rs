//! One import from a file, as `microvalue import` and the Python package run it: read the log,
//! take what the file's own metadata says where the caller left an option out, build the
//! dataset. Options the caller gives win over the file's metadata.
use std::ops::Range;
use std::path::PathBuf;

use super::{build, ActionTable, ImportOptions, ImportSummary, Logged};
use crate::dataset::Dataset;
use crate::Result;

/// The formats a log can be read from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LogFormat {
    /// A NumPy `.npz` with D4RL-style keys.
    Npz,
    /// A Minari dataset in its HDF5 storage.
    #[cfg(feature = "minari")]
    Minari,
}

/// A log to import and what it does not say about itself.
#[derive(Clone, Debug, PartialEq)]
pub struct ImportRequest {
    /// The file's format.
    pub format: LogFormat,
    /// The `.npz` archive; for Minari, the dataset's directory, its `data` directory or its
    /// `main_data.hdf5`.
    pub input: PathBuf,
    /// Goal distance that counts as reached, in goal units (neither format records it).
    pub success_distance: f32,
    /// The action table the actions are mapped onto.
    pub action_table: ActionTable,
    /// Goal-space bounds (default: Minari's `desired_goal` space, else the data's box).
    pub goal_range: Option<(Vec<f32>, Vec<f32>)>,
    /// Largest per-step move of the achieved goal along an axis (default: estimated).
    pub goal_step: Option<f32>,
    /// Observation indices of the achieved goal (default: inferred, exact columns).
    pub goal_in_observation: Option<Vec<u16>>,
    /// When the log holds no achieved goals: these observation columns (after each action).
    pub achieved_in_observation: Option<Range<usize>>,
    /// When the log holds no desired goals: these observation columns.
    pub desired_in_observation: Option<Range<usize>>,
    /// Scenario name (default: the Minari dataset id, or the input file's stem).
    pub scenario: Option<String>,
    /// Behaviour name (default: Minari's algorithm name, or `logged`).
    pub behaviour: Option<String>,
    /// An episode whose desired goal changes becomes one episode per goal (default: refused;
    /// see [`ImportOptions::split_goal_changes`]).
    pub split_goal_changes: bool,
}

impl ImportRequest {
    /// A request with every optional setting left to the file and the data: `grid:3` actions.
    pub fn new(format: LogFormat, input: impl Into<PathBuf>, success_distance: f32) -> Self {
        Self {
            format,
            input: input.into(),
            success_distance,
            action_table: ActionTable::Grid(3),
            goal_range: None,
            goal_step: None,
            goal_in_observation: None,
            achieved_in_observation: None,
            desired_in_observation: None,
            scenario: None,
            behaviour: None,
            split_goal_changes: false,
        }
    }
}

/// What the file's own metadata says.
#[derive(Default)]
struct FromFile {
    scenario: Option<String>,
    behaviour: Option<String>,
    goal_range: Option<(Vec<f32>, Vec<f32>)>,
    action_bounds: Option<(Vec<f32>, Vec<f32>)>,
}

/// Reads the log `request` names and builds its checked dataset; nothing is written.
pub fn import(request: &ImportRequest) -> Result<(Dataset, ImportSummary)> {
    let (log, from_file) = read(request)?;
    let stem = || {
        request
            .input
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "imported".into())
    };
    let options = ImportOptions {
        scenario: request
            .scenario
            .clone()
            .or(from_file.scenario)
            .unwrap_or_else(stem),
        behaviour: request
            .behaviour
            .clone()
            .or(from_file.behaviour)
            .unwrap_or_else(|| "logged".into()),
        action_table: request.action_table.clone(),
        action_bounds: from_file.action_bounds,
        success_distance: request.success_distance,
        goal_range: request.goal_range.clone().or(from_file.goal_range),
        goal_step: request.goal_step,
        goal_in_observation: request.goal_in_observation.clone(),
        split_goal_changes: request.split_goal_changes,
    };
    build(&log, &options)
}

/// The log `request` names, and what its file's metadata says.
fn read(request: &ImportRequest) -> Result<(Logged, FromFile)> {
    match request.format {
        LogFormat::Npz => {
            let goals = super::npz::NpzGoals {
                achieved_in_observation: request.achieved_in_observation.clone(),
                desired_in_observation: request.desired_in_observation.clone(),
            };
            Ok((
                super::npz::read(&request.input, &goals)?,
                FromFile::default(),
            ))
        }
        #[cfg(feature = "minari")]
        LogFormat::Minari => {
            let goals = super::minari::MinariGoals {
                achieved_in_observation: request.achieved_in_observation.clone(),
                desired_in_observation: request.desired_in_observation.clone(),
            };
            let (log, metadata) = super::minari::read(&request.input, &goals)?;
            // Bounds that are infinite or empty (an unbounded space) count as not given.
            let usable = |range: &(Vec<f32>, Vec<f32>), width| {
                super::check_bounds("metadata.json", range, width).is_ok()
            };
            let from_file = FromFile {
                scenario: metadata.dataset_id,
                behaviour: metadata.algorithm,
                goal_range: metadata.goal_bounds.filter(|r| usable(r, log.goal_dim)),
                action_bounds: metadata.action_bounds.filter(|r| usable(r, log.action_dim)),
            };
            Ok((log, from_file))
        }
    }
}
