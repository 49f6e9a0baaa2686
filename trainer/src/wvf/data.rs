//! The dataset seen as WVF training data: transitions, the goal buffer, normalisation and the
//! extended reward of every head.
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::{Result, TrainerError};
use microvalue_model::dataset::{Dataset, Region};
use microvalue_model::wvf::inputs::{distance, farthest_points, Head, Normaliser, Rewards};

/// The dataset flattened into transitions, with the goal buffer.
///
/// The vectors of every transition lie back to back in one array per kind (row `i` of `obs`
/// is `obs[i * O..(i + 1) * O]`): a batch draws transitions at random, and one array per kind
/// costs one cache miss per row where a vector of vectors costs two.
#[derive(Clone, Debug)]
pub struct WvfData {
    /// s_t, rows of the observation width O.
    obs: Vec<f32>,
    /// s_{t+1}, rows of O.
    next_obs: Vec<f32>,
    /// Continuous action a_t, rows of [`WvfData::action_dim`].
    action: Vec<f32>,
    /// Index of a_t in the action table.
    pub action_index: Vec<u16>,
    /// phi(s_{t+1}), rows of the goal width G.
    achieved: Vec<f32>,
    /// The goal the behaviour was heading for (its episode's desired goal), rows of G.
    desired: Vec<f32>,
    /// Observation width O.
    obs_dim: usize,
    /// Goal width G.
    goal_dim: usize,
    /// Whether s_{t+1} is absorbing (the episode terminated there).
    pub terminal: Vec<bool>,
    /// Name of the region s_{t+1} lies in, for terminal transitions of a regions scenario.
    pub region: Vec<Option<char>>,
    /// One past the last transition of each transition's episode.
    pub episode_end: Vec<usize>,
    /// The final achieved goal of each transition's episode, when it terminated.
    pub episode_goal: Vec<Option<Vec<f32>>>,
    /// Goal buffer: the terminal achieved states of the data.
    pub goals: Vec<Vec<f32>>,
    /// Region of each buffer goal (regions scenario).
    pub goal_regions: Vec<Option<char>>,
    /// The heads trained for this scenario.
    pub heads: Vec<Head>,
    /// Observation normalisation fitted on the data.
    pub normaliser: Normaliser,
    /// Reward constants.
    pub rewards: Rewards,
    /// Size of the discrete action table.
    pub actions: usize,
    /// Width of a continuous action.
    pub action_dim: usize,
    /// Target regions (regions scenario).
    pub regions: Vec<Region>,
}

/// How training goals are drawn for each sampled transition.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GoalSampling {
    /// Probability of a hindsight goal from the transition's own episode (reach: a future
    /// achieved position; regions: the episode's terminal state); otherwise a uniform draw from
    /// the goal buffer.
    pub hindsight: f32,
}

/// A sampled training batch, flattened row-major.
#[derive(Clone, Debug, Default)]
pub struct Batch {
    /// Rows of [`Normaliser::state_goal_dim`]: (s_t, g).
    pub state_goal: Vec<f32>,
    /// Rows of [`Normaliser::state_goal_dim`]: (s_{t+1}, g).
    pub next_state_goal: Vec<f32>,
    /// Rows of [`Normaliser::state_goal_dim`]: (s_t, the goal the behaviour was heading
    /// for), the input of a goal-conditioned behaviour model.
    pub behaviour_state_goal: Vec<f32>,
    /// Rows of the observation width: normalised s_t.
    pub obs: Vec<f32>,
    /// Rows of the observation width: normalised s_{t+1}.
    pub next_obs: Vec<f32>,
    /// Action table index of each row.
    pub action_index: Vec<i64>,
    /// Rows of the action width: continuous actions.
    pub action: Vec<f32>,
    /// Rows of `heads`: extended reward of each head.
    pub reward: Vec<f32>,
    /// Rows of `heads`: gamma when s_{t+1} continues the episode for that goal, else 0.
    pub discount: Vec<f32>,
}

