//! Checkpoints: a directory with a JSON manifest, f32 weights in safetensors and the training
//! state, written so that a kill at any moment leaves the last complete checkpoint readable.
//!
//! The layout is specified in `FORMAT.md` beside this file. In short:
//!
//! * `weights-<step>.safetensors`: the networks a controller needs, f32, named
//!   `<network>.<layer>.weight` (`[outputs, inputs]`) and `<network>.<layer>.bias`;
//! * `state-<step>.bin`: everything `--resume` needs (burn records of every network and optimiser);
//! * `manifest.json`: version, learner configuration, dataset digest, step, the two file names
//!   and their CRC-32s, and what acting needs beside the weights.
//!
//! Each file is written to a temporary name, synced and renamed; the manifest is renamed last and
//! older step files are deleted only after it, so the manifest always names complete files.
use std::collections::BTreeMap;
use std::fs;
use std::path::Path;

use safetensors::tensor::{Dtype, TensorView};
use serde::{Deserialize, Serialize};

use crate::dataset::Dataset;
use crate::dense::{DenseLayer, DenseNetwork};
use crate::{ModelError, Result};

/// Current checkpoint format version.
pub const CHECKPOINT_VERSION: u32 = 2;
/// Name of the manifest inside a checkpoint directory.
pub const MANIFEST_FILE: &str = "manifest.json";

/// Identifies the data a model was trained on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DatasetInfo {
    /// CRC-32 (hex) of the dataset's postcard encoding.
    pub digest: String,
    /// Scenario name.
    pub scenario: String,
    /// Episodes in the dataset.
    pub episodes: usize,
    /// Transitions in the dataset.
    pub transitions: usize,
}

impl DatasetInfo {
    /// Describes `dataset`.
    pub fn of(dataset: &Dataset) -> Self {
        let bytes = postcard::to_allocvec(dataset).expect("a dataset always encodes");
        DatasetInfo {
            digest: format!("{:08x}", crc32fast::hash(&bytes)),
            scenario: dataset.meta.scenario.clone(),
            episodes: dataset.episodes.len(),
            transitions: dataset.episodes.iter().map(|e| e.steps.len()).sum(),
        }
    }
}

/// The manifest of a checkpoint directory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`CHECKPOINT_VERSION`] when written.
    pub format_version: u32,
    /// Which learner wrote it, e.g. `wvf`.
    pub kind: String,
    /// Compute backend that trained it.
    pub backend: String,
    /// The learner's configuration (compared on resume).
    pub config: serde_json::Value,
    /// The data it was trained on (compared on resume).
    pub dataset: DatasetInfo,
    /// Optimisation steps done.
    pub step: u64,
    /// Steps the run was asked for.
    pub total_steps: u64,
    /// Wall-clock seconds spent training so far, over every resumed part of the run.
    pub train_seconds: f64,
    /// File of f32 weights, relative to the directory.
    pub weights_file: String,
    /// CRC-32 of the weights file.
    pub weights_crc32: u32,
    /// File of training state for resume, relative to the directory.
    pub state_file: String,
    /// CRC-32 of the state file.
    pub state_crc32: u32,
    /// What acting needs beside the weights (learner-specific).
    pub model: serde_json::Value,
}

/// Named f32 tensors: the content of a weights file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Weights {
    tensors: BTreeMap<String, (Vec<usize>, Vec<f32>)>,
}

impl Weights {
    /// The first tensor (by name) holding a NaN or infinite value, and that value.
    pub fn first_non_finite(&self) -> Option<(&str, f32)> {
        self.tensors.iter().find_map(|(name, (_, values))| {
            values
                .iter()
                .find(|v| !v.is_finite())
                .map(|&v| (name.as_str(), v))
        })
    }

    /// Adds the tensor `name` of `shape` (row-major `values`).
    pub fn insert(&mut self, name: &str, shape: Vec<usize>, values: Vec<f32>) {
        self.tensors.insert(name.into(), (shape, values));
    }

