//! Golden models and inputs: small deterministic blobs that use every op in
//! every dense mode, which the firmware runs on qemu and the host runtime
//! must reproduce bit for bit, and the dense layers of [`BENCH_SHAPES`] the
//! firmware counts instructions on. Weights come from a fixed-seed generator; the
//! files in `runtime/firmware/golden/` are these bytes.

use microvalue_runtime::format::{Activation, Op, Region, SchedulePair};

use crate::blob::{BlobBuilder, BlobError, BlobMetadata, NetworkBuilder};
use crate::quantise::{activation_table, quantise_dense_w8a8, quantise_weights, ActivationQuant};

/// A blob with the inputs to run it on.
#[derive(Debug, Clone, PartialEq)]
pub struct GoldenModel {
    /// The model blob.
    pub blob: Vec<u8>,
    /// For every network in blob order, `cases` cases, each the network's
    /// inputs in order, concatenated.
    pub inputs: Vec<f32>,
    /// Cases per network.
    pub cases: usize,
}

/// The benchmark dense layers' shapes, (inputs, outputs): a wide layer, a
/// controller's hidden layer and a controller's first layer.
pub const BENCH_SHAPES: [(u16, u16); 3] = [(128, 128), (48, 48), (12, 64)];

/// Deterministic uniform numbers (SplitMix64), exact in f32.
struct Numbers(u64);

impl Numbers {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [-amplitude, amplitude), a multiple of amplitude / 2^23.
    fn uniform(&mut self, amplitude: f32) -> f32 {
        let k = (self.next_u64() >> 40) as f32;
        (k / (1u32 << 23) as f32 - 1.0) * amplitude
    }

    fn vec(&mut self, len: usize, amplitude: f32) -> Vec<f32> {
        (0..len).map(|_| self.uniform(amplitude)).collect()
    }
}

/// An f32 dense layer's weights with the usual 1 / sqrt(in) spread.
struct DenseWeights {
    weights: Vec<f32>,
    bias: Vec<f32>,
}

impl DenseWeights {
    fn random(numbers: &mut Numbers, in_len: usize, out_len: usize) -> Self {
        let amplitude = 1.0 / (in_len as f32).sqrt();
        DenseWeights {
            weights: numbers.vec(in_len * out_len, amplitude),
            bias: numbers.vec(out_len, 0.1),
        }
    }

    /// The layer in f64, for calibration.
    fn apply(&self, x: &[f64]) -> Vec<f64> {
        self.weights
            .chunks(x.len())
            .zip(&self.bias)
            .map(|(row, &b)| {
                f64::from(b)
                    + row
                        .iter()
                        .zip(x)
                        .map(|(&w, &x)| f64::from(w) * x)
                        .sum::<f64>()
            })
            .collect()
    }
}

/// Weight-only or f32 dense layers.
#[derive(Debug, Clone, Copy, PartialEq)]
enum FloatMode {
    F32,
    W8,
}

fn dense_float(
    network: &mut NetworkBuilder,
    mode: FloatMode,
    input: u8,
    output: u8,
    layer: &DenseWeights,
    in_len: usize,
) -> Result<usize, BlobError> {
    match mode {
        FloatMode::F32 => network.dense_f32(input, output, &layer.weights, &layer.bias),
        FloatMode::W8 => {
            let (weights, scales) = quantise_weights(&layer.weights, in_len);
            network.dense_w8(input, output, &weights, &scales, &layer.bias)
        }
    }
}

const OBS: usize = 7;
const HIDDEN: usize = 16;
const EMBED: usize = 8;
const NARROW: usize = 13;
const OUT: usize = 5;
const LONE: usize = 12;
const CASES: usize = 4;

fn normalisation() -> (Vec<f32>, Vec<f32>) {
    let offset = (0..OBS).map(|i| 0.25 * i as f32 - 0.5).collect();
    let scale = (0..OBS).map(|i| 1.0 + 0.5 * i as f32).collect();
    (offset, scale)
}

