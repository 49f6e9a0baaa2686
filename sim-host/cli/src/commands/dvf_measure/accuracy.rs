//! What few sampling steps cost: occupancy quality and value accuracy of a trained DVF against
//! simulator rollouts of the behaviour from the same states.
//!
//! A [`Probe`] is one `(s, a)`: the observation history, the action, and the futures of at least
//! 64 rollouts that restored that exact simulator state, took `a`, and then followed the
//! behaviour. The rollouts are read with the training targets' conventions (`microvalue_trainer::dvf::data`):
//! a rollout that ended in an absorbing state stays there; one cut by the time limit has its
//! offsets conditioned on staying inside it. So the rollout value of a reward `r` is
//!
//! ```text
//! Q_rollout(s, a) = 1 / (1 - gamma) * mean over rollouts of  sum_k p(k) r(phi(s_{t+k}))
//! ```
//!
//! with `p` the (conditioned) geometric law of the offset: for rollouts that end in an
//! absorbing state this is exactly their discounted return `sum_k gamma^(k-1) r`.
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use anyhow::ensure;
use microvalue_model::dvf::model::DvfModel;
use microvalue_model::dvf::reward::Reward;
use microvalue_model::dvf::sampler::Sampler;
use microvalue_model::widths::{fixed, ACTION_DIM, GOAL_DIM, OBS_DIM};
use microvalue_trainer::dvf::data::geometric_offset;

use super::metrics::{energy_distance, relative_rmse, spearman};

/// The sampler label of the accuracy rows whose futures are drawn independently from the
/// rollouts' own occupancy: what N futures of an exact occupancy model, without the
/// samplers' Latin hypercube, would give.
pub const EXACT_OCCUPANCY: &str = "exact (independent)";

/// The sampler label of the accuracy rows whose futures are drawn from the rollouts' own
/// occupancy on an N-point Latin hypercube over (rollout, offset quantile): an exact
/// occupancy model whose N futures are stratified over the two numbers that draw one (the
/// samplers' hypercube is over the three coordinates of their initial noise).
pub const EXACT_STRATIFIED: &str = "exact (Latin hypercube)";

/// The positions one rollout reached after `(s, a)`: `phi(s_{t+1}), phi(s_{t+2}), ...`.
#[derive(Clone, Debug, PartialEq)]
pub struct Rollout {
    /// Reached positions, world frame, at least one.
    pub positions: Vec<[f32; GOAL_DIM]>,
    /// Whether it ended in an absorbing state (otherwise the time limit cut it).
    pub terminated: bool,
}

impl Rollout {
    fn weights(&self, gamma: f64) -> Vec<f64> {
        let n = self.positions.len();
        let mut w: Vec<f64> = (0..n)
            .map(|k| (1.0 - gamma) * gamma.powi(k as i32))
            .collect();
        if self.terminated {
            // Every offset past the end reads the terminal state.
            w[n - 1] += gamma.powi(n as i32);
        } else {
            let mass = 1.0 - gamma.powi(n as i32);
            w.iter_mut().for_each(|v| *v /= mass);
        }
        w
    }

    /// `sum_k p(k) r(phi(s_{t+k}))`: the discounted mean reward of this rollout.
    pub fn mean_reward(&self, gamma: f32, reward: &Reward, model: &DvfModel) -> f64 {
        self.weights(f64::from(gamma))
            .iter()
            .zip(&self.positions)
            .map(|(w, x)| w * f64::from(reward.at(x, &|x, goal| model.learned_reward(x, goal))))
            .sum()
    }

    /// One draw of the offset law: a sample of the empirical occupancy.
    pub fn sample(&self, gamma: f32, rng: &mut impl Rng) -> [f32; GOAL_DIM] {
        self.at_quantile(rng.random(), gamma)
    }

    /// The future at quantile `u in [0, 1)` of the offset law.
    fn at_quantile(&self, u: f64, gamma: f32) -> [f32; GOAL_DIM] {
        let n = self.positions.len();
        let limit = (!self.terminated).then_some(n);
        let k = geometric_offset(u, f64::from(gamma), limit).min(n);
        self.positions[k - 1]
    }
}

