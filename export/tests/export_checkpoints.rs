//! Exporting WVF and DVF models: the f32 blob reproduces the trainer's f32
//! networks, the quantised blobs stay close to it, w8a8 refuses to run without
//! calibration data, and the golden vectors check against the blob they belong to.
use microvalue_export::inspect::BlobSummary;
use microvalue_export::probes::Probes;
use microvalue_export::quantise::WeightRounding;
use microvalue_export::report::run_network;
use microvalue_export::report::ExportReport;
use microvalue_export::samples::{dataset, dvf_source, wvf_source};
use microvalue_export::source::Source;
use microvalue_export::{export, ExportError, ExportOptions, Mode};
use microvalue_runtime::control::{DvfController, DvfReward};
use microvalue_runtime::format::{ControllerDesc, Prediction};
use microvalue_runtime::{Error, Model};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Small enough for a debug build: the DVF's controller runs 27 x N x K passes per decision.
fn options(mode: Mode) -> ExportOptions {
    ExportOptions {
        mode,
        goals: 4,
        probes: 200,
        samples: 2,
        sampler_steps: 2,
        agreement_states: 10,
        ..ExportOptions::default()
    }
}

fn relative_close(got: f32, want: f32, tolerance: f32) -> bool {
    (got - want).abs() <= tolerance * want.abs().max(1.0)
}

#[test]
fn an_f32_wvf_blob_computes_the_trainers_q_values() {
    let source = wvf_source(true);
    let data = dataset(20);
    let exported = export(
        &Source::Wvf(source.clone()),
        Some(&data),
        &options(Mode::F32),
    )
    .unwrap();
    let model = Model::from_bytes(&exported.blob).unwrap();
    assert_eq!(model.goals().len(), 4, "2 goals for each of 2 regions");
    let norm = &source.info.normaliser;
    for probe in Probes::from_dataset(&data, 50).held_out {
        let obs = probe.observation().to_vec();
        let goal = probe.goal.clone();
        let mut trainer_input = Vec::new();
        norm.push_state_goal(&obs, &goal, &mut trainer_input);
        let want = source.q.forward(&trainer_input);
        let mut raw = obs.to_vec();
        raw.extend(&goal);
        raw.extend((0..3).map(|d| goal[d] - obs[d]));
        let got = run_network(&model, "q", &[raw.clone()]).unwrap().remove(0);
        for (g, w) in got.iter().zip(&want) {
            // The blob normalises as (x - mean) * (1 / std), the trainer as (x - mean) / std:
            // an ulp apart before the first layer.
            assert!(relative_close(*g, *w, 1e-5), "{g} vs {w}");
        }
        // The goal-conditioned behaviour network reads the same input as `q`.
        let logits = run_network(&model, "behaviour", &[raw]).unwrap().remove(0);
        let want = source.behaviour.as_ref().unwrap().0.forward(&trainer_input);
        for (g, w) in logits.iter().zip(&want) {
            assert!(relative_close(*g, *w, 1e-5), "{g} vs {w}");
        }
    }
    let f32_report = &exported.report.networks[0];
    assert_eq!(
        f32_report.max_abs_diff, 0.0,
        "the f32 blob is its own reference"
    );
}

#[test]
fn quantised_wvf_blobs_stay_close_to_f32() {
    let source = Source::Wvf(wvf_source(false));
    let data = dataset(40);
    for mode in [Mode::W8, Mode::W8A8] {
        let report = export(&source, Some(&data), &options(mode)).unwrap().report;
        assert!(
            !report.weights_on_int8_grid,
            "random weights are not on the grid"
        );
        let q = &report.networks[0];
        assert!(q.cases > 100);
        // Outputs are O(1) here; int8 weights (and activations) keep them within a few percent.
        assert!(q.max_abs_diff < 0.1, "{mode:?}: {q:?}");
        assert!(q.mean_abs_diff < 0.02, "{mode:?}: {q:?}");
        assert!(q.argmax_agreement.unwrap() > 0.8, "{mode:?}: {q:?}");
        let agreement = report.agreement.unwrap();
        assert_eq!(
            agreement.decisions,
            10 * 4,
            "10 states x tasks A, B, A|B, !A"
        );
        assert!(agreement.agreed <= agreement.decisions);
        let regret = agreement.regret;
        assert!((0.0..=regret.max).contains(&regret.mean), "{regret:?}");
        assert!(regret.max <= 1.0, "{regret:?}");
        if agreement.agreed == agreement.decisions {
            assert_eq!(regret.max, 0.0, "nothing given up without a difference");
        }
        assert_eq!(
            agreement.f32_other_noise_agreed, None,
            "a WVF draws no noise"
        );
    }
}

