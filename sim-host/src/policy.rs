//! The `Policy` interface the evaluator drives, and the behaviour policies
//! that collect data: oracle, uniform random, noisy scripted reacher, mixed.
use microvalue_model::dataset::Region;
use microvalue_model::widths::fixed;
use microvalue_runtime::task::TaskExpr;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::env::{Action, Observation};
use crate::scenario;

/// What the controller is asked to achieve.
#[derive(Clone, Debug, PartialEq)]
pub enum TaskSpec {
    /// Reach the observation's desired goal.
    Reach,
    /// End the episode in a region that satisfies `task`.
    Regions {
        /// The scenario's regions.
        regions: Vec<Region>,
        /// The task over their names (boxed: an expression is a few hundred bytes).
        task: Box<TaskExpr>,
    },
}

/// Anything that chooses actions: behaviour policies now, trained models and the
/// microcontroller runtime later.
pub trait Policy {
    /// Called before each episode with a seed for the controller's own randomness.
    fn reset(&mut self, seed: u64);
    /// The action for observation `obs` under `task`.
    fn act(&mut self, obs: &Observation, task: &TaskSpec) -> Action;
}

/// The 27 points of {-1, 0, 1}^3; entry `9 (x+1) + 3 (y+1) + (z+1)`.
pub fn action_table() -> Vec<[f32; 3]> {
    microvalue_runtime::format::GRID_ACTIONS.to_vec()
}

/// Index of the entry of [`action_table`] nearest to `action` (the table is a
/// product grid, so rounding each coordinate finds the Euclidean nearest).
pub fn nearest_table_index(action: &Action) -> u8 {
    let digit = |a: f32| (a.clamp(-1.0, 1.0).round() + 1.0) as u8;
    9 * digit(action[0]) + 3 * digit(action[1]) + digit(action[2])
}

/// Straight line, full speed, to the goal: the observation's desired goal (reach),
/// or the nearest region centre that satisfies the task.
#[derive(Clone, Debug, Default)]
pub struct Oracle;

impl Policy for Oracle {
    fn reset(&mut self, _seed: u64) {}

    fn act(&mut self, obs: &Observation, task: &TaskSpec) -> Action {
        match target_for(obs, task) {
            Some(target) => proportional(&obs.achieved_goal, &target, 1.0),
            None => [0.0; 3],
        }
    }
}

/// The oracle's target under `task`, if any region satisfies it.
fn target_for(obs: &Observation, task: &TaskSpec) -> Option<[f32; 3]> {
    match task {
        TaskSpec::Reach => Some(obs.desired_goal),
        TaskSpec::Regions { regions, task } => {
            let accepted = task.regions(regions.len());
            regions
                .iter()
                .enumerate()
                .filter(|(i, _)| accepted.contains(*i))
                .map(|(_, r)| fixed(&r.centre))
                .min_by(|a, b| {
                    scenario::distance(a, &obs.achieved_goal)
                        .total_cmp(&scenario::distance(b, &obs.achieved_goal))
                })
        }
    }
}

/// `gain * (target - position) / 0.05`, clipped to [-1, 1]: with gain 1 the TCP
/// target lands on the goal whenever it is within one action's reach.
fn proportional(position: &[f32; 3], target: &[f32; 3], gain: f32) -> Action {
    std::array::from_fn(|k| (gain * (target[k] - position[k]) / 0.05).clamp(-1.0, 1.0))
}

/// Uniform continuous actions in [-1, 1]^3.
#[derive(Clone, Debug)]
pub struct RandomPolicy {
    rng: ChaCha8Rng,
}

impl RandomPolicy {
    /// A random controller (seeded again by every `reset`).
    pub fn new() -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(0),
        }
    }
}

impl Default for RandomPolicy {
    fn default() -> Self {
        Self::new()
    }
}

impl Policy for RandomPolicy {
    fn reset(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }

    fn act(&mut self, _obs: &Observation, _task: &TaskSpec) -> Action {
        std::array::from_fn(|_| self.rng.random_range(-1.0..=1.0))
    }
}

