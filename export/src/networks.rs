//! The trained networks as [`Graph`]s, laid out as the runtime controllers
//! expect them (the contract of the blob's controller section):
//!
//! * WVF `q`: input 0 = the raw `[observation (O), goal (G), goal - achieved goal (G)]`
//!   (the Panda's O = 6, G = 3: 12 numbers), which the blob's input normalisation maps to the
//!   trainer's input (`(o - mean) / std`, `(g - mean) / std`, `(g - achieved) / std`, the
//!   goal with the statistics of the observation values that hold the achieved goal);
//!   output 0 = heads x actions.
//! * WVF `behaviour`: input 0 = the same raw vector as `q` (BCQ's behaviour model is
//!   goal-conditioned); output 0 = logits over the action table.
//! * DVF `condition`: input 0 = the raw condition `[s, a, s_{t-1}, .., s_{t-L}, goal, flag]`
//!   (the goal already in network units, 0 and flag 0 when hidden), the states normalised
//!   in the blob; output 0 = `W_c c + b` (the first layer's bias travels here).
//! * DVF `timestep`: input 0 = `[t]`; output 0 = `W_t temb(t)`.
//! * DVF `denoiser`: inputs `x_t` (G), `hc`, `ht`; output 0 = the predicted noise or
//!   velocity (the model's `prediction`).
//! * DVF `reward` (optional): input 0 = `[x (G), g (G)]`, a future and a goal in goal space,
//!   which the blob's input normalisation maps to network units; output 0 = `r_psi(x, g)`.

use microvalue_model::dense::{DenseLayer, DenseNetwork};
use microvalue_model::dvf::condition::{Normaliser as DvfNormaliser, CONTEXT_STATES};
use microvalue_model::dvf::model::DvfModel;
use microvalue_model::wvf::inputs::Normaliser as WvfNormaliser;

use crate::graph::{Graph, Layer};

/// Name of the WVF Q network.
pub const Q: &str = "q";
/// Name of the discrete-BCQ behaviour network.
pub const BEHAVIOUR: &str = "behaviour";
/// Name of the DVF condition projection.
pub const CONDITION: &str = "condition";
/// Name of the DVF timestep projection.
pub const TIMESTEP: &str = "timestep";
/// Name of the DVF denoiser.
pub const DENOISER: &str = "denoiser";
/// Name of the DVF's learned reward network.
pub const REWARD: &str = "reward";
/// Longest period of the timestep embedding (the trainer's).
pub const MAX_PERIOD: f32 = 10_000.0;

/// A ReLU MLP (ReLU between layers, none after the last) reading one normalised input.
fn mlp_graph(name: &str, network: &DenseNetwork, normalisation: (Vec<f32>, Vec<f32>)) -> Graph {
    let mut graph = Graph::new(name);
    let mut x = graph.input(network.inputs(), Some(normalisation));
    let last = network.layers.len() - 1;
    for (i, layer) in network.layers.iter().enumerate() {
        x = graph.dense(x, layer, i < last);
    }
    graph.outputs.push(x);
    graph
}

/// `(offset, scale)` of a standardised observation: `(o - mean) * (1 / std)`.
fn standardise(mean: &[f32], std: &[f32]) -> (Vec<f32>, Vec<f32>) {
    (mean.to_vec(), std.iter().map(|s| 1.0 / s).collect())
}

/// The WVF Q network.
pub fn q_graph(network: &DenseNetwork, normaliser: &WvfNormaliser) -> Graph {
    mlp_graph(Q, network, state_goal_normalisation(normaliser))
}

/// The WVF state-goal normalisation of the raw input (shared by `q` and `behaviour`).
fn state_goal_normalisation(normaliser: &WvfNormaliser) -> (Vec<f32>, Vec<f32>) {
    let (mut offset, mut scale) = standardise(&normaliser.mean, &normaliser.std);
    let at = &normaliser.goal_in_observation;
    let goal_mean: Vec<f32> = at.iter().map(|&i| normaliser.mean[i]).collect();
    let goal_std: Vec<f32> = at.iter().map(|&i| normaliser.std[i]).collect();
    let (goal_offset, goal_scale) = standardise(&goal_mean, &goal_std);
    offset.extend(&goal_offset);
    scale.extend(&goal_scale);
    // goal - achieved goal is a difference of goal-space points: no offset.
    offset.extend(std::iter::repeat_n(0.0, at.len()));
    scale.extend(&goal_scale);
    (offset, scale)
}

/// The discrete-BCQ behaviour network, reading the same input as `q`.
pub fn behaviour_graph(network: &DenseNetwork, normaliser: &WvfNormaliser) -> Graph {
    mlp_graph(BEHAVIOUR, network, state_goal_normalisation(normaliser))
}

/// The raw DVF condition `[s, a, s_{t-1}, .., s_{t-L}, goal, flag]` of `history` (oldest
/// first, current last; padded with its oldest state, as the trainer does), `action` and the
/// behaviour's `goal` (world frame, mapped to network units; `None`: hidden, zeros).
pub fn raw_condition<O: AsRef<[f32]>>(
    normaliser: &DvfNormaliser,
    history: &[O],
    action: &[f32],
    goal: Option<&[f32]>,
) -> Vec<f32> {
    let current = history.len().saturating_sub(1);
    let mut c = Vec::with_capacity(normaliser.condition_dim());
    c.extend_from_slice(history[current].as_ref());
    c.extend_from_slice(action);
    for back in 1..=CONTEXT_STATES {
        c.extend_from_slice(history[current.saturating_sub(back)].as_ref());
    }
    match goal {
        Some(goal) => {
            c.extend_from_slice(&normaliser.position_to_unit(goal));
            c.push(1.0);
        }
        None => c.extend(std::iter::repeat_n(0.0, normaliser.goal_dim() + 1)),
    }
    c
}

