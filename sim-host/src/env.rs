//! The gym-like Panda reach environment (`docs/method.md`).
//!
//! ```
//! use microvalue_sim::env::{EnvConfig, ReachEnv};
//! use microvalue_sim::scenario::Scenario;
//!
//! let mut env = ReachEnv::new(EnvConfig::default(), Scenario::Reach);
//! let first = env.reset(7);
//! let step = env.step([0.0, 0.0, 1.0]); // up
//! assert!(step.observation.achieved_goal[2] > first.achieved_goal[2]);
//! assert!(!step.terminated && !step.truncated);
//! ```
use glam::DVec3;
use microvalue_model::widths::fixed;
use microvalue_runtime::task::{RegionSet, TaskExpr};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::arm::{ArmState, PandaArm, ServoGains};
use crate::panda::{self, IkSettings, JOINTS};
use crate::scenario::{self, Scenario};

/// A continuous action: TCP displacement in units of [`EnvConfig::action_scale`], in [-1, 1]^3.
pub type Action = [f32; 3];

/// `values` as a Panda action, or the error of a model whose actions have another width.
pub fn panda_action(values: &[f32]) -> Result<Action, String> {
    Action::try_from(values).map_err(|_| {
        format!(
            "the model's actions have {} values; the Panda takes 3",
            values.len()
        )
    })
}

/// Sparse or dense reward.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RewardKind {
    /// -1 until success, then 0.
    #[default]
    Sparse,
    /// Minus the distance to the goal (reach) or to the nearest region that satisfies the task.
    Dense,
}

/// Settings of the environment; the defaults are the method's (`docs/method.md`).
#[derive(Clone, Debug)]
pub struct EnvConfig {
    /// Success distance in metres.
    pub success_distance: f32,
    /// Actions before truncation.
    pub max_episode_steps: u32,
    /// TCP displacement per unit action, metres.
    pub action_scale: f32,
    /// Reward shape.
    pub reward: RewardKind,
    /// Joint servo gains.
    pub gains: ServoGains,
    /// Inverse kinematics settings used for every action.
    pub ik: IkSettings,
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            success_distance: 0.05,
            max_episode_steps: 50,
            action_scale: 0.05,
            reward: RewardKind::Sparse,
            gains: ServoGains::default(),
            ik: IkSettings::default(),
        }
    }
}

/// What the agent sees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation {
    /// TCP position (3) and linear velocity (3), world frame.
    pub observation: [f32; 6],
    /// The TCP position, phi(s).
    pub achieved_goal: [f32; 3],
    /// The episode's goal (reach) or the centre of the episode's target region.
    pub desired_goal: [f32; 3],
    /// Joint angles, rad.
    pub joint_positions: [f32; JOINTS],
    /// Joint rates, rad/s.
    pub joint_velocities: [f32; JOINTS],
}

/// Extra facts about a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepInfo {
    /// The episode succeeded on this step.
    pub is_success: bool,
    /// Distance from the TCP to the desired goal.
    pub distance: f32,
    /// The region the TCP entered on this step (multi-goal scenarios).
    pub region_entered: Option<u8>,
}

/// The result of [`ReachEnv::step`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    /// Observation after the action.
    pub observation: Observation,
    /// Reward of the transition.
    pub reward: f32,
    /// The episode reached an absorbing state.
    pub terminated: bool,
    /// The episode hit the time limit.
    pub truncated: bool,
    /// Extra facts.
    pub info: StepInfo,
}

/// Everything that determines the future of an episode: restoring it and
/// applying the same actions reproduces the same trajectory bit for bit.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SimState {
    /// Joint angles and rates.
    pub arm: ArmState,
    /// Joint targets the servos last tracked.
    pub motor_targets: [f32; JOINTS],
    /// Actions taken so far in the episode.
    pub steps: u32,
    /// The desired goal.
    pub goal: [f32; 3],
    /// Index of the target region the goal is the centre of (multi-goal scenarios).
    pub goal_region: Option<u8>,
}

