//! The training loop every learner shares: steps, progress, periodic atomic checkpoints and
//! `--resume`.
//!
//! Determinism: a learner draws the randomness of step `t` from a generator seeded by
//! `(seed, t)` ([`step_rng`]), never from a stream that runs across steps, so a run resumed
//! from a checkpoint at step `t` continues exactly as the uninterrupted run would have: the
//! same seed and thread count give the same weights, killed or not.
use std::path::{Path, PathBuf};
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::progress::TrainProgress;
use crate::{Result, TrainerError};
use microvalue_model::checkpoint::{
    Checkpoint, DatasetInfo, Manifest, TrainState, Weights, CHECKPOINT_VERSION,
};

/// A model being trained step by step.
pub trait Learner {
    /// Runs optimisation step `step` (0-based) and returns its loss.
    fn train_step(&mut self, step: u64) -> Result<f32>;
    /// Everything needed to continue training: networks, target networks, optimiser states.
    fn state(&self) -> Result<TrainState>;
    /// Restores what [`state`](Self::state) saved.
    fn restore(&mut self, state: TrainState) -> Result<()>;
    /// The f32 weights a controller needs.
    fn weights(&self) -> Weights;
    /// What acting needs beside the weights (goal set, normalisation, ...), stored in the manifest.
    fn model_info(&self) -> serde_json::Value;
}

/// The learning rate of step `step` that starts at `lr` and decays harmonically,
/// `lr / (1 + step / decay_steps)` (`decay_steps` 0: constant). It depends on the step alone,
/// so a resumed run follows the same schedule.
pub fn decayed_learning_rate(lr: f64, decay_steps: u64, step: u64) -> f64 {
    if decay_steps == 0 {
        lr
    } else {
        lr / (1.0 + step as f64 / decay_steps as f64)
    }
}

/// The random generator of step `step` of a run seeded with `seed`.
pub fn step_rng(seed: u64, step: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(step);
    rng
}

/// What to run and where to keep it.
#[derive(Clone, Debug)]
pub struct RunSpec {
    /// Learner kind written in the manifest, e.g. `wvf`.
    pub kind: String,
    /// The learner's configuration; a resumed run must have the same.
    pub config: serde_json::Value,
    /// The training data; a resumed run must have the same.
    pub dataset: DatasetInfo,
    /// Total optimisation steps of the run.
    pub steps: u64,
    /// Write a checkpoint every this many steps (and at the end).
    pub checkpoint_every: u64,
    /// Checkpoint directory.
    pub out: PathBuf,
    /// Continue from the checkpoint in `out` if there is one.
    pub resume: bool,
    /// Draw a progress bar on stderr.
    pub progress: bool,
    /// Stop (as if killed) after this step without the final checkpoint; for tests of resume.
    pub stop_after: Option<u64>,
}

/// What a run did.
#[derive(Clone, Debug)]
pub struct RunReport {
    /// The manifest of the last checkpoint written.
    pub manifest: Manifest,
    /// Steps run by this call (less than the total on resume).
    pub steps_run: u64,
    /// Wall-clock seconds of this call's steps.
    pub seconds: f64,
}

impl RunReport {
    /// Milliseconds per optimisation step in this call (checkpoint writes included).
    pub fn ms_per_step(&self) -> f64 {
        if self.steps_run == 0 {
            0.0
        } else {
            self.seconds * 1000.0 / self.steps_run as f64
        }
    }
}

/// Trains `learner` as `spec` says, writing checkpoints into `spec.out`.
pub fn run(learner: &mut dyn Learner, spec: &RunSpec) -> Result<RunReport> {
    if spec.checkpoint_every == 0 {
        return Err(TrainerError::BadConfig(
            "checkpoint interval must be at least 1 step".into(),
        ));
    }
    let (first_step, mut seconds_before) = start_point(learner, spec)?;
    let progress = TrainProgress::new(&spec.kind, spec.steps, first_step, spec.progress);
    let started = Instant::now();
    let mut manifest = None;
    let mut loss = f32::NAN;
    for step in first_step..spec.steps {
        loss = learner.train_step(step)?;
        let done = step + 1;
        if !loss.is_finite() {
            return Err(TrainerError::Diverged {
                step: done,
                what: "the loss".into(),
                value: loss,
            });
        }
        if done % 16 == 0 || done == spec.steps {
            progress.update(done, loss);
        }
        if spec.stop_after == Some(done) {
            break;
        }
        if done % spec.checkpoint_every == 0 || done == spec.steps {
            let seconds = seconds_before + started.elapsed().as_secs_f64();
            manifest = Some(save(learner, spec, done, seconds)?);
        }
    }
    progress.finish();
    let seconds = started.elapsed().as_secs_f64();
    let manifest = match manifest {
        Some(m) => m,
        None => {
            // Nothing was written by this call (already complete, or stopped early): report
            // the checkpoint on disk, or write one if there is none.
            match Checkpoint::read_manifest(&spec.out) {
                Ok(m) => m,
                Err(_) => {
                    seconds_before += seconds;
                    save(learner, spec, first_step, seconds_before)?
                }
            }
        }
    };
    let _ = loss;
    Ok(RunReport {
        manifest,
        steps_run: spec
            .stop_after
            .unwrap_or(spec.steps)
            .min(spec.steps)
            .saturating_sub(first_step),
        seconds,
    })
}