/// One `(s, a)` with its rollouts.
#[derive(Clone, Debug, PartialEq)]
pub struct Probe {
    /// Observations up to and including `s` (oldest first).
    pub history: Vec<[f32; OBS_DIM]>,
    /// The action taken first.
    pub action: [f32; ACTION_DIM],
    /// The behaviour's goal as the model is told it (`None`: hidden).
    pub goal: Option<[f32; GOAL_DIM]>,
    /// The rewards to value this probe with, e.g. dense and sparse for its goal.
    pub rewards: Vec<Reward>,
    /// The rollouts from the restored state.
    pub rollouts: Vec<Rollout>,
}

/// Goal-space points of the Panda's width (the measurement runs on Panda data only).
pub fn panda_points(points: Vec<Vec<f32>>) -> Vec<[f32; GOAL_DIM]> {
    points.iter().map(|p| fixed(p)).collect()
}

/// Occupancy quality of one sampler.
#[derive(Clone, Debug, PartialEq)]
pub struct QualityRow {
    /// Sampler label (`K=4`, `ancestral-100`).
    pub sampler: String,
    /// Mean energy distance (metres) between model samples and rollout samples over the probes.
    pub energy_distance: f64,
}

/// Value accuracy of one sampler, sample count and reward.
#[derive(Clone, Debug, PartialEq)]
pub struct AccuracyRow {
    /// Sampler label.
    pub sampler: String,
    /// Samples per Q estimate.
    pub samples: usize,
    /// Index of the reward in each probe's `rewards`.
    pub reward: usize,
    /// Spearman correlation of model Q with rollout Q over the probes, the mean over the
    /// repeats.
    pub spearman: f64,
    /// Standard deviation of the Spearman correlation over the repeats (0 for one repeat).
    pub spearman_sd: f64,
    /// Relative RMSE of model Q against rollout Q, the mean over the repeats.
    pub relative_rmse: f64,
    /// The model's Q of every probe, the mean over the repeats.
    pub values: Vec<f64>,
}

/// Everything [`measure`] found.
#[derive(Clone, Debug, PartialEq)]
pub struct Measurement {
    /// One row per sampler.
    pub quality: Vec<QualityRow>,
    /// One row per sampler, sample count and reward; then, per sample count and reward, the
    /// rows labelled [`EXACT_OCCUPANCY`]: the same N-future estimate from independent draws
    /// of the rollouts' own occupancy, the accuracy an exact model sampled independently has;
    /// then those labelled [`EXACT_STRATIFIED`], the same with the draws stratified.
    pub accuracy: Vec<AccuracyRow>,
    /// Per reward, the Spearman correlation between the rollout values of the even and of the
    /// odd rollouts: how well the rollouts themselves rank the probes, the ceiling a model's
    /// Spearman is measured against.
    pub split_half_spearman: Vec<f64>,
    /// Per reward, the rollout value of every probe (what the model's Q is measured against).
    pub truth: Vec<Vec<f64>>,
}