/// The precision sweep gives one row per weight width asked for, over the
/// agreement's decisions, and only when asked. 2-bit weights (-max, 0 or +max
/// per row) change the small WVF's decisions; 16-bit ones move a row's outputs
/// by at most 2^-15 of its largest weight times the input's 1-norm and leave
/// them f32's (no near-exact ties among its 10 states).
#[test]
fn the_precision_sweep_measures_agreement_at_each_weight_width() {
    let source = Source::Wvf(wvf_source(false));
    let data = dataset(40);
    let plain = export(&source, Some(&data), &options(Mode::W8))
        .unwrap()
        .report;
    assert_eq!(plain.precision, None, "off by default");
    let swept = ExportOptions {
        precision_bits: vec![2, 16],
        ..options(Mode::W8)
    };
    let report = export(&source, Some(&data), &swept).unwrap().report;
    let decisions = report.agreement.unwrap().decisions;
    let rows = report.precision.unwrap();
    let widths: Vec<u32> = rows.iter().map(|r| r.weight_bits).collect();
    assert_eq!(widths, [2, 16]);
    assert!(rows.iter().all(|r| r.decisions == decisions), "{rows:?}");
    assert!(rows[0].agreed < decisions, "{rows:?}");
    assert!(rows[0].regret.mean > 0.0, "{rows:?}");
    assert_eq!(rows[1].agreed, decisions, "{rows:?}");
    let too_fine = ExportOptions {
        precision_bits: vec![25],
        ..options(Mode::W8)
    };
    assert!(matches!(
        export(&source, Some(&data), &too_fine),
        Err(ExportError::BadOption(_))
    ));
}

/// Weights on the int8 grid (a checkpoint of `--int8-steps`) export to w8 unchanged, however
/// the weights are rounded: each row's largest weight gives back its step, every weight its
/// whole number of steps, so the blob differs from f32 only in summation order and the
/// scale applied after the sum (f32 rounding, 1e-5 relative at these O(1) outputs).
#[test]
fn weights_on_the_int8_grid_export_to_w8_unchanged() {
    let mut source = wvf_source(true);
    let networks =
        std::iter::once(&mut source.q).chain(source.behaviour.as_mut().map(|b| &mut b.0));
    for network in networks {
        for layer in &mut network.layers {
            layer.weight =
                microvalue_model::int8_grid::round_to_grid(&layer.weight, layer.inputs, 8);
        }
    }
    let source = Source::Wvf(source);
    let data = dataset(40);
    for rounding in [WeightRounding::Compensated, WeightRounding::Nearest] {
        let options = ExportOptions {
            rounding,
            ..options(Mode::W8)
        };
        let report = export(&source, Some(&data), &options).unwrap().report;
        assert!(report.weights_on_int8_grid);
        assert!(report
            .to_string()
            .contains("int8 weights: exactly the checkpoint's"));
        for network in &report.networks {
            assert!(network.max_abs_diff < 1e-5, "{rounding:?}: {network:?}");
        }
        let agreement = report.agreement.unwrap();
        assert_eq!(agreement.agreed, agreement.decisions, "{rounding:?}");
    }
}

/// Rounding the weights against the calibration inputs lowers the error on the
/// held-out inputs (different episodes) below rounding to nearest, in both int8
/// modes, for every network of both kinds; the report says which was used.
#[test]
fn compensated_rounding_beats_nearest_on_held_out_inputs() {
    let data = dataset(40);
    for source in [Source::Wvf(wvf_source(true)), Source::Dvf(dvf_source())] {
        for mode in [Mode::W8, Mode::W8A8] {
            let report = |rounding| {
                let options = ExportOptions {
                    rounding,
                    ..options(mode)
                };
                export(&source, Some(&data), &options).unwrap().report
            };
            let (compensated, nearest) = (
                report(WeightRounding::Compensated),
                report(WeightRounding::Nearest),
            );
            assert_eq!(
                compensated.weight_rounding,
                Some(WeightRounding::Compensated)
            );
            assert_eq!(nearest.weight_rounding, Some(WeightRounding::Nearest));
            // Rounding to nearest in w8 reads no calibration data, and the report says so.
            assert_eq!(nearest.calibration.is_some(), mode == Mode::W8A8);
            let error =
                |r: &ExportReport| -> f32 { r.networks.iter().map(|n| n.mean_abs_diff).sum() };
            assert!(
                error(&compensated) < error(&nearest),
                "{mode:?}: {:?} vs {:?}",
                compensated.networks,
                nearest.networks
            );
        }
    }
}

