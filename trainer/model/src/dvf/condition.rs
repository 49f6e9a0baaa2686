//! The DVF's condition `c = (s, a, last L = 4 states, behaviour goal, goal flag)` and the
//! normaliser that maps states and goal-space points to network units.
use serde::{Deserialize, Serialize};

use crate::dataset::Dataset;
use crate::ModelError;

/// Number of past states in the condition's context (the method's L = 4).
pub const CONTEXT_STATES: usize = 4;

/// Maps states and future goal-space points to the network's units, and lays out the
/// condition.
///
/// Goal-space points are mapped to `[-1, 1]` by the workspace bounds (the goal range and
/// every achieved goal in the data, widened by the success distance, 5 cm for the Panda);
/// observations are standardised by the data's mean and standard deviation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Normaliser {
    /// Lower workspace corner (goal space).
    pub low: Vec<f32>,
    /// Upper workspace corner (goal space).
    pub high: Vec<f32>,
    /// Mean of the data's observations.
    pub obs_mean: Vec<f32>,
    /// Standard deviation of the data's observations (at least 1e-3).
    pub obs_std: Vec<f32>,
    /// Width of a continuous action (the condition's action part).
    pub action_dim: usize,
    /// Where the achieved goal lies in an observation.
    pub goal_in_observation: Vec<usize>,
    /// The data's success distance: the radius of a reached goal (goal-space units).
    pub success_distance: f32,
}

