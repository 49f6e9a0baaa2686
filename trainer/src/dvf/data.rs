//! DVF training data: normalisation, conditions and Monte Carlo geometric-offset targets.
//!
//! # Targets and episode ends
//!
//! For the transition at time `t` of an episode with `n` actions, `x_0 = phi(s_{t+k})` with
//! `k ~ Geometric(1 - gamma)` on `{1, 2, ...}`; `phi(s_{t+k})` is the achieved goal recorded with
//! step `t + k - 1`. When `t + k > n`:
//!
//! * **terminated** episode (success or a region entered, an absorbing state): `x_0` is the
//!   terminal position `phi(s_n)`, as if the robot stayed there forever;
//! * **truncated** episode (time limit) or one that simply stops: the future is unknown, so `k`
//!   is drawn again from the geometric distribution *conditioned on* `k <= n - t` (an exact
//!   inverse-CDF draw, not a retry loop). This keeps every transition in the data; it
//!   under-weights the far future of transitions close to the cut, which is the price of not
//!   inventing data we do not have.
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::dataset::{Dataset, ACTION_DIM, GOAL_DIM, OBS_DIM};
use crate::TrainerError;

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
}

impl Normaliser {
    /// The normaliser of `dataset`.
    pub fn fit(dataset: &Dataset) -> crate::Result<Self> {
        let (mut low, mut high) = dataset.meta.goal_range;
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
            return Err(TrainerError::BadDataset("it has no transitions".into()));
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

/// Where a transition's futures are in [`OccupancyData::positions`].
#[derive(Clone, Copy, Debug, PartialEq)]
struct TransitionFuture {
    /// Index of `phi(s_{t+1})` in `positions`.
    first: usize,
    /// Steps left in the episode after `t` (`n - t`, at least 1).
    remaining: usize,
    /// Whether the episode ended in an absorbing state.
    terminated: bool,
}

/// The dataset prepared for DVF training: one condition per transition and every future
/// position, in network units.
#[derive(Clone, Debug)]
pub struct OccupancyData {
    /// The normaliser the conditions were built with.
    pub normaliser: Normaliser,
    /// Conditions with the episode's goal given, row-major `[transitions][COND_DIM]`.
    pub conditions: Vec<f32>,
    /// Achieved positions in network units, per episode in order.
    positions: Vec<[f32; GOAL_DIM]>,
    futures: Vec<TransitionFuture>,
    /// Achieved positions (network units) and desired goals (network units) and rewards of
    /// every transition, for the reward model.
    pub rewards: Vec<RewardSample>,
}

/// One reward observation of the data: `r` at achieved position `x` for goal `g`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RewardSample {
    /// Achieved position `phi(s_{t+1})`, network units.
    pub x: [f32; GOAL_DIM],
    /// The episode's desired goal, network units.
    pub goal: [f32; GOAL_DIM],
    /// The recorded reward.
    pub reward: f32,
}

impl OccupancyData {
    /// Prepares `dataset`.
    pub fn new(dataset: &Dataset) -> crate::Result<Self> {
        let normaliser = Normaliser::fit(dataset)?;
        let mut conditions = Vec::new();
        let mut positions = Vec::new();
        let mut futures = Vec::new();
        let mut rewards = Vec::new();
        for episode in &dataset.episodes {
            let n = episode.steps.len();
            let first = positions.len();
            let history: Vec<[f32; OBS_DIM]> =
                episode.steps.iter().map(|s| s.observation).collect();
            let goal = normaliser.position_to_unit(episode.desired_goal);
            for (t, step) in episode.steps.iter().enumerate() {
                let start = t.saturating_sub(CONTEXT_STATES);
                conditions.extend(normaliser.condition(
                    &history[start..=t],
                    &step.action,
                    Some(episode.desired_goal),
                ));
                let x = normaliser.position_to_unit(step.achieved_goal);
                positions.push(x);
                futures.push(TransitionFuture {
                    first: first + t,
                    remaining: n - t,
                    terminated: episode.terminated,
                });
                rewards.push(RewardSample {
                    x,
                    goal,
                    reward: step.reward,
                });
            }
        }
        if futures.is_empty() {
            return Err(TrainerError::BadDataset("it has no transitions".into()));
        }
        Ok(OccupancyData {
            normaliser,
            conditions,
            positions,
            futures,
            rewards,
        })
    }