/// Settings of the noisy scripted reacher.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoisyReacherSettings {
    /// Proportional gain (1: aim the TCP target at the goal).
    pub gain: f32,
    /// Standard deviation of the Gaussian noise added to each action component.
    pub noise_std: f32,
    /// Probability of a uniform random action instead.
    pub epsilon: f64,
}

impl Default for NoisyReacherSettings {
    fn default() -> Self {
        Self {
            gain: 1.0,
            noise_std: 0.3,
            epsilon: 0.2,
        }
    }
}

/// Proportional control toward the episode's desired goal (a behaviour agent
/// trained for that one goal), with Gaussian noise and epsilon-random actions,
/// quantised to the nearest entry of [`action_table`], which is what it executes.
#[derive(Clone, Debug)]
pub struct NoisyReacher {
    settings: NoisyReacherSettings,
    rng: ChaCha8Rng,
}

impl NoisyReacher {
    /// A noisy reacher with `settings`.
    pub fn new(settings: NoisyReacherSettings) -> Self {
        Self {
            settings,
            rng: ChaCha8Rng::seed_from_u64(0),
        }
    }
}

impl Policy for NoisyReacher {
    fn reset(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }

    fn act(&mut self, obs: &Observation, _task: &TaskSpec) -> Action {
        let s = self.settings;
        let raw: Action = if self.rng.random_bool(s.epsilon) {
            std::array::from_fn(|_| self.rng.random_range(-1.0..=1.0))
        } else {
            let noise = Normal::new(0.0, s.noise_std).expect("noise_std is finite and >= 0");
            let p = proportional(&obs.achieved_goal, &obs.desired_goal, s.gain);
            std::array::from_fn(|k| p[k] + noise.sample(&mut self.rng))
        };
        action_table()[usize::from(nearest_table_index(&raw))]
    }
}

/// Each episode, a noisy reacher or a random controller, half each.
#[derive(Clone, Debug)]
pub struct Mixed {
    noisy: NoisyReacher,
    random: RandomPolicy,
    use_noisy: bool,
}

impl Mixed {
    /// A mixture of a noisy reacher with `settings` and uniform random actions.
    pub fn new(settings: NoisyReacherSettings) -> Self {
        Self {
            noisy: NoisyReacher::new(settings),
            random: RandomPolicy::new(),
            use_noisy: true,
        }
    }
}

impl Policy for Mixed {
    fn reset(&mut self, seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        self.use_noisy = rng.random_bool(0.5);
        let inner = rng.random();
        self.noisy.reset(inner);
        self.random.reset(inner);
    }

    fn act(&mut self, obs: &Observation, task: &TaskSpec) -> Action {
        if self.use_noisy {
            self.noisy.act(obs, task)
        } else {
            self.random.act(obs, task)
        }
    }
}

/// The built-in controllers, by the names datasets record and the command line takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BehaviourKind {
    /// Straight line to the goal.
    Oracle,
    /// Uniform random continuous actions.
    Random,
    /// Noisy scripted reacher on the 27-action table.
    Noisy,
    /// Noisy or random, drawn per episode.
    Mixed,
}

impl BehaviourKind {
    /// Every kind, in the order `--help` lists them.
    pub const ALL: [Self; 4] = [Self::Oracle, Self::Random, Self::Noisy, Self::Mixed];

    /// The kind whose [`name`](Self::name) is `name`.
    pub fn by_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|kind| kind.name() == name)
    }

    /// A fresh controller of this kind with default settings.
    pub fn build(self) -> Box<dyn Policy> {
        match self {
            Self::Oracle => Box::new(Oracle),
            Self::Random => Box::new(RandomPolicy::new()),
            Self::Noisy => Box::new(NoisyReacher::new(NoisyReacherSettings::default())),
            Self::Mixed => Box::new(Mixed::new(NoisyReacherSettings::default())),
        }
    }

    /// The name recorded in datasets.
    pub fn name(self) -> &'static str {
        match self {
            Self::Oracle => "oracle",
            Self::Random => "random",
            Self::Noisy => "noisy",
            Self::Mixed => "mixed",
        }
    }
}

