//! A model blob as a [`Policy`] of the evaluator: the runtime's own WVF or DVF
//! controller (the code that runs on the microcontroller) chooses every action.
use microvalue_export::acting::with_controller;
use microvalue_runtime::control::{Controller as RuntimeController, DvfReward, Objective};
use microvalue_runtime::Model;

use microvalue_sim::env::{panda_action, Action, EnvConfig, Observation, ReachEnv};
use microvalue_sim::evaluate::{run_episode, EpisodeOutcome};
use microvalue_sim::policy::{Policy, TaskSpec};
use microvalue_sim::scenario::Scenario;

/// The objective of `task` at `obs`: the episode's goal (reach) or the task expression.
pub fn objective<'t>(obs: &'t Observation, task: &'t TaskSpec) -> Objective<'t> {
    match task {
        TaskSpec::Reach => Objective::Goal(&obs.desired_goal),
        TaskSpec::Regions { task, .. } => Objective::Task(task),
    }
}

/// The seed of control step `step` of an episode seeded `seed` (the trainer's DVF
/// controller mixes the step in the same way).
pub fn step_seed(seed: u64, step: u64) -> u64 {
    seed ^ step.wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// What an evaluation of a blob is seeded with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EvalSeeds {
    /// Episode `i` starts from `(episodes, i)`: the same episodes for every blob.
    pub episodes: u64,
    /// Re-draws a stochastic controller's noise (the DVF's sampled futures) on the
    /// same episodes; 0 draws what the firmware and `microvalue act` draw.
    pub controller: u64,
}

/// A runtime controller driving the simulation.
pub struct BlobPolicy<'c> {
    inner: &'c mut dyn RuntimeController,
    seed: u64,
    controller_seed: u64,
    step: u64,
    /// The first error the runtime reported, if any (the action was "stay" then).
    pub first_error: Option<String>,
}

impl<'c> BlobPolicy<'c> {
    /// Wraps a runtime controller.
    pub fn new(inner: &'c mut dyn RuntimeController) -> Self {
        BlobPolicy {
            inner,
            seed: 0,
            controller_seed: 0,
            step: 0,
            first_error: None,
        }
    }

    /// The same controller with its noise re-drawn by `seed` (0: unchanged).
    pub fn with_controller_seed(self, seed: u64) -> Self {
        BlobPolicy {
            controller_seed: seed,
            ..self
        }
    }
}

impl Policy for BlobPolicy<'_> {
    fn reset(&mut self, seed: u64) {
        self.inner.reset();
        self.seed = seed;
        self.step = 0;
    }

    fn act(&mut self, obs: &Observation, task: &TaskSpec) -> Action {
        // An odd multiplier keeps distinct controller seeds distinct and 0 a no-op.
        let episode = self.seed ^ self.controller_seed.wrapping_mul(0xD1B5_4A32_D192_ED03);
        let seed = step_seed(episode, self.step);
        self.step += 1;
        let action = self
            .inner
            .act(&obs.observation, objective(obs, task), seed)
            .map_err(|e| e.to_string())
            .and_then(|action| panda_action(&action.vector));
        action.unwrap_or_else(|e| {
            self.first_error.get_or_insert(e);
            [0.0; 3]
        })
    }
}

/// The Panda simulation's widths: observation, goal, action.
pub const PANDA_WIDTHS: (u16, u16, u16) = (6, 3, 3);

/// Refuses a blob whose (observation, goal, action) widths are not those of `task`'s
/// `widths`, naming both.
pub fn require_widths(
    model: &Model<'_>,
    task: &str,
    widths: (u16, u16, u16),
) -> anyhow::Result<()> {
    let meta = model.metadata();
    let found = (meta.observation_dim, meta.goal_dim, meta.action_dim);
    anyhow::ensure!(
        found == widths,
        "the model takes observations of {}, goals of {} and actions of {} numbers; the {task} \
         has {}, {} and {}",
        found.0,
        found.1,
        found.2,
        widths.0,
        widths.1,
        widths.2
    );
    Ok(())
}

