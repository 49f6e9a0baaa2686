//! Untrained models with random weights and a random-walk dataset, for tests and
//! examples of the exporter, the runtime controllers and the command line: the
//! shapes and tables of real checkpoints, none of the training time.
use microvalue_model::dataset::{Dataset, DatasetMeta, Dimensions, Episode, Region, Step};
use microvalue_model::dense::{DenseLayer, DenseNetwork};
use microvalue_model::dvf::condition::Normaliser as DvfNormaliser;
use microvalue_model::dvf::dense::Norm;
use microvalue_model::dvf::model::DvfModel;
use microvalue_model::dvf::networks::{DenoiserShape, DenseBlock, DenseDenoiser, DenseRewardModel};
use microvalue_model::dvf::sampler::Prediction;
use microvalue_model::wvf::inputs::Normaliser;
use microvalue_model::wvf::{Algo, Head, ModelInfo, Rewards};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::source::{DvfSource, WvfSource};

/// The Panda's 27-entry action table.
fn table_actions() -> Vec<Vec<f32>> {
    microvalue_runtime::format::GRID_ACTIONS
        .iter()
        .map(|a| a.to_vec())
        .collect()
}

fn uniform(rng: &mut ChaCha8Rng, n: usize, amplitude: f32) -> Vec<f32> {
    (0..n)
        .map(|_| rng.random_range(-amplitude..amplitude))
        .collect()
}

fn affine(rng: &mut ChaCha8Rng, inputs: usize, outputs: usize) -> DenseLayer {
    DenseLayer {
        inputs,
        outputs,
        weight: uniform(rng, inputs * outputs, 1.0 / (inputs as f32).sqrt()),
        bias: uniform(rng, outputs, 0.1),
    }
}

fn mlp(rng: &mut ChaCha8Rng, widths: &[usize]) -> DenseNetwork {
    let layers = widths
        .windows(2)
        .map(|w| {
            let a = affine(rng, w[0], w[1]);
            DenseLayer {
                inputs: a.inputs,
                outputs: a.outputs,
                weight: a.weight,
                bias: a.bias,
            }
        })
        .collect();
    DenseNetwork::new(layers).expect("consecutive widths agree")
}

/// Two regions, A and B, 20 cm apart.
pub fn regions() -> Vec<Region> {
    [('A', -0.1), ('B', 0.1)]
        .iter()
        .map(|&(name, x)| Region {
            name,
            centre: vec![x, 0.0, 0.1],
            radius: 0.05,
        })
        .collect()
}

/// `episodes` random-walk episodes of 20 steps in a 30 cm box, with [`regions`].
pub fn dataset(episodes: usize) -> Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let actions = table_actions();
    let episodes = (0..episodes)
        .map(|_| {
            let mut p: [f32; 3] = std::array::from_fn(|_| rng.random_range(-0.15..0.15));
            let goal: [f32; 3] = std::array::from_fn(|_| rng.random_range(-0.15..0.15));
            let steps = (0..20)
                .map(|_| {
                    let index = rng.random_range(0..27usize);
                    let a = &actions[index];
                    let v: [f32; 3] = std::array::from_fn(|d| a[d] * 0.05 / 0.04);
                    let observation = [p[0], p[1], p[2], v[0], v[1], v[2]];
                    p = std::array::from_fn(|d| (p[d] + 0.05 * a[d]).clamp(-0.2, 0.2));
                    Step {
                        observation: observation.to_vec(),
                        state: Vec::new(),
                        action: a.to_vec(),
                        action_index: index as u16,
                        reward: -1.0,
                        achieved_goal: p.to_vec(),
                    }
                })
                .collect();
            Episode {
                desired_goal: goal.to_vec(),
                steps,
                final_observation: vec![p[0], p[1], p[2], 0.0, 0.0, 0.0],
                final_state: Vec::new(),
                terminated: false,
                truncated: true,
                region_entered: None,
            }
        })
        .collect();
    Dataset {
        meta: DatasetMeta {
            scenario: "regions2".into(),
            behaviour: "random".into(),
            seed: 0,
            dimensions: Dimensions {
                state: Vec::new(),
                ..Dimensions::panda()
            },
            goal_in_observation: Some(vec![0, 1, 2]),
            action_table: table_actions(),
            regions: regions(),
            goal_range: (vec![-0.15, -0.15, 0.0], vec![0.15, 0.15, 0.3]),
            success_distance: 0.05,
            max_episode_steps: 20,
            goal_step: 0.05,
        },
        episodes,
    }
}

