//! Import of logged goal-reaching data into a version-2 dataset: the readers turn a file
//! into [`Logged`] episodes, [`build`] maps their actions onto an action table, fills in what
//! the file leaves out (goal bounds, the goal's place in the observation, the goal step) and
//! checks every number. `docs/data.md` describes both formats and their errors.
use std::borrow::Cow;
use std::ops::Range;

use crate::dataset::{Dataset, DatasetMeta, Dimension, Dimensions, Episode, Step};
use crate::{ModelError, Result};

#[cfg(feature = "minari")]
pub mod minari;
pub mod npy;
pub mod npz;
mod request;

pub use request::{import, ImportRequest, LogFormat};

/// An error about the array or option `key`.
pub(crate) fn bad(key: &str, problem: impl Into<String>) -> ModelError {
    ModelError::Import {
        key: key.to_string(),
        problem: problem.into(),
    }
}

/// Columns `range` of every row of `values` (rows of `width`).
pub(crate) fn columns(values: &[f32], width: usize, range: &std::ops::Range<usize>) -> Vec<f32> {
    values
        .chunks_exact(width)
        .flat_map(|row| row[range.clone()].iter().copied())
        .collect()
}

/// Episodes as a log holds them, before the action table is applied.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Logged {
    /// Observation width O.
    pub observation_dim: usize,
    /// Goal width G.
    pub goal_dim: usize,
    /// Continuous action width A.
    pub action_dim: usize,
    /// The episodes in log order.
    pub episodes: Vec<LoggedEpisode>,
}

/// One logged episode of T actions.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoggedEpisode {
    /// s_0 .. s_T, (T + 1) x O.
    pub observations: Vec<f32>,
    /// a_0 .. a_{T-1}, T x A.
    pub actions: Vec<f32>,
    /// r_0 .. r_{T-1}.
    pub rewards: Vec<f32>,
    /// phi(s_1) .. phi(s_T), T x G: the goal reached after each action.
    pub achieved_goals: Vec<f32>,
    /// The desired goal at s_0 .. s_{T-1}, T x G (one goal throughout, unless the log is of
    /// a continuing task: see [`ImportOptions::split_goal_changes`]).
    pub desired_goals: Vec<f32>,
    /// Ended in an absorbing state.
    pub terminated: bool,
    /// Cut by a time limit or the end of the log.
    pub truncated: bool,
}

/// The discrete action table the continuous actions are mapped onto.
#[derive(Clone, Debug, PartialEq)]
pub enum ActionTable {
    /// `grid:K`: K evenly spaced values per axis over the action bounds ([-1, 1] unless the
    /// log gives others), every combination, the first axis slowest (`grid:3` over [-1, 1]
    /// is {-1, 0, 1}^A).
    Grid(usize),
    /// Explicit rows of the action's width.
    Rows(Vec<Vec<f32>>),
}