fn start_point(learner: &mut dyn Learner, spec: &RunSpec) -> Result<(u64, f64)> {
    let existing = spec
        .out
        .join(microvalue_model::checkpoint::MANIFEST_FILE)
        .exists();
    if !existing {
        return Ok((0, 0.0));
    }
    if !spec.resume {
        return Err(TrainerError::BadConfig(format!(
            "{} already holds a checkpoint: pass --resume to continue it, or choose another directory",
            spec.out.display()
        )));
    }
    let manifest = Checkpoint::read_manifest(&spec.out)?;
    let mismatch = |reason: String| TrainerError::ResumeMismatch {
        path: spec.out.clone(),
        reason,
    };
    if manifest.kind != spec.kind {
        return Err(mismatch(format!(
            "it holds a {} model, not {}",
            manifest.kind, spec.kind
        )));
    }
    if manifest.config != spec.config {
        return Err(mismatch(format!(
            "its configuration {} differs from {}",
            manifest.config, spec.config
        )));
    }
    if manifest.dataset != spec.dataset {
        return Err(mismatch(format!(
            "it was trained on dataset {} ({} transitions), not {} ({} transitions)",
            manifest.dataset.digest,
            manifest.dataset.transitions,
            spec.dataset.digest,
            spec.dataset.transitions
        )));
    }
    learner.restore(Checkpoint::load_state(&spec.out, &manifest)?)?;
    Ok((manifest.step, manifest.train_seconds))
}

fn save(learner: &dyn Learner, spec: &RunSpec, step: u64, seconds: f64) -> Result<Manifest> {
    let manifest = Manifest {
        format_version: CHECKPOINT_VERSION,
        kind: spec.kind.clone(),
        backend: crate::backend::backend_name().into(),
        config: spec.config.clone(),
        dataset: spec.dataset.clone(),
        step,
        total_steps: spec.steps,
        train_seconds: seconds,
        weights_file: String::new(),
        weights_crc32: 0,
        state_file: String::new(),
        state_crc32: 0,
        model: learner.model_info(),
    };
    let weights = learner.weights();
    if let Some((name, value)) = weights.first_non_finite() {
        return Err(TrainerError::Diverged {
            step,
            what: format!("weight {name}"),
            value,
        });
    }
    Ok(Checkpoint::save(
        &spec.out,
        manifest,
        &weights,
        &learner.state()?,
    )?)
}

/// True when `dir` holds a finished checkpoint of at least `steps` steps.
pub fn is_complete(dir: &Path, steps: u64) -> bool {
    Checkpoint::read_manifest(dir).is_ok_and(|m| m.step >= steps)
}

#[cfg(test)]
mod tests {
    use super::*;
    use microvalue_model::dense::{DenseLayer, DenseNetwork};

    /// A learner whose one weight is `step` and whose loss turns NaN at `nan_loss_at`, or
    /// whose weight turns NaN at `nan_weight_at` (0-based steps).
    struct Poisoned {
        weight: f32,
        nan_loss_at: Option<u64>,
        nan_weight_at: Option<u64>,
    }

    impl Learner for Poisoned {
        fn train_step(&mut self, step: u64) -> Result<f32> {
            self.weight = if self.nan_weight_at == Some(step) {
                f32::NAN
            } else {
                step as f32
            };
            Ok(if self.nan_loss_at == Some(step) {
                f32::NAN
            } else {
                1.0
            })
        }
        fn state(&self) -> Result<TrainState> {
            Ok(vec![("weight".into(), self.weight.to_le_bytes().to_vec())])
        }
        fn restore(&mut self, state: TrainState) -> Result<()> {
            self.weight = f32::from_le_bytes(state[0].1[..4].try_into().unwrap());
            Ok(())
        }
        fn weights(&self) -> Weights {
            let layer = DenseLayer {
                inputs: 1,
                outputs: 1,
                weight: vec![self.weight],
                bias: vec![0.0],
            };
            let mut weights = Weights::default();
            weights.insert_network("w", &DenseNetwork::new(vec![layer]).unwrap());
            weights
        }
        fn model_info(&self) -> serde_json::Value {
            serde_json::Value::Null
        }
    }

    fn spec(name: &str) -> RunSpec {
        let out =
            std::env::temp_dir().join(format!("microvalue-diverge-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        RunSpec {
            kind: "test".into(),
            config: serde_json::Value::Null,
            dataset: DatasetInfo {
                digest: "0".into(),
                scenario: "none".into(),
                episodes: 0,
                transitions: 0,
            },
            steps: 100,
            checkpoint_every: 10,
            out,
            resume: false,
            progress: false,
            stop_after: None,
        }
    }

    #[test]
    fn a_non_finite_loss_stops_the_run_and_keeps_the_last_good_checkpoint() {
        let spec = spec("loss");
        let mut learner = Poisoned {
            weight: 0.0,
            nan_loss_at: Some(24),
            nan_weight_at: None,
        };
        match run(&mut learner, &spec) {
            Err(TrainerError::Diverged {
                step: 25,
                what,
                value,
            }) => {
                assert_eq!(what, "the loss");
                assert!(value.is_nan());
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(Checkpoint::read_manifest(&spec.out).unwrap().step, 20);
        std::fs::remove_dir_all(&spec.out).unwrap();
    }

    #[test]
    fn non_finite_weights_are_never_written() {
        let spec = spec("weights");
        let mut learner = Poisoned {
            weight: 0.0,
            nan_loss_at: None,
            nan_weight_at: Some(39),
        };
        match run(&mut learner, &spec) {
            Err(TrainerError::Diverged { step: 40, what, .. }) => {
                assert_eq!(what, "weight w.0.weight")
            }
            other => panic!("{other:?}"),
        }
        let manifest = Checkpoint::read_manifest(&spec.out).unwrap();
        assert_eq!(manifest.step, 30);
        std::fs::remove_dir_all(&spec.out).unwrap();
    }
}
