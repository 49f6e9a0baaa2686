//! Evaluation: run a controller for many episodes and summarise its success.
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use microvalue_runtime::task::TaskExpr;

use crate::collect::play_episode;
use crate::env::{EnvConfig, ReachEnv};
use crate::policy::{Policy, TaskSpec};
use crate::scenario::Scenario;

/// The outcome of one episode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeOutcome {
    /// The episode ended in success.
    pub success: bool,
    /// Sum of rewards.
    pub episode_return: f32,
    /// Actions taken.
    pub length: u32,
}

/// Summary of an evaluation, as printed by `microvalue eval`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    /// Policy name.
    pub controller: String,
    /// Scenario name.
    pub scenario: String,
    /// Task expression (multi-goal scenarios).
    pub task: Option<String>,
    /// Episodes run.
    pub episodes: u64,
    /// Seed of the run.
    pub seed: u64,
    /// Episodes that succeeded.
    pub successes: u64,
    /// successes / episodes.
    pub success_rate: f64,
    /// 95% Wilson score interval of the success rate: (low, high).
    pub success_interval_95: (f64, f64),
    /// Mean sum of rewards per episode.
    pub mean_return: f64,
    /// Mean number of actions per episode.
    pub mean_length: f64,
}

/// The Wilson score interval for `successes` out of `n` at normal quantile `z`
/// (1.96 for 95%); (0, 1) when `n` is 0.
pub fn wilson_interval(successes: u64, n: u64, z: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let n = n as f64;
    let p = successes as f64 / n;
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = z / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// Runs one episode of `controller` under `task`, with the seeds of episode `index`.
pub fn run_episode(
    env: &mut ReachEnv,
    controller: &mut dyn Policy,
    task: &TaskSpec,
    seed: u64,
    index: u64,
) -> EpisodeOutcome {
    let mut outcome = EpisodeOutcome {
        success: false,
        episode_return: 0.0,
        length: 0,
    };
    let last = play_episode(env, controller, task, seed, index, |_, _, step| {
        outcome.episode_return += step.reward;
        outcome.length += 1;
    });
    outcome.success = last.info.is_success;
    outcome
}

/// Evaluates the controllers `make_controller` builds (one per worker thread) for
/// `episodes` episodes, in parallel; the result does not depend on the thread count.
pub fn evaluate<C, F>(
    config: &EnvConfig,
    scenario: &Scenario,
    task: &TaskSpec,
    make_controller: F,
    episodes: u64,
    seed: u64,
) -> Vec<EpisodeOutcome>
where
    C: Policy,
    F: Fn() -> C + Sync,
{
    let env_task = match task {
        TaskSpec::Reach => None,
        TaskSpec::Regions { task, .. } => Some(TaskExpr::clone(task)),
    };
    (0..episodes)
        .into_par_iter()
        .map_init(
            || {
                let mut env = ReachEnv::new(config.clone(), scenario.clone());
                env.set_task(env_task.clone());
                (env, make_controller())
            },
            |(env, controller), index| run_episode(env, controller, task, seed, index),
        )
        .collect()
}

impl EvalReport {
    /// Summarises `outcomes`.
    pub fn new(
        controller: &str,
        scenario: &Scenario,
        task: &TaskSpec,
        seed: u64,
        outcomes: &[EpisodeOutcome],
    ) -> Self {
        let n = outcomes.len() as u64;
        let successes = outcomes.iter().filter(|o| o.success).count() as u64;
        let mean = |f: &dyn Fn(&EpisodeOutcome) -> f64| {
            if n == 0 {
                0.0
            } else {
                outcomes.iter().map(f).sum::<f64>() / n as f64
            }
        };
        Self {
            controller: controller.to_owned(),
            scenario: scenario.name(),
            task: match task {
                TaskSpec::Reach => None,
                TaskSpec::Regions { task, .. } => Some(task.to_string()),
            },
            episodes: n,
            seed,
            successes,
            success_rate: if n == 0 {
                0.0
            } else {
                successes as f64 / n as f64
            },
            success_interval_95: wilson_interval(successes, n, 1.96),
            mean_return: mean(&|o| f64::from(o.episode_return)),
            mean_length: mean(&|o| f64::from(o.length)),
        }
    }
}

impl std::fmt::Display for EvalReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (lo, hi) = self.success_interval_95;
        write!(f, "{} on {}", self.controller, self.scenario)?;
        if let Some(task) = &self.task {
            write!(f, ", task {task}")?;
        }
        writeln!(f, ", {} episodes (seed {})", self.episodes, self.seed)?;
        writeln!(
            f,
            "success rate  {:.1}%  (95% Wilson interval {:.1}% to {:.1}%, {} of {})",
            100.0 * self.success_rate,
            100.0 * lo,
            100.0 * hi,
            self.successes,
            self.episodes
        )?;
        writeln!(f, "mean return   {:.2}", self.mean_return)?;
        write!(f, "mean length   {:.1} actions", self.mean_length)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_interval_matches_known_values() {
        // 198 of 200: the textbook Wilson 95% interval is (0.9643, 0.9973).
        let (lo, hi) = wilson_interval(198, 200, 1.96);
        assert!(
            (lo - 0.9643).abs() < 1e-3 && (hi - 0.9973).abs() < 1e-3,
            "{lo} {hi}"
        );
        let (lo, hi) = wilson_interval(0, 10, 1.96);
        assert!(lo == 0.0 && (hi - 0.2775).abs() < 1e-3, "{hi}");
        assert_eq!(wilson_interval(0, 0, 1.96), (0.0, 1.0));
    }
}