/// Every float op: normalised input, dense, LayerNorm, SiLU, timestep
/// embedding, concatenation, Mish, tanh, residual add, ReLU.
fn float_network(name: &str, mode: FloatMode, seed: u64) -> Result<NetworkBuilder, BlobError> {
    let mut numbers = Numbers(seed);
    let mut net = NetworkBuilder::new(name);
    let x = net.f32_buffer(OBS as u16)?;
    let t = net.f32_buffer(1)?;
    let h1 = net.f32_buffer(HIDDEN as u16)?;
    let e = net.f32_buffer(EMBED as u16)?;
    let c = net.f32_buffer((HIDDEN + EMBED) as u16)?;
    let h2 = net.f32_buffer(NARROW as u16)?;
    let h3 = net.f32_buffer(NARROW as u16)?;
    let y = net.f32_buffer(OUT as u16)?;
    let (offset, scale) = normalisation();
    net.input(x, Some((&offset, &scale))).input(t, None);
    net.output(y).output(h3);

    let first = DenseWeights::random(&mut numbers, OBS, HIDDEN);
    dense_float(&mut net, mode, x, h1, &first, OBS)?;
    let gain = numbers
        .vec(HIDDEN, 0.5)
        .iter()
        .map(|g| 1.0 + g)
        .collect::<Vec<_>>();
    net.layer_norm(h1, &gain, &numbers.vec(HIDDEN, 0.1), 1e-5)?;
    net.activation(h1, Activation::Silu)?;
    net.op(&Op::TimestepEmbedding {
        input: t,
        output: e,
        max_period: 10_000.0,
    })?;
    net.op(&Op::Concat {
        first: h1,
        second: e,
        output: c,
    })?;
    let second = DenseWeights::random(&mut numbers, HIDDEN + EMBED, NARROW);
    dense_float(&mut net, mode, c, h2, &second, HIDDEN + EMBED)?;
    net.activation(h2, Activation::Mish)?;
    let third = DenseWeights::random(&mut numbers, NARROW, NARROW);
    dense_float(&mut net, mode, h2, h3, &third, NARROW)?;
    net.activation(h3, Activation::Tanh)?;
    net.op(&Op::Add {
        input: h2,
        output: h3,
    })?;
    net.activation(h3, Activation::Relu)?;
    let last = DenseWeights::random(&mut numbers, NARROW, OUT);
    dense_float(&mut net, mode, h3, y, &last, NARROW)?;
    // The timestep alone into twelve outputs: a layer without one whole group
    // of four inputs, whose last block of four rows follows a block of eight
    // (the edges of the Cortex-M4F's f32 kernel).
    let lone = net.f32_buffer(LONE as u16)?;
    net.output(lone);
    let spread = DenseWeights::random(&mut numbers, 1, LONE);
    dense_float(&mut net, mode, t, lone, &spread, 1)?;
    Ok(net)
}

/// Observation cases: moderate values, then one far outside the calibrated
/// range so that quantisation saturates.
fn observation_cases() -> Vec<Vec<f32>> {
    let mut numbers = Numbers(7);
    let mut cases: Vec<Vec<f32>> = (0..CASES - 1).map(|_| numbers.vec(OBS, 1.5)).collect();
    cases.push(vec![40.0, -40.0, 0.0, 1e-3, -2.5, 0.3, 7.0]);
    cases
}

const TIMESTEPS: [f32; CASES] = [0.0, 24.0, 49.0, 99.0];