/// Measures every sampler on every probe: energy distance with `occupancy_samples` model
/// samples against as many rollout samples, and Q with each of `sample_counts` samples; and
/// the same Q from N independent draws of the rollouts' own occupancy ([`EXACT_OCCUPANCY`]),
/// a reference for what N independent samples cost when the occupancy is exact, and from N
/// stratified ones ([`EXACT_STRATIFIED`]).
///
/// An N-sample Q is a random estimate, and with N = 8 its Spearman correlation moves by several
/// hundredths from one set of sampler seeds to the next; so each accuracy is the mean over
/// `repeats` independent seed sets (repeat `r` samples probe `i` from seed
/// `r * probes + i`), with the standard deviation of the Spearman correlation beside it.
pub fn measure(
    model: &DvfModel,
    probes: &[Probe],
    samplers: &[Sampler],
    (sample_counts, repeats): (&[usize], usize),
    occupancy_samples: usize,
    rng: &mut impl Rng,
) -> anyhow::Result<Measurement> {
    ensure!(repeats > 0, "at least one repeat is needed");
    let rewards = probes.first().map_or(0, |p| p.rewards.len());
    ensure!(
        probes
            .iter()
            .all(|p| !p.rollouts.is_empty() && p.rewards.len() == rewards),
        "every probe needs rollouts and the same rewards"
    );
    // Rollout values of every probe for each reward, from the rollouts `keep` selects.
    let values = |r: usize, keep: &dyn Fn(usize) -> bool| -> Vec<f64> {
        probes
            .iter()
            .map(|p| {
                let (sum, count) = p
                    .rollouts
                    .iter()
                    .enumerate()
                    .filter(|(j, _)| keep(*j))
                    .fold((0.0, 0usize), |(s, c), (_, ro)| {
                        (s + ro.mean_reward(model.gamma, &p.rewards[r], model), c + 1)
                    });
                sum / count.max(1) as f64 / (1.0 - f64::from(model.gamma))
            })
            .collect()
    };
    let truth: Vec<Vec<f64>> = (0..rewards).map(|r| values(r, &|_| true)).collect();
    let split_half_spearman = (0..rewards)
        .map(|r| spearman(&values(r, &|j| j % 2 == 0), &values(r, &|j| j % 2 == 1)))
        .collect();
    let empirical: Vec<Vec<[f32; GOAL_DIM]>> = probes
        .iter()
        .map(|p| {
            (0..occupancy_samples)
                .map(|i| p.rollouts[i % p.rollouts.len()].sample(model.gamma, rng))
                .collect()
        })
        .collect();
    let mut measurement = Measurement {
        quality: Vec::new(),
        accuracy: Vec::new(),
        split_half_spearman,
        truth: truth.clone(),
    };
    for sampler in samplers {
        let mut ed = 0.0;
        for (i, probe) in probes.iter().enumerate() {
            let samples = panda_points(model.sample_futures(
                sampler,
                &probe.history,
                &probe.action,
                probe.goal.as_ref().map(|g| &g[..]),
                occupancy_samples,
                i as u64,
            )?);
            ed += energy_distance(&samples, &empirical[i]);
        }
        measurement.quality.push(QualityRow {
            sampler: sampler.label(),
            energy_distance: ed / probes.len().max(1) as f64,
        });
        for &n in sample_counts {
            let rows = accuracy(
                model,
                sampler.label(),
                (n, repeats),
                probes,
                &truth,
                |i, seed| {
                    let probe = &probes[i];
                    Ok(model.sample_futures(
                        sampler,
                        &probe.history,
                        &probe.action,
                        probe.goal.as_ref().map(|g| &g[..]),
                        n,
                        seed,
                    )?)
                },
            )?;
            measurement.accuracy.extend(rows);
        }
    }
    let exact: [(&str, ExactDraw); 2] = [
        (EXACT_OCCUPANCY, independent_futures),
        (EXACT_STRATIFIED, stratified_futures),
    ];
    for (label, draw) in exact {
        for &n in sample_counts {
            let rows = accuracy(
                model,
                label.into(),
                (n, repeats),
                probes,
                &truth,
                |i, seed| {
                    let mut rng = ChaCha8Rng::seed_from_u64(seed);
                    Ok(draw(&probes[i].rollouts, n, model.gamma, &mut rng)
                        .iter()
                        .map(|x| x.to_vec())
                        .collect())
                },
            )?;
            measurement.accuracy.extend(rows);
        }
    }
    Ok(measurement)
}

/// `n` futures of the rollouts' own occupancy at discount `gamma`.
type ExactDraw = fn(&[Rollout], usize, f32, &mut ChaCha8Rng) -> Vec<[f32; GOAL_DIM]>;

/// `n` independent draws: a uniform rollout, then its offset law.
fn independent_futures(
    rollouts: &[Rollout],
    n: usize,
    gamma: f32,
    rng: &mut ChaCha8Rng,
) -> Vec<[f32; GOAL_DIM]> {
    (0..n)
        .map(|_| rollouts[rng.random_range(0..rollouts.len())].sample(gamma, rng))
        .collect()
}

/// `n` draws on a Latin hypercube over (rollout, offset quantile).
fn stratified_futures(
    rollouts: &[Rollout],
    n: usize,
    gamma: f32,
    rng: &mut ChaCha8Rng,
) -> Vec<[f32; GOAL_DIM]> {
    let which = latin_hypercube_column(n, rng);
    let quantile = latin_hypercube_column(n, rng);
    which
        .iter()
        .zip(&quantile)
        .map(|(&w, &u)| {
            let rollout = ((w * rollouts.len() as f64) as usize).min(rollouts.len() - 1);
            rollouts[rollout].at_quantile(u, gamma)
        })
        .collect()
}

/// One coordinate of an `n`-point Latin hypercube in `[0, 1)`: one uniform point in each of
/// the `n` equal strata, in random order.
fn latin_hypercube_column(n: usize, rng: &mut impl Rng) -> Vec<f64> {
    let mut strata: Vec<usize> = (0..n).collect();
    strata.shuffle(rng);
    strata
        .into_iter()
        .map(|s| (s as f64 + rng.random::<f64>()) / n as f64)
        .collect()
}

