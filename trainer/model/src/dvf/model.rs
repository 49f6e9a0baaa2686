//! A trained DVF in f32: sampling the occupancy, reading out Q, and choosing actions; and the
//! model as a checkpoint holds it.
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::checkpoint::{Checkpoint, Weights};
use crate::dvf::condition::Normaliser;
use crate::dvf::dense::Norm;
use crate::dvf::networks::{
    DenoiserShape, DenseBlock, DenseDenoiser, DenseRewardModel, NORM_EPSILON,
};
use crate::dvf::reward::Reward;
use crate::dvf::sampler::{Prediction, Sampler};
use crate::dvf::schedule::CosineSchedule;
use crate::ModelError;

/// The trained occupancy model and reward model, with what is needed to use them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DvfModel {
    /// Maps states and positions to network units.
    pub normaliser: Normaliser,
    /// Discount of the occupancy.
    pub gamma: f32,
    /// Diffusion training steps `T`.
    pub diffusion_steps: usize,
    /// Whether training gave the condition the behaviour's goal (`DvfConfig::goal_dropout`
    /// below 1); a model trained without it is always asked with the goal hidden.
    pub uses_goal: bool,
    /// What the denoiser's output predicts.
    pub prediction: Prediction,
    /// The occupancy denoiser.
    pub denoiser: DenseDenoiser,
    /// The reward model `r_psi(x, g)`.
    pub reward: DenseRewardModel,
    /// The data's discrete action table, which the controller chooses from.
    pub action_table: Vec<Vec<f32>>,
}

/// What a DVF checkpoint's manifest holds beside the weights (its `model` field).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct ModelInfo {
    normaliser: Normaliser,
    gamma: f32,
    diffusion_steps: usize,
    uses_goal: bool,
    prediction: Prediction,
    shape: DenoiserShape,
    action_table: Vec<Vec<f32>>,
}

impl DvfModel {
    /// The networks as a checkpoint's named tensors (`trainer/model/src/checkpoint/FORMAT.md`):
    /// `denoiser.{x_in,t_in,c_in,out}`, `denoiser.blocks.<i>.{first,second}` and the layers
    /// `reward.<i>`, each with `.weight` and `.bias`; the norms' `.gamma` and `.beta` under
    /// `denoiser.blocks.<i>.norm` and `denoiser.out_norm`.
    pub fn weights(&self) -> Weights {
        let d = &self.denoiser;
        let mut w = Weights::default();
        for (name, layer) in [
            ("x_in", &d.x_in),
            ("t_in", &d.t_in),
            ("c_in", &d.c_in),
            ("out", &d.out),
        ] {
            w.insert_layer(&format!("denoiser.{name}"), layer);
        }
        let insert_norm = |w: &mut Weights, name: &str, norm: &Norm| {
            w.insert(
                &format!("{name}.gamma"),
                vec![norm.gamma.len()],
                norm.gamma.clone(),
            );
            w.insert(
                &format!("{name}.beta"),
                vec![norm.beta.len()],
                norm.beta.clone(),
            );
        };
        for (i, block) in d.blocks.iter().enumerate() {
            let name = format!("denoiser.blocks.{i}");
            insert_norm(&mut w, &format!("{name}.norm"), &block.norm);
            w.insert_layer(&format!("{name}.first"), &block.first);
            w.insert_layer(&format!("{name}.second"), &block.second);
        }
        insert_norm(&mut w, "denoiser.out_norm", &d.out_norm);
        for (i, layer) in self.reward.layers.iter().enumerate() {
            w.insert_layer(&format!("reward.{i}"), layer);
        }
        w
    }

    /// What the checkpoint's manifest keeps beside [`weights`](Self::weights).
    pub fn info(&self) -> serde_json::Value {
        serde_json::to_value(ModelInfo {
            normaliser: self.normaliser.clone(),
            gamma: self.gamma,
            diffusion_steps: self.diffusion_steps,
            uses_goal: self.uses_goal,
            prediction: self.prediction,
            shape: self.denoiser.shape,
            action_table: self.action_table.clone(),
        })
        .expect("a model description always encodes")
    }

    /// The model a DVF checkpoint holds.
    pub fn from_checkpoint(checkpoint: &Checkpoint, dir: &Path) -> crate::Result<Self> {
        let bad = |reason: String| ModelError::BadCheckpoint {
            path: dir.to_path_buf(),
            reason,
        };
        let manifest = &checkpoint.manifest;
        if manifest.kind != "dvf" {
            return Err(bad(format!(
                "it holds a {} model, not a DVF",
                manifest.kind
            )));
        }
        let info: ModelInfo = serde_json::from_value(manifest.model.clone())
            .map_err(|e| bad(format!("model description: {e}")))?;
        let w = &checkpoint.weights;
        let h = info.shape.hidden;
        let norm = |name: &str| -> crate::Result<Norm> {
            Ok(Norm {
                gamma: w.tensor(&format!("{name}.gamma"), &[h])?.to_vec(),
                beta: w.tensor(&format!("{name}.beta"), &[h])?.to_vec(),
                epsilon: NORM_EPSILON,
            })
        };
        let blocks = (0..info.shape.blocks)
            .map(|i| {
                let name = format!("denoiser.blocks.{i}");
                Ok(DenseBlock {
                    norm: norm(&format!("{name}.norm"))?,
                    first: w.layer(&format!("{name}.first"))?,
                    second: w.layer(&format!("{name}.second"))?,
                })
            })
            .collect::<crate::Result<_>>()?;
        let denoiser = DenseDenoiser {
            shape: info.shape,
            x_in: w.layer("denoiser.x_in")?,
            t_in: w.layer("denoiser.t_in")?,
            c_in: w.layer("denoiser.c_in")?,
            blocks,
            out_norm: norm("denoiser.out_norm")?,
            out: w.layer("denoiser.out")?,
        };
        let reward = DenseRewardModel {
            layers: w.network("reward")?.layers,
        };
        Ok(DvfModel {
            normaliser: info.normaliser,
            gamma: info.gamma,
            diffusion_steps: info.diffusion_steps,
            uses_goal: info.uses_goal,
            prediction: info.prediction,
            denoiser,
            reward,
            action_table: info.action_table,
        })
    }

