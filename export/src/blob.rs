//! Writing model blobs of format version 6 (`runtime/src/FORMAT.md`).
//!
//! [`NetworkBuilder`] collects a network's buffers, ports and ops;
//! [`BlobBuilder`] adds the model-level tables and writes the blob: a
//! 16-byte header and the postcard payload built from the runtime's own
//! format types, so reader and writer share one definition. Every blob
//! written is loaded back with [`Model::from_bytes`] before it is returned.

use microvalue_runtime::format::{
    Activation, BufferDesc, ControllerDesc, DenseLayer, DvfDesc, Element, Head, InputDesc,
    Metadata, NetworkDesc, Op, Payload, Prediction, Region, SchedulePair, WvfDesc, FORMAT_VERSION,
    HEADER_LEN, MAGIC, MAX_GOAL_DIM,
};
use microvalue_runtime::Model;

/// What can go wrong writing a blob.
#[derive(Debug, thiserror::Error)]
pub enum BlobError {
    /// postcard could not encode a record.
    #[error("encoding the blob failed")]
    Encode(#[from] postcard::Error),
    /// More entries than the format holds.
    #[error("too many {what}: the format holds at most {capacity}")]
    Capacity {
        /// Which list overflowed.
        what: &'static str,
        /// Its capacity.
        capacity: usize,
    },
    /// The blob does not load in the runtime (the runtime's error says why).
    #[error("the blob written does not load")]
    Invalid(#[from] microvalue_runtime::Error),
}

/// f32 values as little-endian bytes.
pub fn f32_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// int32 values as little-endian bytes.
pub fn i32_bytes(values: &[i32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// int8 values as bytes.
pub fn i8_bytes(values: &[i8]) -> Vec<u8> {
    values.iter().map(|&v| v as u8).collect()
}

/// Row-major `out x in` weights in the block order of `FORMAT.md`: rows in
/// blocks of four, each block as groups of four columns (four bytes of each
/// row in turn), then each row's tail columns; the rows after the last whole
/// block row-major. The integer kernel reads a block front to back.
pub fn block_order(weights: &[i8], outputs: usize) -> Vec<i8> {
    let Some(n_in) = weights.len().checked_div(outputs).filter(|&n| n > 0) else {
        return weights.to_vec();
    };
    let groups = n_in / 4;
    let mut ordered = Vec::with_capacity(weights.len());
    let mut blocks = weights.chunks_exact(4 * n_in);
    for block in blocks.by_ref() {
        let rows: Vec<&[i8]> = block.chunks_exact(n_in).collect();
        for group in 0..groups {
            for row in &rows {
                ordered.extend_from_slice(&row[4 * group..4 * group + 4]);
            }
        }
        for row in &rows {
            ordered.extend_from_slice(&row[4 * groups..]);
        }
    }
    ordered.extend_from_slice(blocks.remainder());
    ordered
}

/// The default discrete action table: the 27 points of {-1, 0, 1}^3, x
/// slowest, z fastest (26 directions and "stay" at index 13).
pub fn default_action_table() -> Vec<f32> {
    microvalue_runtime::format::GRID_ACTIONS.concat()
}

/// An integer-only dense layer's parameters (see `DenseLayer::W8A8`).
#[derive(Debug, Clone, PartialEq)]
pub struct W8A8Layer {
    /// `out * in` weights, row-major, in [-127, 127].
    pub weights: Vec<i8>,
    /// Bias per output channel at scale `s_in * s_w_j`.
    pub bias: Vec<i32>,
    /// Q31 multiplier per output channel.
    pub multipliers: Vec<i32>,
    /// Shift per output channel (positive: left).
    pub shifts: Vec<i8>,
    /// Lower clamp of the output.
    pub activation_min: i8,
    /// Upper clamp of the output.
    pub activation_max: i8,
}

/// Builds one network.
#[derive(Debug, Clone)]
pub struct NetworkBuilder {
    name: String,
    buffers: Vec<BufferDesc>,
    inputs: Vec<(u8, Vec<u8>, Vec<u8>)>,
    outputs: Vec<u8>,
    ops: Vec<u8>,
    op_count: u16,
}

impl NetworkBuilder {
    /// An empty network called `name`.
    pub fn new(name: &str) -> Self {
        NetworkBuilder {
            name: name.to_owned(),
            buffers: Vec::new(),
            inputs: Vec::new(),
            outputs: Vec::new(),
            ops: Vec::new(),
            op_count: 0,
        }
    }

    /// Adds a buffer and returns its index.
    pub fn buffer(&mut self, len: u16, element: Element) -> Result<u8, BlobError> {
        let capacity = microvalue_runtime::format::MAX_BUFFERS;
        if self.buffers.len() >= capacity {
            return Err(BlobError::Capacity {
                what: "buffers",
                capacity,
            });
        }
        self.buffers.push(BufferDesc { len, element });
        Ok((self.buffers.len() - 1) as u8)
    }

    /// Adds an f32 buffer.
    pub fn f32_buffer(&mut self, len: u16) -> Result<u8, BlobError> {
        self.buffer(len, Element::F32)
    }

    /// Adds an int8 buffer with its quantisation.
    pub fn i8_buffer(&mut self, len: u16, scale: f32, zero_point: i8) -> Result<u8, BlobError> {
        self.buffer(len, Element::I8 { scale, zero_point })
    }

    /// Declares `buffer` an input, normalised as `(raw - offset) * scale` when
    /// `normalisation` is `Some((offset, scale))`.
    pub fn input(&mut self, buffer: u8, normalisation: Option<(&[f32], &[f32])>) -> &mut Self {
        let (offset, scale) = normalisation
            .map(|(offset, scale)| (f32_bytes(offset), f32_bytes(scale)))
            .unwrap_or_default();
        self.inputs.push((buffer, offset, scale));
        self
    }

    /// Declares `buffer` an output.
    pub fn output(&mut self, buffer: u8) -> &mut Self {
        self.outputs.push(buffer);
        self
    }

    /// Appends an op; returns its index in the op sequence.
    pub fn op(&mut self, op: &Op<'_>) -> Result<usize, BlobError> {
        self.ops.extend(postcard::to_allocvec(op)?);
        self.op_count = self.op_count.checked_add(1).ok_or(BlobError::Capacity {
            what: "ops",
            capacity: usize::from(u16::MAX),
        })?;
        Ok(usize::from(self.op_count) - 1)
    }

    /// Appends an f32 dense layer (`weights` row-major `[out][in]`).
    pub fn dense_f32(
        &mut self,
        input: u8,
        output: u8,
        weights: &[f32],
        bias: &[f32],
    ) -> Result<usize, BlobError> {
        let (weights, bias) = (f32_bytes(weights), f32_bytes(bias));
        let layer = DenseLayer::F32 {
            weights: &weights,
            bias: &bias,
        };
        self.op(&Op::Dense {
            input,
            output,
            layer,
        })
    }

    /// Appends a weight-only int8 dense layer.
    pub fn dense_w8(
        &mut self,
        input: u8,
        output: u8,
        weights: &[i8],
        scales: &[f32],
        bias: &[f32],
    ) -> Result<usize, BlobError> {
        let (weights, scales, bias) = (i8_bytes(weights), f32_bytes(scales), f32_bytes(bias));
        self.scaled_int8_dense(input, output, (&weights, &scales, &bias), |w, s, b| {
            DenseLayer::W8 {
                weights: w,
                scales: s,
                bias: b,
            }
        })
    }

    /// Appends a dense layer of int8 weights with an f32 scale and bias per
    /// output channel, in the mode `layer` makes of the three byte fields.
    fn scaled_int8_dense(
        &mut self,
        input: u8,
        output: u8,
        (weights, scales, bias): (&[u8], &[u8], &[u8]),
        layer: for<'b> fn(&'b [u8], &'b [u8], &'b [u8]) -> DenseLayer<'b>,
    ) -> Result<usize, BlobError> {
        self.op(&Op::Dense {
            input,
            output,
            layer: layer(weights, scales, bias),
        })
    }

    /// Appends an integer-only dense layer between two int8 buffers.
    pub fn dense_w8a8(
        &mut self,
        input: u8,
        output: u8,
        layer: &W8A8Layer,
    ) -> Result<usize, BlobError> {
        let weights = i8_bytes(&block_order(&layer.weights, layer.bias.len()));
        let bias = i32_bytes(&layer.bias);
        let multipliers = i32_bytes(&layer.multipliers);
        let shifts = i8_bytes(&layer.shifts);
        let layer = DenseLayer::W8A8 {
            weights: &weights,
            bias: &bias,
            multipliers: &multipliers,
            shifts: &shifts,
            activation_min: layer.activation_min,
            activation_max: layer.activation_max,
        };
        self.op(&Op::Dense {
            input,
            output,
            layer,
        })
    }

    /// Appends a dense layer from an int8 buffer to an f32 buffer: integer
    /// accumulation of `weights` (row-major `[out][in]`), then `scales` (the
    /// input's scale times each channel's weight scale) and `bias` in f32.
    pub fn dense_w8a8_to_f32(
        &mut self,
        input: u8,
        output: u8,
        weights: &[i8],
        scales: &[f32],
        bias: &[f32],
    ) -> Result<usize, BlobError> {
        let weights = i8_bytes(&block_order(weights, bias.len()));
        let (scales, bias) = (f32_bytes(scales), f32_bytes(bias));
        self.scaled_int8_dense(input, output, (&weights, &scales, &bias), |w, s, b| {
            DenseLayer::W8A8ToF32 {
                weights: w,
                scales: s,
                bias: b,
            }
        })
    }

    /// Appends an int8-to-int8 table lookup (`table[q + 128]` for input `q`).
    pub fn lookup(&mut self, input: u8, output: u8, table: &[i8]) -> Result<usize, BlobError> {
        let table = i8_bytes(table);
        self.op(&Op::Lookup {
            input,
            output,
            table: &table,
        })
    }

    /// Appends an elementwise function in place.
    pub fn activation(&mut self, buffer: u8, function: Activation) -> Result<usize, BlobError> {
        self.op(&Op::Activation { buffer, function })
    }

    /// Appends a layer normalisation in place.
    pub fn layer_norm(
        &mut self,
        buffer: u8,
        gain: &[f32],
        bias: &[f32],
        epsilon: f32,
    ) -> Result<usize, BlobError> {
        let (gain, bias) = (f32_bytes(gain), f32_bytes(bias));
        self.op(&Op::LayerNorm {
            buffer,
            gain: &gain,
            bias: &bias,
            epsilon,
        })
    }

    fn desc(&self) -> Result<NetworkDesc<'_>, BlobError> {
        let capacity = |what| BlobError::Capacity {
            what,
            capacity: microvalue_runtime::format::MAX_PORTS,
        };
        let mut inputs = heapless::Vec::new();
        for (buffer, offset, scale) in &self.inputs {
            let port = InputDesc {
                buffer: *buffer,
                offset,
                scale,
            };
            inputs.push(port).map_err(|_| capacity("inputs"))?;
        }
        Ok(NetworkDesc {
            name: &self.name,
            buffers: heapless::Vec::from_slice(&self.buffers).map_err(|_| BlobError::Capacity {
                what: "buffers",
                capacity: microvalue_runtime::format::MAX_BUFFERS,
            })?,
            inputs,
            outputs: heapless::Vec::from_slice(&self.outputs).map_err(|_| capacity("outputs"))?,
            ops: &self.ops,
            op_count: self.op_count,
        })
    }
}

/// The model-level part of a blob, owned.
#[derive(Debug, Clone, PartialEq)]
pub struct BlobMetadata {
    /// Discount factor, in (0, 1).
    pub gamma: f32,
    /// Length of an observation.
    pub observation_dim: u16,
    /// Length of an action.
    pub action_dim: u16,
    /// Length of a goal.
    pub goal_dim: u16,
    /// Where the achieved goal lies in an observation (`goal_dim` indices; empty for a
    /// blob without a controller).
    pub goal_in_observation: Vec<u8>,
    /// Distance within which a goal counts as reached (goal-space units).
    pub success_distance: f32,
    /// The writing program and version.
    pub producer: String,
    /// Digest of the training data set.
    pub dataset_digest: [u8; 32],
}

/// A WVF controller's roles, owned (see `format::WvfDesc`).
#[derive(Debug, Clone, PartialEq)]
pub struct WvfSpec {
    /// Name of the Q network.
    pub q: String,
    /// Heads of the Q network's output, in order.
    pub heads: Vec<Head>,
    /// Discrete BCQ's behaviour network and threshold tau, if any.
    pub behaviour: Option<(String, f32)>,
}

/// A DVF controller's roles and acting parameters, owned (see `format::DvfDesc`).
#[derive(Debug, Clone, PartialEq)]
pub struct DvfSpec {
    /// Name of the condition network.
    pub condition: String,
    /// Name of the timestep network.
    pub timestep: String,
    /// Name of the denoiser network.
    pub denoiser: String,
    /// What the denoiser's output predicts.
    pub prediction: Prediction,
    /// Whether the condition carries the behaviour's goal.
    pub uses_goal: bool,
    /// Name of the learned reward network, if any.
    pub reward: Option<String>,
    /// Samples per action (N).
    pub samples: u8,
    /// Behaviour goals per task: the task's regions nearest the tool (at least 1).
    pub behaviour_goals: u8,
    /// Past states in the condition (L).
    pub context: u8,
    /// The goal-space point of the unit cube's corner (-1, .., -1).
    pub position_low: Vec<f32>,
    /// The point of the corner (1, .., 1).
    pub position_high: Vec<f32>,
    /// Weight of the exploration bonus (0: off).
    pub explore: f32,
}

/// The acting role of a blob, owned (see `format::ControllerDesc`).
#[derive(Debug, Clone, PartialEq, Default)]
pub enum ControllerSpec {
    /// A bare set of networks.
    #[default]
    None,
    /// A WVF controller.
    Wvf(WvfSpec),
    /// A DVF controller.
    Dvf(DvfSpec),
}

impl ControllerSpec {
    /// The runtime's format type, borrowing from `self`.
    pub fn desc(&self) -> Result<ControllerDesc<'_>, BlobError> {
        Ok(match self {
            ControllerSpec::None => ControllerDesc::None,
            ControllerSpec::Wvf(wvf) => {
                let (behaviour, tau) = wvf
                    .behaviour
                    .as_ref()
                    .map_or(("", 0.0), |(name, tau)| (name.as_str(), *tau));
                ControllerDesc::Wvf(WvfDesc {
                    q: &wvf.q,
                    heads: heapless::Vec::from_slice(&wvf.heads).map_err(|_| {
                        BlobError::Capacity {
                            what: "heads",
                            capacity: microvalue_runtime::format::MAX_HEADS,
                        }
                    })?,
                    behaviour,
                    tau,
                })
            }
            ControllerSpec::Dvf(dvf) => ControllerDesc::Dvf(DvfDesc {
                condition: &dvf.condition,
                timestep: &dvf.timestep,
                denoiser: &dvf.denoiser,
                prediction: dvf.prediction,
                uses_goal: dvf.uses_goal,
                reward: dvf.reward.as_deref().unwrap_or(""),
                samples: dvf.samples,
                behaviour_goals: dvf.behaviour_goals,
                context: dvf.context,
                position_low: bounds(&dvf.position_low)?,
                position_high: bounds(&dvf.position_high)?,
                explore: dvf.explore,
            }),
        })
    }
}

/// A goal-space point as the format holds it.
fn bounds(point: &[f32]) -> Result<heapless::Vec<f32, MAX_GOAL_DIM>, BlobError> {
    heapless::Vec::from_slice(point).map_err(|_| BlobError::Capacity {
        what: "goal components",
        capacity: MAX_GOAL_DIM,
    })
}

/// Builds a whole blob.
#[derive(Debug, Clone)]
pub struct BlobBuilder {
    metadata: BlobMetadata,
    networks: Vec<NetworkBuilder>,
    schedule: Vec<SchedulePair>,
    actions: Vec<u8>,
    goals: Vec<u8>,
    regions: Vec<Region>,
    controller: ControllerSpec,
}

impl BlobBuilder {
    /// A blob with `metadata`, the default action table and nothing else.
    pub fn new(metadata: BlobMetadata) -> Self {
        BlobBuilder {
            metadata,
            networks: Vec::new(),
            schedule: Vec::new(),
            actions: f32_bytes(&default_action_table()),
            goals: Vec::new(),
            regions: Vec::new(),
            controller: ControllerSpec::None,
        }
    }

