//! Model-blob format v1: the wire types, shared by the reader (this crate) and
//! the writer (`microvalue-export`). The byte layout is specified in
//! `FORMAT.md` beside this file; a change of these types is a version bump.
//!
//! Numbers inside byte fields (weights, biases, scales, normalisation, actions,
//! goals) are little-endian and unaligned: the blob is read in place, from
//! flash, without a copy.

use heapless::Vec;
use serde::{Deserialize, Serialize};

/// The first four bytes of every model blob.
pub const MAGIC: [u8; 4] = *b"MVBL";
/// The format version this runtime reads and `microvalue-export` writes.
pub const FORMAT_VERSION: u16 = 1;
/// Bytes before the payload: magic, version, flags, payload length, CRC-32.
pub const HEADER_LEN: usize = 16;

/// Most networks in one blob.
pub const MAX_NETWORKS: usize = 4;
/// Most buffers in one network.
pub const MAX_BUFFERS: usize = 16;
/// Most inputs, and most outputs, of one network.
pub const MAX_PORTS: usize = 4;
/// Most DDIM sampler steps (K).
pub const MAX_SAMPLER_STEPS: usize = 8;
/// Most regions in the region table.
pub const MAX_REGIONS: usize = 16;

/// The decoded payload of a blob: everything after the header.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Payload<'a> {
    /// What the model is and where it came from.
    #[serde(borrow)]
    pub metadata: Metadata<'a>,
    /// The networks, each found by its name.
    #[serde(borrow)]
    pub networks: Vec<NetworkDesc<'a>, MAX_NETWORKS>,
    /// The DDIM sampler's steps in the order they run; empty for a model
    /// without a diffusion network.
    pub schedule: Vec<SchedulePair, MAX_SAMPLER_STEPS>,
    /// The discrete action table: f32, `metadata.action_dim` per action.
    pub actions: &'a [u8],
    /// The goal set: f32, `metadata.goal_dim` per goal (may be empty).
    pub goals: &'a [u8],
    /// The target regions that task expressions name.
    pub regions: Vec<Region, MAX_REGIONS>,
}

/// What a model is and where it came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metadata<'a> {
    /// Discount factor the value functions were trained with, in (0, 1).
    pub gamma: f32,
    /// Length of an observation.
    pub observation_dim: u16,
    /// Length of an action.
    pub action_dim: u16,
    /// Length of a goal (an achieved-goal point, 3 for the TCP position).
    pub goal_dim: u16,
    /// The program and version that wrote the blob, free text.
    pub producer: &'a str,
    /// Digest of the data set the model was trained on (the trainer's choice of hash).
    pub dataset_digest: [u8; 32],
}

/// One step of the DDIM sampler: the cumulative signal levels at the step's
/// timestep and at the timestep it steps to.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SchedulePair {
    /// abar at the current timestep, in (0, 1].
    pub abar_t: f32,
    /// abar at the previous (less noisy) timestep, in [abar_t, 1].
    pub abar_prev: f32,
}

/// A named target region: a sphere.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Region {
    /// The region's name in task expressions: an ASCII letter.
    pub name: u8,
    /// Centre, world frame, metres.
    pub centre: [f32; 3],
    /// Radius, metres, positive.
    pub radius: f32,
}

/// A network: buffers in one scratch arena and an op sequence over them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NetworkDesc<'a> {
    /// Name the controllers look the network up by (for example `"denoiser"`).
    pub name: &'a str,
    /// The buffers, laid out one after another in the scratch arena.
    pub buffers: Vec<BufferDesc, MAX_BUFFERS>,
    /// The buffers the caller writes before running, with their normalisation.
    #[serde(borrow)]
    pub inputs: Vec<InputDesc<'a>, MAX_PORTS>,
    /// The buffers the caller reads after running.
    pub outputs: Vec<u8, MAX_PORTS>,
    /// The op sequence: `op_count` postcard-encoded [`Op`]s back to back.
    /// Kept encoded so that a model costs no RAM per op.
    pub ops: &'a [u8],
    /// Number of ops in `ops`.
    pub op_count: u16,
}

/// A buffer of the scratch arena.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BufferDesc {
    /// Number of elements, at least 1.
    pub len: u16,
    /// Element type.
    pub element: Element,
}

/// Element type of a buffer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Element {
    /// 32-bit float, 4 bytes.
    F32,
    /// int8 with per-tensor quantisation: real = scale * (q - zero_point).
    I8 {
        /// Positive, finite.
        scale: f32,
        /// The int8 value that stands for 0.0.
        zero_point: i8,
    },
}