/// The accuracy rows (one per reward) of an `n`-future value estimate over `repeats` seed
/// sets: `draw(i, seed)` gives the `n` futures of probe `i`, and repeat `r` draws probe `i`
/// from seed `r * probes + i`.
fn accuracy(
    model: &DvfModel,
    label: String,
    (n, repeats): (usize, usize),
    probes: &[Probe],
    truth: &[Vec<f64>],
    mut draw: impl FnMut(usize, u64) -> anyhow::Result<Vec<Vec<f32>>>,
) -> anyhow::Result<Vec<AccuracyRow>> {
    let rewards = truth.len();
    // Per reward, the Spearman correlation and relative RMSE of each repeat, and the sum of
    // each probe's Q over the repeats.
    let mut scores = vec![Vec::with_capacity(repeats); rewards];
    let mut sums = vec![vec![0.0; probes.len()]; rewards];
    for repeat in 0..repeats {
        let mut q = vec![Vec::with_capacity(probes.len()); rewards];
        for (i, probe) in probes.iter().enumerate() {
            let futures = draw(i, (repeat * probes.len() + i) as u64)?;
            for (r, reward) in probe.rewards.iter().enumerate() {
                q[r].push(f64::from(model.q_from_futures(&futures, reward)));
            }
        }
        for r in 0..rewards {
            scores[r].push((spearman(&q[r], &truth[r]), relative_rmse(&q[r], &truth[r])));
            sums[r].iter_mut().zip(&q[r]).for_each(|(s, v)| *s += v);
        }
    }
    Ok(scores
        .iter()
        .enumerate()
        .map(|(r, scores)| {
            let (rho, rmse): (Vec<f64>, Vec<f64>) = scores.iter().copied().unzip();
            let (spearman, spearman_sd) = mean_and_sd(&rho);
            AccuracyRow {
                sampler: label.clone(),
                samples: n,
                reward: r,
                spearman,
                spearman_sd,
                relative_rmse: mean_and_sd(&rmse).0,
                values: sums[r].iter().map(|s| s / repeats as f64).collect(),
            }
        })
        .collect())
}

