//! A second task, of other widths than the Panda's: a puck on a table reaching goals in the
//! plane. The puck is a rapier3d ball locked to the table's plane (it translates in x and y,
//! never turns), inside four walls; an action from the 3 x 3 table {-1, 0, 1}^2 sets the
//! velocity its drive servos towards. Observation `[x, y, vx, vy]` (m, m/s), goal `[x, y]`
//! (m), the achieved goal being the observation's first two values; success within 5 cm.
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;
use rayon::prelude::*;

use microvalue_model::dataset::{Dataset, DatasetMeta, Dimension, Dimensions, Episode, Step};
use microvalue_model::wvf::inputs::distance;

use crate::collect::episode_seeds;
use crate::evaluate::EpisodeOutcome;

/// Half the side of the square inside the walls (m).
pub const ARENA: f32 = 0.5;
/// Goals and starts are drawn from `[-GOAL_RANGE, GOAL_RANGE]^2` (m).
pub const GOAL_RANGE: f32 = 0.4;
/// Speed of a unit action (m/s).
pub const SPEED: f32 = 0.5;
/// Control period (s).
pub const CONTROL_DT: f32 = 0.05;
/// Physics steps per control period.
const SUBSTEPS: usize = 5;
/// Rate (1/s) at which the drive pulls the puck's velocity to the commanded one: a time
/// constant of 2.5 physics steps, so the puck lags its command by about half a period.
const DRIVE_RATE: f32 = 80.0;
/// Radius of the puck (m).
const PUCK_RADIUS: f32 = 0.02;
/// Distance within which a goal is reached (m).
pub const SUCCESS_DISTANCE: f32 = 0.05;
/// Longest episode, in actions.
pub const MAX_STEPS: u32 = 60;
/// Starts are at least this far from the goal (m), so that no episode is won at reset.
const MIN_START_DISTANCE: f32 = 0.1;

/// The 9 actions {-1, 0, 1}^2, x slowest.
pub fn action_table() -> Vec<Vec<f32>> {
    (0..9)
        .map(|i| vec![(i / 3) as f32 - 1.0, (i % 3) as f32 - 1.0])
        .collect()
}

/// One control step's result.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanarStep {
    /// The observation after the action.
    pub observation: [f32; 4],
    /// -1 until the goal is reached, then 0.
    pub reward: f32,
    /// The goal is reached (the episode ends in success).
    pub terminated: bool,
    /// The time limit is reached without success.
    pub truncated: bool,
}

/// The puck, its table and walls, and the episode's goal.
pub struct PlanarEnv {
    world: PhysicsWorld,
    puck: RigidBodyHandle,
    goal: [f32; 2],
    steps: u32,
}

impl Default for PlanarEnv {
    fn default() -> Self {
        Self::new()
    }
}

impl PlanarEnv {
    /// The table with the puck at its centre.
    pub fn new() -> Self {
        let mut world = PhysicsWorld {
            gravity: Vector::ZERO,
            ..PhysicsWorld::default()
        };
        world.integration_parameters.dt = CONTROL_DT / SUBSTEPS as f32;
        let walls = world.bodies.insert(RigidBodyBuilder::fixed());
        let (thick, long) = (0.05, ARENA + 0.1);
        for (x, y, hx, hy) in [
            (ARENA + thick, 0.0, thick, long),
            (-ARENA - thick, 0.0, thick, long),
            (0.0, ARENA + thick, long, thick),
            (0.0, -ARENA - thick, long, thick),
        ] {
            world.colliders.insert_with_parent(
                ColliderBuilder::cuboid(hx, hy, 0.05).translation(Vector::new(x, y, 0.0)),
                walls,
                &mut world.bodies,
            );
        }
        let puck = world.bodies.insert(
            RigidBodyBuilder::dynamic()
                .locked_axes(LockedAxes::TRANSLATION_LOCKED_Z | LockedAxes::ROTATION_LOCKED)
                .can_sleep(false),
        );
        world.colliders.insert_with_parent(
            ColliderBuilder::ball(PUCK_RADIUS).restitution(0.0),
            puck,
            &mut world.bodies,
        );
        PlanarEnv {
            world,
            puck,
            goal: [0.0; 2],
            steps: 0,
        }
    }