    /// Number of transitions.
    pub fn len(&self) -> usize {
        self.futures.len()
    }

    /// Always false: construction rejects empty data.
    pub fn is_empty(&self) -> bool {
        self.futures.is_empty()
    }

    /// The condition of transition `i`.
    pub fn condition(&self, i: usize) -> &[f32] {
        &self.conditions[i * COND_DIM..(i + 1) * COND_DIM]
    }

    /// A Monte Carlo sample `x_0 ~ d(. | s_i, a_i)` of transition `i`'s discounted occupancy,
    /// network units (see the module docs for episode ends).
    pub fn sample_future(&self, i: usize, gamma: f32, rng: &mut impl Rng) -> [f32; GOAL_DIM] {
        let future = self.futures[i];
        let u: f64 = rng.random();
        let gamma = f64::from(gamma);
        let k = if future.terminated {
            geometric_offset(u, gamma, None)
        } else {
            geometric_offset(u, gamma, Some(future.remaining))
        };
        let k = k.min(future.remaining);
        self.positions[future.first + k - 1]
    }
}

/// The offset `k >= 1` at quantile `u in [0, 1)` of `Geometric(1 - gamma)`, conditioned on
/// `k <= limit` when a limit is given. (Without a limit, an offset past the episode's end
/// reads as its terminal state in the caller.)
pub fn geometric_offset(u: f64, gamma: f64, limit: Option<usize>) -> usize {
    // P(k <= j) = 1 - gamma^j; conditioned on k <= m it is (1 - gamma^j) / (1 - gamma^m).
    let mass = limit.map_or(1.0, |m| 1.0 - gamma.powi(m as i32));
    let k = ((1.0 - u * mass).ln() / gamma.ln()).floor() + 1.0;
    let k = if k.is_finite() {
        k.max(1.0) as usize
    } else {
        usize::MAX
    };
    limit.map_or(k, |m| k.min(m))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dvf::testdata::line_dataset;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn geometric_offsets_have_the_geometric_law() {
        let gamma = 0.95;
        let n = 200_000;
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut hist = [0usize; 6];
        let mut sum = 0.0;
        for _ in 0..n {
            let k = geometric_offset(rng.random(), gamma, None);
            sum += k as f64;
            if k <= 5 {
                hist[k] += 1;
            }
        }
        // Mean 1 / (1 - gamma) = 20; the standard error of the mean is sqrt(gamma)/(1-gamma)/sqrt(n) ~ 0.044.
        assert!(
            (sum / n as f64 - 20.0).abs() < 0.25,
            "mean {}",
            sum / n as f64
        );
        for (k, &count) in hist.iter().enumerate().skip(1) {
            let p = (1.0 - gamma) * gamma.powi(k as i32 - 1);
            let got = count as f64 / n as f64;
            assert!((got - p).abs() < 0.003, "P(k = {k}) = {got}, want {p}");
        }
    }

    #[test]
    fn truncated_offsets_stay_in_the_episode_with_the_conditioned_law() {
        let gamma = 0.9;
        let m = 3;
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut hist = [0usize; 4];
        let n = 100_000;
        for _ in 0..n {
            let k = geometric_offset(rng.random(), gamma, Some(m));
            assert!((1..=m).contains(&k));
            hist[k] += 1;
        }
        let norm = 1.0 - gamma.powi(m as i32);
        for (k, &count) in hist.iter().enumerate().skip(1) {
            let p = (1.0 - gamma) * gamma.powi(k as i32 - 1) / norm;
            let got = count as f64 / n as f64;
            assert!((got - p).abs() < 0.005, "P(k = {k}) = {got}, want {p}");
        }
    }

    #[test]
    fn terminated_futures_stay_at_the_terminal_state_and_truncated_ones_inside() {
        // Two episodes along x: the first terminated after 3 steps, the second truncated after 3.
        let dataset = line_dataset(&[(3, true), (3, false)]);
        let data = OccupancyData::new(&dataset).unwrap();
        let terminal = data
            .normaliser
            .position_to_unit(dataset.episodes[0].steps[2].achieved_goal);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (mut at_end, mut draws) = (0, 20_000);
        for _ in 0..draws {
            // Last transition of the terminated episode: every future is the terminal state.
            assert_eq!(data.sample_future(2, 0.95, &mut rng), terminal);
            // Transition 0 of the terminated episode reaches the end with P(k >= 3) = gamma^2.
            if data.sample_future(0, 0.95, &mut rng) == terminal {
                at_end += 1;
            }
        }
        let p = at_end as f64 / draws as f64;
        assert!((p - 0.9025).abs() < 0.01, "P(end) = {p}");
        // Last transition of the truncated episode: only phi(s_n) is known.
        let last = data
            .normaliser
            .position_to_unit(dataset.episodes[1].steps[2].achieved_goal);
        draws = 100;
        for _ in 0..draws {
            assert_eq!(data.sample_future(5, 0.95, &mut rng), last);
        }
    }

    #[test]
    fn conditions_pad_the_context_at_episode_start() {
        let dataset = line_dataset(&[(6, true)]);
        let data = OccupancyData::new(&dataset).unwrap();
        let norm = &data.normaliser;
        let obs = |t: usize| norm.observation(&dataset.episodes[0].steps[t].observation);
        let ctx = |c: &[f32], back: usize| {
            let at = OBS_DIM + ACTION_DIM + (back - 1) * OBS_DIM;
            c[at..at + OBS_DIM].to_vec()
        };
        let c1 = data.condition(1);
        assert_eq!(&c1[..OBS_DIM], &obs(1));
        assert_eq!(ctx(c1, 1), obs(0));
        assert_eq!(ctx(c1, 4), obs(0), "padded with the first state");
        let c5 = data.condition(5);
        assert_eq!(ctx(c5, 1), obs(4));
        assert_eq!(ctx(c5, 4), obs(1));
        assert_eq!(
            &c5[OBS_DIM..OBS_DIM + ACTION_DIM],
            &dataset.episodes[0].steps[5].action
        );
    }

    #[test]
    fn conditions_carry_the_goal_or_hide_it() {
        let dataset = line_dataset(&[(4, true)]);
        let data = OccupancyData::new(&dataset).unwrap();
        let norm = &data.normaliser;
        let goal = dataset.episodes[0].desired_goal;
        let c = data.condition(2);
        assert_eq!(&c[GOAL_AT..GOAL_FLAG_AT], &norm.position_to_unit(goal));
        assert_eq!(c[GOAL_FLAG_AT], 1.0);
        let step = &dataset.episodes[0].steps[2];
        let history: Vec<_> = dataset.episodes[0].steps[..=2]
            .iter()
            .map(|s| s.observation)
            .collect();
        let hidden = norm.condition(&history, &step.action, None);
        let mut masked = c.to_vec();
        hide_goal(&mut masked);
        assert_eq!(masked, hidden);
        assert!(hidden[GOAL_AT..].iter().all(|&v| v == 0.0));
        assert_eq!(&hidden[..GOAL_AT], &c[..GOAL_AT]);
    }

    #[test]
    fn positions_round_trip_through_network_units() {
        let dataset = line_dataset(&[(4, true)]);
        let norm = Normaliser::fit(&dataset).unwrap();
        let p = [0.03, -0.1, 0.2];
        let back = norm.position_from_unit(norm.position_to_unit(p));
        for i in 0..3 {
            assert!((back[i] - p[i]).abs() < 1e-6);
        }
        // The goal range lies strictly inside the unit box.
        for corner in [dataset.meta.goal_range.0, dataset.meta.goal_range.1] {
            assert!(norm.position_to_unit(corner).iter().all(|v| v.abs() < 1.0));
        }
    }
}
