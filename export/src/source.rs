//! Reading a trained checkpoint (without burn): its manifest and safetensors weights
//! (`trainer/model/src/checkpoint/FORMAT.md`), written by a WVF or the DVF learner.
use std::path::Path;

use microvalue_model::checkpoint::{Checkpoint, MANIFEST_FILE};
use microvalue_model::dense::DenseNetwork;
use microvalue_model::dvf::model::DvfModel;
use microvalue_model::wvf::{Algo, ModelInfo};

use crate::{ExportError, Result};

/// A trained WVF with a discrete action table (offline DQN or discrete BCQ).
#[derive(Debug, Clone)]
pub struct WvfSource {
    /// What acting needs beside the weights (boxed, as a DVF's model: the tables make it
    /// most of a source's size).
    pub info: Box<ModelInfo>,
    /// The Q network.
    pub q: DenseNetwork,
    /// The behaviour network and BCQ's tau (discrete BCQ only).
    pub behaviour: Option<(DenseNetwork, f32)>,
    /// The discount it was trained with.
    pub gamma: f32,
    /// CRC-32 (hex) of the training data.
    pub dataset_digest: String,
}

/// A trained DVF.
#[derive(Debug, Clone)]
pub struct DvfSource {
    /// The f32 model (boxed: it is most of a source's size).
    pub model: Box<DvfModel>,
    /// CRC-32 (hex) of the training data.
    pub dataset_digest: String,
}

/// A checkpoint the exporter can turn into a blob.
#[derive(Debug, Clone)]
pub enum Source {
    /// A World Value Function.
    Wvf(WvfSource),
    /// A Diffusion Value Function.
    Dvf(DvfSource),
}

fn unsupported(dir: &Path, reason: impl Into<String>) -> ExportError {
    ExportError::Unsupported {
        path: dir.to_path_buf(),
        reason: reason.into(),
    }
}

impl Source {
    /// Reads the checkpoint in `dir`, whatever learner wrote it.
    pub fn load(dir: &Path) -> Result<Self> {
        let path = dir.join(MANIFEST_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| ExportError::io(&path, e))?;
        let manifest: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| unsupported(dir, format!("manifest.json is not JSON: {e}")))?;
        match manifest.get("kind").and_then(|k| k.as_str()) {
            Some("wvf") => Self::load_wvf(dir),
            Some("dvf") => {
                let checkpoint = Checkpoint::load(dir)?;
                Ok(Source::Dvf(DvfSource {
                    model: Box::new(DvfModel::from_checkpoint(&checkpoint, dir)?),
                    dataset_digest: checkpoint.manifest.dataset.digest,
                }))
            }
            Some(other) => Err(unsupported(dir, format!("it holds a {other} model"))),
            None => Err(unsupported(dir, "its manifest names no model kind")),
        }
    }

    fn load_wvf(dir: &Path) -> Result<Self> {
        let checkpoint = Checkpoint::load(dir)?;
        let info: ModelInfo = serde_json::from_value(checkpoint.manifest.model.clone())
            .map_err(|e| unsupported(dir, format!("model description: {e}")))?;
        let gamma = checkpoint
            .manifest
            .config
            .get("gamma")
            .and_then(|g| g.as_f64())
            .ok_or_else(|| unsupported(dir, "its configuration has no gamma"))?
            as f32;
        let weights = &checkpoint.weights;
        let behaviour = match (info.algo, info.bcq_tau) {
            (Algo::Cbcq, _) => {
                return Err(unsupported(
                    dir,
                    "continuous BCQ has no blob form: the runtime's WVF controller acts on a discrete action table (export dqn or bcq)",
                ))
            }
            (Algo::Bcq, Some(tau)) => Some((weights.network("behaviour")?, tau)),
            _ => None,
        };
        Ok(Source::Wvf(WvfSource {
            info: Box::new(info),
            q: weights.network("q")?,
            behaviour,
            gamma,
            dataset_digest: checkpoint.manifest.dataset.digest,
        }))
    }

    /// `wvf` or `dvf`.
    pub fn kind(&self) -> &'static str {
        match self {
            Source::Wvf(_) => "wvf",
            Source::Dvf(_) => "dvf",
        }
    }
}
