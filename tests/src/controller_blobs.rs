//! Controller blobs built from the trainer's f32 networks: randomly
//! initialised WVF and DVF twins, and their blobs in each dense mode. The
//! runtime-controller tests compare the runtime with the trainer on them; the
//! control-step benchmark times them.
//!
//! The `w8a8` variants are for timing, laid out as the exporter lowers a
//! network (integer hidden layers; an output layer after an integer layer from
//! int8 to f32; in a denoiser block Mish by table between the integer first
//! layer and the second, which goes from int8 to the f32 residual branch;
//! `w8` input layers and other output layers); their
//! activation ranges are bounds propagated through each layer from the inputs'
//! box (wide, so they never saturate, and coarse), not a calibration on data.

use microvalue_export::blob::{
    BlobBuilder, BlobMetadata, ControllerSpec, DvfSpec, NetworkBuilder, WvfSpec,
};
use microvalue_export::export::blob_prediction;
use microvalue_export::quantise::{
    activation_table, quantise_dense_w8a8, quantise_weights, ActivationQuant,
};
use microvalue_model::dense::{DenseLayer, DenseNetwork};
use microvalue_model::dvf::condition::{Normaliser as DvfNormaliser, CONTEXT_STATES};
use microvalue_model::dvf::dense::Norm;
use microvalue_model::dvf::model::DvfModel;
use microvalue_model::dvf::networks::{DenoiserShape, DenseBlock, DenseDenoiser, DenseRewardModel};
use microvalue_model::dvf::sampler::Prediction;
use microvalue_model::dvf::schedule::CosineSchedule;
use microvalue_model::widths::{ACTION_DIM, GOAL_DIM, OBS_DIM};

/// Width of the Panda's DVF condition: the state and its context, the action, the goal and
/// its flag.
const COND_DIM: usize = OBS_DIM * (CONTEXT_STATES + 1) + ACTION_DIM + GOAL_DIM + 1;
/// Width of the learned reward's input: a future and a goal.
const REWARD_INPUT: usize = 2 * GOAL_DIM;
use microvalue_model::wvf::inputs::Normaliser as WvfNormaliser;
use microvalue_runtime::control::NoiseRng;
use microvalue_runtime::format::{Activation, Head, Op, Region, SchedulePair, GRID_ACTIONS};

/// How a blob's dense layers compute (FORMAT.md, `DenseLayer`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// f32 weights and activations.
    F32,
    /// int8 weights, f32 activations.
    W8,
    /// int8 weights and activations.
    W8A8,
}

impl Mode {
    /// Every mode.
    pub const ALL: [Mode; 3] = [Mode::F32, Mode::W8, Mode::W8A8];

    /// The mode's name in FORMAT.md.
    pub fn name(self) -> &'static str {
        match self {
            Mode::F32 => "f32",
            Mode::W8 => "w8",
            Mode::W8A8 => "w8a8",
        }
    }

    /// The mode of a network's input and output layers and of its residual
    /// branches' last layers: the exporter keeps them in `w8` when the hidden
    /// ones are `w8a8` (export/src/lower.rs).
    pub fn with_f32_activations(self) -> Mode {
        match self {
            Mode::W8A8 => Mode::W8,
            other => other,
        }
    }
}

/// Random numbers for weights: the runtime's documented generator.
pub struct Weights(NoiseRng);

impl Weights {
    /// Weights from `seed`.
    pub fn new(seed: u64) -> Self {
        Weights(NoiseRng::new(seed))
    }

    /// `len` normal values times `scale`.
    pub fn normal(&mut self, len: usize, scale: f32) -> Vec<f32> {
        (0..len).map(|_| self.0.gaussian() * scale).collect()
    }

    /// An `inputs -> outputs` affine map with 1 / sqrt(inputs) weights.
    pub fn affine(&mut self, inputs: usize, outputs: usize, bias: bool) -> DenseLayer {
        DenseLayer {
            inputs,
            outputs,
            weight: self.normal(inputs * outputs, 1.0 / (inputs as f32).sqrt()),
            bias: if bias {
                self.normal(outputs, 0.1)
            } else {
                vec![0.0; outputs]
            },
        }
    }

