//! Actions per second of the Panda reach environment on one core (`docs/simulation.md`).
//!
//! `env_step` is the whole action: inverse kinematics plus 20 physics steps of 2 ms.
//! `inverse_kinematics` and `physics_20_substeps` time its two parts alone.
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::DVec3;
use microvalue_sim::arm::{ArmState, PandaArm, ServoGains};
use microvalue_sim::env::{EnvConfig, ReachEnv};
use microvalue_sim::panda::{self, IkSettings};
use microvalue_sim::scenario::Scenario;
use rand::{Rng, SeedableRng};

fn env_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("reach");
    group.throughput(Throughput::Elements(1));
    let mut env = ReachEnv::new(EnvConfig::default(), Scenario::Reach);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let mut episode = 0;
    env.reset(episode);
    group.bench_function("env_step", |b| {
        b.iter(|| {
            let action = std::array::from_fn(|_| rng.random_range(-1.0..=1.0));
            let step = env.step(action);
            if step.terminated || step.truncated {
                episode += 1;
                env.reset(episode);
            }
            step.reward
        })
    });

    let q = panda::NEUTRAL;
    let start = panda::tcp_position(&q);
    let down = panda::tool_down();
    group.bench_function("inverse_kinematics", |b| {
        b.iter(|| {
            let step = DVec3::new(
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
            );
            panda::inverse_kinematics(&q, start + step, down, &IkSettings::default())
        })
    });

    let rest = ArmState {
        positions: q.map(|v| v as f32),
        velocities: [0.0; 7],
    };
    let mut arm = PandaArm::new(&rest, ServoGains::default());
    let targets = [rest.positions, q.map(|v| v as f32 + 0.05)];
    let mut flip = 0;
    group.bench_function("physics_20_substeps", |b| {
        b.iter(|| {
            flip ^= 1;
            arm.step(&targets[flip]);
        })
    });
    group.finish();
}

criterion_group! {
    name = benches;
    // Criterion's plots need a system font, which a minimal machine lacks; the numbers print.
    config = Criterion::default().without_plots();
    targets = env_step
}
criterion_main!(benches);
