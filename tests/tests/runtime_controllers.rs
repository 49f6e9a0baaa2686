//! An f32 blob built from the trainer's f32 networks makes the runtime's
//! controllers compute what the trainer computes: WVF Q values and actions,
//! DVF noise predictions, sampled futures (given the same initial noise), Q
//! values and actions.
//!
//! Tolerance: 1e-5 relative to the largest magnitude of the compared vector.
//! Both sides run the same f32 formulas; they differ in summation order
//! (the runtime adds the bias first and blocks of four), in normalising by a
//! stored reciprocal instead of a division, in the timestep embedding's f32
//! frequencies (the trainer's are f64) and in libm against std
//! transcendentals: each a few ulps per operation, about 1e-6 relative
//! after a network. An action is compared where the best Q beats the second
//! by more than the tolerance (otherwise either is a correct arg-max).
//!
//! Sampled futures and Q of a noise-predicting DVF are compared within
//! [`NOISE_SAMPLER_TOLERANCE`]: its first sampler step divides by
//! `sqrt(abar) ~ 5e-4`, so the same ulp-level differences of the denoiser's
//! output move an unclipped `x0` estimate ~2000 times as much (seen: 8e-5 m
//! on one future, 6e-5 of the scale on a Q). The velocity parametrisation has
//! no such division and keeps [`TOLERANCE`].

use std::path::PathBuf;

use microvalue_export::blob::default_action_table;
use microvalue_model::checkpoint::{Checkpoint, DatasetInfo, Manifest, Weights as Tensors};
use microvalue_model::dataset::Region as TrainerRegion;
use microvalue_model::dvf::condition::CONTEXT_STATES;
use microvalue_model::dvf::model::DvfModel;
use microvalue_model::dvf::networks::{timestep_embedding, DenoiserShape};
use microvalue_model::dvf::reward::{behaviour_goals as nearest_behaviour_goals, Reward};
use microvalue_model::dvf::sampler::{ddim_step, Prediction, Sampler};
use microvalue_model::dvf::schedule::DdimSchedule;
use microvalue_model::widths::{fixed, OBS_DIM};
use microvalue_model::wvf::compose::HeadValues;
use microvalue_model::wvf::inputs::Head as TrainerHead;
use microvalue_model::wvf::{Algo, ModelInfo, Rewards, WvfPolicy};
use microvalue_runtime::control::{
    Controller, DvfController, DvfReward, NoiseRng, Objective, WvfController,
};
use microvalue_runtime::format::Head;
use microvalue_runtime::task::TaskExpr;
use microvalue_runtime::{Error, Model, Point};
use microvalue_tests::controller_blobs::{
    random_dvf, regions4, DvfActing, Mode, Weights, WvfTwin, ACTIONS,
};

const TOLERANCE: f32 = 1e-5;
/// Sampler outputs of a noise-predicting DVF: over ten times the difference seen,
/// far below what a wrong condition, goal or step changes (the scale itself).
const NOISE_SAMPLER_TOLERANCE: f32 = 1e-3;

/// The tolerance of what `model`'s sampler computes.
fn sampler_tolerance(model: &DvfModel) -> f32 {
    match model.prediction {
        Prediction::Noise => NOISE_SAMPLER_TOLERANCE,
        Prediction::Velocity => TOLERANCE,
    }
}

/// Fails unless `got` is within [`TOLERANCE`] of `want`, relative to `want`'s
/// largest finite magnitude (an infinite `want`, a masked action, must be met exactly).
fn assert_close(got: &[f32], want: &[f32], what: &str) {
    assert_within(got, want, TOLERANCE, what);
}

/// [`assert_close`] within `tolerance`.
fn assert_within(got: &[f32], want: &[f32], tolerance: f32, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: lengths");
    let finite = want.iter().filter(|v| v.is_finite());
    let scale = finite.fold(0.0f32, |m, v| m.max(v.abs())).max(1e-6);
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            g == w || (g - w).abs() <= tolerance * scale,
            "{what}[{i}]: runtime {g}, trainer {w} (scale {scale})"
        );
    }
}

/// Whether the arg-max of `values` is decided by more than the tolerance.
/// (Actions masked out with -inf are never the second best of a decision.)
fn decisive(values: &[f32]) -> Option<usize> {
    decisive_within(values, TOLERANCE)
}

