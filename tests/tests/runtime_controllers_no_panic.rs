//! The controllers never panic: arbitrary observations (NaN, infinities,
//! huge values, wrong lengths), goals, tasks and seeds give an action or a
//! typed error, and so do damaged controller blobs that still load.

use microvalue_export::blob::frame_payload;
use microvalue_model::dvf::networks::DenoiserShape;
use microvalue_runtime::control::{
    required_scratch, Controller, DvfController, DvfReward, Objective, WvfController,
};
use microvalue_runtime::format::ControllerDesc;
use microvalue_runtime::task::TaskExpr;
use microvalue_runtime::{Error, Model, Point};
use microvalue_tests::controller_blobs::{dvf_blob, random_dvf, DvfActing, Mode, WvfTwin};
use proptest::prelude::*;

fn wvf_blob() -> Vec<u8> {
    WvfTwin::regions(1, &[8], Some(0.3)).blob(Mode::W8A8)
}

fn small_dvf_blob() -> Vec<u8> {
    let shape = DenoiserShape {
        hidden: 4,
        blocks: 1,
        time_embedding: 4,
    };
    let acting = DvfActing {
        steps: 2,
        samples: 2,
        behaviour_goals: 2,
        explore: 0.1,
    };
    dvf_blob(&random_dvf(2, shape, 4), acting, Mode::F32)
}

/// Any f32: ordinary, huge, tiny, infinite or NaN.
fn any_value() -> impl Strategy<Value = f32> {
    prop_oneof![
        -1.0f32..1.0,
        Just(f32::NAN),
        Just(f32::INFINITY),
        Just(f32::NEG_INFINITY),
        Just(f32::MAX),
        Just(-1e30f32),
        any::<f32>(),
    ]
}

fn task() -> impl Strategy<Value = TaskExpr> {
    prop_oneof![
        Just("A"),
        Just("!A"),
        Just("(A | B) & !C"),
        Just("E | A"),
        Just("!(A & B) | D"),
    ]
    .prop_map(|text| TaskExpr::parse(text).unwrap())
}

/// Acts with whatever controller the model has, on one observation.
fn act_once(model: &Model<'_>, observation: &[f32], objective: Objective<'_>, seed: u64) {
    let Ok(needed) = required_scratch(model) else {
        return;
    };
    let mut scratch = vec![0u8; needed];
    let actions = model.actions().len();
    let result = match model.controller() {
        ControllerDesc::Wvf(_) => WvfController::new(model, &mut scratch)
            .and_then(|mut c| c.act(observation, objective, seed)),
        ControllerDesc::Dvf(_) => DvfController::new(model, &mut scratch, DvfReward::Dense)
            .and_then(|mut c| c.act(observation, objective, seed)),
        ControllerDesc::None => return,
    };
    if let Ok(action) = result {
        assert!(action.index < actions);
        assert!(!action.value.is_nan());
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn wvf_never_panics(
        observation in proptest::collection::vec(any_value(), 0..9),
        goal in proptest::collection::vec(any_value(), 0..5),
        task in task(),
    ) {
        let blob = wvf_blob();
        let model = Model::from_bytes(&blob).unwrap();
        act_once(&model, &observation, Objective::Task(&task), 0);
        act_once(&model, &observation, Objective::Goal(&goal), 0);
    }

    #[test]
    fn dvf_never_panics(
        observations in proptest::collection::vec(
            proptest::collection::vec(any_value(), 5..8), 1..4),
        goal in proptest::collection::vec(any_value(), 0..5),
        task in task(),
        seed in any::<u64>(),
        reward in prop_oneof![Just(DvfReward::Dense), Just(DvfReward::Sparse), Just(DvfReward::Learned)],
    ) {
        let blob = small_dvf_blob();
        let model = Model::from_bytes(&blob).unwrap();
        let mut scratch = vec![0u8; required_scratch(&model).unwrap()];
        let mut controller = DvfController::new(&model, &mut scratch, reward).unwrap();
        for observation in &observations {
            for objective in [Objective::Goal(&goal), Objective::Task(&task)] {
                match controller.act(observation, objective, seed) {
                    Ok(action) => prop_assert!(action.index < 27 && !action.value.is_nan()),
                    Err(error) => prop_assert!(!error.to_string().is_empty()),
                }
            }
        }
        let mut values = [0.0f32; 27];
        let history: Vec<f32> = observations.concat();
        let _ = controller.q_values(&history, Objective::Goal(&goal), seed, &mut values);
        let point = Point::from_slice(&goal).unwrap();
        let noise = [point; 2];
        let mut futures = [Point::zeros(3).unwrap(); 2];
        let goal = Some(&goal[..]).filter(|_| seed % 2 == 0);
        let _ = controller.sample_futures(&history, (seed % 40) as usize, goal, &noise, &mut futures);
    }
}

/// Deterministic xorshift edits of a payload.
fn mutate(bytes: &mut Vec<u8>, state: &mut u64) {
    let mut next = || {
        *state ^= *state << 13;
        *state ^= *state >> 7;
        *state ^= *state << 17;
        *state
    };
    for _ in 0..1 + next() % 3 {
        let at = (next() % bytes.len().max(1) as u64) as usize;
        match next() % 3 {
            0 => bytes[at] ^= 1 << (next() % 8),
            1 => bytes[at] = next() as u8,
            _ => {
                bytes.remove(at);
            }
        }
        if bytes.is_empty() {
            return;
        }
    }
}

#[test]
fn damaged_controller_blobs_never_panic() {
    let task = TaskExpr::parse("(A | B) & !C").unwrap();
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut loaded = 0;
    for valid in [wvf_blob(), small_dvf_blob()] {
        for _ in 0..600 {
            let mut payload = valid[16..].to_vec();
            mutate(&mut payload, &mut state);
            let blob = frame_payload(&payload).unwrap();
            let Ok(model) = Model::from_bytes(&blob) else {
                continue;
            };
            loaded += 1;
            let observation = [0.05, -0.02, 0.18, 0.1, 0.0, -0.1];
            act_once(&model, &observation, Objective::Task(&task), 1);
            act_once(&model, &observation, Objective::Goal(&[0.1, 0.0, 0.1]), 2);
        }
    }
    // Edits inside weights keep a blob loadable: some must have been acted with.
    assert!(loaded > 50, "only {loaded} damaged blobs loaded");
}

#[test]
fn a_controller_of_the_wrong_kind_is_a_typed_error() {
    let blob = wvf_blob();
    let model = Model::from_bytes(&blob).unwrap();
    let mut scratch = vec![0u8; required_scratch(&model).unwrap()];
    assert!(matches!(
        DvfController::new(&model, &mut scratch, DvfReward::Dense).err(),
        Some(Error::ControllerMismatch)
    ));
}