/// Mean and (population) standard deviation.
fn mean_and_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use microvalue_trainer::backend::training_device;
    use microvalue_trainer::dvf::data::OccupancyData;
    use microvalue_trainer::dvf::learner::{DvfConfig, DvfLearner};

    use crate::commands::sweep::noisy_reach_data;

    /// A freshly initialised model of a few simulated reach episodes: the tests value probes
    /// with hand-made rollouts, so the model only has to exist.
    fn untrained_model() -> DvfModel {
        let dataset = noisy_reach_data(3, 0);
        DvfLearner::new(
            OccupancyData::new(&dataset).unwrap(),
            DvfConfig::default(),
            training_device(),
        )
        .unwrap()
        .model()
    }

    #[test]
    fn rollout_weights_are_the_training_targets_law() {
        let gamma = 0.9f64;
        let terminated = Rollout {
            positions: vec![[0.0; 3]; 3],
            terminated: true,
        };
        let w = terminated.weights(gamma);
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!((w[2] - gamma * gamma).abs() < 1e-12, "P(k >= 3) = gamma^2");
        let cut = Rollout {
            terminated: false,
            ..terminated
        };
        let w = cut.weights(gamma);
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(w[0] > w[1] && w[1] > w[2]);
    }

    #[test]
    fn an_absorbed_rollout_value_is_its_discounted_return() {
        // Sparse reach reward: -1 for two steps, then 0 forever in the goal.
        let goal = [0.0, 0.0, 0.1];
        let rollout = Rollout {
            positions: vec![[0.2, 0.0, 0.1], [0.1, 0.0, 0.1], goal],
            terminated: true,
        };
        let model = untrained_model();
        let reward = Reward::GoalReached {
            goal: goal.to_vec(),
            radius: 0.05,
        };
        let q = rollout.mean_reward(0.95, &reward, &model) / (1.0 - f64::from(0.95f32));
        assert!((q - (-1.0 - f64::from(0.95f32))).abs() < 1e-9, "{q}");
    }

    /// A probe at rest at `start`, valued by its distance to `goal`, whose one rollout
    /// reaches `positions` and is absorbed at the last.
    fn reach_probe(start: [f32; 3], goal: [f32; 3], positions: Vec<[f32; 3]>) -> Probe {
        Probe {
            history: vec![[start[0], start[1], start[2], 0.0, 0.0, 0.0]],
            action: [-1.0, 0.0, 0.0],
            goal: Some(goal),
            rewards: vec![Reward::GoalDistance {
                goal: goal.to_vec(),
            }],
            rollouts: vec![Rollout {
                positions,
                terminated: true,
            }],
        }
    }

    #[test]
    fn accuracy_is_a_reproducible_mean_over_sampler_seed_sets() {
        let model = untrained_model();
        let goal = [0.0, 0.0, 0.1];
        let probes: Vec<Probe> = (0..6)
            .map(|i| {
                let start = [0.05 * i as f32, 0.0, 0.1];
                reach_probe(start, goal, vec![start, goal])
            })
            .collect();
        let samplers = [model.ddim(2).unwrap()];
        let run = |repeats| {
            let mut rng = ChaCha8Rng::seed_from_u64(1);
            measure(&model, &probes, &samplers, (&[4], repeats), 8, &mut rng)
        };
        assert!(run(0).is_err(), "no repeats");
        let (a, b) = (run(4).unwrap(), run(4).unwrap());
        // (The split-half Spearman is NaN here: one rollout per probe has no odd half.)
        // Compared as text: a Spearman correlation may be NaN (a repeat in which every draw
        // lands on the goal values all probes alike).
        assert_eq!(
            a.accuracy.len(),
            3,
            "the sampler's row and the two exact ones"
        );
        assert_eq!(
            format!("{:?}", (&a.quality, &a.accuracy)),
            format!("{:?}", (&b.quality, &b.accuracy)),
            "a pure function of its inputs and seed"
        );
        let row = &a.accuracy[0];
        assert!(
            row.spearman.abs() <= 1.0 && row.spearman_sd >= 0.0,
            "{row:?}"
        );
        assert!(row.relative_rmse.is_finite());
        // The rollout values beside the model's: one step at distance 0.05 i, then the goal.
        for (i, truth) in a.truth[0].iter().enumerate() {
            assert!((truth + 0.05 * i as f64).abs() < 1e-6, "{i}: {truth}");
        }
        assert_eq!(row.values.len(), probes.len());
        assert!(row.values.iter().all(|v| v.is_finite()));
        // One seed set has no spread.
        assert_eq!(run(1).unwrap().accuracy[0].spearman_sd, 0.0);
    }

    #[test]
    fn exact_occupancy_rows_converge_to_the_rollout_values() {
        let model = untrained_model();
        let goal = [0.0, 0.0, 0.1];
        // Probe i stays 5 i cm from the goal for 10 steps, then enters it: its occupancy is
        // there with probability 1 - gamma^10 = 0.40, so its dense value is -0.02 i / (1 - gamma).
        let probes: Vec<Probe> = (1..7)
            .map(|i| {
                let start = [0.05 * i as f32, 0.0, 0.1];
                let mut positions = vec![start; 10];
                positions.push(goal);
                reach_probe(start, goal, positions)
            })
            .collect();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let m = measure(&model, &probes, &[], (&[4000], 2), 8, &mut rng).unwrap();
        let [independent, stratified] = &m.accuracy[..] else {
            panic!("two exact rows per N and reward: {:?}", m.accuracy);
        };
        assert_eq!(independent.sampler, EXACT_OCCUPANCY);
        assert_eq!(stratified.sampler, EXACT_STRATIFIED);
        // 4,000 draws estimate a probability of 0.40 to within 2% (one sd): the ranks are
        // exact and the relative error well under 5%.
        for exact in [independent, stratified] {
            assert!(exact.spearman > 0.99, "{exact:?}");
            assert!(exact.relative_rmse < 0.05, "{exact:?}");
        }
        // With 8 futures, independent draws count the start's 0.40 with a standard deviation
        // of sqrt(0.4 * 0.6 / 8) = 0.17; the offset quantile's 8 strata leave at most one
        // stratum undecided (sd <= 0.5 / 8 = 0.06).
        let m = measure(&model, &probes, &[], (&[8], 64), 8, &mut rng).unwrap();
        let [independent, stratified] = &m.accuracy[..] else {
            panic!("two exact rows per N and reward: {:?}", m.accuracy);
        };
        assert!(
            stratified.relative_rmse < 0.5 * independent.relative_rmse,
            "{stratified:?} against {independent:?}"
        );
    }
}