impl WvfData {
    /// Flattens `dataset` for discount `gamma`; fails if it has no transitions or no terminal
    /// states.
    pub fn new(dataset: &Dataset, gamma: f32) -> Result<Self> {
        let goal_in_observation = dataset.meta.goal_indices("the WVF learners")?;
        let regions = &dataset.meta.regions;
        let heads: Vec<Head> = if regions.is_empty() {
            vec![Head::Reach]
        } else {
            regions
                .iter()
                .map(|r| Head::Region(r.name))
                .chain([Head::Sup, Head::Inf])
                .collect()
        };
        let actions = dataset.meta.action_table.len();
        if actions == 0 {
            return Err(TrainerError::BadDataset("the action table is empty".into()));
        }
        let widths = (
            dataset.meta.observation_dim(),
            dataset.meta.goal_dim(),
            dataset.meta.action_dim(),
        );
        let mut data = WvfData {
            obs: vec![],
            next_obs: vec![],
            action: vec![],
            action_index: vec![],
            achieved: vec![],
            desired: vec![],
            obs_dim: widths.0,
            goal_dim: widths.1,
            terminal: vec![],
            region: vec![],
            episode_end: vec![],
            episode_goal: vec![],
            goals: vec![],
            goal_regions: vec![],
            heads,
            normaliser: Normaliser::fit(&[], 0, Vec::new()),
            rewards: Rewards::for_dataset(dataset, gamma),
            actions,
            action_dim: widths.2,
            regions: regions.clone(),
        };
        for (e, episode) in dataset.episodes.iter().enumerate() {
            let n = episode.steps.len();
            if n == 0 {
                continue;
            }
            let start = data.len();
            let region_name = match episode.region_entered {
                Some(i) => Some(regions.get(i as usize).map(|r| r.name).ok_or_else(|| {
                    TrainerError::BadDataset(format!(
                        "episode {e} entered region {i} of {}",
                        regions.len()
                    ))
                })?),
                None => None,
            };
            let final_goal = episode
                .terminated
                .then(|| episode.steps[n - 1].achieved_goal.clone());
            for (t, step) in episode.steps.iter().enumerate() {
                if step.action_index as usize >= actions {
                    return Err(TrainerError::BadDataset(format!(
                        "episode {e} step {t}: action index {} outside the table of {actions}",
                        step.action_index
                    )));
                }
                let last = t + 1 == n;
                let next = if last {
                    &episode.final_observation
                } else {
                    &episode.steps[t + 1].observation
                };
                let vectors = [
                    (&mut data.obs, &step.observation, widths.0),
                    (&mut data.next_obs, next, widths.0),
                    (&mut data.action, &step.action, widths.2),
                    (&mut data.achieved, &step.achieved_goal, widths.1),
                    (&mut data.desired, &episode.desired_goal, widths.1),
                ];
                for (rows, vector, width) in vectors {
                    if vector.len() != width {
                        return Err(TrainerError::BadDataset(format!(
                            "episode {e} step {t}: a vector of {} numbers where the dataset's \
                             widths (observation, goal, action) are {widths:?}",
                            vector.len()
                        )));
                    }
                    rows.extend_from_slice(vector);
                }
                data.action_index.push(step.action_index);
                let terminal = last && episode.terminated;
                data.terminal.push(terminal);
                data.region.push(if terminal { region_name } else { None });
                data.episode_goal.push(final_goal.clone());
            }
            data.episode_end.extend(std::iter::repeat_n(start + n, n));
            if let Some(goal) = final_goal {
                data.goals.push(goal);
                data.goal_regions.push(region_name);
            }
        }
        if data.is_empty() {
            return Err(TrainerError::BadDataset("no transitions".into()));
        }
        if data.goals.is_empty() {
            return Err(TrainerError::BadDataset(
                "no episode terminated, so the goal buffer is empty".into(),
            ));
        }
        data.normaliser = Normaliser::fit(&data.obs, data.obs_dim, goal_in_observation);
        Ok(data)
    }

    /// Number of transitions.
    pub fn len(&self) -> usize {
        self.action_index.len()
    }

    /// Whether there are no transitions (never true for a constructed value).
    pub fn is_empty(&self) -> bool {
        self.action_index.is_empty()
    }

    fn is_regions(&self) -> bool {
        !matches!(self.heads[..], [Head::Reach])
    }

    /// The region a goal of the buffer lies in.
    fn region_of(&self, goal: &[f32]) -> Option<char> {
        self.regions
            .iter()
            .find(|r| distance(&r.centre, goal) <= r.radius + 1e-4)
            .map(|r| r.name)
    }