impl Normaliser {
    /// The normaliser of `dataset`.
    pub fn fit(dataset: &Dataset) -> crate::Result<Self> {
        let meta = &dataset.meta;
        let goal_in_observation = meta.goal_indices("the DVF")?;
        let (obs_dim, goal_dim) = (meta.observation_dim(), meta.goal_dim());
        // The sampler draws its noise as the runtime does, in points of at most this width.
        if goal_dim > microvalue_runtime::MAX_POINT_DIM {
            return Err(ModelError::BadDataset(format!(
                "the DVF samples goals of at most {} numbers; this dataset's have {goal_dim}",
                microvalue_runtime::MAX_POINT_DIM
            )));
        }
        let (mut low, mut high) = meta.goal_range.clone();
        let mut sum = vec![0f64; obs_dim];
        let mut sum_sq = vec![0f64; obs_dim];
        let mut count = 0usize;
        let mut include = |p: &mut dyn Iterator<Item = f32>| {
            for (i, v) in p.enumerate().take(goal_dim) {
                low[i] = low[i].min(v);
                high[i] = high[i].max(v);
            }
        };
        for episode in &dataset.episodes {
            for step in &episode.steps {
                include(&mut goal_in_observation.iter().map(|&i| step.observation[i]));
                include(&mut step.achieved_goal.iter().copied());
                for i in 0..obs_dim {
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
        let mut obs_mean = vec![0f32; obs_dim];
        let mut obs_std = vec![0f32; obs_dim];
        for i in 0..obs_dim {
            let mean = sum[i] / count as f64;
            obs_mean[i] = mean as f32;
            obs_std[i] =
                ((sum_sq[i] / count as f64 - mean * mean).max(0.0).sqrt() as f32).max(1e-3);
        }
        // A margin of one success distance: a sampled future may end that far outside the
        // data's goals and still count as reaching one.
        let margin = meta.success_distance;
        for i in 0..goal_dim {
            low[i] -= margin;
            high[i] += margin;
        }
        Ok(Normaliser {
            low,
            high,
            obs_mean,
            obs_std,
            action_dim: meta.action_dim(),
            goal_in_observation,
            success_distance: meta.success_distance,
        })
    }

    /// Width of an observation.
    pub fn observation_dim(&self) -> usize {
        self.obs_mean.len()
    }

    /// Width of a goal-space point.
    pub fn goal_dim(&self) -> usize {
        self.low.len()
    }

    /// Where the behaviour's goal starts in the condition (after `s`, `a` and the context).
    pub fn goal_at(&self) -> usize {
        self.observation_dim() * (CONTEXT_STATES + 1) + self.action_dim
    }

    /// Where the goal flag is in the condition: 1 when the goal is given, 0 when it is hidden.
    pub fn goal_flag_at(&self) -> usize {
        self.goal_at() + self.goal_dim()
    }

    /// Width of the condition (see [`Normaliser::condition`] for its layout).
    pub fn condition_dim(&self) -> usize {
        self.goal_flag_at() + 1
    }

    /// The achieved goal inside observation `o`.
    pub fn achieved_goal(&self, o: &[f32]) -> Vec<f32> {
        self.goal_in_observation.iter().map(|&i| o[i]).collect()
    }

    /// A goal-space point in network units, `[-1, 1]` inside the bounds.
    pub fn position_to_unit(&self, p: &[f32]) -> Vec<f32> {
        p.iter()
            .zip(self.low.iter().zip(&self.high))
            .map(|(p, (l, h))| 2.0 * (p - l) / (h - l) - 1.0)
            .collect()
    }

    /// A point in network units back in goal space.
    pub fn position_from_unit(&self, u: &[f32]) -> Vec<f32> {
        u.iter()
            .zip(self.low.iter().zip(&self.high))
            .map(|(u, (l, h))| l + (u + 1.0) * 0.5 * (h - l))
            .collect()
    }

    /// A standardised observation.
    pub fn observation(&self, o: &[f32]) -> Vec<f32> {
        o.iter()
            .zip(self.obs_mean.iter().zip(&self.obs_std))
            .map(|(o, (m, s))| (o - m) / s)
            .collect()
    }

    /// The condition `c` of taking `action` after the observations `history` (oldest first,
    /// the current state last) under a behaviour heading for `goal` (goal space; `None`: not
    /// known). A history shorter than `L + 1` states is padded with its oldest state, as at the
    /// start of an episode.
    ///
    /// # Layout (every feature is an affine map of a raw input; the Panda's widths, O = 6,
    /// A = 3, G = 3, give 37 numbers)
    ///
    /// | index | feature |
    /// |---|---|
    /// | 0..O | `s_t` standardised (`(o - obs_mean) / obs_std`) |
    /// | O..O+A | the action `a`, raw |
    /// | O+A..5O+A | `s_{t-1}, .., s_{t-4}` standardised, O each, newest first |
    /// | [`goal_at`](Self::goal_at), G of them | the behaviour's goal in network units ([`position_to_unit`](Self::position_to_unit)), 0 when hidden |
    /// | [`goal_flag_at`](Self::goal_flag_at) | 1 when the goal is given, 0 when hidden |
    ///
    /// The goal is the observation's desired goal: the reach goal, or the centre of the region
    /// the data's behaviour was sent to. Without it the model knows the direction of travel
    /// from `(s, a)` and the context but not where the behaviour stops; training hides it in a
    /// share of the batches (`DvfConfig::goal_dropout`) so that one model also serves tasks
    /// whose behaviour goal is unknown (regions tasks).
    ///
    /// # Panics
    /// If `history` is empty.
    pub fn condition<O: AsRef<[f32]>>(
        &self,
        history: &[O],
        action: &[f32],
        goal: Option<&[f32]>,
    ) -> Vec<f32> {
        let current = history.len() - 1;
        let mut c = Vec::with_capacity(self.condition_dim());
        c.extend(self.observation(history[current].as_ref()));
        c.extend_from_slice(action);
        for back in 1..=CONTEXT_STATES {
            c.extend(self.observation(history[current.saturating_sub(back)].as_ref()));
        }
        match goal {
            Some(goal) => {
                c.extend(self.position_to_unit(goal));
                c.push(1.0);
            }
            None => c.extend(std::iter::repeat_n(0.0, self.goal_dim() + 1)),
        }
        c
    }

    /// Hides the goal of condition `c` (the layout of [`Normaliser::condition`] with `None`).
    pub fn hide_goal(&self, c: &mut [f32]) {
        c[self.goal_at()..=self.goal_flag_at()].fill(0.0);
    }
}
