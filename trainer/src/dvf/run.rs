//! Running a DVF training to the end: progress bar, periodic atomic checkpoints, `--resume`.
//!
//! A checkpoint directory holds `model-<step>.json` (the f32 [`DvfModel`] a controller needs;
//! in the int8 phase of `int8_steps`, its denoiser's weight matrices on the int8 grid),
//! `state-<step>.bin` (postcard of the burn records of both networks and both optimisers) and
//! `manifest.json` (written last: configuration, dataset digest, step, the two file names and
//! their CRC-32s). Every file is written to a temporary name, synced and renamed, and the files
//! of older steps are deleted only after the new manifest is in place, so a run killed at any
//! moment leaves a complete checkpoint. Batches are drawn from a generator seeded by `(seed, step)`, so a run
//! resumed at step `t` continues exactly as the uninterrupted run.
use std::fs;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::dataset::Dataset;
use crate::dvf::learner::{DvfConfig, DvfLearner};
use crate::dvf::model::DvfModel;
use crate::dvf::DvfError;
use crate::progress::TrainProgress;
use crate::TrainerError;

/// Version of the DVF checkpoint layout.
pub const DVF_CHECKPOINT_VERSION: u32 = 2;
const MANIFEST: &str = "manifest.json";

/// The manifest of a DVF checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DvfManifest {
    /// [`DVF_CHECKPOINT_VERSION`].
    pub format_version: u32,
    /// Always `dvf`.
    pub kind: String,
    /// The run's configuration.
    pub config: DvfConfig,
    /// CRC-32 (hex) of the training dataset's postcard bytes.
    pub dataset_digest: String,
    /// Transitions in the training dataset.
    pub transitions: usize,
    /// Steps done.
    pub step: u64,
    /// Seconds of training so far, over every resumed part.
    pub train_seconds: f64,
    /// File of the f32 model, relative to the directory.
    pub model_file: String,
    /// CRC-32 of the model file.
    pub model_crc32: u32,
    /// File of the training state, relative to the directory.
    pub state_file: String,
    /// CRC-32 of the state file.
    pub state_crc32: u32,
}

/// Where and how to run.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Checkpoint directory.
    pub out: PathBuf,
    /// Continue the checkpoint in `out`.
    pub resume: bool,
    /// Draw a progress bar on stderr.
    pub progress: bool,
    /// Checkpoint every this many steps (and at the end).
    pub checkpoint_every: u64,
    /// Stop after this step without the final checkpoint, as if killed (for tests of resume).
    pub stop_after: Option<u64>,
}

/// The CRC-32 digest of a dataset, as the manifest records it.
pub fn dataset_digest(dataset: &Dataset) -> String {
    let bytes = postcard::to_allocvec(dataset).expect("a dataset always encodes");
    format!("{:08x}", crc32fast::hash(&bytes))
}

/// Trains `learner` (built on `dataset`) to `learner.config().total_steps()`, as `options` say, and
/// returns the manifest of the last checkpoint.
pub fn train(
    learner: &mut DvfLearner,
    dataset: &Dataset,
    options: &RunOptions,
) -> Result<DvfManifest, DvfError> {
    if options.checkpoint_every == 0 {
        return Err(DvfError::BadConfig(
            "the checkpoint interval must be at least 1 step".into(),
        ));
    }
    let digest = dataset_digest(dataset);
    let transitions = dataset.episodes.iter().map(|e| e.steps.len()).sum();
    let (first, seconds_before) = start(learner, &digest, options)?;
    let total = learner.config().total_steps();
    let bar = TrainProgress::new("dvf", total, first, options.progress);
    let started = Instant::now();
    let mut manifest = None;
    for step in first..total {
        let loss = learner.train_step(step);
        let done = step + 1;
        for (what, value) in [
            ("the denoiser's loss", Some(loss.denoise)),
            ("the reward loss", loss.reward),
        ] {
            if let Some(value) = value.filter(|v| !v.is_finite()) {
                return Err(TrainerError::Diverged {
                    step: done,
                    what: what.into(),
                    value,
                }
                .into());
            }
        }
        if done % 16 == 0 || done == total {
            // The bar shows the denoiser's loss, the one that matters for sampling.
            bar.update(done, loss.denoise);
        }
        if options.stop_after == Some(done) {
            bar.finish();
            return read_manifest(&options.out);
        }
        if done % options.checkpoint_every == 0 || done == total {
            let m = DvfManifest {
                format_version: DVF_CHECKPOINT_VERSION,
                kind: "dvf".into(),
                config: learner.config().clone(),
                dataset_digest: digest.clone(),
                transitions,
                step: done,
                train_seconds: seconds_before + started.elapsed().as_secs_f64(),
                model_file: format!("model-{done}.json"),
                model_crc32: 0,
                state_file: format!("state-{done}.bin"),
                state_crc32: 0,
            };
            manifest = Some(save(&options.out, learner, m)?);
        }
    }
    bar.finish();
    match manifest {
        Some(m) => Ok(m),
        None => read_manifest(&options.out),
    }
}