/// The normalisation of the raw condition: observations standardised, the action, the goal
/// (already in network units) and its flag as they are.
fn condition_normalisation(normaliser: &DvfNormaliser) -> (Vec<f32>, Vec<f32>) {
    let (mean, inverse) = standardise(&normaliser.obs_mean, &normaliser.obs_std);
    let mut offset = mean.clone();
    let mut scale = inverse.clone();
    offset.extend(std::iter::repeat_n(0.0, normaliser.action_dim));
    scale.extend(std::iter::repeat_n(1.0, normaliser.action_dim));
    for _ in 0..CONTEXT_STATES {
        offset.extend(&mean);
        scale.extend(&inverse);
    }
    offset.extend(std::iter::repeat_n(0.0, normaliser.goal_dim() + 1));
    scale.extend(std::iter::repeat_n(1.0, normaliser.goal_dim() + 1));
    (offset, scale)
}

/// The DVF condition projection `W_c c + b`.
pub fn condition_graph(model: &DvfModel) -> Graph {
    let denoiser = &model.denoiser;
    let mut graph = Graph::new(CONDITION);
    let c = graph.input(
        model.normaliser.condition_dim(),
        Some(condition_normalisation(&model.normaliser)),
    );
    let projection = DenseLayer {
        bias: denoiser.x_in.bias.clone(),
        ..denoiser.c_in.clone()
    };
    let hc = graph.dense(c, &projection, false);
    graph.outputs.push(hc);
    graph
}

/// The DVF timestep projection `W_t temb(t)`.
pub fn timestep_graph(model: &DvfModel) -> Graph {
    let denoiser = &model.denoiser;
    let mut graph = Graph::new(TIMESTEP);
    let t = graph.input(1, None);
    let embedding = graph.tensor(denoiser.shape.time_embedding);
    graph.layers.push(Layer::TimestepEmbedding {
        input: t,
        output: embedding,
        max_period: MAX_PERIOD,
    });
    let ht = graph.dense(embedding, &denoiser.t_in, false);
    graph.outputs.push(ht);
    graph
}

/// The DVF denoiser from the cached projections: `h = W_x x_t + hc + ht`, the
/// residual blocks, then `W_o mish(LayerNorm(h)) + b_o`.
pub fn denoiser_graph(model: &DvfModel) -> Graph {
    let denoiser = &model.denoiser;
    let hidden = denoiser.shape.hidden;
    let mut graph = Graph::new(DENOISER);
    let x = graph.input(denoiser.goal_dim(), None);
    let hc = graph.input(hidden, None);
    let ht = graph.input(hidden, None);
    let position = DenseLayer {
        bias: vec![0.0; hidden],
        ..denoiser.x_in.clone()
    };
    let h = graph.dense(x, &position, false);
    graph.layers.push(Layer::Add {
        input: hc,
        output: h,
    });
    graph.layers.push(Layer::Add {
        input: ht,
        output: h,
    });
    let inner = graph.tensor(hidden);
    for block in &denoiser.blocks {
        graph.layers.push(Layer::Copy { from: h, to: inner });
        graph.layers.push(Layer::LayerNorm {
            tensor: inner,
            gain: block.norm.gamma.clone(),
            bias: block.norm.beta.clone(),
            epsilon: block.norm.epsilon,
        });
        graph.layers.push(Layer::Mish(inner));
        let first = graph.dense(inner, &block.first, false);
        graph.layers.push(Layer::Mish(first));
        let second = graph.dense(first, &block.second, false);
        graph.layers.push(Layer::Add {
            input: second,
            output: h,
        });
    }
    graph.layers.push(Layer::LayerNorm {
        tensor: h,
        gain: denoiser.out_norm.gamma.clone(),
        bias: denoiser.out_norm.beta.clone(),
        epsilon: denoiser.out_norm.epsilon,
    });
    graph.layers.push(Layer::Mish(h));
    let eps = graph.dense(h, &denoiser.out, false);
    graph.outputs.push(eps);
    graph
}

/// The DVF's learned reward model `r_psi(x, g)` (Mish between layers), reading goal-space
/// points; `None` for a model that has none.
pub fn reward_graph(model: &DvfModel) -> Option<Graph> {
    let layers = &model.reward.layers;
    let last = layers.len().checked_sub(1)?;
    let (low, high) = (&model.normaliser.low, &model.normaliser.high);
    // 2 (p - low) / (high - low) - 1, the trainer's unit cube, as (p - offset) * scale.
    let offset: Vec<f32> = low.iter().zip(high).map(|(l, h)| 0.5 * (l + h)).collect();
    let scale: Vec<f32> = low.iter().zip(high).map(|(l, h)| 2.0 / (h - l)).collect();
    let mut graph = Graph::new(REWARD);
    let mut h = graph.input(
        2 * low.len(),
        Some((
            [&offset[..], &offset].concat(),
            [&scale[..], &scale].concat(),
        )),
    );
    for (i, layer) in layers.iter().enumerate() {
        h = graph.dense(h, layer, false);
        if i < last {
            graph.layers.push(Layer::Mish(h));
        }
    }
    graph.outputs.push(h);
    Some(graph)
}