    /// The values of the tensor `name`, which must have `shape`.
    pub fn tensor(&self, name: &str, shape: &[usize]) -> Result<&[f32]> {
        match self.tensors.get(name) {
            Some((found, values)) if found == shape => Ok(values),
            Some((found, _)) => Err(ModelError::BadConfig(format!(
                "tensor {name} has shape {found:?}, expected {shape:?}"
            ))),
            None => Err(ModelError::BadConfig(format!("no tensor named {name}"))),
        }
    }

    /// Adds `layer` as `<name>.weight` (`[outputs, inputs]`) and `<name>.bias`.
    pub fn insert_layer(&mut self, name: &str, layer: &DenseLayer) {
        let shape = vec![layer.outputs, layer.inputs];
        self.insert(&format!("{name}.weight"), shape, layer.weight.clone());
        self.insert(
            &format!("{name}.bias"),
            vec![layer.outputs],
            layer.bias.clone(),
        );
    }

    /// The layer stored under `name`.
    pub fn layer(&self, name: &str) -> Result<DenseLayer> {
        let weight = format!("{name}.weight");
        let [outputs, inputs] = match self.tensors.get(&weight) {
            Some((shape, _)) => shape[..].try_into().map_err(|_| {
                ModelError::BadConfig(format!("{weight} has rank {}, expected 2", shape.len()))
            })?,
            None => return Err(ModelError::BadConfig(format!("no layer named {name}"))),
        };
        Ok(DenseLayer {
            inputs,
            outputs,
            weight: self.tensor(&weight, &[outputs, inputs])?.to_vec(),
            bias: self.tensor(&format!("{name}.bias"), &[outputs])?.to_vec(),
        })
    }

    /// Adds the layers of `network` as the layers `<name>.<i>`.
    pub fn insert_network(&mut self, name: &str, network: &DenseNetwork) {
        for (i, layer) in network.layers.iter().enumerate() {
            self.insert_layer(&format!("{name}.{i}"), layer);
        }
    }

    /// The network stored under `name`: its layers `<name>.0`, `<name>.1`, ... up to the first
    /// missing one.
    pub fn network(&self, name: &str) -> Result<DenseNetwork> {
        let mut layers = Vec::new();
        while self
            .tensors
            .contains_key(&format!("{name}.{}.weight", layers.len()))
        {
            layers.push(self.layer(&format!("{name}.{}", layers.len()))?);
        }
        if layers.is_empty() {
            return Err(ModelError::BadConfig(format!("no network named {name}")));
        }
        DenseNetwork::new(layers)
    }

    /// Names of the stored tensors.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.tensors.keys().map(String::as_str)
    }

    fn to_safetensors(&self) -> Vec<u8> {
        let bytes: Vec<(String, Vec<usize>, Vec<u8>)> = self
            .tensors
            .iter()
            .map(|(name, (shape, values))| {
                let raw = values.iter().flat_map(|v| v.to_le_bytes()).collect();
                (name.clone(), shape.clone(), raw)
            })
            .collect();
        let views: Vec<(String, TensorView<'_>)> = bytes
            .iter()
            .map(|(name, shape, raw)| {
                let view =
                    TensorView::new(Dtype::F32, shape.clone(), raw).expect("shape matches data");
                (name.clone(), view)
            })
            .collect();
        safetensors::serialize(views, None).expect("f32 tensors always serialise")
    }

    fn from_safetensors(bytes: &[u8]) -> std::result::Result<Self, String> {
        let file = safetensors::SafeTensors::deserialize(bytes).map_err(|e| e.to_string())?;
        let mut tensors = BTreeMap::new();
        for (name, view) in file.tensors() {
            if view.dtype() != Dtype::F32 {
                return Err(format!("tensor {name} is {:?}, expected F32", view.dtype()));
            }
            let values = view
                .data()
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect();
            tensors.insert(name, (view.shape().to_vec(), values));
        }
        Ok(Weights { tensors })
    }
}

/// Named opaque byte blobs (burn records) that let a run resume.
pub type TrainState = Vec<(String, Vec<u8>)>;