fn start(
    learner: &mut DvfLearner,
    digest: &str,
    options: &RunOptions,
) -> Result<(u64, f64), DvfError> {
    if !options.out.join(MANIFEST).exists() {
        return Ok((0, 0.0));
    }
    if !options.resume {
        return Err(DvfError::BadConfig(format!(
            "{} already holds a checkpoint: pass --resume to continue it, or choose another directory",
            options.out.display()
        )));
    }
    let manifest = read_manifest(&options.out)?;
    let mismatch = |reason: String| {
        DvfError::Trainer(TrainerError::ResumeMismatch {
            path: options.out.clone(),
            reason,
        })
    };
    let asked = learner.config();
    if &manifest.config != asked {
        // Another step count alone extends (or shortens) the run, as for every learner; every
        // other setting shapes the steps already taken.
        let other_steps_only = DvfConfig {
            steps: asked.steps,
            ..manifest.config.clone()
        } == *asked;
        if !other_steps_only {
            return Err(mismatch(format!(
                "its configuration {:?} differs from {:?}",
                manifest.config, asked
            )));
        }
        if manifest.config.distill_steps > 0 {
            return Err(mismatch(format!(
                "its {} distillation steps follow its {} training steps, so its training \
                 cannot be extended",
                manifest.config.distill_steps, manifest.config.steps
            )));
        }
        if manifest.step > asked.total_steps() {
            return Err(mismatch(format!(
                "it has run {} steps, more than the {} asked for",
                manifest.step,
                asked.total_steps()
            )));
        }
    }
    if manifest.dataset_digest != digest {
        return Err(mismatch(format!(
            "it was trained on dataset {}, not {digest}",
            manifest.dataset_digest
        )));
    }
    let state_path = options.out.join(&manifest.state_file);
    let bytes = read_checked(&state_path, manifest.state_crc32)?;
    let state: Vec<(String, Vec<u8>)> =
        postcard::from_bytes(&bytes).map_err(|e| bad(&state_path, e.to_string()))?;
    learner.restore(&state)?;
    Ok((manifest.step, manifest.train_seconds))
}

fn bad(path: &Path, reason: String) -> DvfError {
    DvfError::Trainer(TrainerError::BadCheckpoint {
        path: path.to_path_buf(),
        reason,
    })
}

fn read_checked(path: &Path, crc: u32) -> Result<Vec<u8>, DvfError> {
    let bytes = fs::read(path).map_err(|e| DvfError::io(path, e))?;
    if crc32fast::hash(&bytes) != crc {
        return Err(bad(path, "its CRC-32 does not match the manifest".into()));
    }
    Ok(bytes)
}

fn save(
    dir: &Path,
    learner: &DvfLearner,
    mut manifest: DvfManifest,
) -> Result<DvfManifest, DvfError> {
    fs::create_dir_all(dir).map_err(|e| DvfError::io(dir, e))?;
    let model = serde_json::to_vec(&learner.model()).expect("a model always encodes");
    let state = postcard::to_allocvec(&learner.state()?).expect("named bytes always encode");
    manifest.model_crc32 = crc32fast::hash(&model);
    manifest.state_crc32 = crc32fast::hash(&state);
    let old = read_manifest(dir).ok();
    write_atomic(&dir.join(&manifest.model_file), &model)?;
    write_atomic(&dir.join(&manifest.state_file), &state)?;
    let text = serde_json::to_vec_pretty(&manifest).expect("a manifest always encodes");
    write_atomic(&dir.join(MANIFEST), &text)?;
    // Only now is the old checkpoint unreferenced.
    if let Some(old) = old {
        for file in [old.model_file, old.state_file] {
            if file != manifest.model_file && file != manifest.state_file {
                let _ = fs::remove_file(dir.join(file));
            }
        }
    }
    Ok(manifest)
}

