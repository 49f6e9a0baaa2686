//! Time per control step of the runtime's controllers on the host, for every
//! dense mode and, for the DVF, with the condition and timestep parts reused
//! (the default) and recomputed for every denoiser pass.
//!
//! Networks are random at the trainer's default sizes: WVF `q` 12-64-64-6x27
//! (regions4 heads) with a behaviour network over 8 goals, and one pass of
//! that `q` alone; DVF denoiser h = 48, one residual block, time embedding
//! 16, with N = 8, K = 4.
//!
//! `cargo bench -p microvalue-tests --bench control_step`

use criterion::{criterion_group, criterion_main, Criterion};
use microvalue_model::dvf::networks::DenoiserShape;
use microvalue_runtime::control::{Controller, DvfController, DvfReward, Objective, WvfController};
use microvalue_runtime::task::TaskExpr;
use microvalue_runtime::Model;
use microvalue_tests::controller_blobs::{dvf_blob, random_dvf, DvfActing, Mode, WvfTwin};

const OBSERVATION: [f32; 6] = [0.05, -0.02, 0.18, 0.1, 0.0, -0.1];

fn wvf(c: &mut Criterion) {
    let twin = WvfTwin::regions(1, &[64, 64], Some(0.3));
    let task = TaskExpr::parse("(A | B) & !C").unwrap();
    let mut group = c.benchmark_group("wvf regions4 8 goals");
    for mode in Mode::ALL {
        let blob = twin.blob(mode);
        let model = Model::from_bytes(&blob).unwrap();
        let mut scratch = vec![0u8; WvfController::required_scratch(&model).unwrap()];
        let mut controller = WvfController::new(&model, &mut scratch).unwrap();
        group.bench_function(mode.name(), |b| {
            b.iter(|| {
                controller
                    .act(&OBSERVATION, Objective::Task(&task), 0)
                    .unwrap()
            })
        });
    }
    group.finish();
}

/// One pass of the WVF's `q` network alone (12-64-64-162), the inference
/// the kernels serve, without the controller around it.
fn q_pass(c: &mut Criterion) {
    let twin = WvfTwin::regions(1, &[64, 64], Some(0.3));
    let input = [
        0.05f32, -0.02, 0.18, 0.1, 0.0, -0.1, 0.1, 0.1, 0.1, 0.05, 0.12, -0.08,
    ];
    let mut group = c.benchmark_group("wvf q pass");
    for mode in Mode::ALL {
        let blob = twin.blob(mode);
        let model = Model::from_bytes(&blob).unwrap();
        let network = model.network("q").unwrap();
        let mut scratch = vec![0u8; network.scratch_len()];
        let mut executor = network.executor(&mut scratch).unwrap();
        group.bench_function(mode.name(), |b| {
            b.iter(|| {
                executor.set_input(0, &input).unwrap();
                executor.run().unwrap()
            })
        });
    }
    group.finish();
}

fn dvf(c: &mut Criterion) {
    let model = random_dvf(2, DenoiserShape::default(), 32);
    let acting = DvfActing {
        steps: 4,
        samples: 8,
        behaviour_goals: 1,
        explore: 0.0,
    };
    let task = TaskExpr::parse("A | B").unwrap();
    let mut group = c.benchmark_group("dvf h48 N8 K4");
    group.sample_size(20);
    for mode in Mode::ALL {
        let blob = dvf_blob(&model, acting, mode);
        let loaded = Model::from_bytes(&blob).unwrap();
        let mut scratch = vec![0u8; DvfController::required_scratch(&loaded).unwrap()];
        let mut controller = DvfController::new(&loaded, &mut scratch, DvfReward::Sparse).unwrap();
        for reuse in [true, false] {
            controller.set_reuse(reuse);
            let label = format!("{} reuse {}", mode.name(), if reuse { "on" } else { "off" });
            let mut seed = 0u64;
            group.bench_function(label, |b| {
                b.iter(|| {
                    seed += 1;
                    controller
                        .act(&OBSERVATION, Objective::Task(&task), seed)
                        .unwrap()
                })
            });
        }
    }
    group.finish();
}

criterion_group! {
    name = benches;
    // Criterion's plots need a system font, which a minimal machine lacks; the numbers print.
    config = Criterion::default().without_plots();
    targets = wvf, q_pass, dvf
}
criterion_main!(benches);
