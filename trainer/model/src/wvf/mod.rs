//! World Value Functions as trained (`docs/wvf.md`): the learner a checkpoint names, the
//! networks' inputs and heads, Boolean task composition, and acting from a checkpoint.
//!
//! * [`inputs`]: heads, reward constants, the normaliser and the goal set;
//! * [`compose`]: OR / AND / NOT over the heads' values;
//! * [`policy`]: a checkpoint as a policy: goals and tasks to actions.
use serde::{Deserialize, Serialize};

use crate::{ModelError, Result};

pub mod compose;
pub mod inputs;
pub mod policy;

pub use inputs::{Head, Rewards};
pub use policy::{ModelInfo, WvfPolicy};

/// Which offline learner trains the WVF.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Algo {
    /// Offline DQN over the action table.
    Dqn,
    /// Discrete BCQ over the action table.
    Bcq,
    /// Continuous BCQ over continuous actions.
    Cbcq,
}

impl std::str::FromStr for Algo {
    type Err = ModelError;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "dqn" => Ok(Algo::Dqn),
            "bcq" => Ok(Algo::Bcq),
            "cbcq" => Ok(Algo::Cbcq),
            other => Err(ModelError::BadConfig(format!(
                "unknown algorithm {other:?}: use dqn, bcq or cbcq"
            ))),
        }
    }
}

impl std::fmt::Display for Algo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Algo::Dqn => "dqn",
            Algo::Bcq => "bcq",
            Algo::Cbcq => "cbcq",
        })
    }
}

/// Continuous-BCQ settings (the method's defaults, `docs/method.md#continuous-bcq`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CbcqConfig {
    /// Latent width of the VAE generator.
    pub latent: usize,
    /// Latent samples are clipped to `[-latent_clip, latent_clip]` when decoding.
    pub latent_clip: f32,
    /// Largest perturbation the actor adds, Phi.
    pub phi: f32,
    /// Candidate actions sampled per state, n.
    pub candidates: usize,
    /// Weight of the smaller twin critic in the target, lambda.
    pub lambda: f32,
}

impl Default for CbcqConfig {
    fn default() -> Self {
        CbcqConfig {
            latent: 6,
            latent_clip: 0.5,
            phi: 0.05,
            candidates: 10,
            lambda: 0.75,
        }
    }
}