/// A loaded checkpoint: manifest and weights (the training state is read separately, on resume).
#[derive(Clone, Debug)]
pub struct Checkpoint {
    /// The manifest.
    pub manifest: Manifest,
    /// The f32 weights.
    pub weights: Weights,
}

impl Checkpoint {
    /// Reads the manifest of the checkpoint in `dir`.
    pub fn read_manifest(dir: &Path) -> Result<Manifest> {
        let path = dir.join(MANIFEST_FILE);
        let text = fs::read_to_string(&path).map_err(|e| ModelError::io("reading", &path, e))?;
        let manifest: Manifest =
            serde_json::from_str(&text).map_err(|e| bad(&path, e.to_string()))?;
        if manifest.format_version != CHECKPOINT_VERSION {
            return Err(bad(
                &path,
                format!(
                    "format version {} (this build reads {CHECKPOINT_VERSION})",
                    manifest.format_version
                ),
            ));
        }
        Ok(manifest)
    }

    /// Reads the checkpoint in `dir`: manifest and weights, checking the weights' CRC.
    pub fn load(dir: &Path) -> Result<Checkpoint> {
        let manifest = Self::read_manifest(dir)?;
        let bytes = read_checked(dir, &manifest.weights_file, manifest.weights_crc32)?;
        let weights = Weights::from_safetensors(&bytes)
            .map_err(|e| bad(&dir.join(&manifest.weights_file), e))?;
        Ok(Checkpoint { manifest, weights })
    }

    /// Reads the training state named by `manifest`.
    pub fn load_state(dir: &Path, manifest: &Manifest) -> Result<TrainState> {
        let bytes = read_checked(dir, &manifest.state_file, manifest.state_crc32)?;
        postcard::from_bytes(&bytes)
            .map_err(|e| bad(&dir.join(&manifest.state_file), e.to_string()))
    }

    /// Writes a checkpoint into `dir` (created if missing). `manifest`'s file names and CRCs are
    /// filled in here; older step files in `dir` are removed once the new manifest is in place.
    pub fn save(
        dir: &Path,
        mut manifest: Manifest,
        weights: &Weights,
        state: &TrainState,
    ) -> Result<Manifest> {
        fs::create_dir_all(dir).map_err(|e| ModelError::io("creating", dir, e))?;
        let weights_bytes = weights.to_safetensors();
        let state_bytes = postcard::to_allocvec(state).expect("byte blobs always encode");
        manifest.format_version = CHECKPOINT_VERSION;
        manifest.weights_file = format!("weights-{:08}.safetensors", manifest.step);
        manifest.weights_crc32 = crc32fast::hash(&weights_bytes);
        manifest.state_file = format!("state-{:08}.bin", manifest.step);
        manifest.state_crc32 = crc32fast::hash(&state_bytes);
        write_atomic(&dir.join(&manifest.weights_file), &weights_bytes)?;
        write_atomic(&dir.join(&manifest.state_file), &state_bytes)?;
        let json = serde_json::to_vec_pretty(&manifest).expect("a manifest always encodes");
        write_atomic(&dir.join(MANIFEST_FILE), &json)?;
        remove_stale(dir, &manifest)?;
        Ok(manifest)
    }
}

fn bad(path: &Path, reason: String) -> ModelError {
    ModelError::BadCheckpoint {
        path: path.to_path_buf(),
        reason,
    }
}

fn read_checked(dir: &Path, name: &str, crc: u32) -> Result<Vec<u8>> {
    if name.contains('/') || name.contains("..") {
        return Err(bad(dir, format!("file name {name:?} leaves the directory")));
    }
    let path = dir.join(name);
    let bytes = fs::read(&path).map_err(|e| ModelError::io("reading", &path, e))?;
    let actual = crc32fast::hash(&bytes);
    if actual != crc {
        return Err(bad(
            &path,
            format!("CRC-32 {actual:08x}, manifest says {crc:08x}"),
        ));
    }
    Ok(bytes)
}

/// Writes `bytes` to `path` atomically ([`crate::atomic_file::write`]).
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    crate::atomic_file::write(path, bytes).map_err(|e| ModelError::io("writing", path, e))
}