    /// Starts an episode: start and goal uniform in the goal range, at least 10 cm apart.
    pub fn reset(&mut self, seed: u64) -> [f32; 4] {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut point =
            || -> [f32; 2] { std::array::from_fn(|_| rng.random_range(-GOAL_RANGE..=GOAL_RANGE)) };
        let (start, goal) = loop {
            let (start, goal) = (point(), point());
            if distance(&start, &goal) >= MIN_START_DISTANCE {
                break (start, goal);
            }
        };
        let body = &mut self.world.bodies[self.puck];
        body.set_translation(Vector::new(start[0], start[1], 0.0), true);
        body.set_linvel(Vector::ZERO, true);
        self.goal = goal;
        self.steps = 0;
        self.observation()
    }

    /// The episode's goal.
    pub fn goal(&self) -> [f32; 2] {
        self.goal
    }

    /// Position and velocity of the puck.
    pub fn observation(&self) -> [f32; 4] {
        let body = &self.world.bodies[self.puck];
        let (p, v) = (body.translation(), body.linvel());
        [p.x, p.y, v.x, v.y]
    }

    /// One control period under `action` (each component clamped to [-1, 1]): the drive
    /// pulls the velocity towards `SPEED * action` at every physics step.
    pub fn step(&mut self, action: [f32; 2]) -> PlanarStep {
        let command = action.map(|a| SPEED * a.clamp(-1.0, 1.0));
        let h = self.world.integration_parameters.dt;
        for _ in 0..SUBSTEPS {
            let body = &mut self.world.bodies[self.puck];
            let v = body.linvel();
            let mass = body.mass();
            let pull = (DRIVE_RATE * h).min(1.0) * mass;
            let impulse = Vector::new((command[0] - v.x) * pull, (command[1] - v.y) * pull, 0.0);
            body.apply_impulse(impulse, true);
            self.world.step();
        }
        self.steps += 1;
        let observation = self.observation();
        let reached = distance(&observation[..2], &self.goal) < SUCCESS_DISTANCE;
        PlanarStep {
            observation,
            reward: if reached { 0.0 } else { -1.0 },
            terminated: reached,
            truncated: !reached && self.steps >= MAX_STEPS,
        }
    }
}

/// The data's behaviour: towards the goal along each axis (0 within 2 cm of it), a uniform
/// random action instead with probability `noise`.
fn noisy_heading(observation: &[f32; 4], goal: [f32; 2], noise: f64, rng: &mut impl Rng) -> usize {
    if rng.random_bool(noise) {
        return rng.random_range(0..9);
    }
    let axis = |d: f32| {
        if d > 0.02 {
            2
        } else if d < -0.02 {
            0
        } else {
            1
        }
    };
    3 * axis(goal[0] - observation[0]) + axis(goal[1] - observation[1])
}

/// `episodes` episodes of the noisy goal-heading behaviour (`noise`: the share of random
/// actions), episode `i` seeded from `(seed, i)` as the Panda's collection is; the same
/// dataset on any number of threads.
pub fn collect(episodes: u64, seed: u64, noise: f64) -> Dataset {
    let table = action_table();
    let episodes = (0..episodes)
        .into_par_iter()
        .map_init(PlanarEnv::new, |env, index| {
            let (env_seed, behaviour_seed) = episode_seeds(seed, index);
            let mut rng = ChaCha8Rng::seed_from_u64(behaviour_seed);
            let mut observation = env.reset(env_seed);
            let goal = env.goal();
            let mut steps = Vec::new();
            loop {
                let index = noisy_heading(&observation, goal, noise, &mut rng);
                let action = &table[index];
                let step = env.step([action[0], action[1]]);
                steps.push(Step {
                    observation: observation.to_vec(),
                    state: Vec::new(),
                    action: action.clone(),
                    action_index: index as u16,
                    reward: step.reward,
                    achieved_goal: step.observation[..2].to_vec(),
                });
                observation = step.observation;
                if step.terminated || step.truncated {
                    break Episode {
                        desired_goal: goal.to_vec(),
                        steps,
                        final_observation: observation.to_vec(),
                        final_state: Vec::new(),
                        terminated: step.terminated,
                        truncated: step.truncated,
                        region_entered: None,
                    };
                }
            }
        })
        .collect();
    Dataset {
        meta: meta(seed),
        episodes,
    }
}