/// [`decisive`] for values compared within `tolerance`.
fn decisive_within(values: &[f32], tolerance: f32) -> Option<usize> {
    let finite = values.iter().filter(|v| v.is_finite());
    let scale = finite.fold(0.0f32, |m, v| m.max(v.abs())).max(1e-6);
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| values[b].total_cmp(&values[a]));
    let gap = values[order[0]] - values[order[1]];
    (gap > 4.0 * tolerance * scale).then_some(order[0])
}

fn observations(seed: u64, count: usize) -> Vec<[f32; OBS_DIM]> {
    let mut w = Weights::new(seed);
    (0..count)
        .map(|_| {
            let v = w.normal(OBS_DIM, 1.0);
            [
                0.12 * v[0],
                0.12 * v[1],
                0.15 + 0.08 * v[2],
                0.2 * v[3],
                0.2 * v[4],
                0.2 * v[5],
            ]
        })
        .collect()
}

fn trainer_heads(heads: &[Head]) -> Vec<TrainerHead> {
    heads
        .iter()
        .map(|h| match *h {
            Head::Reach => TrainerHead::Reach,
            Head::Region(name) => TrainerHead::Region(char::from(name)),
            Head::Sup => TrainerHead::Sup,
            Head::Inf => TrainerHead::Inf,
        })
        .collect()
}

fn trainer_regions() -> Vec<TrainerRegion> {
    regions4()
        .0
        .iter()
        .map(|r| TrainerRegion {
            name: char::from(r.name),
            centre: r.centre.to_vec(),
            radius: r.radius,
        })
        .collect()
}

fn action_table() -> Vec<Vec<f32>> {
    default_action_table()
        .chunks_exact(3)
        .map(|a| a.to_vec())
        .collect()
}

