//! What a WVF network reads and answers: its task heads, the extended reward's constants, the
//! observation normaliser, and the goal set a controller asks about.
use serde::{Deserialize, Serialize};

use crate::dataset::Dataset;

/// One head of a WVF network: the task whose terminal rewards it learns.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Head {
    /// Single-goal reach: reaching the goal is the task.
    Reach,
    /// The base task of one target region: entering it gives R_MAX, entering another R_MIN.
    Region(char),
    /// Every region gives R_MAX (the SUP task that NOT needs).
    Sup,
    /// Every region gives R_MIN (the INF task that NOT needs).
    Inf,
}

impl Head {
    /// Short name used in manifests and reports.
    pub fn name(&self) -> String {
        match self {
            Head::Reach => "reach".into(),
            Head::Region(c) => c.to_string(),
            Head::Sup => "SUP".into(),
            Head::Inf => "INF".into(),
        }
    }
}

/// The reward constants of the extended reward (`docs/method.md#extended-reward`).
///
/// Every non-terminal step costs 1 (the dataset's sparse reward), ending in a desired goal gives
/// R_MAX = 0 and ending in an undesired one R_MIN = -1 / (1 - gamma), the value of wandering
/// forever, so every return lies in [R_MIN, R_MAX]. R_bar_MIN = min(R_MIN, (R_MIN - R_MAX) * D)
/// with D the diameter in steps (goal-range diagonal over the step length).
///
/// The step is -1 rather than scaled by (1 - gamma) (step -0.02, R_MIN = -1): at the scaled size
/// the difference between neighbouring actions (0.02) is below the network's fitting noise and
/// offline DQN's values drift upwards without bound; at step -1 they converge.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rewards {
    /// Reward of ending in a desired goal.
    pub r_max: f32,
    /// Reward of ending in an undesired goal.
    pub r_min: f32,
    /// Reward of every other step.
    pub step: f32,
    /// Extended reward of ending anywhere but the conditioning goal.
    pub r_bar_min: f32,
    /// Distance below which an achieved position is the conditioning goal (metres).
    pub goal_tolerance: f32,
}

impl Rewards {
    /// The constants for `dataset` at discount `gamma`.
    pub fn for_dataset(dataset: &Dataset, gamma: f32) -> Self {
        let (lo, hi) = &dataset.meta.goal_range;
        let diagonal = (0..lo.len().min(hi.len()))
            .map(|i| (hi[i] - lo[i]).powi(2))
            .sum::<f32>()
            .sqrt();
        let diameter = (diagonal / dataset.meta.goal_step.max(1e-6))
            .ceil()
            .max(1.0);
        let step = -1.0;
        let (r_max, r_min) = (0.0, step / (1.0 - gamma));
        Rewards {
            r_max,
            r_min,
            step,
            r_bar_min: f32::min(r_min, (r_min - r_max) * diameter),
            goal_tolerance: dataset.meta.success_distance,
        }
    }

    /// The range every value lies in: at best R_MAX (no reward exceeds it), at worst wandering
    /// until an undesired end, R_MIN + R_bar_MIN.
    ///
    /// Learning targets are clamped to it: a projection onto values the true `Q_bar` satisfies,
    /// so it leaves the fixed point alone (`docs/method.md#value-range`). Without it offline
    /// DQN's values on regions4 drift above 0 at start states, although no return exceeds 0.
    /// The clamp bounds that drift but does not make offline DQN work there: the values of
    /// actions the data never took next to the R_bar_MIN cliff are extrapolated, and the max
    /// over 27 of them picks the worst errors. Discrete BCQ's support constraint is what fixes it.
    pub fn value_range(&self) -> (f32, f32) {
        (self.r_min + self.r_bar_min, self.r_max)
    }

    /// Terminal reward of `head` for an episode that ended in region `region` at the
    /// conditioning goal.
    pub fn terminal(&self, head: Head, region: Option<char>) -> f32 {
        match head {
            Head::Reach | Head::Sup => self.r_max,
            Head::Inf => self.r_min,
            Head::Region(c) if region == Some(c) => self.r_max,
            Head::Region(_) => self.r_min,
        }
    }
}

