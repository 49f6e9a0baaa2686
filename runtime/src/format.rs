//! Model-blob format, version 6: the wire types, shared by the reader (this crate) and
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
pub const FORMAT_VERSION: u16 = 6;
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
/// Most heads of a WVF controller's `q` network.
pub const MAX_HEADS: usize = 8;
/// Most samples per action (N) of a DVF controller.
pub const MAX_SAMPLES: usize = 32;
/// Most past states in a DVF controller's condition (L).
pub const MAX_CONTEXT: usize = 8;
/// Longest observation a controller takes.
pub const MAX_OBSERVATION_DIM: usize = 16;
/// Longest goal a controller takes (a point of goal space: a region centre, a DVF future).
pub const MAX_GOAL_DIM: usize = 8;
/// Longest entry of a controller's action table.
pub const MAX_ACTION_DIM: usize = 8;
/// Most entries of the action table a controller chooses from.
pub const MAX_ACTIONS: usize = 64;
/// The Panda's action table: the 27 points of {-1, 0, 1}^3, x slowest, z fastest (entry
/// `9 (x + 1) + 3 (y + 1) + (z + 1)`), each a tool displacement in units of the action scale.
/// The simulation's behaviours and datasets index it.
pub const GRID_ACTIONS: [[f32; 3]; 27] = grid_actions();

// Only evaluated at compile time (for the constant): an index out of bounds would fail the
// build, never panic at run time.
#[allow(clippy::indexing_slicing)]
const fn grid_actions() -> [[f32; 3]; 27] {
    let mut table = [[0.0; 3]; 27];
    let mut i = 0;
    while i < 27 {
        table[i] = [
            (i / 9) as f32 - 1.0,
            ((i / 3) % 3) as f32 - 1.0,
            (i % 3) as f32 - 1.0,
        ];
        i += 1;
    }
    table
}

/// Most goals in a WVF controller's goal set: each costs one `q` pass per control step.
pub const MAX_GOALS: usize = 256;
/// Most behaviour goals a DVF values a task under: each costs N sampled futures per action.
pub const MAX_BEHAVIOUR_GOALS: usize = MAX_REGIONS;
/// Training timesteps `t_i` of a DVF schedule lie in `0..MAX_TIMESTEPS` (the diffusion
/// steps T the trainer accepts).
pub const MAX_TIMESTEPS: usize = 4096;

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
    /// Which networks play which role in acting, and the acting parameters.
    #[serde(borrow)]
    pub controller: ControllerDesc<'a>,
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
    /// Length of a goal (a point of goal space: 3 for the Panda's TCP position).
    pub goal_dim: u16,
    /// Where the achieved goal lies in the observation: `goal_dim` indices, component `i`
    /// of the achieved goal being observation value `goal_in_observation[i]` (empty for
    /// a blob without a controller).
    pub goal_in_observation: Vec<u8, MAX_GOAL_DIM>,
    /// Distance (goal-space units) within which a goal counts as reached: a sparse
    /// reward's radius.
    pub success_distance: f32,
    /// The program and version that wrote the blob, free text.
    pub producer: &'a str,
    /// Digest of the data set the model was trained on (the trainer's choice of hash).
    #[serde(with = "digest")]
    pub dataset_digest: [u8; 32],
}

/// A 32-byte digest as serde's arrays are: a tuple of 32 bytes. serde's own
/// impl unrolls all 32 elements; this loop is a fraction of its flash.
mod digest {
    use core::fmt;
    use serde::de::{Error, SeqAccess, Visitor};
    use serde::ser::SerializeTuple;
    use serde::{Deserializer, Serializer};

    pub fn serialize<S: Serializer>(digest: &[u8; 32], serializer: S) -> Result<S::Ok, S::Error> {
        let mut tuple = serializer.serialize_tuple(digest.len())?;
        for byte in digest {
            tuple.serialize_element(byte)?;
        }
        tuple.end()
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<[u8; 32], D::Error> {
        deserializer.deserialize_tuple(32, DigestVisitor)
    }

    struct DigestVisitor;

    impl<'de> Visitor<'de> for DigestVisitor {
        type Value = [u8; 32];

        fn expecting(&self, formatter: &mut fmt::Formatter<'_>) -> fmt::Result {
            formatter.write_str("32 bytes")
        }

        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[u8; 32], A::Error> {
            let mut digest = [0u8; 32];
            for (i, byte) in digest.iter_mut().enumerate() {
                *byte = seq
                    .next_element()?
                    .ok_or_else(|| A::Error::invalid_length(i, &self))?;
            }
            Ok(digest)
        }
    }
}

/// One step of the DDIM sampler: the training timestep the denoiser is
/// evaluated at, and the cumulative signal levels at that timestep and at the
/// one it steps to.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SchedulePair {
    /// Training timestep `t_i` (0-based; the timestep embedding's input).
    pub timestep: u16,
    /// abar at the current timestep, in (0, 1].
    pub abar_t: f32,
    /// abar at the previous (less noisy) timestep, in [abar_t, 1].
    pub abar_prev: f32,
}