/// The trainer's WVF policy of `twin`, through a checkpoint in a fresh directory.
fn trainer_policy(twin: &WvfTwin, name: &str) -> WvfPolicy {
    let dir: PathBuf = std::env::temp_dir().join(format!(
        "microvalue-runtime-controllers-{name}-{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    let info = ModelInfo {
        algo: if twin.behaviour.is_some() {
            Algo::Bcq
        } else {
            Algo::Dqn
        },
        heads: trainer_heads(&twin.heads),
        normaliser: twin.normaliser.clone(),
        action_table: action_table(),
        goal_set: twin.goals.iter().map(|g| g.to_vec()).collect(),
        rewards: Rewards {
            r_max: 0.0,
            r_min: -20.0,
            step: -1.0,
            r_bar_min: -200.0,
            goal_tolerance: 0.05,
        },
        bcq_tau: twin.behaviour.as_ref().map(|(_, tau)| *tau),
        cbcq: None,
        regions: if twin.goals.is_empty() {
            vec![]
        } else {
            trainer_regions()
        },
    };
    let mut tensors = Tensors::default();
    tensors.insert_network("q", &twin.q);
    if let Some((behaviour, _)) = &twin.behaviour {
        tensors.insert_network("behaviour", behaviour);
    }
    let manifest = Manifest {
        format_version: 0,
        kind: "wvf".to_owned(),
        backend: "f32 twin".to_owned(),
        config: serde_json::Value::Null,
        dataset: DatasetInfo {
            digest: "0".to_owned(),
            scenario: name.to_owned(),
            episodes: 0,
            transitions: 0,
        },
        step: 0,
        total_steps: 0,
        train_seconds: 0.0,
        weights_file: String::new(),
        weights_crc32: 0,
        state_file: String::new(),
        state_crc32: 0,
        model: serde_json::to_value(&info).unwrap(),
    };
    Checkpoint::save(&dir, manifest, &tensors, &vec![]).unwrap();
    let policy = WvfPolicy::load(&dir, 0).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    policy
}

/// The trainer's task values: compose per goal, drop the actions the goal-conditioned
/// behaviour model does not take towards that goal, max over goals.
fn trainer_task_values(twin: &WvfTwin, obs: &[f32; OBS_DIM], task: &TaskExpr) -> Vec<f32> {
    let heads = trainer_heads(&twin.heads);
    let mut best = vec![f32::NEG_INFINITY; ACTIONS];
    for goal in &twin.goals {
        let mut input = Vec::new();
        twin.normaliser.push_state_goal(obs, goal, &mut input);
        let values = twin.q.forward(&input);
        let mut composed = HeadValues::new(&heads, &values, ACTIONS)
            .compose(task)
            .unwrap();
        if let Some((behaviour, tau)) = &twin.behaviour {
            let logits = behaviour.forward(&input);
            let top = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            for (v, l) in composed.iter_mut().zip(&logits) {
                if (l - top).exp() < *tau {
                    *v = f32::NEG_INFINITY;
                }
            }
        }
        best.iter_mut()
            .zip(composed)
            .for_each(|(b, v)| *b = b.max(v));
    }
    best
}

const TASKS: [&str; 6] = [
    "A",
    "A | B",
    "{A,B} & {B,C}",
    "!A",
    "(A | B) & !C",
    "!(B & D)",
];

#[test]
fn wvf_regions_blob_reproduces_the_trainers_task_values_and_actions() {
    let twin = WvfTwin::regions(1, &[32, 32], Some(0.3));
    let blob = twin.blob(Mode::F32);
    let model = Model::from_bytes(&blob).unwrap();
    let mut scratch = vec![0u8; WvfController::required_scratch(&model).unwrap()];
    let mut controller = WvfController::new(&model, &mut scratch).unwrap();
    let mut policy = trainer_policy(&twin, "regions");
    let mut decided = 0;
    for obs in observations(2, 12) {
        for text in TASKS {
            let task = TaskExpr::parse(text).unwrap();
            let mut values = [0.0f32; ACTIONS];
            controller
                .q_values(&obs, Objective::Task(&task), &mut values)
                .unwrap();
            let want = trainer_task_values(&twin, &obs, &task);
            assert_close(&values, &want, text);
            let action = controller.act(&obs, Objective::Task(&task), 0).unwrap();
            let trainer_action = policy.act_task(&obs, &task).unwrap();
            if decisive(&want).is_some() {
                assert_eq!(*action.vector, trainer_action, "{text}");
                decided += 1;
            }
        }
    }
    // Random networks rarely tie: nearly every choice must have been compared.
    assert!(decided >= 60, "only {decided} of 72 choices were decisive");
}

#[test]
fn wvf_reach_blob_reproduces_the_trainers_goal_values_and_actions() {
    let twin = WvfTwin::reach(3, &[32, 32]);
    let blob = twin.blob(Mode::F32);
    let model = Model::from_bytes(&blob).unwrap();
    let mut scratch = vec![0u8; WvfController::required_scratch(&model).unwrap()];
    let mut controller = WvfController::new(&model, &mut scratch).unwrap();
    let mut policy = trainer_policy(&twin, "reach");
    let goals = observations(4, 10);
    let mut decided = 0;
    for (obs, g) in observations(5, 10).iter().zip(&goals) {
        let goal = [g[0], g[1], g[2]];
        let mut values = [0.0f32; ACTIONS];
        controller
            .q_values(obs, Objective::Goal(&goal), &mut values)
            .unwrap();
        let mut input = Vec::new();
        twin.normaliser.push_state_goal(obs, &goal, &mut input);
        let want = twin.q.forward(&input);
        assert_close(&values, &want, "reach");
        let action = controller.act(obs, Objective::Goal(&goal), 0).unwrap();
        if decisive(&want).is_some() {
            assert_eq!(*action.vector, policy.act_goal(obs, &goal).unwrap());
            decided += 1;
        }
    }
    assert!(decided >= 8, "only {decided} of 10 choices were decisive");
}

#[test]
fn wvf_objectives_the_model_cannot_serve_are_typed_errors() {
    let twin = WvfTwin::regions(6, &[16], None);
    let blob = twin.blob(Mode::F32);
    let model = Model::from_bytes(&blob).unwrap();
    let mut scratch = vec![0u8; WvfController::required_scratch(&model).unwrap()];
    let mut controller = WvfController::new(&model, &mut scratch).unwrap();
    let obs = observations(7, 1)[0];
    let act = |c: &mut WvfController<'_, '_, '_>, text: &str| {
        let task = TaskExpr::parse(text).unwrap();
        c.act(&obs, Objective::Task(&task), 0)
    };
    assert_eq!(
        act(&mut controller, "A | E").unwrap_err(),
        Error::UnknownRegion { name: 'E' }
    );
    assert_eq!(
        controller
            .act(&obs, Objective::Goal(&[0.0; 3]), 0)
            .unwrap_err(),
        Error::UnsupportedObjective
    );
    assert_eq!(
        controller
            .act(&obs[..5], Objective::Goal(&[0.0; 3]), 0)
            .unwrap_err(),
        Error::WrongLength {
            expected: 6,
            found: 5
        }
    );
    let reach = WvfTwin::reach(8, &[16]);
    let blob = reach.blob(Mode::F32);
    let model = Model::from_bytes(&blob).unwrap();
    let mut scratch = vec![0u8; WvfController::required_scratch(&model).unwrap()];
    let mut controller = WvfController::new(&model, &mut scratch).unwrap();
    assert_eq!(
        act(&mut controller, "A").unwrap_err(),
        Error::UnsupportedObjective
    );
    let mut small = [0u8; 16];
    assert!(matches!(
        WvfController::new(&model, &mut small).err(),
        Some(Error::ScratchTooSmall { .. })
    ));
    assert!(matches!(
        DvfController::new(&model, &mut scratch, DvfReward::Dense).err(),
        Some(Error::ControllerMismatch)
    ));
}

