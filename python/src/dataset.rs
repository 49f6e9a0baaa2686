//! `microvalue.Dataset`, and the import behind `microvalue.import_npz` / `import_minari`.
use std::ops::Range;
use std::path::PathBuf;

use microvalue_model::dataset::{Columns, Dataset as Data};
use microvalue_model::import::{self, ActionTable, ImportRequest, LogFormat};
use microvalue_model::ModelError;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::IntoPyDict as _;

use crate::error::{model, refused};

/// A dataset (`.mvd`, `microvalue collect` or an import): its metadata and its transitions
/// as read-only NumPy arrays, one row per transition in episode order.
///
/// `Dataset(path)` reads and checks the file. The arrays are built once, when it is read:
/// `observations`, `next_observations`, `actions`, `achieved_goals`, `desired_goals`
/// (float32, rows x width), `action_indices` (uint16), `rewards` (float32), `terminals` and
/// `timeouts` (bool, set on an episode's last row), and `episode_lengths` (int64).
#[pyclass(frozen, module = "microvalue")]
pub struct Dataset {
    data: Data,
    observations: Py<PyAny>,
    next_observations: Py<PyAny>,
    actions: Py<PyAny>,
    action_indices: Py<PyAny>,
    rewards: Py<PyAny>,
    terminals: Py<PyAny>,
    timeouts: Py<PyAny>,
    achieved_goals: Py<PyAny>,
    desired_goals: Py<PyAny>,
    episode_lengths: Py<PyAny>,
}

/// `values` as a read-only `rows x width` array.
fn read_only<T: numpy::Element>(
    py: Python<'_>,
    values: Vec<T>,
    rows: usize,
    width: Option<usize>,
) -> PyResult<Py<PyAny>> {
    let array = PyArray1::from_vec(py, values);
    let shaped = match width {
        Some(width) => array.reshape([rows, width])?.into_any(),
        None => array.into_any(),
    };
    shaped.call_method("setflags", (), Some(&[("write", false)].into_py_dict(py)?))?;
    Ok(shaped.unbind())
}

impl Dataset {
    /// Wraps `data`, building its arrays.
    fn of(py: Python<'_>, data: Data) -> PyResult<Self> {
        let meta = &data.meta;
        let (obs, goal, action) = (meta.observation_dim(), meta.goal_dim(), meta.action_dim());
        let Columns {
            rows,
            observations,
            next_observations,
            actions,
            action_indices,
            rewards,
            terminals,
            timeouts,
            achieved_goals,
            desired_goals,
        } = data.columns();
        let flags = |v: Vec<u8>| v.into_iter().map(|b| b != 0).collect::<Vec<bool>>();
        let lengths: Vec<i64> = data.episodes.iter().map(|e| e.steps.len() as i64).collect();
        let episodes = lengths.len();
        Ok(Self {
            observations: read_only(py, observations, rows, Some(obs))?,
            next_observations: read_only(py, next_observations, rows, Some(obs))?,
            actions: read_only(py, actions, rows, Some(action))?,
            action_indices: read_only(py, action_indices, rows, None)?,
            rewards: read_only(py, rewards, rows, None)?,
            terminals: read_only(py, flags(terminals), rows, None)?,
            timeouts: read_only(py, flags(timeouts), rows, None)?,
            achieved_goals: read_only(py, achieved_goals, rows, Some(goal))?,
            desired_goals: read_only(py, desired_goals, rows, Some(goal))?,
            episode_lengths: read_only(py, lengths, episodes, None)?,
            data,
        })
    }
}
#[pymethods]
impl Dataset {
    #[new]
    fn new(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let data = py.detach(|| Data::read(&path)).map_err(model)?;
        Self::of(py, data)
    }