/// The Panda reach environment.
pub struct ReachEnv {
    config: EnvConfig,
    scenario: Scenario,
    task: Option<TaskExpr>,
    arm: PandaArm,
    state: SimState,
}

impl ReachEnv {
    /// An environment for `scenario`, at the neutral pose until [`Self::reset`].
    pub fn new(config: EnvConfig, scenario: Scenario) -> Self {
        let arm_state = ArmState {
            positions: panda::NEUTRAL.map(|v| v as f32),
            velocities: [0.0; JOINTS],
        };
        let arm = PandaArm::new(&arm_state, config.gains);
        let goal = arm.tcp_position();
        Self {
            config,
            scenario,
            task: None,
            arm,
            state: SimState {
                arm: arm_state,
                motor_targets: arm_state.positions,
                steps: 0,
                goal,
                goal_region: None,
            },
        }
    }

    /// The configuration.
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// In a multi-goal scenario, the task that decides success and reward. Without
    /// one (`None`, the default), the episode's target region alone is a success.
    pub fn set_task(&mut self, task: Option<TaskExpr>) {
        self.task = task;
    }

    /// Starts an episode drawn from `seed`.
    ///
    /// Reach: the neutral pose and a goal uniform in the goal range. Regions: a
    /// target region drawn uniformly (the desired goal is its centre) and a start
    /// uniform in the goal range outside every region, reached from the neutral
    /// pose by inverse kinematics, at rest.
    pub fn reset(&mut self, seed: u64) -> Observation {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let neutral = panda::NEUTRAL;
        let (q, goal, goal_region) = match &self.scenario {
            Scenario::Reach => (neutral, scenario::uniform_in_goal_range(&mut rng), None),
            Scenario::Regions(regions) => {
                let index = rng.random_range(0..regions.len());
                let start = loop {
                    let p = scenario::uniform_in_goal_range(&mut rng);
                    if self.scenario.region_at(&p).is_none() {
                        break p;
                    }
                };
                let settings = IkSettings {
                    max_iterations: 200,
                    ..self.config.ik
                };
                let q = panda::inverse_kinematics(
                    &neutral,
                    to_dvec(&start),
                    panda::tool_down(),
                    &settings,
                );
                (q, fixed(&regions[index].centre), Some(index as u8))
            }
        };
        let arm = ArmState {
            positions: q.map(|v| v as f32),
            velocities: [0.0; JOINTS],
        };
        self.restore(&SimState {
            arm,
            motor_targets: arm.positions,
            steps: 0,
            goal,
            goal_region,
        });
        self.observe()
    }

    /// The full state, for [`Self::restore`].
    pub fn state(&self) -> SimState {
        self.state
    }

    /// Puts the environment in `state` (from [`Self::state`], possibly of another
    /// environment of the same configuration and scenario).
    pub fn restore(&mut self, state: &SimState) {
        self.arm = PandaArm::new(&state.arm, self.config.gains);
        self.state = *state;
    }

    /// The current observation.
    pub fn observe(&self) -> Observation {
        let arm = self.state.arm;
        let tcp = self.arm.tcp_position();
        let q = arm.positions.map(f64::from);
        let qd = arm.velocities.map(f64::from);
        let v = panda::tcp_velocity(&q, &qd);
        Observation {
            observation: [tcp[0], tcp[1], tcp[2], v.x as f32, v.y as f32, v.z as f32],
            achieved_goal: tcp,
            desired_goal: self.state.goal,
            joint_positions: arm.positions,
            joint_velocities: arm.velocities,
        }
    }