fn small_shape() -> DenoiserShape {
    DenoiserShape {
        hidden: 16,
        blocks: 2,
        time_embedding: 8,
    }
}

fn acting(steps: usize, samples: u8, explore: f32) -> DvfActing {
    DvfActing {
        steps,
        samples,
        behaviour_goals: 1,
        explore,
    }
}

/// A history of `L + 1` observations, oldest first, flattened.
fn history(seed: u64) -> (Vec<[f32; OBS_DIM]>, Vec<f32>) {
    let states = observations(seed, CONTEXT_STATES + 1);
    let flat = states.concat();
    (states, flat)
}

/// The three kinds of trained DVF: goal-conditioned (noise), goal-free and
/// goal-conditioned predicting the velocity.
fn dvf_kinds(seed: u64, reward_hidden: usize) -> Vec<(&'static str, DvfModel)> {
    let given = random_dvf(seed, small_shape(), reward_hidden);
    let hidden = DvfModel {
        uses_goal: false,
        ..given.clone()
    };
    let velocity = DvfModel {
        prediction: Prediction::Velocity,
        ..given.clone()
    };
    vec![("goal", given), ("no goal", hidden), ("velocity", velocity)]
}

fn dvf_blob(model: &DvfModel, acting: DvfActing) -> Vec<u8> {
    microvalue_tests::controller_blobs::dvf_blob(model, acting, Mode::F32)
}