fn remove_stale(dir: &Path, manifest: &Manifest) -> Result<()> {
    let entries = fs::read_dir(dir).map_err(|e| ModelError::io("listing", dir, e))?;
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        let ours = (name.starts_with("weights-") && name.ends_with(".safetensors"))
            || (name.starts_with("state-") && name.ends_with(".bin"))
            || name.contains(".tmp");
        if ours && name != manifest.weights_file && name != manifest.state_file {
            fs::remove_file(entry.path())
                .map_err(|e| ModelError::io("removing", entry.path(), e))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn manifest(step: u64) -> Manifest {
        Manifest {
            format_version: 0,
            kind: "test".into(),
            backend: "none".into(),
            config: serde_json::json!({"lr": 0.001}),
            dataset: DatasetInfo {
                digest: "00000000".into(),
                scenario: "reach".into(),
                episodes: 1,
                transitions: 2,
            },
            step,
            total_steps: 10,
            train_seconds: 1.5,
            weights_file: String::new(),
            weights_crc32: 0,
            state_file: String::new(),
            state_crc32: 0,
            model: serde_json::json!({}),
        }
    }

    fn network() -> DenseNetwork {
        DenseNetwork::new(vec![
            DenseLayer {
                inputs: 2,
                outputs: 3,
                weight: vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
                bias: vec![0.5, -0.5, 0.25],
            },
            DenseLayer {
                inputs: 3,
                outputs: 1,
                weight: vec![-1.0, 0.0, 1.0],
                bias: vec![2.0],
            },
        ])
        .unwrap()
    }

    fn temp_dir(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("microvalue-ckpt-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn round_trip_keeps_weights_state_and_manifest() {
        let dir = temp_dir("roundtrip");
        let mut weights = Weights::default();
        weights.insert_network("q", &network());
        let state: TrainState = vec![("q".into(), vec![1, 2, 3])];
        let written = Checkpoint::save(&dir, manifest(5), &weights, &state).unwrap();
        let loaded = Checkpoint::load(&dir).unwrap();
        assert_eq!(loaded.manifest, written);
        assert_eq!(loaded.weights.network("q").unwrap(), network());
        assert_eq!(Checkpoint::load_state(&dir, &written).unwrap(), state);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_newer_checkpoint_replaces_the_older_files() {
        let dir = temp_dir("replace");
        let weights = Weights::default();
        Checkpoint::save(&dir, manifest(1), &weights, &vec![]).unwrap();
        Checkpoint::save(&dir, manifest(2), &weights, &vec![]).unwrap();
        let mut names: Vec<String> = fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        names.sort();
        assert_eq!(
            names,
            [
                "manifest.json",
                "state-00000002.bin",
                "weights-00000002.safetensors"
            ]
        );
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_corrupted_weights_file_is_reported() {
        let dir = temp_dir("corrupt");
        let mut weights = Weights::default();
        weights.insert_network("q", &network());
        let m = Checkpoint::save(&dir, manifest(3), &weights, &vec![]).unwrap();
        let path = dir.join(&m.weights_file);
        let mut bytes = fs::read(&path).unwrap();
        let last = bytes.len() - 1;
        bytes[last] ^= 0xff;
        fs::write(&path, bytes).unwrap();
        let err = Checkpoint::load(&dir).unwrap_err();
        assert!(matches!(err, ModelError::BadCheckpoint { .. }), "{err}");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_future_version_is_refused() {
        let dir = temp_dir("version");
        let m = Checkpoint::save(&dir, manifest(1), &Weights::default(), &vec![]).unwrap();
        let mut future = m.clone();
        future.format_version = CHECKPOINT_VERSION + 1;
        fs::write(
            dir.join(MANIFEST_FILE),
            serde_json::to_vec(&future).unwrap(),
        )
        .unwrap();
        let err = Checkpoint::read_manifest(&dir).unwrap_err();
        assert!(err.to_string().contains("format version"), "{err}");
        fs::remove_dir_all(&dir).unwrap();
    }
}