    /// Applies `action` (clipped to [-1, 1]^3; NaN counts as 0) for one control period.
    pub fn step(&mut self, action: Action) -> Step {
        let action = executed_action(action);
        // The rapier world keeps contact memory (manifolds, warm-start impulses,
        // pair order) that `SimState` does not hold; building the arm afresh from
        // the state makes every action a function of `SimState` alone, so a restored
        // episode continues bit for bit.
        self.arm = PandaArm::new(&self.state.arm, self.config.gains);
        let tcp = self.arm.tcp_position();
        let mut target: [f32; 3] =
            std::array::from_fn(|k| tcp[k] + self.config.action_scale * action[k]);
        target[2] = target[2].max(0.0);
        let q = self.state.arm.positions.map(f64::from);
        let q_target =
            panda::inverse_kinematics(&q, to_dvec(&target), panda::tool_down(), &self.config.ik)
                .map(|v| v as f32);
        self.arm.step(&q_target);
        self.state.arm = self.arm.state();
        self.state.motor_targets = q_target;
        self.state.steps += 1;

        let observation = self.observe();
        let achieved = observation.achieved_goal;
        let distance = scenario::distance(&achieved, &self.state.goal);
        let (terminated, is_success, region_entered, nearest) = match &self.scenario {
            Scenario::Reach => {
                let success = distance < self.config.success_distance;
                (success, success, None, distance)
            }
            Scenario::Regions(regions) => {
                let accepted = self.accepted_regions();
                let entered = self.scenario.region_at(&achieved);
                let success = entered.is_some_and(|r| accepted.contains(usize::from(r)));
                let nearest = regions
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| accepted.contains(*i))
                    .map(|(_, r)| scenario::distance(&r.centre, &achieved))
                    .fold(f32::INFINITY, f32::min);
                (entered.is_some(), success, entered, nearest)
            }
        };
        let reward = match self.config.reward {
            RewardKind::Sparse => {
                if is_success {
                    0.0
                } else {
                    -1.0
                }
            }
            RewardKind::Dense => -nearest,
        };
        let truncated = !terminated && self.state.steps >= self.config.max_episode_steps;
        Step {
            observation,
            reward,
            terminated,
            truncated,
            info: StepInfo {
                is_success,
                distance,
                region_entered,
            },
        }
    }

    /// The task set by [`Self::set_task`].
    pub fn task(&self) -> Option<&TaskExpr> {
        self.task.as_ref()
    }

    /// Regions whose entry counts as success now: the task's, else the episode's target
    /// region (none in reach).
    pub fn accepted_regions(&self) -> RegionSet {
        let count = self.scenario.region_list().len();
        match (&self.task, self.state.goal_region) {
            (Some(task), _) => task.regions(count),
            (None, Some(goal)) => RegionSet::single(usize::from(goal)),
            (None, None) => RegionSet::EMPTY,
        }
    }
}

fn to_dvec(p: &[f32; 3]) -> DVec3 {
    DVec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))
}