/// The dataset metadata of the planar task.
fn meta(seed: u64) -> DatasetMeta {
    let axes = ["x", "y"];
    DatasetMeta {
        scenario: "planar".into(),
        behaviour: "noisy-heading".into(),
        seed,
        dimensions: Dimensions {
            observation: axes
                .iter()
                .map(|a| Dimension::new(format!("puck.{a}"), "m"))
                .chain(
                    axes.iter()
                        .map(|a| Dimension::new(format!("puck.v{a}"), "m/s")),
                )
                .collect(),
            goal: axes.iter().map(|a| Dimension::new(*a, "m")).collect(),
            action: axes
                .iter()
                .map(|a| Dimension::new(format!("v{a}"), ""))
                .collect(),
            state: Vec::new(),
        },
        goal_in_observation: Some(vec![0, 1]),
        action_table: action_table(),
        regions: Vec::new(),
        goal_range: (vec![-GOAL_RANGE; 2], vec![GOAL_RANGE; 2]),
        success_distance: SUCCESS_DISTANCE,
        max_episode_steps: MAX_STEPS,
        goal_step: SPEED * CONTROL_DT,
    }
}

/// A controller of the planar task: the action (of the table's width) for `observation`,
/// the episode's `goal` and the step number, or why it cannot act.
pub trait PlanarController {
    /// Called before an episode's first step, with the episode's seed for any sampling.
    fn reset(&mut self, seed: u64);
    /// The action at `step` of the episode.
    fn act(
        &mut self,
        observation: &[f32; 4],
        goal: [f32; 2],
        step: u32,
    ) -> Result<Vec<f32>, String>;
}

/// Plays episode `index` of an evaluation seeded `seed` with `controller`; an error of the
/// controller ends it and is returned.
pub fn run_episode(
    env: &mut PlanarEnv,
    controller: &mut dyn PlanarController,
    seed: u64,
    index: u64,
) -> Result<EpisodeOutcome, String> {
    let (env_seed, controller_seed) = episode_seeds(seed, index);
    let mut observation = env.reset(env_seed);
    let goal = env.goal();
    controller.reset(controller_seed);
    let mut outcome = EpisodeOutcome {
        success: false,
        episode_return: 0.0,
        length: 0,
    };
    loop {
        let action = controller.act(&observation, goal, outcome.length)?;
        let [ax, ay] = action[..] else {
            return Err(format!(
                "an action of {} values; the puck takes 2",
                action.len()
            ));
        };
        let step = env.step([ax, ay]);
        outcome.episode_return += step.reward;
        outcome.length += 1;
        observation = step.observation;
        if step.terminated || step.truncated {
            outcome.success = step.terminated;
            return Ok(outcome);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_drive_moves_the_puck_at_the_commanded_speed_and_the_walls_stop_it() {
        let mut env = PlanarEnv::new();
        env.reset(1);
        let start = env.observation();
        for _ in 0..10 {
            env.step([1.0, 0.0]);
        }
        let moved = env.observation();
        // 10 periods of 0.5 m/s less the lag of about half a period: 0.225 to 0.25 m.
        let dx = moved[0] - start[0];
        assert!(
            (0.2..=0.25).contains(&dx) || moved[0] > ARENA - 0.03,
            "moved {dx}"
        );
        assert!((moved[2] - SPEED).abs() < 0.01 || moved[0] > ARENA - 0.03);
        assert!((moved[1] - start[1]).abs() < 1e-5, "y stays");
        for _ in 0..60 {
            env.step([1.0, 1.0]);
        }
        let cornered = env.observation();
        for v in &cornered[..2] {
            assert!(
                *v <= ARENA - PUCK_RADIUS + 0.005,
                "inside the walls: {cornered:?}"
            );
        }
    }

    #[test]
    fn collection_is_a_valid_dataset_of_the_planar_widths_on_any_thread_count() {
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| collect(20, 3, 0.3));
        let many = collect(20, 3, 0.3);
        assert_eq!(one.to_bytes(), many.to_bytes());
        one.check().unwrap();
        let meta = &one.meta;
        assert_eq!(
            (meta.observation_dim(), meta.goal_dim(), meta.action_dim()),
            (4, 2, 2)
        );
        // The heading behaviour reaches most goals within the limit despite its noise.
        let reached = one.episodes.iter().filter(|e| e.terminated).count();
        assert!(reached >= 15, "{reached} of 20");
    }
}