impl ActionTable {
    /// Parses `grid:K` or a text file path holding one row per line (numbers separated by
    /// spaces or commas).
    pub fn parse(text: &str) -> Result<Self> {
        if let Some(k) = text.strip_prefix("grid:") {
            let k: usize =
                k.parse().ok().filter(|&k| k >= 2).ok_or_else(|| {
                    bad("--action-table", format!("{text:?}: grid:K needs K >= 2"))
                })?;
            return Ok(ActionTable::Grid(k));
        }
        let path = std::path::Path::new(text);
        let content =
            std::fs::read_to_string(path).map_err(|e| ModelError::io("reading", path, e))?;
        let rows = content
            .lines()
            .map(str::trim)
            .enumerate()
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
            .map(|(i, line)| {
                line.split([' ', ',', '\t'])
                    .filter(|s| !s.is_empty())
                    .map(|s| s.parse::<f32>().ok().filter(|v| v.is_finite()))
                    .collect::<Option<Vec<f32>>>()
                    .ok_or_else(|| {
                        bad(
                            "--action-table",
                            format!("{text}: line {} is not a list of finite numbers", i + 1),
                        )
                    })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(ActionTable::Rows(rows))
    }

    /// The table's rows for actions of `width` numbers within `bounds` (per-axis min and max;
    /// `None`: [-1, 1]).
    pub fn rows(
        &self,
        width: usize,
        bounds: Option<&(Vec<f32>, Vec<f32>)>,
    ) -> Result<Vec<Vec<f32>>> {
        let rows = match self {
            ActionTable::Grid(k) => {
                let count = k
                    .checked_pow(width as u32)
                    .filter(|&n| n <= usize::from(u16::MAX))
                    .ok_or_else(|| {
                        bad(
                            "--action-table",
                            format!("grid:{k} over {width} axes has more than 65535 entries"),
                        )
                    })?;
                let (low, high) = match bounds {
                    Some((low, high)) if low.len() == width && high.len() == width => {
                        (low.clone(), high.clone())
                    }
                    Some(_) => {
                        return Err(bad(
                            "action bounds",
                            format!("need {width} numbers per corner"),
                        ))
                    }
                    None => (vec![-1.0; width], vec![1.0; width]),
                };
                let value = |axis: usize, i: usize| {
                    low[axis] + (high[axis] - low[axis]) * i as f32 / (*k - 1) as f32
                };
                (0..count)
                    .map(|n| {
                        (0..width)
                            .map(|axis| value(axis, n / k.pow((width - 1 - axis) as u32) % k))
                            .collect()
                    })
                    .collect()
            }
            ActionTable::Rows(rows) => rows.clone(),
        };
        if rows.is_empty() || rows.len() > usize::from(u16::MAX) {
            return Err(bad(
                "--action-table",
                format!("{} rows; a table needs 1 to 65535", rows.len()),
            ));
        }
        if let Some(i) = rows.iter().position(|r| r.len() != width) {
            return Err(bad(
                "--action-table",
                format!(
                    "row {i} has {} numbers; the actions have {width}",
                    rows[i].len()
                ),
            ));
        }
        Ok(rows)
    }
}

/// What [`build`] needs beyond the log.
#[derive(Clone, Debug, PartialEq)]
pub struct ImportOptions {
    /// Dataset's scenario name (the environment's).
    pub scenario: String,
    /// Dataset's behaviour name.
    pub behaviour: String,
    /// The action table the actions are mapped onto.
    pub action_table: ActionTable,
    /// Per-axis action bounds a grid table spans (default [-1, 1]).
    pub action_bounds: Option<(Vec<f32>, Vec<f32>)>,
    /// Success distance in goal units (neither format records one).
    pub success_distance: f32,
    /// Goal-space bounds; default: the box of every achieved and desired goal (a flat axis
    /// widened by the success distance either side).
    pub goal_range: Option<(Vec<f32>, Vec<f32>)>,
    /// Largest per-step move of the achieved goal along an axis; default: estimated.
    pub goal_step: Option<f32>,
    /// Observation indices of the achieved goal; default: inferred (exact columns).
    pub goal_in_observation: Option<Vec<u16>>,
    /// A logged episode whose desired goal changes (a continuing task, as D4RL's mazes log)
    /// becomes one episode per goal, each cut where the next goal begins (truncated: the
    /// robot went on); otherwise such an episode is refused.
    pub split_goal_changes: bool,
}

/// What an import read and decided, for the user to check.
#[derive(Clone, Debug, PartialEq)]
pub struct ImportSummary {
    /// Episodes written.
    pub episodes: usize,
    /// Episodes as logged: fewer than written when they were cut at goal changes.
    pub logged_episodes: usize,
    /// Transitions written.
    pub transitions: usize,
    /// Episodes that ended terminated.
    pub terminated: usize,
    /// (observation, goal, action) widths.
    pub widths: (usize, usize, usize),
    /// Per-coordinate (min, max) of the observations.
    pub observation_range: Vec<(f32, f32)>,
    /// Goal bounds written.
    pub goal_range: (Vec<f32>, Vec<f32>),
    /// Action table size.
    pub table_entries: usize,
    /// Mean and largest Euclidean distance from an action to its table entry.
    pub mapping_error: (f32, f32),
    /// The achieved goal's observation indices, and whether they were inferred.
    pub goal_in_observation: Option<(Vec<u16>, bool)>,
    /// The goal step written, and whether it was estimated.
    pub goal_step: (f32, bool),
}

impl std::fmt::Display for ImportSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (o, g, a) = self.widths;
        writeln!(
            f,
            "{} episodes ({} terminated), {} transitions; observation {o} numbers, goal {g}, action {a}",
            self.episodes, self.terminated, self.transitions
        )?;
        if self.logged_episodes != self.episodes {
            writeln!(
                f,
                "{} episodes as logged, cut at {} goal changes",
                self.logged_episodes,
                self.episodes - self.logged_episodes
            )?;
        }
        let ranges: Vec<String> = self
            .observation_range
            .iter()
            .map(|(lo, hi)| format!("[{lo:.3}, {hi:.3}]"))
            .collect();
        writeln!(f, "observation ranges: {}", ranges.join(" "))?;
        writeln!(
            f,
            "goal range: {:?} .. {:?}",
            self.goal_range.0, self.goal_range.1
        )?;
        writeln!(
            f,
            "action table: {} entries; distance from an action to its entry: mean {:.4}, max {:.4}",
            self.table_entries, self.mapping_error.0, self.mapping_error.1
        )?;
        match &self.goal_in_observation {
            Some((idx, inferred)) => writeln!(
                f,
                "achieved goal = observation{idx:?}{}",
                if *inferred {
                    " (inferred: those columns equal it exactly)"
                } else {
                    ""
                }
            )?,
            None => writeln!(f, "achieved goal: not a selection of the observation")?,
        }
        write!(
            f,
            "goal step: {:.4}{}",
            self.goal_step.0,
            if self.goal_step.1 {
                " (estimated from the data)"
            } else {
                ""
            }
        )
    }
}