/// Writes `bytes` to `path` atomically ([`crate::atomic_file::write`]).
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), DvfError> {
    crate::atomic_file::write(path, bytes).map_err(|e| DvfError::io(path, e))
}

/// Reads the manifest of the DVF checkpoint in `dir`.
pub fn read_manifest(dir: &Path) -> Result<DvfManifest, DvfError> {
    let path = dir.join(MANIFEST);
    let text = fs::read(&path).map_err(|e| DvfError::io(&path, e))?;
    let manifest: DvfManifest =
        serde_json::from_slice(&text).map_err(|e| bad(&path, e.to_string()))?;
    if manifest.format_version != DVF_CHECKPOINT_VERSION || manifest.kind != "dvf" {
        return Err(bad(
            &path,
            format!(
                "a {} checkpoint of version {} (this build reads dvf version {DVF_CHECKPOINT_VERSION})",
                manifest.kind, manifest.format_version
            ),
        ));
    }
    Ok(manifest)
}

/// Loads the f32 model of the DVF checkpoint in `dir`.
pub fn load_model(dir: &Path) -> Result<DvfModel, DvfError> {
    let manifest = read_manifest(dir)?;
    let path = dir.join(&manifest.model_file);
    let bytes = read_checked(&path, manifest.model_crc32)?;
    serde_json::from_slice(&bytes).map_err(|e| bad(&path, e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dvf::data::OccupancyData;
    use crate::dvf::denoiser::DenoiserShape;
    use crate::dvf::testdata::{point_reach_dataset, training_device};

    /// Held by each test here that trains: learners draw their initial weights lazily from
    /// the device's one shared generator, so two of these tests training at once would
    /// interleave their draws and break the weight comparisons.
    static TRAINING: std::sync::Mutex<()> = std::sync::Mutex::new(());

    fn serial() -> std::sync::MutexGuard<'static, ()> {
        TRAINING
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    fn config() -> DvfConfig {
        // 24 training and 16 distillation steps: the checkpoint of step 30 holds the teacher.
        DvfConfig {
            steps: 24,
            distill_steps: 16,
            batch: 32,
            shape: DenoiserShape {
                hidden: 16,
                blocks: 1,
                time_embedding: 8,
            },
            reward_hidden: vec![8],
            ..DvfConfig::default()
        }
    }

    fn options(out: &Path, resume: bool, stop_after: Option<u64>) -> RunOptions {
        RunOptions {
            out: out.to_path_buf(),
            resume,
            progress: false,
            checkpoint_every: 10,
            stop_after,
        }
    }

    fn scratch(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("microvalue-dvf-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn a_killed_run_resumes_to_the_same_weights() {
        let _serial = serial();
        let dataset = point_reach_dataset(30, 0.5, 1);
        let learner = || {
            DvfLearner::new(
                OccupancyData::new(&dataset).unwrap(),
                config(),
                training_device(),
            )
            .unwrap()
        };
        let whole = scratch("whole");
        let m = train(&mut learner(), &dataset, &options(&whole, false, None)).unwrap();
        assert_eq!(m.step, 40);

        let parts = scratch("parts");
        // "Killed" after step 25: the last checkpoint on disk is the one of step 20.
        let killed = train(&mut learner(), &dataset, &options(&parts, false, Some(25))).unwrap();
        assert_eq!(killed.step, 20);
        // Resumed and killed again during distillation, after the checkpoint of step 30.
        let killed = train(&mut learner(), &dataset, &options(&parts, true, Some(35))).unwrap();
        assert_eq!(killed.step, 30);
        // Without --resume the directory is refused; with it, the run completes.
        assert!(matches!(
            train(&mut learner(), &dataset, &options(&parts, false, None)),
            Err(DvfError::BadConfig(_))
        ));
        let resumed = train(&mut learner(), &dataset, &options(&parts, true, None)).unwrap();
        assert_eq!(resumed.step, 40);
        assert_eq!(load_model(&whole).unwrap(), load_model(&parts).unwrap());
        // Only the newest step's files remain.
        let files: Vec<_> = fs::read_dir(&parts)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(files.len(), 3, "{files:?}");

        // Another configuration cannot resume this run.
        let mut other = config();
        other.lr = 5e-4;
        let mut learner = DvfLearner::new(
            OccupancyData::new(&dataset).unwrap(),
            other,
            training_device(),
        )
        .unwrap();
        assert!(matches!(
            train(&mut learner, &dataset, &options(&parts, true, None)),
            Err(DvfError::Trainer(TrainerError::ResumeMismatch { .. }))
        ));
        fs::remove_dir_all(&whole).unwrap();
        fs::remove_dir_all(&parts).unwrap();
    }

    #[test]
    fn resume_with_more_steps_extends_an_undistilled_run() {
        let _serial = serial();
        let dataset = point_reach_dataset(30, 0.5, 3);
        let learner = |steps, distill_steps| {
            let config = DvfConfig {
                steps,
                distill_steps,
                ..config()
            };
            DvfLearner::new(
                OccupancyData::new(&dataset).unwrap(),
                config,
                training_device(),
            )
            .unwrap()
        };
        // A 20-step run, extended to 30 steps twice from the same checkpoint: the extension
        // trains on and is deterministic. (That a resumed run equals an uninterrupted one is
        // `a_killed_run_resumes_to_the_same_weights`; comparing against a fresh 30-step run
        // here would also compare two initialisations, which tests running in parallel threads
        // draw from one shared generator.)
        let short = scratch("short");
        train(&mut learner(20, 0), &dataset, &options(&short, false, None)).unwrap();
        let twenty = load_model(&short).unwrap();
        let copy = scratch("short-copy");
        fs::create_dir_all(&copy).unwrap();
        for entry in fs::read_dir(&short).unwrap() {
            let entry = entry.unwrap();
            fs::copy(entry.path(), copy.join(entry.file_name())).unwrap();
        }
        for dir in [&short, &copy] {
            let m = train(&mut learner(30, 0), &dataset, &options(dir, true, None)).unwrap();
            assert_eq!(m.step, 30);
        }
        let extended = load_model(&short).unwrap();
        assert_ne!(extended, twenty, "the extension trained");
        assert_eq!(extended, load_model(&copy).unwrap());

        // A distilled run's training steps are behind its distillation: not extensible.
        let distilled = scratch("distilled");
        train(
            &mut learner(10, 10),
            &dataset,
            &options(&distilled, false, None),
        )
        .unwrap();
        let refused = train(
            &mut learner(20, 10),
            &dataset,
            &options(&distilled, true, None),
        );
        match refused {
            Err(DvfError::Trainer(TrainerError::ResumeMismatch { reason, .. })) => {
                assert!(reason.contains("cannot be extended"), "{reason}");
            }
            other => panic!("{other:?}"),
        }
        for dir in [short, copy, distilled] {
            fs::remove_dir_all(&dir).unwrap();
        }
    }

    #[test]
    fn a_corrupted_model_file_is_refused() {
        let _serial = serial();
        let dataset = point_reach_dataset(10, 0.5, 2);
        let out = scratch("corrupt");
        let mut learner = DvfLearner::new(
            OccupancyData::new(&dataset).unwrap(),
            config(),
            training_device(),
        )
        .unwrap();
        let m = train(&mut learner, &dataset, &options(&out, false, None)).unwrap();
        let path = out.join(&m.model_file);
        let mut bytes = fs::read(&path).unwrap();
        bytes[10] ^= 1;
        fs::write(&path, bytes).unwrap();
        assert!(matches!(
            load_model(&out),
            Err(DvfError::Trainer(TrainerError::BadCheckpoint { .. }))
        ));
        fs::remove_dir_all(&out).unwrap();
    }
}