/// A named target region: a ball in goal space.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Region {
    /// The region's name in task expressions: an ASCII letter.
    pub name: u8,
    /// Centre in goal space (`goal_dim` values).
    pub centre: Vec<f32, MAX_GOAL_DIM>,
    /// Radius (goal-space units), positive.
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
    /// `output = input`: a copy, so that a residual block can normalise its
    /// input and still add to it.
    Copy {
        /// Buffer read.
        input: u8,
        /// Buffer written, distinct, of the same length and element type.
        output: u8,
    },
    /// int8 to int8 through a 256-entry table, `output_i = table[input_i + 128]`:
    /// an elementwise function between two quantisations (the exporter fills
    /// it with `quantize(f(dequantize(q)))`), so an int8 network needs no `exp`.
    Lookup {
        /// int8 buffer read.
        input: u8,
        /// int8 buffer written, distinct, of the same length.
        output: u8,
        /// 256 int8 outputs, for inputs -128 to 127 in order.
        table: &'a [u8],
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

/// Weights of a dense layer, row-major `[out][in]` (the integer modes in
/// block order, `FORMAT.md`), in one of four modes.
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
    /// Integer multiply-accumulate, f32 output: int8 input buffer, f32 output
    /// buffer, `y_j = scale_j * (sum_i q_ji (x_i - zp_in)) + b_j` with the sum
    /// in int32 (exact) and `scale_j = s_in * s_w_j`. For a layer whose input
    /// is int8 already and whose output must not be rounded to int8 (Q values,
    /// a residual stream).
    W8A8ToF32 {
        /// int8, `out * in`, in [-127, 127], in block order as `W8A8`'s.
        weights: &'a [u8],
        /// f32, `out`, finite.
        scales: &'a [u8],
        /// f32, `out`.
        bias: &'a [u8],
    },
}

/// The acting role of a blob: a bare set of networks, a WVF or a DVF controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ControllerDesc<'a> {
    /// No controller: the networks are run directly (kernel checks, benchmarks).
    None,
    /// A World Value Function controller.
    #[serde(borrow)]
    Wvf(WvfDesc<'a>),
    /// A Diffusion Value Function controller.
    #[serde(borrow)]
    Dvf(DvfDesc<'a>),
}

/// A WVF controller: `Q(s, a) = max over goals of the task's composition of
/// the heads of `q``, optionally restricted to the actions discrete BCQ's
/// behaviour model allows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WvfDesc<'a> {
    /// Network with input 0 the raw `[observation, goal, goal - achieved goal]`
    /// and output 0 the Q values `heads x actions`, head-major.
    pub q: &'a str,
    /// The heads of `q`'s output, in order.
    pub heads: Vec<Head, MAX_HEADS>,
    /// Discrete BCQ's goal-conditioned behaviour network (input 0 the same raw
    /// `[observation, goal, goal - achieved goal]` as `q`, output 0 one logit per
    /// action), or empty for none.
    pub behaviour: &'a str,
    /// Behaviour threshold in [0, 1]: an action counts at a goal when
    /// `exp(logit - max logit) >= tau` there.
    pub tau: f32,
}

/// What one head of a WVF's output values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Head {
    /// Reaching the given goal (single-goal reach).
    Reach,
    /// The base task of the region with this name (an ASCII capital letter).
    Region(u8),
    /// The task in which every goal is desired (upper bound for NOT).
    Sup,
    /// The task in which no goal is desired (lower bound for NOT).
    Inf,
}

/// A DVF controller: per action, `N` futures from the K-step DDIM sampler
/// over the denoiser, valued by a reward; the schedule is the payload's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DvfDesc<'a> {
    /// Network with input 0 the raw condition `[s, a, s_{t-1}, .., s_{t-L},
    /// goal (goal_dim, network units), goal flag]` and output 0 the condition part of
    /// the first layer (width `h`).
    pub condition: &'a str,
    /// Network with input 0 `[t]` and output 0 the timestep part of the
    /// first layer (width `h`).
    pub timestep: &'a str,
    /// Network with inputs `x_t` (goal_dim), the condition part (`h`) and the
    /// timestep part (`h`), and output 0 the prediction (goal_dim) that
    /// `prediction` names.
    pub denoiser: &'a str,
    /// What the denoiser's output predicts.
    pub prediction: Prediction,
    /// Whether the condition carries the behaviour's goal; without it the goal
    /// slots and the flag are always 0.
    pub uses_goal: bool,
    /// Learned reward network (input 0 a goal-space point and a goal,
    /// `2 goal_dim` values, output 0 one value), or empty for none.
    pub reward: &'a str,
    /// Samples per action, N, in 1..=[`MAX_SAMPLES`].
    pub samples: u8,
    /// Acting on a task with `uses_goal`: how many of the task's regions, the
    /// nearest to the achieved goal, are behaviour goals (at least 1).
    pub behaviour_goals: u8,
    /// Past states in the condition, L, at most [`MAX_CONTEXT`].
    pub context: u8,
    /// The goal-space point (`goal_dim` values) of the unit cube's corner (-1, .., -1).
    pub position_low: Vec<f32, MAX_GOAL_DIM>,
    /// The point of the corner (1, .., 1); above `position_low` in every component.
    pub position_high: Vec<f32, MAX_GOAL_DIM>,
    /// Weight of the exploration bonus `mean ||x - position||` (0: off).
    pub explore: f32,
}

/// What a DVF denoiser's output `o` predicts at noise level `abar` of
/// `x_t = sqrt(abar) x_0 + sqrt(1 - abar) eps`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Prediction {
    /// The noise: `o = eps`.
    Noise,
    /// The velocity `o = sqrt(abar) eps - sqrt(1 - abar) x_0`.
    Velocity,
}