/// Every number of the log finite, every vector of its width; or the first that is not,
/// named by key, episode and step.
fn check_logged(log: &Logged) -> Result<()> {
    let (o, g, a) = (log.observation_dim, log.goal_dim, log.action_dim);
    for (e, ep) in log.episodes.iter().enumerate() {
        let t = ep.rewards.len();
        let sizes = [
            ("observations", ep.observations.len(), (t + 1) * o),
            ("actions", ep.actions.len(), t * a),
            ("achieved_goals", ep.achieved_goals.len(), t * g),
            ("desired_goals", ep.desired_goals.len(), t * g),
        ];
        for (key, found, expected) in sizes {
            if found != expected {
                return Err(bad(
                    key,
                    format!("episode {e}: {found} numbers where {expected} are needed"),
                ));
            }
        }
        let arrays: [(&str, &[f32], usize); 5] = [
            ("observations", &ep.observations, o),
            ("actions", &ep.actions, a),
            ("rewards", &ep.rewards, 1),
            ("achieved_goals", &ep.achieved_goals, g),
            ("desired_goals", &ep.desired_goals, g),
        ];
        for (key, values, width) in arrays {
            if let Some(i) = values.iter().position(|v| !v.is_finite()) {
                return Err(bad(
                    key,
                    format!(
                        "episode {e}, step {}: {} is not finite",
                        i / width.max(1),
                        values[i]
                    ),
                ));
            }
        }
        if ep.terminated == ep.truncated {
            return Err(bad(
                "terminals",
                format!("episode {e}: needs exactly one of terminated and truncated"),
            ));
        }
    }
    Ok(())
}

impl LoggedEpisode {
    /// The desired goal of its first step (of every step, once [`one_goal_each`] has run).
    fn desired_goal(&self, g: usize) -> &[f32] {
        self.desired_goals.get(..g).unwrap_or_default()
    }

    /// Steps `steps` as an episode of their own, with the given ending.
    fn part(&self, log: &Logged, steps: Range<usize>, terminated: bool) -> LoggedEpisode {
        let (o, g, a) = (log.observation_dim, log.goal_dim, log.action_dim);
        let Range { start, end } = steps;
        LoggedEpisode {
            observations: self.observations[start * o..(end + 1) * o].to_vec(),
            actions: self.actions[start * a..end * a].to_vec(),
            rewards: self.rewards[start..end].to_vec(),
            achieved_goals: self.achieved_goals[start * g..end * g].to_vec(),
            desired_goals: self.desired_goals[start * g..end * g].to_vec(),
            terminated,
            truncated: !terminated,
        }
    }
}

/// The log with one desired goal per episode: as it is when it already has, else with each
/// episode cut at every change of goal (`split`), else refused at the first change.
fn one_goal_each(log: &Logged, split: bool) -> Result<Cow<'_, Logged>> {
    let g = log.goal_dim;
    // Per episode, the steps whose goal differs from the step before's.
    let changes: Vec<Vec<usize>> = log
        .episodes
        .iter()
        .map(|ep| {
            let goals: Vec<&[f32]> = ep.desired_goals.chunks_exact(g).collect();
            (1..goals.len())
                .filter(|&t| goals[t] != goals[t - 1])
                .collect()
        })
        .collect();
    let first = changes
        .iter()
        .enumerate()
        .find_map(|(e, cuts)| cuts.first().map(|&t| (e, t)));
    let Some((e, t)) = first else {
        return Ok(Cow::Borrowed(log));
    };
    if !split {
        return Err(bad(
            "desired_goals",
            format!(
                "episode {e}: the desired goal changes at step {t} (a continuing task? \
                 --split-goal-changes makes each goal's steps an episode of their own)"
            ),
        ));
    }
    let mut episodes = Vec::with_capacity(log.episodes.len());
    for (ep, cuts) in log.episodes.iter().zip(changes) {
        let mut start = 0;
        for cut in cuts {
            episodes.push(ep.part(log, start..cut, false));
            start = cut;
        }
        episodes.push(ep.part(log, start..ep.rewards.len(), ep.terminated));
    }
    Ok(Cow::Owned(Logged {
        observation_dim: log.observation_dim,
        goal_dim: g,
        action_dim: log.action_dim,
        episodes,
    }))
}