    /// Draws a training goal for transition `i`.
    fn sample_goal(&self, i: usize, sampling: GoalSampling, rng: &mut impl Rng) -> &[f32] {
        if rng.random::<f32>() < sampling.hindsight {
            if self.is_regions() {
                if let Some(goal) = &self.episode_goal[i] {
                    return goal;
                }
            } else {
                return row(
                    &self.achieved,
                    self.goal_dim,
                    rng.random_range(i..self.episode_end[i]),
                );
            }
        }
        &self.goals[rng.random_range(0..self.goals.len())]
    }

    /// Extended reward and discount of transition `i` under goal `goal`, for every head.
    ///
    /// Reach: termination depends on the goal (the episode stops when the tool is within the
    /// success distance of it), so reaching `goal` is terminal with R_MAX, and the data's stops
    /// at other episodes' goals are not terminal for `goal` (the simulator would have gone on):
    /// they bootstrap from s_{t+1} like any step. Regions: the regions are absorbing whatever
    /// the goal, and phi(s) of an absorbing state is the region it lies in (two entry points of
    /// one sphere can be 0.1 m apart, points of two regions 0.02 m): ending in `goal`'s region
    /// gives the head's terminal reward, ending in another R_bar_MIN.
    fn extended_reward(
        &self,
        i: usize,
        goal: &[f32],
        gamma: f32,
        reward: &mut Vec<f32>,
        discount: &mut Vec<f32>,
    ) {
        let r = &self.rewards;
        let at_goal = if self.is_regions() {
            self.terminal[i] && self.region[i].is_some() && self.region[i] == self.region_of(goal)
        } else {
            distance(row(&self.achieved, self.goal_dim, i), goal) < r.goal_tolerance
        };
        let terminal = if self.is_regions() {
            self.terminal[i]
        } else {
            at_goal
        };
        for &head in &self.heads {
            if !terminal {
                reward.push(r.step);
                discount.push(gamma);
            } else if at_goal {
                reward.push(r.terminal(head, self.region[i]));
                discount.push(0.0);
            } else {
                reward.push(r.r_bar_min);
                discount.push(0.0);
            }
        }
    }

    /// Samples `size` transitions with goals.
    pub fn sample(
        &self,
        size: usize,
        sampling: GoalSampling,
        gamma: f32,
        rng: &mut impl Rng,
    ) -> Batch {
        let mut batch = Batch::default();
        for _ in 0..size {
            let i = rng.random_range(0..self.len());
            let goal = self.sample_goal(i, sampling, rng);
            let norm = &self.normaliser;
            let obs = row(&self.obs, self.obs_dim, i);
            let next_obs = row(&self.next_obs, self.obs_dim, i);
            norm.push_state_goal(obs, goal, &mut batch.state_goal);
            norm.push_state_goal(next_obs, goal, &mut batch.next_state_goal);
            let desired = row(&self.desired, self.goal_dim, i);
            norm.push_state_goal(obs, desired, &mut batch.behaviour_state_goal);
            norm.push_observation(obs, &mut batch.obs);
            norm.push_observation(next_obs, &mut batch.next_obs);
            batch.action_index.push(self.action_index[i] as i64);
            batch
                .action
                .extend_from_slice(row(&self.action, self.action_dim, i));
            self.extended_reward(i, goal, gamma, &mut batch.reward, &mut batch.discount);
        }
        batch
    }

    /// A goal set for acting in the regions scenario: up to `per_region` buffer goals of each
    /// region, spread out by farthest-point selection (deterministic: it starts from the buffer
    /// goal nearest the mean of the region's goals, the representative when `per_region` is 1).
    pub fn goal_set(&self, per_region: usize) -> Vec<Vec<f32>> {
        let mut names: Vec<char> = self.goal_regions.iter().flatten().copied().collect();
        names.sort_unstable();
        names.dedup();
        let mut set = Vec::new();
        for name in names {
            let members: Vec<Vec<f32>> = self
                .goals
                .iter()
                .zip(&self.goal_regions)
                .filter(|(_, r)| **r == Some(name))
                .map(|(g, _)| g.clone())
                .collect();
            set.extend(farthest_points(&members, per_region));
        }
        set
    }
}

/// Row `i` of `rows`, `width` numbers each.
fn row(rows: &[f32], width: usize, i: usize) -> &[f32] {
    &rows[i * width..(i + 1) * width]
}