#[test]
fn dvf_blob_reproduces_the_trainers_noise_predictions() {
    for (kind, model) in dvf_kinds(10, 16) {
        let blob = dvf_blob(&model, acting(4, 4, 0.0));
        let loaded = Model::from_bytes(&blob).unwrap();
        let net = |name| loaded.network(name).unwrap();
        let (condition, timestep, denoiser) = (net("condition"), net("timestep"), net("denoiser"));
        let mut scratch = [vec![0u8; 4096], vec![0u8; 4096], vec![0u8; 4096]];
        let [s0, s1, s2] = &mut scratch;
        let mut cond = condition.executor(s0).unwrap();
        let mut time = timestep.executor(s1).unwrap();
        let mut den = denoiser.executor(s2).unwrap();
        let actions = action_table();
        let mut noise = NoiseRng::new(11);
        for case in 0..8 {
            let (states, _) = history(12 + case);
            let action = actions[(5 * case as usize) % ACTIONS].clone();
            // Every other case gives the behaviour's goal.
            let goal = (case % 2 == 0)
                .then_some(states[0])
                .map(|s| [s[0], s[1], s[2]]);
            let c = model
                .normaliser
                .condition(&states, &action, goal.as_ref().map(|g| &g[..]));
            let mut raw = states[CONTEXT_STATES].to_vec();
            raw.extend(&action);
            for back in 1..=CONTEXT_STATES {
                raw.extend(states[CONTEXT_STATES - back]);
            }
            match goal {
                Some(g) => {
                    raw.extend(model.normaliser.position_to_unit(&g));
                    raw.push(1.0);
                }
                None => raw.extend([0.0; 4]),
            }
            let t = [99usize, 74, 49, 24, 12, 0, 66, 32][case as usize];
            let mut x = [0.0f32; 3];
            noise.fill_gaussian(&mut x);
            cond.set_input(0, &raw).unwrap();
            cond.run().unwrap();
            time.set_input(0, &[t as f32]).unwrap();
            time.run().unwrap();
            let (mut hc, mut ht) = (vec![0.0; 16], vec![0.0; 16]);
            cond.read_output(0, &mut hc).unwrap();
            time.read_output(0, &mut ht).unwrap();
            assert_close(
                &hc,
                &model.denoiser.condition_projection(&c),
                &format!("{kind}: condition part"),
            );
            assert_close(&ht, &model.denoiser.timestep_projection(t), "timestep part");
            assert_eq!(timestep_embedding(t, 8).len(), 8);
            den.set_input(0, &x).unwrap();
            den.set_input(1, &hc).unwrap();
            den.set_input(2, &ht).unwrap();
            den.run().unwrap();
            let mut e = [0.0f32; 3];
            den.read_output(0, &mut e).unwrap();
            let want = model.denoiser.predict_noise(
                &x,
                &model.denoiser.timestep_projection(t),
                &model.denoiser.condition_projection(&c),
            );
            assert_close(&e, &want, &format!("{kind}: output at t = {t}"));
        }
    }
}

/// The trainer's K-step DDIM futures (world frame) of `(states, action)` under the
/// behaviour heading for `goal` (hidden for a goal-free model) from `noise`.
fn trainer_futures(
    model: &DvfModel,
    ddim: &DdimSchedule,
    (states, action, goal): (&[[f32; OBS_DIM]], &[f32], Option<&[f32]>),
    noise: &[[f32; 3]],
) -> Vec<Vec<f32>> {
    let c = model
        .normaliser
        .condition(states, action, goal.filter(|_| model.uses_goal));
    let c_proj = model.denoiser.condition_projection(&c);
    noise
        .iter()
        .map(|x_t| {
            let mut x = x_t.to_vec();
            for step in ddim.steps() {
                let t_proj = model.denoiser.timestep_projection(step.timestep);
                let o = model.denoiser.predict_noise(&x, &t_proj, &c_proj);
                let (x0, e) = model.prediction.split(&x, &o, step.abar);
                x = ddim_step(&x0, &e, step.abar_prev);
            }
            model.normaliser.position_from_unit(&x)
        })
        .collect()
}

fn ddim_of(model: &DvfModel, steps: usize) -> DdimSchedule {
    match model.ddim(steps).unwrap() {
        Sampler::Ddim(d) => d,
        Sampler::Ancestral(_) => unreachable!("ddim gives the DDIM sampler"),
    }
}

#[test]
fn dvf_sampled_futures_match_the_trainers_given_the_same_noise() {
    for (kind, model) in dvf_kinds(20, 16) {
        for steps in [1, 4, 8] {
            let blob = dvf_blob(&model, acting(steps, 4, 0.0));
            let loaded = Model::from_bytes(&blob).unwrap();
            let mut scratch = vec![0u8; DvfController::required_scratch(&loaded).unwrap()];
            let mut controller =
                DvfController::new(&loaded, &mut scratch, DvfReward::Dense).unwrap();
            let ddim = ddim_of(&model, steps);
            let mut rng = NoiseRng::new(21);
            let noise: Vec<Point> = (0..16)
                .map(|_| {
                    let mut x = Point::zeros(3).unwrap();
                    rng.fill_gaussian(&mut x);
                    x
                })
                .collect();
            let noise3: Vec<[f32; 3]> = noise.iter().map(|p| fixed(p)).collect();
            for (case, action) in [0usize, 13, 26].into_iter().enumerate() {
                let (states, flat) = history(30 + case as u64);
                for goal in [Some([0.05, -0.1, 0.2]), None] {
                    let what = format!("{kind}, goal {goal:?}, K = {steps}");
                    let mut futures = vec![Point::zeros(3).unwrap(); noise.len()];
                    let goal_slice = goal.as_ref().map(|g: &[f32; 3]| &g[..]);
                    controller
                        .sample_futures(&flat, action, goal_slice, &noise, &mut futures)
                        .unwrap();
                    let futures: Vec<[f32; 3]> = futures.iter().map(|p| fixed(p)).collect();
                    let table = action_table();
                    let condition = (&states[..], &table[action][..], goal_slice);
                    let want = trainer_futures(&model, &ddim, condition, &noise3);
                    let tolerance = sampler_tolerance(&model);
                    assert_within(&futures.concat(), &want.concat(), tolerance, &what);
                    // Reuse off computes the same numbers.
                    controller.set_reuse(false);
                    let mut again = vec![Point::zeros(3).unwrap(); noise.len()];
                    controller
                        .sample_futures(&flat, action, goal_slice, &noise, &mut again)
                        .unwrap();
                    let again: Vec<[f32; 3]> = again.iter().map(|p| fixed(p)).collect();
                    controller.set_reuse(true);
                    assert_eq!(again, futures, "{what}");
                }
            }
        }
    }
}

