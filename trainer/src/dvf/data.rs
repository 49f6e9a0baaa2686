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

use crate::TrainerError;
use microvalue_model::dataset::Dataset;
use microvalue_model::dvf::condition::{Normaliser, CONTEXT_STATES};
use microvalue_model::dvf::networks::DenoiserWidths;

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
    /// The data's discrete action table.
    pub action_table: Vec<Vec<f32>>,
    /// Conditions with the episode's goal given, row-major `[transitions][condition_dim]`.
    pub conditions: Vec<f32>,
    /// Achieved goals in network units, per episode in order, row-major `[steps][goal_dim]`.
    positions: Vec<f32>,
    futures: Vec<TransitionFuture>,
    /// Achieved positions (network units) and desired goals (network units) and rewards of
    /// every transition, for the reward model.
    pub rewards: Vec<RewardSample>,
}

/// One reward observation of the data: `r` at achieved goal `x` for goal `g`.
#[derive(Clone, Debug, PartialEq)]
pub struct RewardSample {
    /// Achieved goal `phi(s_{t+1})`, network units.
    pub x: Vec<f32>,
    /// The episode's desired goal, network units.
    pub goal: Vec<f32>,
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
            let first = futures.len();
            let history: Vec<&[f32]> = episode
                .steps
                .iter()
                .map(|s| s.observation.as_slice())
                .collect();
            let desired = &episode.desired_goal;
            let goal = normaliser.position_to_unit(desired);
            for (t, step) in episode.steps.iter().enumerate() {
                let start = t.saturating_sub(CONTEXT_STATES);
                conditions.extend(normaliser.condition(
                    &history[start..=t],
                    &step.action,
                    Some(desired),
                ));
                let x = normaliser.position_to_unit(&step.achieved_goal);
                positions.extend_from_slice(&x);
                futures.push(TransitionFuture {
                    first: first + t,
                    remaining: n - t,
                    terminated: episode.terminated,
                });
                rewards.push(RewardSample {
                    x,
                    goal: goal.clone(),
                    reward: step.reward,
                });
            }
        }
        if futures.is_empty() {
            return Err(TrainerError::BadDataset("it has no transitions".into()));
        }
        Ok(OccupancyData {
            normaliser,
            action_table: dataset.meta.action_table.clone(),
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

    /// The widths the denoiser reads and writes.
    pub fn widths(&self) -> DenoiserWidths {
        DenoiserWidths {
            goal: self.normaliser.goal_dim(),
            condition: self.normaliser.condition_dim(),
        }
    }

    /// The condition of transition `i`.
    pub fn condition(&self, i: usize) -> &[f32] {
        let width = self.normaliser.condition_dim();
        &self.conditions[i * width..(i + 1) * width]
    }

    /// A Monte Carlo sample `x_0 ~ d(. | s_i, a_i)` of transition `i`'s discounted occupancy,
    /// network units (see the module docs for episode ends).
    pub fn sample_future(&self, i: usize, gamma: f32, rng: &mut impl Rng) -> &[f32] {
        let future = self.futures[i];
        let u: f64 = rng.random();
        let gamma = f64::from(gamma);
        let k = if future.terminated {
            geometric_offset(u, gamma, None)
        } else {
            geometric_offset(u, gamma, Some(future.remaining))
        };
        let k = k.min(future.remaining);
        let (width, at) = (self.normaliser.goal_dim(), future.first + k - 1);
        &self.positions[at * width..(at + 1) * width]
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
    use microvalue_model::widths::{ACTION_DIM, OBS_DIM};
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
            .position_to_unit(&dataset.episodes[0].steps[2].achieved_goal);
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
            .position_to_unit(&dataset.episodes[1].steps[2].achieved_goal);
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
        let goal = &dataset.episodes[0].desired_goal;
        let c = data.condition(2);
        let (goal_at, flag_at) = (norm.goal_at(), norm.goal_flag_at());
        assert_eq!(&c[goal_at..flag_at], &norm.position_to_unit(goal));
        assert_eq!(c[flag_at], 1.0);
        let step = &dataset.episodes[0].steps[2];
        let history: Vec<_> = dataset.episodes[0].steps[..=2]
            .iter()
            .map(|s| s.observation.clone())
            .collect();
        let hidden = norm.condition(&history, &step.action, None);
        let mut masked = c.to_vec();
        norm.hide_goal(&mut masked);
        assert_eq!(masked, hidden);
        assert!(hidden[goal_at..].iter().all(|&v| v == 0.0));
        assert_eq!(&hidden[..goal_at], &c[..goal_at]);
    }

    #[test]
    fn positions_round_trip_through_network_units() {
        let dataset = line_dataset(&[(4, true)]);
        let norm = Normaliser::fit(&dataset).unwrap();
        let p = [0.03, -0.1, 0.2];
        let back = norm.position_from_unit(&norm.position_to_unit(&p));
        for i in 0..3 {
            assert!((back[i] - p[i]).abs() < 1e-6);
        }
        // The goal range lies strictly inside the unit box.
        for corner in [&dataset.meta.goal_range.0, &dataset.meta.goal_range.1] {
            assert!(norm.position_to_unit(corner).iter().all(|v| v.abs() < 1.0));
        }
    }
}