impl Policy for Box<dyn Policy> {
    fn reset(&mut self, seed: u64) {
        (**self).reset(seed);
    }
    fn act(&mut self, obs: &Observation, task: &TaskSpec) -> Action {
        (**self).act(obs, task)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs_at(p: [f32; 3], goal: [f32; 3]) -> Observation {
        Observation {
            observation: [p[0], p[1], p[2], 0.0, 0.0, 0.0],
            achieved_goal: p,
            desired_goal: goal,
            joint_positions: [0.0; 7],
            joint_velocities: [0.0; 7],
        }
    }

    #[test]
    fn table_indices_round_trip() {
        let table = action_table();
        assert_eq!(table.len(), 27);
        assert_eq!(table[13], [0.0, 0.0, 0.0]);
        for (i, a) in table.iter().enumerate() {
            assert_eq!(usize::from(nearest_table_index(a)), i);
        }
        assert_eq!(nearest_table_index(&[0.49, -0.51, 7.0]), 9 + 2);
    }

    #[test]
    fn oracle_aims_at_goal_and_nearest_accepted_region() {
        let obs = obs_at([0.0, 0.0, 0.1], [0.01, -0.2, 0.1]);
        let a = Oracle.act(&obs, &TaskSpec::Reach);
        assert!(
            (a[0] - 0.2).abs() < 1e-6 && a[1] == -1.0 && a[2] == 0.0,
            "{a:?}"
        );
        let region = |name, centre: [f32; 3]| Region {
            name,
            centre: Vec::from(centre),
            radius: 0.05,
        };
        let regions = vec![
            region('A', [0.0, 0.0, 0.0]),
            region('B', [0.0, 0.0, 0.3]),
            region('C', [0.0, 0.0, 0.15]),
        ];
        let spec = |t: &str| TaskSpec::Regions {
            regions: regions.clone(),
            task: Box::new(t.parse().unwrap()),
        };
        assert_eq!(Oracle.act(&obs, &spec("A|B")), [0.0, 0.0, -1.0]);
        assert_eq!(Oracle.act(&obs, &spec("!A")), [0.0, 0.0, 1.0]);
        assert_eq!(Oracle.act(&obs, &spec("A&B")), [0.0; 3]);
    }

    #[test]
    fn noisy_reacher_executes_table_actions_and_mostly_heads_to_goal() {
        let mut noisy = NoisyReacher::new(NoisyReacherSettings::default());
        noisy.reset(1);
        let obs = obs_at([0.0, 0.0, 0.1], [0.2, 0.0, 0.1]);
        let table = action_table();
        let mut toward = 0;
        for _ in 0..1000 {
            let a = noisy.act(&obs, &TaskSpec::Reach);
            assert!(table.contains(&a));
            toward += usize::from(a[0] == 1.0);
        }
        // 80% proportional (x saturates at +1; noise 0.3 rarely pulls it under 0.5),
        // 20% uniform (a third of which rounds to +1).
        assert!((800..960).contains(&toward), "{toward}");
    }

    #[test]
    fn random_is_uniform_in_the_box_and_reseeds() {
        let mut random = RandomPolicy::new();
        random.reset(3);
        let obs = obs_at([0.0; 3], [0.0; 3]);
        let first: Vec<Action> = (0..500)
            .map(|_| random.act(&obs, &TaskSpec::Reach))
            .collect();
        assert!(first.iter().flatten().all(|a| (-1.0..=1.0).contains(a)));
        let mean = first.iter().flatten().sum::<f32>() / 1500.0;
        assert!(mean.abs() < 0.05, "{mean}");
        random.reset(3);
        assert_eq!(random.act(&obs, &TaskSpec::Reach), first[0]);
    }
}