fn range(values: impl Iterator<Item = f64>) -> ActivationQuant {
    let (min, max) = values.fold((0.0f64, 0.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
    ActivationQuant::from_range(min as f32, max as f32)
}

/// Integer path: quantise, dense + fused ReLU, then dense, dequantise, tanh;
/// beside it, on the hidden layer, an integer-to-f32 head and tanh by table.
/// Activation ranges are calibrated in f64 on the moderate cases.
fn integer_network(name: &str, seed: u64) -> Result<NetworkBuilder, BlobError> {
    let mut numbers = Numbers(seed);
    let first = DenseWeights::random(&mut numbers, OBS, HIDDEN);
    let second = DenseWeights::random(&mut numbers, HIDDEN, NARROW);
    let head = DenseWeights::random(&mut numbers, HIDDEN, OUT);
    let (offset, scale) = normalisation();
    let calibration: Vec<Vec<f64>> = observation_cases()
        .iter()
        .take(CASES - 1)
        .map(|case| {
            case.iter()
                .zip(offset.iter().zip(&scale))
                .map(|(&x, (&o, &s))| f64::from((x - o) * s))
                .collect()
        })
        .collect();
    let hidden: Vec<Vec<f64>> = calibration
        .iter()
        .map(|x| first.apply(x).into_iter().map(|v| v.max(0.0)).collect())
        .collect();
    let quant_in = range(calibration.iter().flatten().copied());
    let quant_hidden = range(hidden.iter().flatten().copied());
    let quant_out = range(hidden.iter().flat_map(|h| second.apply(h)));

    let mut net = NetworkBuilder::new(name);
    let x = net.f32_buffer(OBS as u16)?;
    let q0 = net.i8_buffer(OBS as u16, quant_in.scale, quant_in.zero_point)?;
    let q1 = net.i8_buffer(HIDDEN as u16, quant_hidden.scale, quant_hidden.zero_point)?;
    let q2 = net.i8_buffer(NARROW as u16, quant_out.scale, quant_out.zero_point)?;
    let f = net.f32_buffer(NARROW as u16)?;
    let g = net.f32_buffer(OUT as u16)?;
    let quant_tanh = ActivationQuant::from_range(-1.0, 1.0);
    let t = net.i8_buffer(HIDDEN as u16, quant_tanh.scale, quant_tanh.zero_point)?;
    net.input(x, Some((&offset, &scale)));
    net.output(q2).output(f).output(g).output(t);
    net.op(&Op::Quantize {
        input: x,
        output: q0,
    })?;
    let layer = quantise_dense_w8a8(&first.weights, &first.bias, quant_in, quant_hidden, true);
    net.dense_w8a8(q0, q1, &layer)?;
    let layer = quantise_dense_w8a8(
        &second.weights,
        &second.bias,
        quant_hidden,
        quant_out,
        false,
    );
    net.dense_w8a8(q1, q2, &layer)?;
    net.op(&Op::Dequantize {
        input: q2,
        output: f,
    })?;
    net.activation(f, Activation::Tanh)?;
    // A head from the int8 hidden layer straight to f32, as a Q head is lowered.
    let (weights, weight_scales) = quantise_weights(&head.weights, HIDDEN);
    let scales: Vec<f32> = weight_scales
        .iter()
        .map(|s| s * quant_hidden.scale)
        .collect();
    net.dense_w8a8_to_f32(q1, g, &weights, &scales, &head.bias)?;
    // And tanh of the hidden layer by table, int8 to int8.
    let table = activation_table(Activation::Tanh, quant_hidden, quant_tanh);
    net.lookup(q1, t, &table)?;
    Ok(net)
}

/// The cosine-schedule DDIM pairs of the method (`docs/method.md#trailing-timesteps`) for
/// T = 100, K = 4, so the golden blob carries a realistic schedule table.
fn cosine_pairs() -> Vec<SchedulePair> {
    const T: usize = 100;
    const K: usize = 4;
    let f = |t: f64| {
        (((t / T as f64) + 0.008) / 1.008 * std::f64::consts::FRAC_PI_2)
            .cos()
            .powi(2)
    };
    let mut abar = Vec::with_capacity(T);
    let mut product = 1.0;
    for t in 0..T {
        let beta = (1.0 - f(t as f64 + 1.0) / f(t as f64)).min(0.999);
        product *= 1.0 - beta;
        abar.push(product);
    }
    let timesteps: Vec<usize> = (0..K)
        .map(|i| (T as f64 - (i * T) as f64 / K as f64).round() as usize - 1)
        .collect();
    timesteps
        .iter()
        .enumerate()
        .map(|(i, &t)| SchedulePair {
            timestep: t as u16,
            abar_t: abar[t] as f32,
            abar_prev: timesteps.get(i + 1).map_or(1.0, |&p| abar[p] as f32),
        })
        .collect()
}

fn metadata() -> BlobMetadata {
    BlobMetadata {
        gamma: 0.95,
        observation_dim: 6,
        action_dim: 3,
        goal_dim: 3,
        goal_in_observation: Vec::new(),
        success_distance: 0.05,
        producer: "microvalue-export golden".to_owned(),
        dataset_digest: [0x5a; 32],
    }
}

/// The mixed model: every op, in the three dense modes (`mix-f32`,
/// `mix-w8`, `mix-w8a8`), with a schedule, goals and regions.
pub fn mixed_model() -> Result<GoldenModel, BlobError> {
    let regions = [
        Region {
            name: b'A',
            centre: heapless::Vec::from_slice(&[0.1, 0.1, 0.05]).unwrap(),
            radius: 0.05,
        },
        Region {
            name: b'B',
            centre: heapless::Vec::from_slice(&[-0.1, 0.05, 0.2]).unwrap(),
            radius: 0.05,
        },
    ];
    let blob = BlobBuilder::new(metadata())
        .network(float_network("mix-f32", FloatMode::F32, 1)?)
        .network(float_network("mix-w8", FloatMode::W8, 1)?)
        .network(integer_network("mix-w8a8", 2)?)
        .schedule(&cosine_pairs())
        .goals(&[0.1, 0.1, 0.05, -0.1, 0.05, 0.2, 0.0, -0.12, 0.29])
        .regions(&regions)
        .build()?;
    let observations = observation_cases();
    let float_inputs = observations
        .iter()
        .zip(TIMESTEPS)
        .flat_map(|(x, t)| x.iter().copied().chain([t]));
    let float_inputs: Vec<f32> = float_inputs.collect();
    let mut inputs = float_inputs.clone();
    inputs.extend(&float_inputs);
    inputs.extend(observations.iter().flatten());
    Ok(GoldenModel {
        blob,
        inputs,
        cases: CASES,
    })
}

/// One `n_in x n_out` dense layer per mode (`bench-f32`, `bench-w8`,
/// `bench-w8a8`): the layer is the network's last op.
pub fn bench_model(n_in: u16, n_out: u16) -> Result<GoldenModel, BlobError> {
    let mut numbers = Numbers(3);
    let (in_len, out_len) = (usize::from(n_in), usize::from(n_out));
    let layer = DenseWeights::random(&mut numbers, in_len, out_len);
    let mut networks = Vec::new();
    for mode in [FloatMode::F32, FloatMode::W8] {
        let name = if mode == FloatMode::F32 {
            "bench-f32"
        } else {
            "bench-w8"
        };
        let mut net = NetworkBuilder::new(name);
        let (x, y) = (net.f32_buffer(n_in)?, net.f32_buffer(n_out)?);
        net.input(x, None).output(y);
        dense_float(&mut net, mode, x, y, &layer, in_len)?;
        networks.push(net);
    }
    let quant = ActivationQuant::from_range(-1.0, 1.0);
    let mut net = NetworkBuilder::new("bench-w8a8");
    let x = net.f32_buffer(n_in)?;
    let q0 = net.i8_buffer(n_in, quant.scale, quant.zero_point)?;
    let q1 = net.i8_buffer(n_out, quant.scale, quant.zero_point)?;
    net.input(x, None).output(q1);
    net.op(&Op::Quantize {
        input: x,
        output: q0,
    })?;
    let integer = quantise_dense_w8a8(&layer.weights, &layer.bias, quant, quant, false);
    net.dense_w8a8(q0, q1, &integer)?;
    networks.push(net);

    let blob = networks
        .into_iter()
        .fold(BlobBuilder::new(metadata()), BlobBuilder::network)
        .build()?;
    let input = numbers.vec(in_len, 1.0);
    Ok(GoldenModel {
        blob,
        inputs: [input.clone(), input.clone(), input].concat(),
        cases: 1,
    })
}