    /// Writes the dataset to `path` (`.mvd`), atomically: a reader sees the old file or the
    /// whole new one.
    fn write(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| self.data.write(&path)).map_err(model)
    }

    /// Writes the transitions as a NumPy `.npz` with D4RL-style keys (the array names here).
    fn write_npz(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| self.data.write_npz(&path)).map_err(model)
    }

    fn __len__(&self) -> usize {
        self.data.transitions()
    }

    fn __repr__(&self) -> String {
        let meta = &self.data.meta;
        format!(
            "Dataset({:?}, {} episodes, {} transitions; observation {}, goal {}, action {})",
            meta.scenario,
            self.data.episodes.len(),
            self.data.transitions(),
            meta.observation_dim(),
            meta.goal_dim(),
            meta.action_dim()
        )
    }

    /// s_t, float32, transitions x observation width.
    #[getter]
    fn observations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(self.observations.bind(py).clone())
    }
    /// s_{t+1} (an episode's last row holds its final observation).
    #[getter]
    fn next_observations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(self.next_observations.bind(py).clone())
    }
    /// The executed continuous actions, float32, transitions x action width.
    #[getter]
    fn actions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(self.actions.bind(py).clone())
    }
    /// Each action's nearest entry of `action_table`, uint16.
    #[getter]
    fn action_indices<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(self.action_indices.bind(py).clone())
    }
    /// r_t for the episode's desired goal, float32.
    #[getter]
    fn rewards<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(self.rewards.bind(py).clone())
    }
    /// True on the last row of an episode that ended in an absorbing state.
    #[getter]
    fn terminals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(self.terminals.bind(py).clone())
    }
    /// True on the last row of an episode cut by the time limit.
    #[getter]
    fn timeouts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(self.timeouts.bind(py).clone())
    }
    /// phi(s_{t+1}), the goal achieved after each action, float32.
    #[getter]
    fn achieved_goals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(self.achieved_goals.bind(py).clone())
    }
    /// The episode's desired goal on each of its rows, float32.
    #[getter]
    fn desired_goals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(self.desired_goals.bind(py).clone())
    }
    /// Actions per episode, int64; their sum is `len(dataset)`.
    #[getter]
    fn episode_lengths<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(self.episode_lengths.bind(py).clone())
    }

    /// The discrete action table, float32, entries x action width.
    #[getter]
    fn action_table<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        PyArray2::from_vec2(py, &self.data.meta.action_table).map_err(refused)
    }
    /// Scenario or environment name.
    #[getter]
    fn scenario(&self) -> &str {
        &self.data.meta.scenario
    }
    /// Behaviour that collected the data.
    #[getter]
    fn behaviour(&self) -> &str {
        &self.data.meta.behaviour
    }
    /// Width of an observation.
    #[getter]
    fn observation_dim(&self) -> usize {
        self.data.meta.observation_dim()
    }
    /// Width of a goal.
    #[getter]
    fn goal_dim(&self) -> usize {
        self.data.meta.goal_dim()
    }
    /// Width of an action.
    #[getter]
    fn action_dim(&self) -> usize {
        self.data.meta.action_dim()
    }
    /// Observation indices of the achieved goal, or None when the goal is no selection of it.
    #[getter]
    fn goal_in_observation(&self) -> Option<Vec<u16>> {
        self.data.meta.goal_in_observation.clone()
    }
    /// Goal-space bounds, (min corner, max corner).
    #[getter]
    fn goal_range(&self) -> (Vec<f32>, Vec<f32>) {
        self.data.meta.goal_range.clone()
    }
    /// A goal is reached closer than this, in goal units.
    #[getter]
    fn success_distance(&self) -> f32 {
        self.data.meta.success_distance
    }
    /// Largest move of the achieved goal along an axis per step and unit of action.
    #[getter]
    fn goal_step(&self) -> f32 {
        self.data.meta.goal_step
    }
    /// Most actions in an episode before truncation.
    #[getter]
    fn max_episode_steps(&self) -> u32 {
        self.data.meta.max_episode_steps
    }
    /// Episodes.
    #[getter]
    fn episodes(&self) -> usize {
        self.data.episodes.len()
    }
}