    /// Adds a network.
    pub fn network(mut self, network: NetworkBuilder) -> Self {
        self.networks.push(network);
        self
    }

    /// Sets the DDIM sampler's steps.
    pub fn schedule(mut self, pairs: &[SchedulePair]) -> Self {
        self.schedule = pairs.to_vec();
        self
    }

    /// Sets the action table (`action_dim` values per action).
    pub fn actions(mut self, table: &[f32]) -> Self {
        self.actions = f32_bytes(table);
        self
    }

    /// Sets the goal set (`goal_dim` values per goal).
    pub fn goals(mut self, goals: &[f32]) -> Self {
        self.goals = f32_bytes(goals);
        self
    }

    /// Sets the region table.
    pub fn regions(mut self, regions: &[Region]) -> Self {
        self.regions = regions.to_vec();
        self
    }

    /// Sets the controller (default: none).
    pub fn controller(mut self, controller: ControllerSpec) -> Self {
        self.controller = controller;
        self
    }

    /// The payload as the runtime's format types, borrowing from `self`.
    fn payload(&self) -> Result<Payload<'_>, BlobError> {
        let capacity = |what, capacity| BlobError::Capacity { what, capacity };
        let mut networks = heapless::Vec::new();
        for network in &self.networks {
            networks
                .push(network.desc()?)
                .map_err(|_| capacity("networks", microvalue_runtime::format::MAX_NETWORKS))?;
        }
        let meta = &self.metadata;
        Ok(Payload {
            metadata: Metadata {
                gamma: meta.gamma,
                observation_dim: meta.observation_dim,
                action_dim: meta.action_dim,
                goal_dim: meta.goal_dim,
                goal_in_observation: heapless::Vec::from_slice(&meta.goal_in_observation)
                    .map_err(|_| capacity("goal components", MAX_GOAL_DIM))?,
                success_distance: meta.success_distance,
                producer: &meta.producer,
                dataset_digest: meta.dataset_digest,
            },
            networks,
            schedule: heapless::Vec::from_slice(&self.schedule).map_err(|_| {
                capacity(
                    "sampler steps",
                    microvalue_runtime::format::MAX_SAMPLER_STEPS,
                )
            })?,
            actions: &self.actions,
            goals: &self.goals,
            regions: heapless::Vec::from_slice(&self.regions)
                .map_err(|_| capacity("regions", microvalue_runtime::format::MAX_REGIONS))?,
            controller: self.controller.desc()?,
        })
    }