#[test]
fn w8a8_without_calibration_data_is_refused_and_w8_uses_synthetic_states() {
    let source = Source::Wvf(wvf_source(false));
    assert!(matches!(
        export(&source, None, &options(Mode::W8A8)),
        Err(ExportError::NoCalibration)
    ));
    let report = export(&source, None, &options(Mode::W8)).unwrap().report;
    assert!(
        report.held_out.contains("normaliser"),
        "{}",
        report.held_out
    );
    assert!(report.networks[0].cases > 0);
    assert_eq!(
        report.weight_rounding,
        Some(WeightRounding::Nearest),
        "nothing to round against"
    );
}

#[test]
fn an_f32_dvf_blob_predicts_the_trainers_noise() {
    let source = dvf_source();
    let data = dataset(10);
    let exported = export(
        &Source::Dvf(source.clone()),
        Some(&data),
        &options(Mode::F32),
    )
    .unwrap();
    let model = Model::from_bytes(&exported.blob).unwrap();
    assert_eq!(model.schedule().len(), 2);
    assert_eq!(model.regions().len(), 2, "regions come from the dataset");
    let ControllerDesc::Dvf(desc) = model.controller() else {
        panic!("a DVF export has a DVF controller")
    };
    // The sample model is goal-conditioned and predicts the velocity.
    assert_eq!(
        (desc.prediction, desc.uses_goal),
        (Prediction::Velocity, true)
    );
    let dense = &source.model.denoiser;
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for probe in Probes::from_dataset(&data, 20).held_out {
        let norm = &source.model.normaliser;
        for goal in [Some(&probe.goal[..]), None] {
            let raw = microvalue_export::networks::raw_condition(
                norm,
                &probe.history,
                &probe.action,
                goal,
            );
            let c = norm.condition(&probe.history, &probe.action, goal);
            let hc_want = dense.condition_projection(&c);
            let hc = run_network(&model, "condition", &[raw]).unwrap().remove(0);
            for (g, w) in hc.iter().zip(&hc_want) {
                assert!(relative_close(*g, *w, 1e-5), "condition {g} vs {w}");
            }
            for t in [99usize, 49] {
                let ht_want = dense.timestep_projection(t);
                let ht = run_network(&model, "timestep", &[vec![t as f32]])
                    .unwrap()
                    .remove(0);
                for (g, w) in ht.iter().zip(&ht_want) {
                    // f32 sines of t f_i on the runtime against f64 ones in the trainer.
                    assert!((g - w).abs() < 1e-4, "timestep {t}: {g} vs {w}");
                }
                let x: [f32; 3] = std::array::from_fn(|_| rng.random_range(-1.5..1.5));
                let want = dense.predict_noise(&x, &ht_want, &hc_want);
                let got = run_network(
                    &model,
                    "denoiser",
                    &[x.to_vec(), hc_want.clone(), ht_want.clone()],
                )
                .unwrap()
                .remove(0);
                for (g, w) in got.iter().zip(&want) {
                    assert!(relative_close(*g, *w, 1e-5), "denoiser {g} vs {w}");
                }
            }
        }
    }
}