    /// Loads the model of the DVF checkpoint in `dir`.
    pub fn load(dir: &Path) -> crate::Result<Self> {
        Self::from_checkpoint(&Checkpoint::load(dir)?, dir)
    }

    /// The cosine schedule the model was trained with.
    pub fn schedule(&self) -> CosineSchedule {
        CosineSchedule::new(self.diffusion_steps)
    }

    /// The fixed `k`-step DDIM sampler of this model.
    pub fn ddim(&self, k: usize) -> crate::Result<Sampler> {
        Ok(Sampler::Ddim(self.schedule().ddim(k)?))
    }

    /// The full ancestral sampler of this model.
    pub fn ancestral(&self) -> Sampler {
        Sampler::Ancestral(self.schedule())
    }

    /// `n` goal-space samples of the discounted occupancy of taking `action` after the
    /// observations `history` (oldest first, current last), the behaviour heading for `goal`
    /// (`None`: the goal-marginal occupancy).
    pub fn sample_futures<O: AsRef<[f32]>>(
        &self,
        sampler: &Sampler,
        history: &[O],
        action: &[f32],
        goal: Option<&[f32]>,
        n: usize,
        seed: u64,
    ) -> crate::Result<Vec<Vec<f32>>> {
        if history.is_empty() {
            return Err(ModelError::BadInput(
                "the observation history is empty".into(),
            ));
        }
        let goal = goal.filter(|_| self.uses_goal);
        let c = self.normaliser.condition(history, action, goal);
        Ok(sampler
            .sample(&self.denoiser, self.prediction, &c, n, seed)
            .into_iter()
            .map(|u| self.normaliser.position_from_unit(&u))
            .collect())
    }

    /// `Q(s, a) = 1 / (1 - gamma) * mean r(x)` over `futures`.
    pub fn q_from_futures(&self, futures: &[Vec<f32>], reward: &Reward) -> f32 {
        let learned = |x: &[f32], goal: &[f32]| self.learned_reward(x, goal);
        let mean = futures.iter().map(|x| reward.at(x, &learned)).sum::<f32>()
            / futures.len().max(1) as f32;
        mean / (1.0 - self.gamma)
    }

    /// The learned reward model's `r(x)` for reaching `goal`, both goal-space points.
    pub fn learned_reward(&self, x: &[f32], goal: &[f32]) -> f32 {
        let n = &self.normaliser;
        self.reward
            .reward(&n.position_to_unit(x), &n.position_to_unit(goal))
    }
}

/// How the DVF controller acts.
#[derive(Clone, Debug, PartialEq)]
pub struct ActingConfig {
    /// The sampler (the method's default: DDIM with K = 4).
    pub sampler: Sampler,
    /// Samples per action (N, default 8).
    pub samples: usize,
    /// Regions tasks: how many of the task's regions, the nearest to the achieved goal, are behaviour
    /// goals (`reward::behaviour_goals`; default 1).
    pub behaviour_goals: usize,
    /// Weight of the exploration bonus `||x - phi(s)||` (0: off).
    pub exploration: f32,
    /// Seed of the sampler's noise; the step number is mixed in.
    pub seed: u64,
}

/// The arg-max over `actions` of `Q(s, a)` (plus the exploration bonus) for `reward`, with the
/// Q of every action, the occupancy that of the behaviour heading for `goal` (`None`: hidden).
/// Ties go to the first action.
pub fn choose_action<O: AsRef<[f32]>>(
    model: &DvfModel,
    acting: &ActingConfig,
    history: &[O],
    goal: Option<&[f32]>,
    actions: &[Vec<f32>],
    reward: &Reward,
    step: u64,
) -> crate::Result<(usize, Vec<f32>)> {
    let current = history
        .last()
        .ok_or_else(|| ModelError::BadInput("the observation history is empty".into()))?;
    let here = model.normaliser.achieved_goal(current.as_ref());
    let mut scores = Vec::with_capacity(actions.len());
    for action in actions {
        // The same noise for every action (common random numbers) makes the comparison fairer.
        let seed = acting.seed ^ step.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        let futures =
            model.sample_futures(&acting.sampler, history, action, goal, acting.samples, seed)?;
        let mut q = model.q_from_futures(&futures, reward);
        if acting.exploration != 0.0 {
            let bonus = futures
                .iter()
                .map(|x| {
                    x.iter()
                        .zip(&here)
                        .map(|(a, b)| (a - b) * (a - b))
                        .sum::<f32>()
                        .sqrt()
                })
                .sum::<f32>()
                / futures.len().max(1) as f32;
            q += acting.exploration * bonus;
        }
        scores.push(q);
    }
    let best = scores
        .iter()
        .enumerate()
        .fold(None::<(usize, f32)>, |best, (i, &q)| match best {
            Some((_, b)) if b >= q => best,
            _ => Some((i, q)),
        })
        .map(|(i, _)| i)
        .ok_or_else(|| ModelError::BadInput("the action table is empty".into()))?;
    Ok((best, scores))
}