    /// A LayerNorm with gains near 1 and small shifts.
    pub fn norm(&mut self, width: usize) -> Norm {
        Norm {
            gamma: self.normal(width, 0.1).iter().map(|g| 1.0 + g).collect(),
            beta: self.normal(width, 0.1),
            epsilon: 1e-5,
        }
    }

    /// An MLP with ReLU between layers of the given widths.
    pub fn mlp(&mut self, widths: &[usize]) -> DenseNetwork {
        let layers = widths
            .windows(2)
            .map(|w| {
                let a = self.affine(w[0], w[1], true);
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
}

/// A WVF in f32, as the trainer's `WvfPolicy` holds it.
#[derive(Clone, Debug)]
pub struct WvfTwin {
    /// `q`: `[normalised obs, normalised goal, their difference]` to `heads x actions`.
    pub q: DenseNetwork,
    /// Discrete BCQ's behaviour network and threshold.
    pub behaviour: Option<(DenseNetwork, f32)>,
    /// The heads of `q`, in order.
    pub heads: Vec<Head>,
    /// Observation normalisation.
    pub normaliser: WvfNormaliser,
    /// The goal set.
    pub goals: Vec<[f32; GOAL_DIM]>,
    /// The target regions.
    pub regions: Vec<Region>,
}

/// The default action table's size.
pub const ACTIONS: usize = 27;

/// Four regions `A`..`D` on a square, and one goal at each centre and one
/// between each pair of neighbours.
pub fn regions4() -> (Vec<Region>, Vec<[f32; GOAL_DIM]>) {
    let centres = [
        [0.1, 0.1, 0.1],
        [-0.1, 0.1, 0.15],
        [-0.1, -0.1, 0.2],
        [0.1, -0.1, 0.05],
    ];
    let regions = centres
        .iter()
        .enumerate()
        .map(|(i, &centre)| Region {
            name: b'A' + i as u8,
            centre: centre.into(),
            radius: 0.05,
        })
        .collect();
    let mut goals: Vec<[f32; 3]> = centres.to_vec();
    goals.extend((0..4).map(|i| {
        let (a, b) = (centres[i], centres[(i + 1) % 4]);
        std::array::from_fn(|d| 0.5 * (a[d] + b[d]))
    }));
    (regions, goals)
}

impl WvfTwin {
    /// A random regions WVF (heads A..D, SUP, INF) with `hidden` layers and,
    /// with `tau`, a behaviour network.
    pub fn regions(seed: u64, hidden: &[usize], tau: Option<f32>) -> Self {
        let heads = vec![
            Head::Region(b'A'),
            Head::Region(b'B'),
            Head::Region(b'C'),
            Head::Region(b'D'),
            Head::Sup,
            Head::Inf,
        ];
        let (regions, goals) = regions4();
        Self::random(seed, hidden, tau, heads, goals, regions)
    }

    /// A random single-goal reach WVF (one `Reach` head).
    pub fn reach(seed: u64, hidden: &[usize]) -> Self {
        Self::random(seed, hidden, None, vec![Head::Reach], vec![], vec![])
    }

    fn random(
        seed: u64,
        hidden: &[usize],
        tau: Option<f32>,
        heads: Vec<Head>,
        goals: Vec<[f32; 3]>,
        regions: Vec<Region>,
    ) -> Self {
        let mut w = Weights::new(seed);
        let mut widths = vec![OBS_DIM + 2 * GOAL_DIM];
        widths.extend(hidden);
        widths.push(heads.len() * ACTIONS);
        let q = w.mlp(&widths);
        // Discrete BCQ's behaviour model reads the same state-goal input as `q`.
        let behaviour = tau.map(|tau| (w.mlp(&[OBS_DIM + 2 * GOAL_DIM, 32, ACTIONS]), tau));
        let normaliser = WvfNormaliser {
            mean: vec![0.0, 0.0, 0.15, 0.0, 0.0, 0.0],
            std: vec![0.1, 0.1, 0.08, 0.2, 0.2, 0.2],
            goal_in_observation: vec![0, 1, 2],
        };
        WvfTwin {
            q,
            behaviour,
            heads,
            normaliser,
            goals,
            regions,
        }
    }

    /// The blob of this WVF in `mode`.
    pub fn blob(&self, mode: Mode) -> Vec<u8> {
        let n = &self.normaliser;
        let inv: Vec<f32> = n.std.iter().map(|s| 1.0 / s).collect();
        let mut offset = n.mean.to_vec();
        offset.extend(&n.mean[..GOAL_DIM]);
        offset.extend([0.0; GOAL_DIM]);
        let mut scale = inv.clone();
        scale.extend(&inv[..GOAL_DIM]);
        scale.extend(&inv[..GOAL_DIM]);
        // Normalised inputs of a workspace-sized box: +-0.3 m, +-1 m/s.
        let input_bound: Vec<f32> = scale.iter().map(|s| 0.6 * s).collect();
        let mut builder = BlobBuilder::new(metadata())
            .network(mlp_network(
                "q",
                &self.q,
                mode,
                (&offset, &scale),
                &input_bound,
            ))
            .goals(&self.goals.concat())
            .regions(&self.regions);
        if let Some((behaviour, _)) = &self.behaviour {
            builder = builder.network(mlp_network(
                "behaviour",
                behaviour,
                mode,
                (&offset, &scale),
                &input_bound,
            ));
        }
        let spec = WvfSpec {
            q: "q".to_owned(),
            heads: self.heads.clone(),
            behaviour: self
                .behaviour
                .as_ref()
                .map(|(_, tau)| ("behaviour".to_owned(), *tau)),
        };
        builder
            .controller(ControllerSpec::Wvf(spec))
            .build()
            .expect("the WVF blob builds")
    }
}

fn metadata() -> BlobMetadata {
    BlobMetadata {
        gamma: 0.95,
        observation_dim: OBS_DIM as u16,
        action_dim: ACTION_DIM as u16,
        goal_dim: GOAL_DIM as u16,
        goal_in_observation: vec![0, 1, 2],
        success_distance: 0.05,
        producer: "microvalue-tests controller_blobs".to_owned(),
        dataset_digest: [0; 32],
    }
}

/// Per-channel bounds `[lo, hi]` of `W x + b` for `x` in `[lo_x, hi_x]`.
fn affine_bounds(a: &DenseLayer, lo: &[f32], hi: &[f32]) -> (Vec<f32>, Vec<f32>) {
    let rows = a.weight.chunks_exact(a.inputs).zip(&a.bias);
    rows.map(|(row, b)| {
        row.iter()
            .zip(lo.iter().zip(hi))
            .fold((*b, *b), |(l, h), (w, (x0, x1))| {
                let (p, q) = (w * x0, w * x1);
                (l + p.min(q), h + p.max(q))
            })
    })
    .unzip()
}

fn total_range(lo: &[f32], hi: &[f32]) -> ActivationQuant {
    let min = lo.iter().copied().fold(0.0, f32::min);
    let max = hi.iter().copied().fold(0.0, f32::max);
    ActivationQuant::from_range(min, max)
}

/// A new int8 buffer of `len` elements in `quant`, and the op that quantises
/// f32 buffer `x` into it.
fn quantised(net: &mut NetworkBuilder, x: u8, len: usize, quant: ActivationQuant) -> u8 {
    let q = net
        .i8_buffer(len as u16, quant.scale, quant.zero_point)
        .unwrap();
    net.op(&Op::Quantize {
        input: x,
        output: q,
    })
    .unwrap();
    q
}

/// One dense layer between f32 buffers `x` and `y` in `mode`; for `w8a8` it is
/// quantise, integer layer, dequantise, with ranges from the input bounds.
/// Returns the output bounds.
fn dense(
    net: &mut NetworkBuilder,
    mode: Mode,
    (x, y): (u8, u8),
    a: &DenseLayer,
    (lo, hi): (&[f32], &[f32]),
) -> (Vec<f32>, Vec<f32>) {
    let bounds = affine_bounds(a, lo, hi);
    match mode {
        Mode::F32 => {
            net.dense_f32(x, y, &a.weight, &a.bias).unwrap();
        }
        Mode::W8 => {
            let (q, scales) = quantise_weights(&a.weight, a.inputs);
            net.dense_w8(x, y, &q, &scales, &a.bias).unwrap();
        }
        Mode::W8A8 => {
            let (quant_in, quant_out) = (total_range(lo, hi), total_range(&bounds.0, &bounds.1));
            let qx = quantised(net, x, a.inputs, quant_in);
            let qy = net
                .i8_buffer(a.outputs as u16, quant_out.scale, quant_out.zero_point)
                .unwrap();
            let layer = quantise_dense_w8a8(&a.weight, &a.bias, quant_in, quant_out, false);
            net.dense_w8a8(qx, qy, &layer).unwrap();
            net.op(&Op::Dequantize {
                input: qy,
                output: y,
            })
            .unwrap();
        }
    }
    bounds
}

/// An MLP with ReLU, laid out as the exporter lowers it: f32 and w8 on f32
/// buffers; in w8a8 the first layer w8 on f32 buffers, the hidden ones integer
/// between int8 buffers (fused ReLU, one quantise in) and the last integer
/// from int8 to f32.
fn mlp_network(
    name: &str,
    mlp: &DenseNetwork,
    mode: Mode,
    (offset, scale): (&[f32], &[f32]),
    input_bound: &[f32],
) -> NetworkBuilder {
    let mut net = NetworkBuilder::new(name);
    let x = net.f32_buffer(mlp.inputs() as u16).unwrap();
    net.input(x, Some((offset, scale)));
    let last = mlp.layers.len() - 1;
    let mut lo: Vec<f32> = input_bound.iter().map(|b| -b).collect();
    let mut hi: Vec<f32> = input_bound.to_vec();
    // The current value: its f32 buffer, or its int8 buffer and quantisation.
    let mut current = x;
    let mut integer: Option<(u8, ActivationQuant)> = None;
    for (i, layer) in mlp.layers.iter().enumerate() {
        let relu = i < last;
        if mode == Mode::W8A8 && i != 0 && i != last {
            let (input, quant) = match integer {
                Some(int8) => int8,
                None => {
                    let quant = total_range(&lo, &hi);
                    (quantised(&mut net, current, layer.inputs, quant), quant)
                }
            };
            let (l, mut h) = affine_bounds(layer, &lo, &hi);
            let l = if relu { vec![0.0; l.len()] } else { l };
            if relu {
                h.iter_mut().for_each(|v| *v = v.max(0.0));
            }
            let out_quant = total_range(&l, &h);
            let next = net
                .i8_buffer(layer.outputs as u16, out_quant.scale, out_quant.zero_point)
                .unwrap();
            let quantised = quantise_dense_w8a8(&layer.weight, &layer.bias, quant, out_quant, relu);
            net.dense_w8a8(input, next, &quantised).unwrap();
            integer = Some((next, out_quant));
            (lo, hi) = (l, h);
            continue;
        }
        if let (Mode::W8A8, Some((int8, quant))) = (mode, integer) {
            if i == last {
                let next = net.f32_buffer(layer.outputs as u16).unwrap();
                let (weights, weight_scales) = quantise_weights(&layer.weight, layer.inputs);
                let scales: Vec<f32> = weight_scales.iter().map(|s| s * quant.scale).collect();
                net.dense_w8a8_to_f32(int8, next, &weights, &scales, &layer.bias)
                    .unwrap();
                current = next;
                break;
            }
        }
        if let Some((int8, _)) = integer.take() {
            let f32_input = net.f32_buffer(layer.inputs as u16).unwrap();
            net.op(&Op::Dequantize {
                input: int8,
                output: f32_input,
            })
            .unwrap();
            current = f32_input;
        }
        let next = net.f32_buffer(layer.outputs as u16).unwrap();
        (lo, hi) = dense(
            &mut net,
            mode.with_f32_activations(),
            (current, next),
            layer,
            (&lo, &hi),
        );
        if relu {
            net.activation(next, Activation::Relu).unwrap();
            lo.iter_mut().for_each(|v| *v = v.max(0.0));
            hi.iter_mut().for_each(|v| *v = v.max(0.0));
        }
        current = next;
    }
    net.output(current);
    net
}

/// A random DVF model (trainer f32 twin) of `shape`, goal-conditioned and predicting the
/// noise (set `uses_goal` and `prediction` for the other kinds).
pub fn random_dvf(seed: u64, shape: DenoiserShape, reward_hidden: usize) -> DvfModel {
    let mut w = Weights::new(seed);
    let h = shape.hidden;
    let denoiser = DenseDenoiser {
        shape,
        x_in: w.affine(GOAL_DIM, h, true),
        t_in: w.affine(shape.time_embedding, h, false),
        c_in: w.affine(COND_DIM, h, false),
        blocks: (0..shape.blocks)
            .map(|_| DenseBlock {
                norm: w.norm(h),
                first: w.affine(h, h, true),
                second: w.affine(h, h, true),
            })
            .collect(),
        out_norm: w.norm(h),
        out: w.affine(h, GOAL_DIM, true),
    };
    let reward = DenseRewardModel {
        layers: vec![
            w.affine(REWARD_INPUT, reward_hidden, true),
            w.affine(reward_hidden, 1, true),
        ],
    };
    DvfModel {
        normaliser: DvfNormaliser {
            low: vec![-0.25, -0.25, -0.05],
            high: vec![0.25, 0.25, 0.4],
            obs_mean: vec![0.0, 0.0, 0.15, 0.0, 0.0, 0.0],
            obs_std: vec![0.1, 0.1, 0.08, 0.2, 0.2, 0.2],
            action_dim: ACTION_DIM,
            goal_in_observation: vec![0, 1, 2],
            success_distance: 0.05,
        },
        gamma: 0.95,
        diffusion_steps: 100,
        uses_goal: true,
        prediction: Prediction::Noise,
        denoiser,
        reward,
        action_table: GRID_ACTIONS.iter().map(|a| a.to_vec()).collect(),
    }
}

/// How a DVF blob acts.
#[derive(Debug, Clone, Copy)]
pub struct DvfActing {
    /// Sampler steps K.
    pub steps: usize,
    /// Samples per action N.
    pub samples: u8,
    /// Behaviour goals per task (its regions nearest the tool).
    pub behaviour_goals: u8,
    /// Exploration bonus weight.
    pub explore: f32,
}

/// The blob of a DVF model in `mode`: networks `condition`, `timestep`,
/// `denoiser` and `reward`, the K-step schedule, regions4.
pub fn dvf_blob(model: &DvfModel, acting: DvfActing, mode: Mode) -> Vec<u8> {
    let n = &model.normaliser;
    let d = &model.denoiser;
    let h = d.shape.hidden as u16;
    let inv: Vec<f32> = n.obs_std.iter().map(|s| 1.0 / s).collect();
    let mut offset = n.obs_mean.to_vec();
    let mut scale = inv.clone();
    offset.extend([0.0; ACTION_DIM]);
    scale.extend([1.0; ACTION_DIM]);
    for _ in 0..CONTEXT_STATES {
        offset.extend(&n.obs_mean);
        scale.extend(&inv);
    }
    let mut condition_bound: Vec<f32> = scale.iter().map(|s| 0.6 * s).collect();
    // The goal (network units, in the unit cube) and its flag go in as they are.
    offset.extend([0.0; GOAL_DIM + 1]);
    scale.extend([1.0; GOAL_DIM + 1]);
    condition_bound.extend([1.0; GOAL_DIM + 1]);

    let mut condition = NetworkBuilder::new("condition");
    let c = condition.f32_buffer(COND_DIM as u16).unwrap();
    let hc = condition.f32_buffer(h).unwrap();
    condition.input(c, Some((&offset, &scale))).output(hc);
    let first_layer = DenseLayer {
        bias: d.x_in.bias.clone(),
        ..d.c_in.clone()
    };
    let lo: Vec<f32> = condition_bound.iter().map(|b| -b).collect();
    dense(
        &mut condition,
        mode.with_f32_activations(),
        (c, hc),
        &first_layer,
        (&lo, &condition_bound),
    );

    let mut timestep = NetworkBuilder::new("timestep");
    let t = timestep.f32_buffer(1).unwrap();
    let e = timestep.f32_buffer(d.shape.time_embedding as u16).unwrap();
    let ht = timestep.f32_buffer(h).unwrap();
    timestep.input(t, None).output(ht);
    timestep
        .op(&Op::TimestepEmbedding {
            input: t,
            output: e,
            max_period: 10_000.0,
        })
        .unwrap();
    let unit = vec![1.0; d.shape.time_embedding];
    let minus: Vec<f32> = unit.iter().map(|v| -v).collect();
    dense(
        &mut timestep,
        mode.with_f32_activations(),
        (e, ht),
        &d.t_in,
        (&minus, &unit),
    );

    let mut denoiser = NetworkBuilder::new("denoiser");
    let x = denoiser.f32_buffer(GOAL_DIM as u16).unwrap();
    let dc = denoiser.f32_buffer(h).unwrap();
    let dt = denoiser.f32_buffer(h).unwrap();
    let hidden = denoiser.f32_buffer(h).unwrap();
    let normed = denoiser.f32_buffer(h).unwrap();
    let inner = denoiser.f32_buffer(h).unwrap();
    let eps = denoiser.f32_buffer(GOAL_DIM as u16).unwrap();
    denoiser
        .input(x, None)
        .input(dc, None)
        .input(dt, None)
        .output(eps);
    let x_part = DenseLayer {
        bias: vec![0.0; d.shape.hidden],
        ..d.x_in.clone()
    };
    let box3 = [1.0f32; GOAL_DIM];
    let minus3: Vec<f32> = box3.iter().map(|v| -4.0 * v).collect();
    let plus3: Vec<f32> = box3.iter().map(|v| 4.0 * v).collect();
    dense(
        &mut denoiser,
        mode.with_f32_activations(),
        (x, hidden),
        &x_part,
        (&minus3, &plus3),
    );
    for input in [dc, dt] {
        denoiser
            .op(&Op::Add {
                input,
                output: hidden,
            })
            .unwrap();
    }
    // The residual stream is normalised before every dense layer: after LayerNorm
    // |x| <= sqrt(h - 1), so gain and shift bound the Mish of it (at least -0.31).
    let norm_bounds = |norm: &Norm| -> (Vec<f32>, Vec<f32>) {
        let r = ((d.shape.hidden - 1) as f32).sqrt();
        norm.gamma
            .iter()
            .zip(&norm.beta)
            .map(|(g, b)| (-0.31f32, (g.abs() * r + b).max(0.0)))
            .unzip()
    };
    let mish_floor = |(l, h): (Vec<f32>, Vec<f32>)| -> (Vec<f32>, Vec<f32>) {
        (
            l.iter().map(|v| v.max(-0.31)).collect(),
            h.iter().map(|v| v.max(0.0)).collect(),
        )
    };
    for block in &d.blocks {
        denoiser
            .op(&Op::Copy {
                input: hidden,
                output: normed,
            })
            .unwrap();
        denoiser
            .layer_norm(
                normed,
                &block.norm.gamma,
                &block.norm.beta,
                block.norm.epsilon,
            )
            .unwrap();
        denoiser.activation(normed, Activation::Mish).unwrap();
        let (a_lo, a_hi) = norm_bounds(&block.norm);
        if mode == Mode::W8A8 {
            // As the exporter lowers it: integer first layer, Mish by table, and the
            // second layer from int8 straight to the f32 residual branch.
            let quant_in = total_range(&a_lo, &a_hi);
            let first_bounds = affine_bounds(&block.first, &a_lo, &a_hi);
            let quant_first = total_range(&first_bounds.0, &first_bounds.1);
            let (m_lo, m_hi) = mish_floor(first_bounds);
            let quant_mish = total_range(&m_lo, &m_hi);
            let qx = quantised(&mut denoiser, normed, block.first.inputs, quant_in);
            let len = block.first.outputs as u16;
            let qf = denoiser
                .i8_buffer(len, quant_first.scale, quant_first.zero_point)
                .unwrap();
            let first = quantise_dense_w8a8(
                &block.first.weight,
                &block.first.bias,
                quant_in,
                quant_first,
                false,
            );
            denoiser.dense_w8a8(qx, qf, &first).unwrap();
            let qm = denoiser
                .i8_buffer(len, quant_mish.scale, quant_mish.zero_point)
                .unwrap();
            let table = activation_table(Activation::Mish, quant_first, quant_mish);
            denoiser.lookup(qf, qm, &table).unwrap();
            let (weights, weight_scales) =
                quantise_weights(&block.second.weight, block.second.inputs);
            let scales: Vec<f32> = weight_scales.iter().map(|s| s * quant_mish.scale).collect();
            denoiser
                .dense_w8a8_to_f32(qm, normed, &weights, &scales, &block.second.bias)
                .unwrap();
        } else {
            let first = dense(
                &mut denoiser,
                mode,
                (normed, inner),
                &block.first,
                (&a_lo, &a_hi),
            );
            denoiser.activation(inner, Activation::Mish).unwrap();
            let (m_lo, m_hi) = mish_floor(first);
            dense(
                &mut denoiser,
                mode,
                (inner, normed),
                &block.second,
                (&m_lo, &m_hi),
            );
        }
        denoiser
            .op(&Op::Add {
                input: normed,
                output: hidden,
            })
            .unwrap();
    }
    let out = &d.out_norm;
    denoiser
        .layer_norm(hidden, &out.gamma, &out.beta, out.epsilon)
        .unwrap();
    denoiser.activation(hidden, Activation::Mish).unwrap();
    let (o_lo, o_hi) = norm_bounds(out);
    dense(
        &mut denoiser,
        mode.with_f32_activations(),
        (hidden, eps),
        &d.out,
        (&o_lo, &o_hi),
    );

    let mut reward = NetworkBuilder::new("reward");
    let layers = &model.reward.layers;
    let r_in = reward.f32_buffer(REWARD_INPUT as u16).unwrap();
    let (centre, unit_scale): (Vec<f32>, Vec<f32>) = (0..REWARD_INPUT)
        .map(|i| {
            let (l, h) = (n.low[i % GOAL_DIM], n.high[i % GOAL_DIM]);
            (0.5 * (l + h), 2.0 / (h - l))
        })
        .unzip();
    reward.input(r_in, Some((&centre, &unit_scale)));
    let mut current = r_in;
    let (mut lo, mut hi) = (vec![-1.5; REWARD_INPUT], vec![1.5; REWARD_INPUT]);
    for (i, layer) in layers.iter().enumerate() {
        let next = reward.f32_buffer(layer.outputs as u16).unwrap();
        let edge = i == 0 || i + 1 == layers.len();
        let layer_mode = if edge {
            mode.with_f32_activations()
        } else {
            mode
        };
        (lo, hi) = dense(&mut reward, layer_mode, (current, next), layer, (&lo, &hi));
        if i + 1 < layers.len() {
            reward.activation(next, Activation::Mish).unwrap();
            (lo, hi) = mish_floor((lo, hi));
        }
        current = next;
    }
    reward.output(current);

    let ddim = CosineSchedule::new(model.diffusion_steps)
        .ddim(acting.steps)
        .expect("1 to 8 steps");
    let schedule: Vec<SchedulePair> = ddim
        .steps()
        .iter()
        .map(|s| SchedulePair {
            timestep: s.timestep as u16,
            abar_t: s.abar,
            abar_prev: s.abar_prev,
        })
        .collect();
    let (regions, goals) = regions4();
    let spec = DvfSpec {
        condition: "condition".to_owned(),
        timestep: "timestep".to_owned(),
        denoiser: "denoiser".to_owned(),
        prediction: blob_prediction(model.prediction),
        uses_goal: model.uses_goal,
        reward: Some("reward".to_owned()),
        samples: acting.samples,
        behaviour_goals: acting.behaviour_goals,
        context: CONTEXT_STATES as u8,
        position_low: n.low.to_vec(),
        position_high: n.high.to_vec(),
        explore: acting.explore,
    };
    BlobBuilder::new(BlobMetadata {
        gamma: model.gamma,
        ..metadata()
    })
    .network(condition)
    .network(timestep)
    .network(denoiser)
    .network(reward)
    .schedule(&schedule)
    .goals(&goals.concat())
    .regions(&regions)
    .controller(ControllerSpec::Dvf(spec))
    .build()
    .expect("the DVF blob builds")
}