/// A network input: an f32 buffer, filled by the caller through the
/// normalisation `(raw - offset) * scale`, per element.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputDesc<'a> {
    /// The f32 buffer the input goes to.
    pub buffer: u8,
    /// f32 per element, or empty for no normalisation (then `scale` is empty too).
    pub offset: &'a [u8],
    /// f32 per element, or empty.
    pub scale: &'a [u8],
}

/// One operation. Ops name buffers by their index in [`NetworkDesc::buffers`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Op<'a> {
    /// `output = W input + b`, input and output lengths from the buffers.
    Dense {
        /// Buffer read (length `in`).
        input: u8,
        /// Buffer written (length `out`), distinct from `input`.
        output: u8,
        /// Weights and arithmetic.
        #[serde(borrow)]
        layer: DenseLayer<'a>,
    },
    /// An elementwise function, in place on an f32 buffer.
    Activation {
        /// The buffer.
        buffer: u8,
        /// The function.
        function: Activation,
    },
    /// Layer normalisation in place: `(x - mean) / sqrt(var + epsilon) * gain + bias`.
    LayerNorm {
        /// The f32 buffer.
        buffer: u8,
        /// f32 per element.
        gain: &'a [u8],
        /// f32 per element.
        bias: &'a [u8],
        /// Positive, finite.
        epsilon: f32,
    },
    /// Residual add: `output += input`, elementwise, f32, equal lengths.
    Add {
        /// Buffer read.
        input: u8,
        /// Buffer updated, distinct from `input`.
        output: u8,
    },
    /// `output = [first, second]`, f32.
    Concat {
        /// Buffer copied to the front.
        first: u8,
        /// Buffer copied behind it.
        second: u8,
        /// Buffer written, distinct from both.
        output: u8,
    },
    /// Sinusoidal embedding of a scalar timestep `t` (input length 1) into an
    /// even-length output: `[sin(t f_0), .., sin(t f_{h-1}), cos(t f_0), .., cos(t f_{h-1})]`,
    /// `f_i = exp(-ln(max_period) i / h)`, `h` = half the output length.
    TimestepEmbedding {
        /// f32 buffer of length 1.
        input: u8,
        /// f32 buffer of even length.
        output: u8,
        /// Longest period, greater than 1 (10000 is usual).
        max_period: f32,
    },
    /// f32 to int8 with the output buffer's scale and zero point:
    /// `clamp(round(x / scale) + zero_point, -128, 127)`, round half away from zero.
    Quantize {
        /// f32 buffer.
        input: u8,
        /// int8 buffer of the same length.
        output: u8,
    },
    /// int8 to f32 with the input buffer's scale and zero point: `scale * (q - zero_point)`.
    Dequantize {
        /// int8 buffer.
        input: u8,
        /// f32 buffer of the same length.
        output: u8,
    },
}

/// An elementwise function.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Activation {
    /// `max(x, 0)`.
    Relu,
    /// `x / (1 + exp(-x))`.
    Silu,
    /// `x tanh(softplus(x))`, softplus taken as `x` above 20.
    Mish,
    /// `tanh(x)`.
    Tanh,
}

/// Weights of a dense layer, row-major `[out][in]`, in one of three modes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum DenseLayer<'a> {
    /// f32 weights and bias, f32 buffers.
    F32 {
        /// f32, `out * in`.
        weights: &'a [u8],
        /// f32, `out`.
        bias: &'a [u8],
    },
    /// int8 weights per output channel, f32 buffers:
    /// `y_j = scale_j * sum_i q_ji x_i + b_j`.
    W8 {
        /// int8, `out * in`, in [-127, 127].
        weights: &'a [u8],
        /// f32, `out`, finite.
        scales: &'a [u8],
        /// f32, `out`.
        bias: &'a [u8],
    },
    /// Integer only, int8 buffers (TFLite-Micro / CMSIS-NN fully connected,
    /// per-channel): `acc_j = bias_j + sum_i q_ji (x_i - zp_in)`, then
    /// `clamp(MultiplyByQuantizedMultiplier(acc_j, multiplier_j, shift_j) + zp_out,
    /// activation_min, activation_max)`.
    W8A8 {
        /// int8, `out * in`, in [-127, 127] (weight zero point 0).
        weights: &'a [u8],
        /// int32, `out`, at scale `s_in * s_w_j`.
        bias: &'a [u8],
        /// int32, `out`, non-negative (Q31 mantissa of the real multiplier).
        multipliers: &'a [u8],
        /// int8, `out`, in [-31, 30]; positive shifts left.
        shifts: &'a [u8],
        /// Lower clamp (fuses ReLU: the output zero point).
        activation_min: i8,
        /// Upper clamp.
        activation_max: i8,
    },
}