/// Per-dimension affine normalisation of observations; a goal is normalised as the
/// observation values that hold the achieved goal (`goal_in_observation`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Normaliser {
    /// Mean of each observation dimension.
    pub mean: Vec<f32>,
    /// Standard deviation of each observation dimension (at least 1e-3).
    pub std: Vec<f32>,
    /// Where the achieved goal lies in an observation: goal component `d` is observation value
    /// `goal_in_observation[d]`.
    pub goal_in_observation: Vec<usize>,
}

impl Normaliser {
    /// The per-dimension mean and standard deviation (at least 1e-3) of `observations`, rows
    /// of `width` numbers back to back, whose achieved goal is at `goal_in_observation`.
    pub fn fit(observations: &[f32], width: usize, goal_in_observation: Vec<usize>) -> Self {
        let rows = || observations.chunks_exact(width.max(1));
        let n = rows().len().max(1) as f64;
        let mut mean = vec![0.0f32; width];
        let mut std = vec![0.0f32; width];
        for d in 0..width {
            let m = rows().map(|o| o[d] as f64).sum::<f64>() / n;
            let v = rows().map(|o| (o[d] as f64 - m).powi(2)).sum::<f64>() / n;
            mean[d] = m as f32;
            std[d] = (v.sqrt() as f32).max(1e-3);
        }
        Normaliser {
            mean,
            std,
            goal_in_observation,
        }
    }

    /// Width of an observation.
    pub fn observation_dim(&self) -> usize {
        self.mean.len()
    }

    /// Width of a goal.
    pub fn goal_dim(&self) -> usize {
        self.goal_in_observation.len()
    }

    /// Width of a state-goal input: normalised observation, normalised goal, and their
    /// difference at the achieved goal (which lets one network generalise across goals).
    pub fn state_goal_dim(&self) -> usize {
        self.observation_dim() + 2 * self.goal_dim()
    }

    /// Normalised observation.
    pub fn observation(&self, obs: &[f32]) -> Vec<f32> {
        let mut o = Vec::with_capacity(obs.len());
        self.push_observation(obs, &mut o);
        o
    }

    /// Appends the normalised observation to `out`.
    pub fn push_observation(&self, obs: &[f32], out: &mut Vec<f32>) {
        out.extend(
            obs.iter()
                .zip(self.mean.iter().zip(&self.std))
                .map(|(o, (m, s))| (o - m) / s),
        );
    }

    /// Appends the network input of state `obs` (of the fitted width: callers check it) and goal
    /// `goal` to `out`.
    ///
    /// It is built in place, allocating nothing: a training batch calls this three times for
    /// each transition it draws.
    pub fn push_state_goal(&self, obs: &[f32], goal: &[f32], out: &mut Vec<f32>) {
        let at = &self.goal_in_observation;
        let o = out.len();
        self.push_observation(obs, out);
        let g = out.len();
        out.extend(
            goal.iter()
                .zip(at)
                .map(|(v, &i)| (v - self.mean[i]) / self.std[i]),
        );
        for (k, &i) in at.iter().enumerate().take(out.len() - g) {
            out.push(out[g + k] - out[o + i]);
        }
    }
}

/// Euclidean distance between two goal-space points.
pub fn distance(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f32>()
        .sqrt()
}

/// Index of the point nearest the mean of `points` (0 when empty).
fn medoid(points: &[Vec<f32>]) -> usize {
    let n = points.len().max(1) as f32;
    let width = points.first().map_or(0, Vec::len);
    let mean: Vec<f32> = (0..width)
        .map(|d| points.iter().map(|p| p[d]).sum::<f32>() / n)
        .collect();
    (0..points.len())
        .min_by(|&a, &b| distance(&points[a], &mean).total_cmp(&distance(&points[b], &mean)))
        .unwrap_or(0)
}

/// Up to `k` of `points`, each the farthest from those chosen before, starting with the
/// medoid (deterministic).
pub fn farthest_points(points: &[Vec<f32>], k: usize) -> Vec<Vec<f32>> {
    let mut chosen: Vec<Vec<f32>> = Vec::new();
    let mut nearest = vec![f32::INFINITY; points.len()];
    while chosen.len() < k.min(points.len()) {
        let next = if chosen.is_empty() {
            medoid(points)
        } else {
            (0..points.len())
                .max_by(|&a, &b| nearest[a].total_cmp(&nearest[b]))
                .unwrap_or(0)
        };
        let p = points[next].clone();
        for (d, q) in nearest.iter_mut().zip(points) {
            *d = d.min(distance(&p, q));
        }
        chosen.push(p);
    }
    chosen
}
