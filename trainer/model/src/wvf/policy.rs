//! A trained WVF checkpoint as a policy: `pi(s) = argmax_a max_{g in G} Q(s, g, a)` for a goal
//! (single-goal reach) or a composed task (regions).
use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use microvalue_runtime::task::TaskExpr;

use super::compose::{ComposeError, HeadValues};
use super::inputs::{Head, Normaliser, Rewards};
use super::{Algo, CbcqConfig};
use crate::checkpoint::Checkpoint;
use crate::dataset::Region;
use crate::dense::DenseNetwork;
use crate::{ModelError, Result};

/// What acting needs beside the weights; stored in the checkpoint manifest's `model` field.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelInfo {
    /// The learner that trained the model.
    pub algo: Algo,
    /// The heads of the network's output, in order.
    pub heads: Vec<Head>,
    /// Observation normalisation.
    pub normaliser: Normaliser,
    /// The discrete action table (the `q` network's outputs follow it).
    pub action_table: Vec<Vec<f32>>,
    /// The acting goal set G (regions scenario; empty for reach, whose goal comes with the task).
    pub goal_set: Vec<Vec<f32>>,
    /// Reward constants the model was trained with.
    pub rewards: Rewards,
    /// Discrete BCQ threshold, used at acting time too.
    pub bcq_tau: Option<f32>,
    /// Continuous BCQ settings.
    pub cbcq: Option<CbcqConfig>,
    /// The scenario's target regions.
    pub regions: Vec<Region>,
}

#[derive(Clone)]
enum Networks {
    Discrete {
        q: DenseNetwork,
        behaviour: Option<(DenseNetwork, f32)>,
    },
    Continuous {
        critic: DenseNetwork,
        actor: DenseNetwork,
        decoder: DenseNetwork,
        config: CbcqConfig,
        // Boxed: the generator's state would make this variant hundreds of bytes larger than
        // the other (clippy::large_enum_variant), and every policy would carry it.
        rng: Box<ChaCha8Rng>,
    },
}

/// A WVF policy loaded from a checkpoint.
#[derive(Clone)]
pub struct WvfPolicy {
    info: ModelInfo,
    networks: Networks,
}

impl WvfPolicy {
    /// Loads the WVF checkpoint in `dir`. `seed` seeds continuous BCQ's candidate sampling.
    pub fn load(dir: &Path, seed: u64) -> Result<Self> {
        let checkpoint = Checkpoint::load(dir)?;
        if checkpoint.manifest.kind != "wvf" {
            return Err(ModelError::BadCheckpoint {
                path: dir.to_path_buf(),
                reason: format!("it holds a {} model, not a WVF", checkpoint.manifest.kind),
            });
        }
        let info: ModelInfo =
            serde_json::from_value(checkpoint.manifest.model.clone()).map_err(|e| {
                ModelError::BadCheckpoint {
                    path: dir.to_path_buf(),
                    reason: format!("model description: {e}"),
                }
            })?;
        let w = &checkpoint.weights;
        let networks = match info.algo {
            Algo::Dqn | Algo::Bcq => {
                let q = w.network("q")?;
                let behaviour = match info.bcq_tau {
                    Some(tau) => Some((w.network("behaviour")?, tau)),
                    None => None,
                };
                if let Some((model, _)) = &behaviour {
                    if model.inputs() != q.inputs() {
                        return Err(ModelError::BadCheckpoint {
                            path: dir.to_path_buf(),
                            reason: format!(
                                "its behaviour model takes {} inputs, not the {} state-goal inputs \
                                 (trained before BCQ's behaviour model was goal-conditioned: retrain)",
                                model.inputs(),
                                q.inputs()
                            ),
                        });
                    }
                }
                Networks::Discrete { q, behaviour }
            }
            Algo::Cbcq => Networks::Continuous {
                critic: w.network("critic")?,
                actor: w.network("actor")?,
                decoder: w.network("decoder")?,
                config: info.cbcq.clone().unwrap_or_default(),
                rng: Box::new(ChaCha8Rng::seed_from_u64(seed)),
            },
        };
        Ok(WvfPolicy { info, networks })
    }

    /// Reseeds continuous BCQ's candidate sampling (discrete models are deterministic).
    pub fn reseed(&mut self, seed: u64) {
        if let Networks::Continuous { rng, .. } = &mut self.networks {
            **rng = ChaCha8Rng::seed_from_u64(seed);
        }
    }

    /// The model description.
    pub fn info(&self) -> &ModelInfo {
        &self.info
    }

    /// The action for reaching `goal` from observation `obs` (single-goal reach: the goal set
    /// is `{goal}`).
    pub fn act_goal(&mut self, obs: &[f32], goal: &[f32]) -> Result<Vec<f32>> {
        let reach = self.info.heads.iter().position(|&h| h == Head::Reach);
        let score = |v: &HeadValues| -> std::result::Result<Vec<f32>, ComposeError> {
            Ok(v.row(reach.unwrap_or(0)).to_vec())
        };
        self.act_with(obs, &[goal.to_vec()], &score)
    }