/// Observation columns equal to each goal coordinate at every step (phi(s_{t+1}) against
/// s_{t+1}), the first such column per coordinate; `None` unless every coordinate has one.
fn infer_goal_in_observation(log: &Logged) -> Option<Vec<u16>> {
    let (o, g) = (log.observation_dim, log.goal_dim);
    (0..g)
        .map(|k| {
            (0..o).find(|&c| {
                log.episodes.iter().all(|ep| {
                    (0..ep.rewards.len())
                        .all(|t| ep.observations[(t + 1) * o + c] == ep.achieved_goals[t * g + k])
                })
            })
        })
        .map(|c| c.and_then(|c| u16::try_from(c).ok()))
        .collect()
}

/// The 99th percentile over steps of the largest per-axis move of the achieved goal divided
/// by the largest action coordinate's magnitude (moves with no action excluded).
fn estimate_goal_step(log: &Logged) -> f32 {
    let (g, a) = (log.goal_dim, log.action_dim);
    let mut ratios = Vec::new();
    for ep in &log.episodes {
        for t in 1..ep.rewards.len() {
            let moved = (0..g)
                .map(|k| (ep.achieved_goals[t * g + k] - ep.achieved_goals[(t - 1) * g + k]).abs())
                .fold(0.0, f32::max);
            let push = ep.actions[t * a..(t + 1) * a]
                .iter()
                .fold(0.0f32, |m, v| m.max(v.abs()));
            if push > 1e-6 {
                ratios.push(moved / push);
            }
        }
    }
    ratios.sort_by(f32::total_cmp);
    ratios
        .get((ratios.len().max(1) - 1) * 99 / 100)
        .copied()
        .unwrap_or(0.0)
}

/// `(lo, hi)` as bounds of a `g`-dimensional box: finite, `lo < hi` on every axis.
pub fn check_bounds(key: &str, range: &(Vec<f32>, Vec<f32>), g: usize) -> Result<()> {
    let (lo, hi) = range;
    if lo.len() != g || hi.len() != g {
        return Err(bad(key, format!("needs {g} numbers per corner")));
    }
    match (0..g).find(|&k| !(lo[k].is_finite() && hi[k].is_finite() && lo[k] < hi[k])) {
        Some(k) => Err(bad(
            key,
            format!(
                "coordinate {k}: {} .. {} is not a finite interval with MIN < MAX",
                lo[k], hi[k]
            ),
        )),
        None => Ok(()),
    }
}

/// Index of the row of `table` nearest to `action`, and the distance.
fn nearest(table: &[Vec<f32>], action: &[f32]) -> (usize, f32) {
    table
        .iter()
        .map(|row| {
            row.iter()
                .zip(action)
                .map(|(r, x)| (r - x) * (r - x))
                .sum::<f32>()
        })
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, d2)| (i, d2.sqrt()))
        .unwrap_or((0, 0.0))
}