/// The trainer's Q of every action with the runtime's noise (`N` gaussian
/// triples of a Latin hypercube from `seed`, the same for every action and
/// goal) and its exploration bonus: the maximum over the behaviour `goals`.
fn trainer_q_values(
    model: &DvfModel,
    ddim: &DdimSchedule,
    (states, goals): (&[[f32; OBS_DIM]], &[Option<Vec<f32>>]),
    reward: &Reward,
    (samples, seed, explore): (usize, u64, f32),
) -> Vec<f32> {
    let mut points = vec![Point::zeros(3).unwrap(); samples];
    NoiseRng::new(seed).fill_latin_hypercube(&mut points);
    let noise: Vec<[f32; 3]> = points.iter().map(|p| fixed(p)).collect();
    let here = &states[states.len() - 1][..3];
    action_table()
        .iter()
        .map(|action| {
            let value = |goal: &Option<Vec<f32>>| {
                let futures =
                    trainer_futures(model, ddim, (states, action, goal.as_deref()), &noise);
                let mut q = model.q_from_futures(&futures, reward);
                if explore != 0.0 {
                    let bonus = futures
                        .iter()
                        .map(|x| {
                            x.iter()
                                .zip(here)
                                .map(|(a, b)| (a - b) * (a - b))
                                .sum::<f32>()
                                .sqrt()
                        })
                        .sum::<f32>()
                        / futures.len() as f32;
                    q += explore * bonus;
                }
                q
            };
            goals.iter().map(value).fold(f32::NEG_INFINITY, f32::max)
        })
        .collect()
}

/// The behaviour goals the trainer's DVF controller values an objective under: the
/// goal; the `count` region centres of a task nearest `here`; nothing (hidden) for a
/// goal-free model.
fn behaviour_goals(
    model: &DvfModel,
    objective: &Objective<'_>,
    (regions, here, count): (&[TrainerRegion], [f32; 3], usize),
) -> Vec<Option<Vec<f32>>> {
    match objective {
        _ if !model.uses_goal => vec![None],
        Objective::Goal(goal) => vec![Some(goal.to_vec())],
        Objective::Task(task) => nearest_behaviour_goals(task, regions, &here, count)
            .into_iter()
            .map(Some)
            .collect(),
    }
}