    /// The action for the composed task `task`: the arg-max over actions of the max over
    /// the model's goal set of the composed values.
    pub fn act_task(&mut self, obs: &[f32], task: &TaskExpr) -> Result<Vec<f32>> {
        let goals = self.info.goal_set.clone();
        if goals.is_empty() {
            return Err(ModelError::BadConfig(
                "this model has no goal set (a single-goal reach model acts on goals, not task expressions)".into(),
            ));
        }
        let score = |v: &HeadValues| v.compose(task);
        self.act_with(obs, &goals, &score)
    }

    fn act_with(
        &mut self,
        obs: &[f32],
        goals: &[Vec<f32>],
        score: &dyn Fn(&HeadValues) -> std::result::Result<Vec<f32>, ComposeError>,
    ) -> Result<Vec<f32>> {
        let compose_err = |e: ComposeError| ModelError::BadConfig(e.to_string());
        let heads = &self.info.heads;
        let norm = &self.info.normaliser;
        let width = |what: &str, expected: usize, found: usize| {
            ModelError::BadConfig(format!(
                "the {what} has {found} numbers; this model takes {expected}"
            ))
        };
        if obs.len() != norm.observation_dim() {
            return Err(width("observation", norm.observation_dim(), obs.len()));
        }
        if let Some(goal) = goals.iter().find(|g| g.len() != norm.goal_dim()) {
            return Err(width("goal", norm.goal_dim(), goal.len()));
        }
        match &mut self.networks {
            Networks::Discrete { q, behaviour } => {
                let actions = self.info.action_table.len();
                let mut best = vec![f32::NEG_INFINITY; actions];
                let mut input = Vec::with_capacity(q.inputs());
                for goal in goals {
                    input.clear();
                    norm.push_state_goal(obs, goal, &mut input);
                    let values = q.forward(&input);
                    let mut task =
                        score(&HeadValues::new(heads, &values, actions)).map_err(compose_err)?;
                    if let Some((model, tau)) = behaviour {
                        // Only the actions the behaviour takes towards this goal:
                        // G(a|s,g) / max G = exp(logit - max logit) >= tau.
                        let logits = model.forward(&input);
                        let top = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                        for (v, l) in task.iter_mut().zip(&logits) {
                            if (l - top).exp() < *tau {
                                *v = f32::NEG_INFINITY;
                            }
                        }
                    }
                    best.iter_mut().zip(task).for_each(|(b, v)| *b = b.max(v));
                }
                let a = argmax(&best);
                Ok(self.info.action_table[a].clone())
            }
            Networks::Continuous {
                critic,
                actor,
                decoder,
                config,
                rng,
            } => {
                let o = norm.observation(obs);
                let action_dim = self.info.action_table.first().map_or(0, Vec::len);
                let mut best = (f32::NEG_INFINITY, vec![0.0; action_dim]);
                let mut input = Vec::new();
                for goal in goals {
                    let mut state_goal = Vec::new();
                    norm.push_state_goal(obs, goal, &mut state_goal);
                    for _ in 0..config.candidates {
                        let candidate = decode(decoder, &o, action_dim, config, rng);
                        input.clear();
                        input.extend_from_slice(&state_goal);
                        input.extend_from_slice(&candidate);
                        let perturbations = actor.forward(&input);
                        for p in perturbations.chunks_exact(action_dim) {
                            let action: Vec<f32> = (0..action_dim)
                                .map(|d| (candidate[d] + config.phi * p[d].tanh()).clamp(-1.0, 1.0))
                                .collect();
                            input.truncate(state_goal.len());
                            input.extend_from_slice(&action);
                            let values = critic.forward(&input);
                            let task =
                                score(&HeadValues::new(heads, &values, 1)).map_err(compose_err)?;
                            if task[0] > best.0 {
                                best = (task[0], action);
                            }
                        }
                    }
                }
                Ok(best.1)
            }
        }
    }
}

/// A generator sample: the decoder at a latent drawn from N(0, 1) clipped to the configured box.
fn decode(
    decoder: &DenseNetwork,
    obs: &[f32],
    action_dim: usize,
    config: &CbcqConfig,
    rng: &mut impl Rng,
) -> Vec<f32> {
    let mut input = obs.to_vec();
    input.extend((0..config.latent).map(|_| {
        let z: f32 = rng.sample(StandardNormal);
        z.clamp(-config.latent_clip, config.latent_clip)
    }));
    let out = decoder.forward(&input);
    out.iter().take(action_dim).map(|v| v.tanh()).collect()
}

fn argmax(values: &[f32]) -> usize {
    let mut best = 0;
    for (i, v) in values.iter().enumerate() {
        if *v > values[best] {
            best = i;
        }
    }
    best
}
