//! Writes the blobs `runtime/firmware/measure.sh` counts instructions on:
//! dense layers of several shapes in each mode, and the networks of the
//! WVF and DVF controllers at several widths, with weights from a fixed
//! seed. Usage: `cargo run -p microvalue-tests --example cost_blobs -- DIR`.
//! Writes `DIR/<name>.mvb` and `DIR/manifest.txt`, one line per blob:
//! `<name> <kind> <width>`, and per measured layer `layer <network> <op> <in> <out>`.
use std::fmt::Write as _;
use std::path::PathBuf;

use microvalue_export::blob::{BlobBuilder, BlobError, BlobMetadata, NetworkBuilder};
use microvalue_export::quantise::{quantise_dense_w8a8, quantise_weights, ActivationQuant};
use microvalue_runtime::format::{Activation, Op};

/// Deterministic uniform weights in [-1/sqrt(in), 1/sqrt(in)).
struct Numbers(u64);

impl Numbers {
    fn weights(&mut self, in_len: usize, out_len: usize) -> (Vec<f32>, Vec<f32>) {
        let amplitude = 1.0 / (in_len as f32).sqrt();
        let mut next = || {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0) * amplitude
        };
        let weights = (0..in_len * out_len).map(|_| next()).collect();
        let bias = (0..out_len).map(|_| 0.1 * next()).collect();
        (weights, bias)
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Mode {
    F32,
    W8,
    W8A8,
}

impl Mode {
    fn name(self) -> &'static str {
        match self {
            Mode::F32 => "f32",
            Mode::W8 => "w8",
            Mode::W8A8 => "w8a8",
        }
    }
}

/// A float dense layer in mode F32 or W8; returns the op index.
fn dense(
    net: &mut NetworkBuilder,
    mode: Mode,
    (x, y): (u8, u8),
    (in_len, out_len): (usize, usize),
    numbers: &mut Numbers,
) -> Result<usize, BlobError> {
    let (weights, bias) = numbers.weights(in_len, out_len);
    match mode {
        Mode::W8 => {
            let (q, scales) = quantise_weights(&weights, in_len);
            net.dense_w8(x, y, &q, &scales, &bias)
        }
        _ => net.dense_f32(x, y, &weights, &bias),
    }
}

/// A dense op of a network: (op index, in, out).
type DenseShape = (usize, usize, usize);

/// A chain of dense layers through `dims` (ReLU between them where `relu`);
/// returns the network and, per dense op, (op index, in, out).
fn chain(
    name: &str,
    mode: Mode,
    dims: &[usize],
    relu: bool,
    numbers: &mut Numbers,
) -> Result<(NetworkBuilder, Vec<DenseShape>), BlobError> {
    let mut net = NetworkBuilder::new(name);
    let mut layers = Vec::new();
    let input = net.f32_buffer(dims[0] as u16)?;
    net.input(input, None);
    let quant = ActivationQuant::from_range(-4.0, 4.0);
    let mut current = input;
    if mode == Mode::W8A8 {
        let q = net.i8_buffer(dims[0] as u16, quant.scale, quant.zero_point)?;
        net.op(&Op::Quantize { input, output: q })?;
        current = q;
    }
    for (i, pair) in dims.windows(2).enumerate() {
        let last = i + 2 == dims.len();
        let next = if mode == Mode::W8A8 {
            net.i8_buffer(pair[1] as u16, quant.scale, quant.zero_point)?
        } else {
            net.f32_buffer(pair[1] as u16)?
        };
        let op = if mode == Mode::W8A8 {
            let (weights, bias) = numbers.weights(pair[0], pair[1]);
            let layer = quantise_dense_w8a8(&weights, &bias, quant, quant, relu && !last);
            net.dense_w8a8(current, next, &layer)?
        } else {
            let op = dense(&mut net, mode, (current, next), (pair[0], pair[1]), numbers)?;
            if relu && !last {
                net.activation(next, Activation::Relu)?;
            }
            op
        };
        layers.push((op, pair[0], pair[1]));
        current = next;
    }
    net.output(current);
    Ok((net, layers))
}