/// The action [`ReachEnv::step`] executes for `action`: clipped to [-1, 1], NaN as 0.
pub fn executed_action(action: Action) -> Action {
    action.map(|a| if a.is_nan() { 0.0 } else { a.clamp(-1.0, 1.0) })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    fn random_actions(seed: u64, n: usize) -> Vec<Action> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| std::array::from_fn(|_| rng.random_range(-1.0..=1.0)))
            .collect()
    }

    fn rollout(env: &mut ReachEnv, actions: &[Action]) -> Vec<Step> {
        actions.iter().map(|&a| env.step(a)).collect()
    }

    #[test]
    fn same_seed_gives_bit_identical_trajectories() {
        let actions = random_actions(5, 50);
        for scenario in [Scenario::Reach, Scenario::regions4(1)] {
            let mut a = ReachEnv::new(EnvConfig::default(), scenario.clone());
            let mut b = ReachEnv::new(EnvConfig::default(), scenario);
            assert_eq!(a.reset(42), b.reset(42));
            assert_eq!(rollout(&mut a, &actions), rollout(&mut b, &actions));
            assert_ne!(a.reset(43), b.reset(42));
        }
    }

    #[test]
    fn restore_then_same_actions_gives_the_same_trajectory() {
        let actions = random_actions(6, 40);
        let mut env = ReachEnv::new(EnvConfig::default(), Scenario::Reach);
        env.reset(3);
        rollout(&mut env, &actions[..15]);
        let saved = env.state();
        let continued = rollout(&mut env, &actions[15..]);

        let mut other = ReachEnv::new(EnvConfig::default(), Scenario::Reach);
        other.reset(99);
        other.step([1.0, 1.0, 1.0]);
        other.restore(&saved);
        assert_eq!(other.state(), saved);
        assert_eq!(rollout(&mut other, &actions[15..]), continued);
    }

    #[test]
    fn restore_is_exact_while_the_fingers_press_on_the_table() {
        let mut env = ReachEnv::new(EnvConfig::default(), Scenario::Reach);
        env.reset(4);
        let down = |k: usize| [0.5 * (k % 3) as f32 - 0.5, 0.3, -1.0];
        let pressing: Vec<Action> = (0..20).map(down).collect();
        let reached = rollout(&mut env, &pressing[..12]);
        let z: Vec<f32> = reached
            .iter()
            .map(|s| s.observation.achieved_goal[2])
            .collect();
        assert!(z[11] < 0.005, "{z:?}");
        let saved = env.state();
        let continued = rollout(&mut env, &pressing[12..]);
        let mut other = ReachEnv::new(EnvConfig::default(), Scenario::Reach);
        other.restore(&saved);
        assert_eq!(rollout(&mut other, &pressing[12..]), continued);
    }

    #[test]
    fn reset_reach_starts_at_neutral_with_goal_in_range() {
        let mut env = ReachEnv::new(EnvConfig::default(), Scenario::Reach);
        for seed in 0..20 {
            let obs = env.reset(seed);
            assert_eq!(obs.joint_positions, panda::NEUTRAL.map(|v| v as f32));
            for k in 0..3 {
                assert!(obs.desired_goal[k] >= scenario::GOAL_MIN[k]);
                assert!(obs.desired_goal[k] <= scenario::GOAL_MAX[k]);
            }
            assert_eq!(obs.observation[3..], [0.0; 3]);
        }
    }

    #[test]
    fn reset_regions_starts_outside_every_region() {
        let scenario = Scenario::regions4(2);
        let mut env = ReachEnv::new(EnvConfig::default(), scenario.clone());
        for seed in 0..20 {
            let obs = env.reset(seed);
            let tcp = obs.achieved_goal;
            for r in scenario.region_list() {
                assert!(scenario::distance(&r.centre, &tcp) >= r.radius, "{tcp:?}");
            }
            assert!(scenario
                .region_list()
                .iter()
                .any(|r| r.centre == obs.desired_goal));
        }
    }

    #[test]
    fn truncates_after_fifty_actions() {
        let mut env = ReachEnv::new(EnvConfig::default(), Scenario::Reach);
        let obs = env.reset(0);
        // Push away from the goal so the episode cannot succeed.
        let away: Action =
            std::array::from_fn(|k| (obs.achieved_goal[k] - obs.desired_goal[k]).signum());
        let mut steps = 0;
        loop {
            let step = env.step([away[0], away[1], 0.0]);
            steps += 1;
            assert_eq!(step.reward, -1.0);
            if step.terminated || step.truncated {
                assert!(step.truncated && !step.terminated);
                break;
            }
        }
        assert_eq!(steps, 50);
    }

    #[test]
    fn dense_reward_is_minus_distance() {
        let config = EnvConfig {
            reward: RewardKind::Dense,
            ..EnvConfig::default()
        };
        let mut env = ReachEnv::new(config, Scenario::Reach);
        env.reset(1);
        let step = env.step([0.3, -0.2, 0.1]);
        assert_eq!(step.reward, -step.info.distance);
    }
}