/// `(start, stop)` as a column range.
fn columns(range: Option<(usize, usize)>, what: &str) -> PyResult<Option<Range<usize>>> {
    match range {
        Some((a, b)) if a < b => Ok(Some(a..b)),
        Some((a, b)) => Err(refused(format!(
            "{what} ({a}, {b}): expected (start, stop) with start < stop"
        ))),
        None => Ok(None),
    }
}

/// The command line's import options and the keywords that stand for them here.
const KEYWORDS: [(&str, &str); 10] = [
    ("--success-distance", "success_distance"),
    ("--action-table", "action_table"),
    ("--goal-range", "goal_range"),
    ("--goal-step", "goal_step"),
    ("--goal-in-observation", "goal_in_observation"),
    ("--achieved-in-observation", "achieved_in_observation"),
    ("--desired-in-observation", "desired_in_observation"),
    ("--scenario", "scenario"),
    ("--behaviour", "behaviour"),
    ("--split-goal-changes", "split_goal_changes=True"),
];

/// An import error as a Python caller gives the options: keywords, not command-line flags.
fn in_keywords(e: ModelError) -> ModelError {
    let rename = |text: &str| {
        KEYWORDS
            .iter()
            .fold(text.to_string(), |text, (flag, keyword)| {
                text.replace(flag, keyword)
            })
    };
    match e {
        ModelError::Import { key, problem } => ModelError::Import {
            key: rename(&key),
            problem: rename(&problem),
        },
        other => other,
    }
}

/// Imports the log at `path` in `format` (`"npz"` or `"minari"`) as a `Dataset`, written to
/// `out` when given; `microvalue.import_npz` and `microvalue.import_minari` document the
/// options.
#[pyfunction]
#[pyo3(signature = (format, path, *, success_distance, out = None, action_table = None, goal_range = None, goal_step = None, goal_in_observation = None, achieved_in_observation = None, desired_in_observation = None, scenario = None, behaviour = None, split_goal_changes = false))]
#[allow(clippy::too_many_arguments)]
fn import_log(
    py: Python<'_>,
    format: &str,
    path: PathBuf,
    success_distance: f32,
    out: Option<PathBuf>,
    action_table: Option<&str>,
    goal_range: Option<(Vec<f32>, Vec<f32>)>,
    goal_step: Option<f32>,
    goal_in_observation: Option<Vec<u16>>,
    achieved_in_observation: Option<(usize, usize)>,
    desired_in_observation: Option<(usize, usize)>,
    scenario: Option<String>,
    behaviour: Option<String>,
    split_goal_changes: bool,
) -> PyResult<Dataset> {
    let format = match format {
        "npz" => LogFormat::Npz,
        "minari" => LogFormat::Minari,
        other => {
            return Err(refused(format!(
                "format {other:?}: expected \"npz\" or \"minari\""
            )))
        }
    };
    let defaults = ImportRequest::new(format, path, success_distance);
    let request = ImportRequest {
        action_table: match action_table {
            Some(text) => ActionTable::parse(text).map_err(|e| model(in_keywords(e)))?,
            None => defaults.action_table.clone(),
        },
        goal_range,
        goal_step,
        goal_in_observation,
        achieved_in_observation: columns(achieved_in_observation, "achieved_in_observation")?,
        desired_in_observation: columns(desired_in_observation, "desired_in_observation")?,
        scenario,
        behaviour,
        split_goal_changes,
        ..defaults
    };
    let (data, _summary) = py
        .detach(|| import::import(&request))
        .map_err(|e| model(in_keywords(e)))?;
    if let Some(out) = out {
        py.detach(|| data.write(&out)).map_err(model)?;
    }
    Dataset::of(py, data)
}

/// Adds `Dataset` and `import_log` to the module.
pub fn register(module: &Bound<'_, PyModule>) -> PyResult<()> {
    module.add_class::<Dataset>()?;
    module.add_function(wrap_pyfunction!(import_log, module)?)?;
    Ok(())
}