/// `work` over episodes `0..episodes` split into one contiguous range per core, each on a
/// thread of its own, the results in episode order; the first error of any range.
pub fn in_chunks<T: Send>(
    episodes: u64,
    work: impl Fn(std::ops::Range<u64>) -> anyhow::Result<Vec<T>> + Sync,
) -> anyhow::Result<Vec<T>> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get() as u64);
    let chunk = episodes.div_ceil(threads.max(1)).max(1);
    let work = &work;
    let results = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..episodes)
            .step_by(chunk as usize)
            .map(|start| scope.spawn(move || work(start..(start + chunk).min(episodes))))
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .map_err(|_| anyhow::anyhow!("an evaluation thread panicked"))
            })
            .collect::<Vec<_>>()
    });
    let mut all = Vec::new();
    for result in results {
        all.extend(result??);
    }
    Ok(all)
}

/// Evaluates `blob` for `episodes` episodes from `seeds`, split over the available
/// cores, each thread with its own runtime controller; episode `i` depends on
/// `(seeds, i)` only, so the outcomes do not depend on the thread count. Fails if the
/// blob does not load or any control step fails.
pub fn evaluate_blob(
    blob: &[u8],
    reward: DvfReward,
    config: &EnvConfig,
    scenario: &Scenario,
    task: &TaskSpec,
    episodes: u64,
    seeds: EvalSeeds,
) -> anyhow::Result<Vec<EpisodeOutcome>> {
    let model = Model::from_bytes(blob)?;
    require_widths(&model, "Panda simulation", PANDA_WIDTHS)?;
    let env_task = match task {
        TaskSpec::Reach => None,
        TaskSpec::Regions { task, .. } => Some((**task).clone()),
    };
    in_chunks(episodes, |range| {
        let (outcomes, error) = with_controller(&model, reward, |inner| {
            let mut env = ReachEnv::new(config.clone(), scenario.clone());
            env.set_task(env_task.clone());
            let mut controller = BlobPolicy::new(inner).with_controller_seed(seeds.controller);
            let outcomes: Vec<EpisodeOutcome> = range
                .map(|i| run_episode(&mut env, &mut controller, task, seeds.episodes, i))
                .collect();
            Ok((outcomes, controller.first_error))
        })?;
        if let Some(error) = error {
            let objective = match task {
                TaskSpec::Reach => "the episodes' goals".to_string(),
                TaskSpec::Regions { task, .. } => format!("task {task}"),
            };
            anyhow::bail!("the runtime controller failed on {objective}: {error}");
        }
        Ok(outcomes)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use microvalue_runtime::control::Action as RuntimeAction;
    use microvalue_sim::panda::JOINTS;

    /// Records the seed of every call.
    struct Seeds(Vec<u64>);

    impl RuntimeController for Seeds {
        fn reset(&mut self) {}

        fn act(
            &mut self,
            _: &[f32],
            _: Objective<'_>,
            seed: u64,
        ) -> microvalue_runtime::Result<RuntimeAction> {
            self.0.push(seed);
            Ok(RuntimeAction {
                index: 0,
                vector: microvalue_runtime::Point::zeros(3).unwrap(),
                value: 0.0,
            })
        }
    }

    fn seeds_of(controller_seed: u64, episode_seed: u64) -> Vec<u64> {
        let mut inner = Seeds(Vec::new());
        let mut controller = BlobPolicy::new(&mut inner).with_controller_seed(controller_seed);
        controller.reset(episode_seed);
        let observation = Observation {
            observation: [0.0; 6],
            achieved_goal: [0.0; 3],
            desired_goal: [0.1; 3],
            joint_positions: [0.0; JOINTS],
            joint_velocities: [0.0; JOINTS],
        };
        for _ in 0..3 {
            controller.act(&observation, &TaskSpec::Reach);
        }
        inner.0
    }

    /// Policy seed 0 draws the firmware's seeds (`step_seed` of the episode's),
    /// others draw different ones, the same on every run.
    #[test]
    fn controller_seed_redraws_noise_and_zero_keeps_it() {
        let default: Vec<u64> = (0..3).map(|step| step_seed(77, step)).collect();
        assert_eq!(seeds_of(0, 77), default);
        let redrawn = seeds_of(5, 77);
        assert_eq!(redrawn, seeds_of(5, 77));
        assert!(redrawn.iter().zip(&default).all(|(a, b)| a != b));
        assert_ne!(redrawn, seeds_of(6, 77));
    }
}
