//! The states the exporter feeds its networks: calibration states for `w8a8` and
//! held-out states for the report, both from the dataset given with
//! `--calibration` (even-numbered episodes calibrate, odd-numbered ones are held
//! out, so the report never sees a calibration state), or, without a dataset,
//! held-out states drawn from the checkpoint's own observation normaliser.
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use microvalue_model::dataset::Dataset;
use microvalue_model::dvf::condition::CONTEXT_STATES;

/// One state with what the networks are asked about it.
#[derive(Debug, Clone, PartialEq)]
pub struct Probe {
    /// The last `L + 1` observations, oldest first, current last (shorter at an episode's start).
    pub history: Vec<Vec<f32>>,
    /// The action taken there (a table entry).
    pub action: Vec<f32>,
    /// The episode's desired goal.
    pub goal: Vec<f32>,
}

impl Probe {
    /// The current observation.
    pub fn observation(&self) -> &[f32] {
        self.history.last().map_or(&[], Vec::as_slice)
    }
}

/// Calibration and held-out probes.
#[derive(Debug, Clone, PartialEq)]
pub struct Probes {
    /// For activation ranges (empty without a dataset).
    pub calibration: Vec<Probe>,
    /// For the report.
    pub held_out: Vec<Probe>,
    /// Where the held-out probes came from, for the report.
    pub origin: String,
}

/// At most `limit` of `items`, evenly spaced (deterministic).
pub(crate) fn spread<T: Clone>(items: Vec<T>, limit: usize) -> Vec<T> {
    if items.len() <= limit || limit == 0 {
        return items;
    }
    let stride = items.len() as f64 / limit as f64;
    (0..limit)
        .map(|i| items[(i as f64 * stride) as usize].clone())
        .collect()
}

impl Probes {
    /// Probes from `dataset`: at most `limit` of each kind.
    pub fn from_dataset(dataset: &Dataset, limit: usize) -> Self {
        let (mut calibration, mut held_out) = (Vec::new(), Vec::new());
        for (index, episode) in dataset.episodes.iter().enumerate() {
            let target = if index % 2 == 0 {
                &mut calibration
            } else {
                &mut held_out
            };
            for t in 0..episode.steps.len() {
                let start = t.saturating_sub(CONTEXT_STATES);
                target.push(Probe {
                    history: episode.steps[start..=t]
                        .iter()
                        .map(|s| s.observation.clone())
                        .collect(),
                    action: episode.steps[t].action.clone(),
                    goal: episode.desired_goal.clone(),
                });
            }
        }
        Probes {
            calibration: spread(calibration, limit),
            held_out: spread(held_out, limit),
            origin: format!(
                "odd-numbered episodes of the {} dataset",
                dataset.meta.scenario
            ),
        }
    }

    /// `count` held-out probes drawn from N(mean, std) per observation component
    /// (a stationary history), actions uniform over `actions`, goals at the achieved goal
    /// (observation values `goal_in_observation`) plus N(0, std); no calibration probes.
    pub fn synthetic(
        (mean, std): (&[f32], &[f32]),
        goal_in_observation: &[usize],
        actions: &[Vec<f32>],
        count: usize,
        seed: u64,
    ) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let gaussian = |m: f32, s: f32, rng: &mut ChaCha8Rng| {
            Normal::new(m, s.max(1e-6)).map_or(m, |n| n.sample(rng))
        };
        let held_out = (0..count)
            .map(|_| {
                let obs: Vec<f32> = (0..mean.len())
                    .map(|d| gaussian(mean[d], std[d], &mut rng))
                    .collect();
                let goal = goal_in_observation
                    .iter()
                    .map(|&i| gaussian(obs[i], std[i], &mut rng))
                    .collect();
                let action = if actions.is_empty() {
                    Vec::new()
                } else {
                    actions[rng.random_range(0..actions.len())].clone()
                };
                Probe {
                    history: vec![obs],
                    action,
                    goal,
                }
            })
            .collect();
        Probes {
            calibration: Vec::new(),
            held_out,
            origin: "states drawn from the checkpoint's observation normaliser (no --calibration dataset)".into(),
        }
    }
}