/// The DVF denoiser of width `h` (trainer/src/dvf/denoiser.rs, one
/// residual block): inputs x_t (3), hc (h), ht (h); output eps (3).
fn denoiser(mode: Mode, h: usize, numbers: &mut Numbers) -> Result<NetworkBuilder, BlobError> {
    let mut net = NetworkBuilder::new(&format!("denoiser-{}", mode.name()));
    let width = h as u16;
    let (x_t, hc, ht) = (
        net.f32_buffer(3)?,
        net.f32_buffer(width)?,
        net.f32_buffer(width)?,
    );
    let (x, t, u, eps) = (
        net.f32_buffer(width)?,
        net.f32_buffer(width)?,
        net.f32_buffer(width)?,
        net.f32_buffer(3)?,
    );
    net.input(x_t, None)
        .input(hc, None)
        .input(ht, None)
        .output(eps);
    dense(&mut net, mode, (x_t, x), (3, h), numbers)?;
    net.op(&Op::Add {
        input: hc,
        output: x,
    })?;
    net.op(&Op::Add {
        input: ht,
        output: x,
    })?;
    let (gain, bias) = (vec![1.0; h], vec![0.0; h]);
    net.op(&Op::Copy {
        input: x,
        output: t,
    })?;
    net.layer_norm(t, &gain, &bias, 1e-5)?;
    net.activation(t, Activation::Mish)?;
    dense(&mut net, mode, (t, u), (h, h), numbers)?;
    net.activation(u, Activation::Mish)?;
    dense(&mut net, mode, (u, t), (h, h), numbers)?;
    net.op(&Op::Add {
        input: t,
        output: x,
    })?;
    net.layer_norm(x, &gain, &bias, 1e-5)?;
    net.activation(x, Activation::Mish)?;
    dense(&mut net, mode, (x, eps), (h, 3), numbers)?;
    Ok(net)
}

/// The DVF timestep network: [t] -> sinusoidal embedding -> dense.
fn timestep(h: usize, numbers: &mut Numbers) -> Result<NetworkBuilder, BlobError> {
    let mut net = NetworkBuilder::new("timestep-f32");
    let (t, embedding, out) = (
        net.f32_buffer(1)?,
        net.f32_buffer(h as u16)?,
        net.f32_buffer(h as u16)?,
    );
    net.input(t, None).output(out);
    net.op(&Op::TimestepEmbedding {
        input: t,
        output: embedding,
        max_period: 10_000.0,
    })?;
    dense(&mut net, Mode::F32, (embedding, out), (h, h), numbers)?;
    Ok(net)
}

fn metadata() -> BlobMetadata {
    BlobMetadata {
        gamma: 0.95,
        observation_dim: 6,
        action_dim: 3,
        goal_dim: 3,
        goal_in_observation: vec![0, 1, 2],
        success_distance: 0.05,
        producer: "microvalue-tests cost_blobs".to_owned(),
        dataset_digest: [0; 32],
    }
}

/// Observation (6), context (4 x 6) and action (3): trainer/src/dvf/data.rs.
const CONDITION: usize = 33;
/// Q heads of a regions4 WVF: one per region, SUP and INF.
const WVF_HEADS: usize = 6;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = PathBuf::from(std::env::args().nth(1).ok_or("usage: cost_blobs DIR")?);
    std::fs::create_dir_all(&dir)?;
    let mut numbers = Numbers(7);
    let mut manifest = String::new();
    let mut blobs: Vec<(String, Vec<u8>)> = Vec::new();

    let mut builder = BlobBuilder::new(metadata());
    writeln!(manifest, "layers layers 0")?;
    for mode in [Mode::F32, Mode::W8, Mode::W8A8] {
        let name = format!("layers-{}", mode.name());
        let dims = [12, 64, 162, 48, 48, 128, 128];
        let (net, layers) = chain(&name, mode, &dims, false, &mut numbers)?;
        for (op, in_len, out_len) in layers {
            writeln!(manifest, "layer {name} {op} {in_len} {out_len}")?;
        }
        builder = builder.network(net);
    }
    blobs.push(("layers".to_owned(), builder.build()?));

    for width in [32, 64, 128] {
        let mut builder = BlobBuilder::new(metadata());
        for mode in [Mode::F32, Mode::W8, Mode::W8A8] {
            let dims = [12, width, width, WVF_HEADS * 27];
            let (net, _) = chain(
                &format!("q-{}", mode.name()),
                mode,
                &dims,
                true,
                &mut numbers,
            )?;
            builder = builder.network(net);
        }
        let dims = [6, width, width, 27];
        let (net, _) = chain("behaviour-f32", Mode::F32, &dims, true, &mut numbers)?;
        let name = format!("wvf-{width}");
        writeln!(manifest, "{name} wvf {width}")?;
        blobs.push((name, builder.network(net).build()?));
    }

    for h in [16, 32, 48] {
        let (condition, _) = chain(
            "condition-f32",
            Mode::F32,
            &[CONDITION, h],
            false,
            &mut numbers,
        )?;
        let blob = BlobBuilder::new(metadata())
            .network(denoiser(Mode::F32, h, &mut numbers)?)
            .network(denoiser(Mode::W8, h, &mut numbers)?)
            .network(condition)
            .network(timestep(h, &mut numbers)?)
            .build()?;
        let name = format!("dvf-{h}");
        writeln!(manifest, "{name} dvf {h}")?;
        blobs.push((name, blob));
    }

    for (name, blob) in &blobs {
        std::fs::write(dir.join(format!("{name}.mvb")), blob)?;
    }
    std::fs::write(dir.join("manifest.txt"), manifest)?;
    Ok(())
}