#[test]
fn dvf_q_values_and_actions_match_the_trainers_for_every_reward() {
    let (samples, steps) = (4u8, 4);
    let regions = trainer_regions();
    let goal = [0.05, -0.08, 0.12];
    let task = TaskExpr::parse("(A | B) & !C").unwrap();
    let cases: Vec<(DvfReward, Objective<'_>, Reward)> = vec![
        (
            DvfReward::Dense,
            Objective::Goal(&goal),
            Reward::GoalDistance {
                goal: goal.to_vec(),
            },
        ),
        (
            DvfReward::Sparse,
            Objective::Goal(&goal),
            Reward::GoalReached {
                goal: goal.to_vec(),
                radius: 0.05,
            },
        ),
        (
            DvfReward::Learned,
            Objective::Goal(&goal),
            Reward::Learned {
                goal: goal.to_vec(),
            },
        ),
        (
            DvfReward::Sparse,
            Objective::Task(&task),
            Reward::for_task(&task, &regions),
        ),
        (
            DvfReward::Dense,
            Objective::Task(&task),
            Reward::nearest_region_of_task(&task, &regions),
        ),
    ];
    let mut decided = 0;
    for (kind, model) in dvf_kinds(40, 16) {
        let ddim = ddim_of(&model, steps);
        // Two behaviour goals with the exploration bonus, the nearest one without.
        for (explore, goal_count) in [(0.0, 1u8), (0.5, 2)] {
            let blob = dvf_blob(
                &model,
                DvfActing {
                    behaviour_goals: goal_count,
                    ..acting(steps, samples, explore)
                },
            );
            let loaded = Model::from_bytes(&blob).unwrap();
            let mut scratch = vec![0u8; DvfController::required_scratch(&loaded).unwrap()];
            for (i, (reward_kind, objective, reward)) in cases.iter().enumerate() {
                let what = format!(
                    "{kind}: {reward_kind:?} {objective:?} explore {explore}, {goal_count} goal(s)"
                );
                let mut controller =
                    DvfController::new(&loaded, &mut scratch, *reward_kind).unwrap();
                let (states, flat) = history(50 + i as u64);
                let seed = 60 + i as u64;
                let mut values = [0.0f32; ACTIONS];
                controller
                    .q_values(&flat, *objective, seed, &mut values)
                    .unwrap();
                let here = [
                    states[CONTEXT_STATES][0],
                    states[CONTEXT_STATES][1],
                    states[CONTEXT_STATES][2],
                ];
                let goals =
                    behaviour_goals(&model, objective, (&regions, here, usize::from(goal_count)));
                let want = trainer_q_values(
                    &model,
                    &ddim,
                    (&states, &goals),
                    reward,
                    (usize::from(samples), seed, explore),
                );
                let tolerance = sampler_tolerance(&model);
                assert_within(&values, &want, tolerance, &what);
                // `act` with the same history gives the arg-max of the same values.
                controller.reset();
                let mut last = None;
                for state in &states {
                    last = Some(controller.act(state, *objective, seed).unwrap());
                }
                let action = last.unwrap();
                assert_eq!(action.value, values[action.index], "{what}");
                if let Some(best) = decisive_within(&want, tolerance) {
                    assert_eq!(action.index, best, "{what}");
                    decided += 1;
                }
            }
        }
    }
    // Sparse rewards of random models tie often; the 18 dense and learned ones must
    // nearly all decide (a noise model's wider tolerance leaves a close call undecided).
    assert!(decided >= 15, "only {decided} of 30 choices were decisive");
}

#[test]
fn dvf_objectives_the_model_cannot_serve_are_typed_errors() {
    let model = random_dvf(70, small_shape(), 8);
    let blob = microvalue_tests::controller_blobs::dvf_blob(&model, acting(2, 2, 0.0), Mode::F32);
    let loaded = Model::from_bytes(&blob).unwrap();
    let mut scratch = vec![0u8; DvfController::required_scratch(&loaded).unwrap()];
    let task = TaskExpr::parse("A").unwrap();
    let mut controller = DvfController::new(&loaded, &mut scratch, DvfReward::Learned).unwrap();
    let obs = observations(71, 1)[0];
    assert_eq!(
        controller.act(&obs, Objective::Task(&task), 0).unwrap_err(),
        Error::UnsupportedObjective
    );
    assert_eq!(
        controller.q_values(&[], Objective::Goal(&[0.0; 3]), 0, &mut [0.0; ACTIONS]),
        Err(Error::WrongLength {
            expected: 6,
            found: 0
        })
    );
    assert_eq!(
        controller.act(&[f32::NAN; 6], Objective::Goal(&[0.0; 3]), 0),
        Err(Error::NonFiniteInput { position: 0 })
    );
    assert_eq!(
        controller.set_explore(f32::INFINITY),
        Err(Error::NonFiniteInput { position: 0 })
    );
    assert!(matches!(
        WvfController::new(&loaded, &mut scratch).err(),
        Some(Error::ControllerMismatch)
    ));
}