#[test]
fn a_dvf_blob_exported_with_its_learned_reward_computes_the_trainers_reward() {
    let source = dvf_source();
    let data = dataset(10);
    let with = |mode| ExportOptions {
        learned_reward: true,
        ..options(mode)
    };
    let blob = export(&Source::Dvf(source.clone()), Some(&data), &with(Mode::F32))
        .unwrap()
        .blob;
    let model = Model::from_bytes(&blob).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for _ in 0..50 {
        let [x, goal]: [[f32; 3]; 2] =
            std::array::from_fn(|_| std::array::from_fn(|_| rng.random_range(-0.3..0.3)));
        let want = source.model.learned_reward(&x, &goal);
        let got = run_network(&model, "reward", &[[x, goal].concat()]).unwrap()[0][0];
        // The blob maps positions to network units as (p - centre) * (2 / extent), the trainer
        // as 2 (p - low) / extent - 1: the inputs differ by an ulp or two.
        assert!(relative_close(got, want, 1e-5), "reward {got} vs {want}");
    }
    let mut scratch = vec![0u8; DvfController::required_scratch(&model).unwrap()];
    assert!(DvfController::new(&model, &mut scratch, DvfReward::Learned).is_ok());

    let without = export(
        &Source::Dvf(source.clone()),
        Some(&data),
        &options(Mode::F32),
    )
    .unwrap();
    let model = Model::from_bytes(&without.blob).unwrap();
    assert!(matches!(
        DvfController::new(&model, &mut scratch, DvfReward::Learned),
        Err(Error::UnsupportedObjective)
    ));

    // Quantised, the reward network is calibrated on sampled futures like the others.
    let report = export(&Source::Dvf(source.clone()), Some(&data), &with(Mode::W8A8))
        .unwrap()
        .report;
    let reward = report.networks.iter().find(|n| n.name == "reward").unwrap();
    assert!(reward.cases > 0, "{reward:?}");
    assert!(reward.max_abs_diff < 0.15, "{reward:?}");

    let mut bare = source;
    bare.model.reward.layers.clear();
    let refused = export(&Source::Dvf(bare), Some(&data), &with(Mode::F32)).unwrap_err();
    assert!(
        refused
            .to_string()
            .contains("the checkpoint has no reward model"),
        "{refused}"
    );
}

#[test]
fn quantised_dvf_blobs_stay_close_to_f32() {
    let source = Source::Dvf(dvf_source());
    let data = dataset(20);
    for mode in [Mode::W8, Mode::W8A8] {
        let report = export(&source, Some(&data), &options(mode)).unwrap().report;
        for network in &report.networks {
            assert!(network.cases > 0, "{network:?}");
            assert!(network.max_abs_diff < 0.15, "{mode:?}: {network:?}");
            assert!(network.mean_abs_diff < 0.03, "{mode:?}: {network:?}");
        }
        // The f32 blob decides each case a second time with other sampler noise.
        let agreement = report.agreement.unwrap();
        let other_noise = agreement.f32_other_noise_agreed.unwrap();
        assert!(other_noise <= agreement.decisions, "{agreement:?}");
        assert_eq!(agreement.forbidden, 0, "a DVF forbids no action");
    }
}

/// In w8a8 a denoiser block's first Dense runs integer-only; its second, whose output is added
/// into the residual stream, reads the int8 Mish table's output and writes f32; the input and
/// output layers, which read f32, keep int8 weights on f32 activations.
#[test]
fn w8a8_keeps_residual_branch_outputs_in_f32() {
    let exported = export(
        &Source::Dvf(dvf_source()),
        Some(&dataset(20)),
        &options(Mode::W8A8),
    )
    .unwrap();
    let summary = BlobSummary::of(&exported.blob).unwrap();
    let denoiser = summary
        .networks
        .iter()
        .find(|n| n.name == "denoiser")
        .expect("a denoiser network");
    let modes: Vec<&str> = denoiser
        .dense
        .iter()
        .map(|d| d.rsplit(' ').next().unwrap())
        .collect();
    let blocks = dvf_source().model.denoiser.blocks.len();
    assert!(blocks > 0);
    let mut expected = vec!["w8"];
    (0..blocks).for_each(|_| expected.extend(["w8a8", "w8a8->f32"]));
    expected.push("w8");
    assert_eq!(modes, expected, "{:?}", denoiser.dense);
}

#[test]
fn golden_vectors_check_against_their_own_blob_only() {
    let data = dataset(10);
    let a = export(
        &Source::Wvf(wvf_source(true)),
        Some(&data),
        &options(Mode::W8A8),
    )
    .unwrap();
    let b = export(&Source::Dvf(dvf_source()), Some(&data), &options(Mode::W8)).unwrap();
    let model = Model::from_bytes(&a.blob).unwrap();
    assert_eq!(a.golden.check(&a.blob, &model).unwrap(), 0.0);
    assert_eq!(a.golden.networks.len(), 2);
    assert_eq!(a.golden.networks[0].cases.len(), 3);
    let other = Model::from_bytes(&b.blob).unwrap();
    assert!(a.golden.check(&b.blob, &other).is_err());
    let text = a.golden.to_json();
    let back: microvalue_export::vectors::GoldenVectors = serde_json::from_str(&text).unwrap();
    assert_eq!(back, a.golden, "JSON keeps every f32 exactly");
}