    /// Writes the blob and checks that the runtime loads it.
    pub fn build(&self) -> Result<Vec<u8>, BlobError> {
        let blob = encode_payload(&self.payload()?)?;
        Model::from_bytes(&blob)?;
        Ok(blob)
    }
}

/// Header and payload of a blob, without the load check (for tests that need
/// well-framed but invalid blobs).
pub fn encode_payload(payload: &Payload<'_>) -> Result<Vec<u8>, BlobError> {
    frame_payload(&postcard::to_allocvec(payload)?)
}

/// Wraps payload bytes in a v2 header: magic, version, flags 0, length, CRC-32.
pub fn frame_payload(payload: &[u8]) -> Result<Vec<u8>, BlobError> {
    let len = u32::try_from(payload.len()).map_err(|_| BlobError::Capacity {
        what: "payload bytes",
        capacity: u32::MAX as usize,
    })?;
    let mut blob = Vec::with_capacity(HEADER_LEN + payload.len());
    blob.extend_from_slice(&MAGIC);
    blob.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    blob.extend_from_slice(&0u16.to_le_bytes());
    blob.extend_from_slice(&len.to_le_bytes());
    blob.extend_from_slice(&microvalue_runtime::crc32(payload).to_le_bytes());
    blob.extend_from_slice(payload);
    Ok(blob)
}

#[cfg(test)]
mod tests {
    use super::block_order;

    #[test]
    fn block_order_is_the_format_example() {
        // FORMAT.md: in = 5, out = 4 stores w00..w03, w10..w13, w20..w23, w30..w33, w04, w14, w24, w34.
        let row_major: Vec<i8> = (0..20).collect();
        let expected = [
            0, 1, 2, 3, 5, 6, 7, 8, 10, 11, 12, 13, 15, 16, 17, 18, 4, 9, 14, 19,
        ];
        assert_eq!(block_order(&row_major, 4), expected);
        // A fifth row stays row-major behind the block.
        let five_rows: Vec<i8> = (0..25).collect();
        assert_eq!(block_order(&five_rows, 5)[20..], [20, 21, 22, 23, 24]);
    }
}