/// The dataset of `log` under `options`, and what was decided on the way.
pub fn build(log: &Logged, options: &ImportOptions) -> Result<(Dataset, ImportSummary)> {
    let (o, g, a) = (log.observation_dim, log.goal_dim, log.action_dim);
    if log.episodes.is_empty() {
        return Err(bad("observations", "no episodes"));
    }
    for (key, width) in [("observations", o), ("achieved_goals", g), ("actions", a)] {
        if width == 0 {
            return Err(bad(key, "rows of 0 numbers"));
        }
    }
    check_logged(log)?;
    // The physics estimates read the log as logged: cuts at goal changes would drop steps.
    let logged = log;
    let log = &one_goal_each(logged, options.split_goal_changes)?;
    let success_distance = options.success_distance;
    if !(success_distance.is_finite() && success_distance > 0.0) {
        return Err(bad(
            "--success-distance",
            format!("{success_distance} is not a positive distance"),
        ));
    }
    let table = options
        .action_table
        .rows(a, options.action_bounds.as_ref())?;
    let goal_in_observation = match &options.goal_in_observation {
        Some(idx) => {
            if idx.len() != g || idx.iter().any(|&i| usize::from(i) >= o) {
                return Err(bad(
                    "--goal-in-observation",
                    format!("{idx:?}: needs {g} indices below the observation's {o}"),
                ));
            }
            Some((idx.clone(), false))
        }
        None => infer_goal_in_observation(logged).map(|idx| (idx, true)),
    };
    let goal_range = match &options.goal_range {
        Some(range) => {
            check_bounds("--goal-range", range, g)?;
            range.clone()
        }
        None => {
            let (mut lo, mut hi) = (vec![f32::INFINITY; g], vec![f32::NEG_INFINITY; g]);
            for ep in &log.episodes {
                for p in ep
                    .achieved_goals
                    .chunks_exact(g)
                    .chain([ep.desired_goal(g)])
                {
                    for k in 0..g {
                        lo[k] = lo[k].min(p[k]);
                        hi[k] = hi[k].max(p[k]);
                    }
                }
            }
            // An axis the goals never leave (a planar task's height) gets the success distance
            // either side, so that the box has a volume to sample and normalise by.
            for k in 0..g {
                if lo[k] == hi[k] {
                    lo[k] -= success_distance;
                    hi[k] += success_distance;
                }
            }
            (lo, hi)
        }
    };
    let goal_step = match options.goal_step {
        Some(step) => (step, false),
        None => (estimate_goal_step(logged), true),
    };
    if !(goal_step.0.is_finite() && goal_step.0 > 0.0) {
        return Err(bad(
            "--goal-step",
            if goal_step.1 {
                "cannot be estimated: no achieved goal moves under a nonzero action; give it"
                    .to_string()
            } else {
                format!("{} is not a positive step", goal_step.0)
            },
        ));
    }
    let mut observation_range = vec![(f32::INFINITY, f32::NEG_INFINITY); o];
    let (mut error_sum, mut error_max) = (0f64, 0f32);
    let mut episodes = Vec::with_capacity(log.episodes.len());
    for ep in &log.episodes {
        let steps = (0..ep.rewards.len())
            .map(|t| {
                let action = &ep.actions[t * a..(t + 1) * a];
                let (index, error) = nearest(&table, action);
                error_sum += f64::from(error);
                error_max = error_max.max(error);
                let observation = &ep.observations[t * o..(t + 1) * o];
                for (range, &v) in observation_range.iter_mut().zip(observation) {
                    *range = (range.0.min(v), range.1.max(v));
                }
                Step {
                    observation: observation.to_vec(),
                    state: Vec::new(),
                    action: action.to_vec(),
                    action_index: index as u16,
                    reward: ep.rewards[t],
                    achieved_goal: ep.achieved_goals[t * g..(t + 1) * g].to_vec(),
                }
            })
            .collect::<Vec<_>>();
        let t = steps.len();
        episodes.push(Episode {
            desired_goal: ep.desired_goal(g).to_vec(),
            steps,
            final_observation: ep.observations[t * o..(t + 1) * o].to_vec(),
            final_state: Vec::new(),
            terminated: ep.terminated,
            truncated: ep.truncated,
            region_entered: None,
        });
    }
    let named = |prefix: &str, n: usize| {
        (0..n)
            .map(|i| Dimension::new(format!("{prefix}[{i}]"), ""))
            .collect()
    };
    let dataset = Dataset {
        meta: DatasetMeta {
            scenario: options.scenario.clone(),
            behaviour: options.behaviour.clone(),
            seed: 0,
            dimensions: Dimensions {
                observation: named("observation", o),
                goal: named("goal", g),
                action: named("action", a),
                state: Vec::new(),
            },
            goal_in_observation: goal_in_observation.as_ref().map(|(idx, _)| idx.clone()),
            action_table: table.clone(),
            regions: Vec::new(),
            goal_range: goal_range.clone(),
            success_distance,
            max_episode_steps: episodes.iter().map(|e| e.steps.len()).max().unwrap_or(0) as u32,
            goal_step: goal_step.0,
        },
        episodes,
    };
    dataset.check()?;
    let transitions = dataset.transitions();
    let summary = ImportSummary {
        episodes: dataset.episodes.len(),
        logged_episodes: logged.episodes.len(),
        transitions,
        terminated: dataset.episodes.iter().filter(|e| e.terminated).count(),
        widths: (o, g, a),
        observation_range,
        goal_range,
        table_entries: table.len(),
        mapping_error: ((error_sum / transitions.max(1) as f64) as f32, error_max),
        goal_in_observation,
        goal_step,
    };
    Ok((dataset, summary))
}
