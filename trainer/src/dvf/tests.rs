//! Training runs of the DVF through the shared loop: resume, extension, damaged checkpoints.
use std::fs;
use std::path::{Path, PathBuf};

use super::data::OccupancyData;
use super::learner::{DvfConfig, DvfLearner};
use super::testdata::{point_reach_dataset, training_device};
use super::train;
use crate::training::{RunReport, RunSpec};
use crate::{Result, TrainerError};
use microvalue_model::checkpoint::DatasetInfo;
use microvalue_model::dvf::model::DvfModel;
use microvalue_model::dvf::networks::DenoiserShape;
use microvalue_model::ModelError;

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

fn options(out: &Path, resume: bool, stop_after: Option<u64>) -> RunSpec {
    RunSpec {
        kind: String::new(),
        config: serde_json::Value::Null,
        dataset: DatasetInfo::of(&point_reach_dataset(1, 0.5, 0)),
        steps: 0,
        checkpoint_every: 10,
        out: out.to_path_buf(),
        resume,
        progress: false,
        stop_after,
    }
}

/// The step of the checkpoint a run left.
fn step(run: Result<RunReport>) -> u64 {
    run.unwrap().manifest.step
}

fn load_model(dir: &Path) -> microvalue_model::Result<DvfModel> {
    DvfModel::load(dir)
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("microvalue-dvf-{name}-{}", std::process::id()));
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
    assert_eq!(
        step(train(
            &mut learner(),
            &dataset,
            options(&whole, false, None)
        )),
        40
    );

    let parts = scratch("parts");
    // "Killed" after step 25: the last checkpoint on disk is the one of step 20.
    let killed = train(&mut learner(), &dataset, options(&parts, false, Some(25)));
    assert_eq!(step(killed), 20);
    // Resumed and killed again during distillation, after the checkpoint of step 30.
    let killed = train(&mut learner(), &dataset, options(&parts, true, Some(35)));
    assert_eq!(step(killed), 30);
    // Without --resume the directory is refused; with it, the run completes.
    assert!(matches!(
        train(&mut learner(), &dataset, options(&parts, false, None)),
        Err(TrainerError::BadConfig(_))
    ));
    let resumed = train(&mut learner(), &dataset, options(&parts, true, None));
    assert_eq!(step(resumed), 40);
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
        train(&mut learner, &dataset, options(&parts, true, None)),
        Err(TrainerError::ResumeMismatch { .. })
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
    train(&mut learner(20, 0), &dataset, options(&short, false, None)).unwrap();
    let twenty = load_model(&short).unwrap();
    let copy = scratch("short-copy");
    fs::create_dir_all(&copy).unwrap();
    for entry in fs::read_dir(&short).unwrap() {
        let entry = entry.unwrap();
        fs::copy(entry.path(), copy.join(entry.file_name())).unwrap();
    }
    for dir in [&short, &copy] {
        let resumed = train(&mut learner(30, 0), &dataset, options(dir, true, None));
        assert_eq!(step(resumed), 30);
    }
    let extended = load_model(&short).unwrap();
    assert_ne!(extended, twenty, "the extension trained");
    assert_eq!(extended, load_model(&copy).unwrap());

    // A distilled run's training steps are behind its distillation: not extensible.
    let distilled = scratch("distilled");
    train(
        &mut learner(10, 10),
        &dataset,
        options(&distilled, false, None),
    )
    .unwrap();
    let refused = train(
        &mut learner(20, 10),
        &dataset,
        options(&distilled, true, None),
    );
    // Its step count is part of the configuration compared on resume.
    assert!(
        matches!(refused, Err(TrainerError::ResumeMismatch { .. })),
        "{refused:?}"
    );
    for dir in [short, copy, distilled] {
        fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn a_corrupted_weights_file_is_refused() {
    let _serial = serial();
    let dataset = point_reach_dataset(10, 0.5, 2);
    let out = scratch("corrupt");
    let mut learner = DvfLearner::new(
        OccupancyData::new(&dataset).unwrap(),
        config(),
        training_device(),
    )
    .unwrap();
    let m = train(&mut learner, &dataset, options(&out, false, None)).unwrap();
    let path = out.join(&m.manifest.weights_file);
    let mut bytes = fs::read(&path).unwrap();
    bytes[10] ^= 1;
    fs::write(&path, bytes).unwrap();
    assert!(matches!(
        load_model(&out),
        Err(ModelError::BadCheckpoint { .. })
    ));
    fs::remove_dir_all(&out).unwrap();
}
