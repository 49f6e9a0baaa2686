//! The DVF's condition `c = (s, a, last L = 4 states, behaviour goal, goal flag)` and the
//! normaliser that maps states and positions to network units.
use serde::{Deserialize, Serialize};

use crate::dataset::Dataset;
use crate::widths::{fixed, ACTION_DIM, GOAL_DIM, OBS_DIM, WIDTHS};
use crate::ModelError;

/// Number of past states in the condition's context (the method's L = 4).
pub const CONTEXT_STATES: usize = 4;
/// Where the behaviour's goal starts in the condition (after `s`, `a` and the context).
pub const GOAL_AT: usize = OBS_DIM + ACTION_DIM + CONTEXT_STATES * OBS_DIM;
/// Where the goal flag is in the condition: 1 when the goal is given, 0 when it is hidden.
pub const GOAL_FLAG_AT: usize = GOAL_AT + GOAL_DIM;
/// Width of the condition (see [`Normaliser::condition`] for its layout).
pub const COND_DIM: usize = GOAL_FLAG_AT + 1;
/// Margin in metres added around the data's positions to get the workspace bounds.
const BOUNDS_MARGIN: f32 = 0.05;

/// Maps states and future positions to the network's units.
///
/// Positions are mapped to `[-1, 1]` by the workspace bounds (the goal range and every position
/// in the data, plus a margin of 5 cm); observations are standardised by the data's mean and
/// standard deviation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Normaliser {
    /// Lower workspace corner (world frame, metres).
    pub low: [f32; GOAL_DIM],
    /// Upper workspace corner (world frame, metres).
    pub high: [f32; GOAL_DIM],
    /// Mean of the data's observations.
    pub obs_mean: [f32; OBS_DIM],
    /// Standard deviation of the data's observations (at least 1e-3).
    pub obs_std: [f32; OBS_DIM],
    /// The data's success distance: the radius of a reached goal (goal-space units).
    pub success_distance: f32,
}

impl Normaliser {
    /// The normaliser of `dataset`.
    pub fn fit(dataset: &Dataset) -> crate::Result<Self> {
        dataset.meta.require_widths("the DVF", WIDTHS)?;
        let (low, high) = &dataset.meta.goal_range;
        let (mut low, mut high): ([f32; GOAL_DIM], [f32; GOAL_DIM]) = (fixed(low), fixed(high));
        let mut sum = [0f64; OBS_DIM];
        let mut sum_sq = [0f64; OBS_DIM];
        let mut count = 0usize;
        let mut include = |p: &[f32]| {
            for i in 0..GOAL_DIM {
                low[i] = low[i].min(p[i]);
                high[i] = high[i].max(p[i]);
            }
        };
        for episode in &dataset.episodes {
            for step in &episode.steps {
                include(&step.observation[..GOAL_DIM]);
                include(&step.achieved_goal);
                for i in 0..OBS_DIM {
                    let v = f64::from(step.observation[i]);
                    sum[i] += v;
                    sum_sq[i] += v * v;
                }
                count += 1;
            }
        }
        if count == 0 {
            return Err(ModelError::BadDataset("it has no transitions".into()));
        }
        let mut obs_mean = [0f32; OBS_DIM];
        let mut obs_std = [0f32; OBS_DIM];
        for i in 0..OBS_DIM {
            let mean = sum[i] / count as f64;
            obs_mean[i] = mean as f32;
            obs_std[i] =
                ((sum_sq[i] / count as f64 - mean * mean).max(0.0).sqrt() as f32).max(1e-3);
        }
        for i in 0..GOAL_DIM {
            low[i] -= BOUNDS_MARGIN;
            high[i] += BOUNDS_MARGIN;
        }
        Ok(Normaliser {
            low,
            high,
            obs_mean,
            obs_std,
            success_distance: dataset.meta.success_distance,
        })
    }

    /// A world position in network units, `[-1, 1]` inside the bounds.
    pub fn position_to_unit(&self, p: [f32; GOAL_DIM]) -> [f32; GOAL_DIM] {
        std::array::from_fn(|i| 2.0 * (p[i] - self.low[i]) / (self.high[i] - self.low[i]) - 1.0)
    }

    /// A position in network units back in the world frame.
    pub fn position_from_unit(&self, u: [f32; GOAL_DIM]) -> [f32; GOAL_DIM] {
        std::array::from_fn(|i| self.low[i] + (u[i] + 1.0) * 0.5 * (self.high[i] - self.low[i]))
    }

    /// A standardised observation.
    pub fn observation(&self, o: &[f32; OBS_DIM]) -> [f32; OBS_DIM] {
        std::array::from_fn(|i| (o[i] - self.obs_mean[i]) / self.obs_std[i])
    }

    /// The condition `c` of taking `action` after the observations `history` (oldest first,
    /// the current state last) under a behaviour heading for `goal` (world frame; `None`: not
    /// known). A history shorter than `L + 1` states is padded with its oldest state, as at the
    /// start of an episode.
    ///
    /// # Layout (37 numbers; every feature is an affine map of a raw input)
    ///
    /// | index | feature |
    /// |---|---|
    /// | 0..6 | `s_t` standardised (`(o - obs_mean) / obs_std`) |
    /// | 6..9 | the action `a`, raw |
    /// | 9..33 | `s_{t-1}, .., s_{t-4}` standardised, 6 each, newest first |
    /// | 33..36 ([`GOAL_AT`]) | the behaviour's goal in network units ([`position_to_unit`](Self::position_to_unit)), 0 when hidden |
    /// | 36 ([`GOAL_FLAG_AT`]) | 1 when the goal is given, 0 when hidden |
    ///
    /// The goal is the observation's desired goal: the reach goal, or the centre of the region
    /// the data's behaviour was sent to. Without it the model knows the direction of travel
    /// from `(s, a)` and the context but not where the behaviour stops; training hides it in a
    /// share of the batches (`DvfConfig::goal_dropout`) so that one model also serves tasks
    /// whose behaviour goal is unknown (regions tasks).
    ///
    /// # Panics
    /// If `history` is empty.
    pub fn condition(
        &self,
        history: &[[f32; OBS_DIM]],
        action: &[f32; ACTION_DIM],
        goal: Option<[f32; GOAL_DIM]>,
    ) -> [f32; COND_DIM] {
        let current = history.len() - 1;
        let mut c = [0f32; COND_DIM];
        c[..OBS_DIM].copy_from_slice(&self.observation(&history[current]));
        c[OBS_DIM..OBS_DIM + ACTION_DIM].copy_from_slice(action);
        for back in 1..=CONTEXT_STATES {
            let state = &history[current.saturating_sub(back)];
            let at = OBS_DIM + ACTION_DIM + (back - 1) * OBS_DIM;
            c[at..at + OBS_DIM].copy_from_slice(&self.observation(state));
        }
        if let Some(goal) = goal {
            c[GOAL_AT..GOAL_FLAG_AT].copy_from_slice(&self.position_to_unit(goal));
            c[GOAL_FLAG_AT] = 1.0;
        }
        c
    }
}

/// Hides the goal of condition `c` (the layout of [`Normaliser::condition`] with `None`).
pub fn hide_goal(c: &mut [f32]) {
    c[GOAL_AT..=GOAL_FLAG_AT].fill(0.0);
}