/// A WVF over the two regions (heads A, B, SUP, INF), 12-32-32-108, with a
/// behaviour network when `bcq`.
pub fn wvf_source(bcq: bool) -> WvfSource {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let heads = vec![Head::Region('A'), Head::Region('B'), Head::Sup, Head::Inf];
    let q = mlp(&mut rng, &[12, 32, 32, heads.len() * 27]);
    let behaviour = bcq.then(|| (mlp(&mut rng, &[12, 32, 32, 27]), 0.3));
    let normaliser = Normaliser {
        mean: vec![0.0, 0.0, 0.1, 0.0, 0.0, 0.0],
        std: vec![0.1, 0.1, 0.1, 0.7, 0.7, 0.7],
        goal_in_observation: vec![0, 1, 2],
    };
    let goal_set = vec![
        vec![-0.1, 0.0, 0.1],
        vec![-0.12, 0.01, 0.1],
        vec![-0.08, -0.02, 0.11],
        vec![0.1, 0.0, 0.1],
        vec![0.11, 0.02, 0.09],
    ];
    WvfSource {
        info: Box::new(ModelInfo {
            algo: if bcq { Algo::Bcq } else { Algo::Dqn },
            heads,
            normaliser,
            action_table: table_actions(),
            goal_set,
            rewards: Rewards {
                r_max: 0.0,
                r_min: -50.0,
                step: -1.0,
                r_bar_min: -500.0,
                goal_tolerance: 0.05,
            },
            bcq_tau: behaviour.as_ref().map(|(_, tau)| *tau),
            cbcq: None,
            regions: regions(),
        }),
        q,
        behaviour,
        gamma: 0.98,
        dataset_digest: "0badcafe".into(),
    }
}

/// A DVF of hidden width 16, one residual block, 8-wide timestep embedding.
pub fn dvf_source() -> DvfSource {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let shape = DenoiserShape {
        hidden: 16,
        blocks: 1,
        time_embedding: 8,
    };
    let norm = |rng: &mut ChaCha8Rng| Norm {
        gamma: uniform(rng, 16, 1.0)
            .iter()
            .map(|g| 1.0 + 0.2 * g)
            .collect(),
        beta: uniform(rng, 16, 0.1),
        epsilon: 1e-5,
    };
    let no_bias = |mut a: DenseLayer| {
        a.bias.iter_mut().for_each(|b| *b = 0.0);
        a
    };
    let denoiser = DenseDenoiser {
        shape,
        x_in: affine(&mut rng, 3, 16),
        t_in: no_bias(affine(&mut rng, 8, 16)),
        c_in: no_bias(affine(&mut rng, 37, 16)),
        blocks: vec![DenseBlock {
            norm: norm(&mut rng),
            first: affine(&mut rng, 16, 16),
            second: affine(&mut rng, 16, 16),
        }],
        out_norm: norm(&mut rng),
        out: affine(&mut rng, 16, 3),
    };
    DvfSource {
        model: Box::new(DvfModel {
            normaliser: DvfNormaliser {
                low: vec![-0.25, -0.25, -0.05],
                high: vec![0.25, 0.25, 0.35],
                obs_mean: vec![0.0, 0.0, 0.1, 0.0, 0.0, 0.0],
                obs_std: vec![0.1, 0.1, 0.1, 0.7, 0.7, 0.7],
                action_dim: 3,
                goal_in_observation: vec![0, 1, 2],
                success_distance: 0.05,
            },
            gamma: 0.95,
            diffusion_steps: 100,
            uses_goal: true,
            prediction: Prediction::Velocity,
            denoiser,
            reward: DenseRewardModel {
                layers: vec![affine(&mut rng, 6, 8), affine(&mut rng, 8, 1)],
            },
            action_table: table_actions(),
        }),
        dataset_digest: "12345678".into(),
    }
}
