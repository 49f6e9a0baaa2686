//! What a blob holds, for `microvalue inspect`: header, metadata, networks with
//! their shapes and dense modes, sizes, scratch, sampler steps and tables.
use std::fmt;

use microvalue_runtime::format::{
    Activation, ControllerDesc, DenseLayer, Element, Head, NetworkDesc, Op, Prediction,
};
use microvalue_runtime::Model;
use serde::Serialize;

/// One network of a blob.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NetworkSummary {
    /// Its name.
    pub name: String,
    /// Input lengths, in port order.
    pub inputs: Vec<usize>,
    /// Output lengths, in port order.
    pub outputs: Vec<usize>,
    /// Buffers in its arena.
    pub buffers: usize,
    /// int8 buffers among them.
    pub int8_buffers: usize,
    /// Ops in its sequence.
    pub ops: usize,
    /// Dense layers as `in x out` with their mode (`f32`, `w8`, `w8a8`).
    pub dense: Vec<String>,
    /// Every op in order, as its kind and lengths (`dense 24x24 w8a8`,
    /// `mish 24`, `layer-norm 24`, ...): what a per-op count is of.
    pub op_labels: Vec<String>,
    /// Bytes of its op sequence (weights included).
    pub op_bytes: usize,
    /// Scratch bytes it needs.
    pub scratch_bytes: usize,
}

/// The blob's controller section.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum ControllerSummary {
    /// A bare set of networks.
    None,
    /// A WVF controller.
    Wvf {
        /// The Q network.
        q: String,
        /// Heads of its output, in order (`A`.., `SUP`, `INF`, `reach`).
        heads: Vec<String>,
        /// The behaviour network, if any.
        behaviour: Option<String>,
        /// BCQ's threshold.
        tau: f32,
    },
    /// A DVF controller.
    Dvf {
        /// The condition, timestep and denoiser networks.
        networks: [String; 3],
        /// The learned reward network, if any.
        reward: Option<String>,
        /// What the denoiser predicts: `noise` or `velocity`.
        prediction: String,
        /// Whether the condition carries the behaviour's goal.
        uses_goal: bool,
        /// Samples per action N.
        samples: u8,
        /// Behaviour goals per task: its regions nearest the tool.
        behaviour_goals: u8,
        /// Past states in the condition L.
        context: u8,
        /// Goal-space corner of the unit cube's (-1, .., -1).
        position_low: Vec<f32>,
        /// Goal-space corner of the unit cube's (1, .., 1).
        position_high: Vec<f32>,
        /// Weight of the exploration bonus.
        explore: f32,
    },
}

fn head_name(head: &Head) -> String {
    match head {
        Head::Reach => "reach".into(),
        Head::Region(name) => char::from(*name).to_string(),
        Head::Sup => "SUP".into(),
        Head::Inf => "INF".into(),
    }
}

fn non_empty(name: &str) -> Option<String> {
    (!name.is_empty()).then(|| name.to_owned())
}

impl ControllerSummary {
    fn of(desc: &ControllerDesc<'_>) -> Self {
        match desc {
            ControllerDesc::None => ControllerSummary::None,
            ControllerDesc::Wvf(wvf) => ControllerSummary::Wvf {
                q: wvf.q.to_owned(),
                heads: wvf.heads.iter().map(head_name).collect(),
                behaviour: non_empty(wvf.behaviour),
                tau: wvf.tau,
            },
            ControllerDesc::Dvf(dvf) => ControllerSummary::Dvf {
                networks: [dvf.condition, dvf.timestep, dvf.denoiser].map(str::to_owned),
                reward: non_empty(dvf.reward),
                prediction: match dvf.prediction {
                    Prediction::Noise => "noise".into(),
                    Prediction::Velocity => "velocity".into(),
                },
                uses_goal: dvf.uses_goal,
                samples: dvf.samples,
                behaviour_goals: dvf.behaviour_goals,
                context: dvf.context,
                position_low: dvf.position_low.to_vec(),
                position_high: dvf.position_high.to_vec(),
                explore: dvf.explore,
            },
        }
    }
}

impl fmt::Display for ControllerSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ControllerSummary::None => write!(f, "controller: none (bare networks)"),
            ControllerSummary::Wvf {
                q,
                heads,
                behaviour,
                tau,
            } => {
                write!(f, "controller: wvf, q {q:?}, heads {}", heads.join(" "))?;
                match behaviour {
                    Some(b) => write!(f, ", behaviour {b:?} with tau {tau}"),
                    None => write!(f, ", no behaviour filter"),
                }
            }
            ControllerSummary::Dvf {
                networks,
                reward,
                prediction,
                uses_goal,
                samples,
                behaviour_goals,
                context,
                position_low,
                position_high,
                explore,
            } => write!(
                f,
                "controller: dvf, networks {networks:?}, reward {}, predicts the {prediction}, behaviour goal {}, N = {samples} samples, {behaviour_goals} behaviour goal(s) per task, context L = {context}, workspace {position_low:?} to {position_high:?}, explore {explore}",
                reward.as_deref().unwrap_or("analytic only"),
                if *uses_goal { "given" } else { "hidden" },
            ),
        }
    }
}

/// A DDIM step of the blob's sampler.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StepSummary {
    /// Training timestep the denoiser is evaluated at.
    pub timestep: u16,
    /// abar at the step.
    pub abar_t: f32,
    /// abar it steps to.
    pub abar_prev: f32,
}

/// A target region.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RegionSummary {
    /// Its letter.
    pub name: char,
    /// Centre in goal space.
    pub centre: Vec<f32>,
    /// Radius, goal-space units.
    pub radius: f32,
}

/// Everything `inspect` prints.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BlobSummary {
    /// File size.
    pub blob_bytes: usize,
    /// Format version from the header.
    pub format_version: u16,
    /// Payload length from the header.
    pub payload_bytes: usize,
    /// CRC-32 of the payload from the header.
    pub payload_crc32: u32,
    /// The writing program.
    pub producer: String,
    /// Discount.
    pub gamma: f32,
    /// Observation, action and goal lengths.
    pub dims: [u16; 3],
    /// Where the achieved goal lies in an observation.
    pub goal_in_observation: Vec<u8>,
    /// Distance within which a goal counts as reached.
    pub success_distance: f32,
    /// The action table, `action_dim` values per entry.
    pub action_table: Vec<Vec<f32>>,
    /// Scratch bytes every network fits in.
    pub scratch_bytes: usize,
    /// The networks.
    pub networks: Vec<NetworkSummary>,
    /// The sampler's steps.
    pub sampler_steps: Vec<StepSummary>,
    /// Entries of the action table.
    pub actions: usize,
    /// Entries of the goal set.
    pub goals: usize,
    /// The regions.
    pub regions: Vec<RegionSummary>,
    /// The controller section.
    pub controller: ControllerSummary,
}

fn dense_label(input: usize, output: usize, layer: &DenseLayer<'_>) -> String {
    let mode = match layer {
        DenseLayer::F32 { .. } => "f32",
        DenseLayer::W8 { .. } => "w8",
        DenseLayer::W8A8 { .. } => "w8a8",
        DenseLayer::W8A8ToF32 { .. } => "w8a8->f32",
    };
    format!("{input}x{output} {mode}")
}

fn activation_label(function: Activation) -> &'static str {
    match function {
        Activation::Relu => "relu",
        Activation::Silu => "silu",
        Activation::Mish => "mish",
        Activation::Tanh => "tanh",
    }
}

fn summarise_network(model: &Model<'_>, desc: &NetworkDesc<'_>) -> NetworkSummary {
    let len = |id: u8| {
        desc.buffers
            .get(usize::from(id))
            .map_or(0, |b| usize::from(b.len))
    };
    let mut dense = Vec::new();
    let mut op_labels = Vec::new();
    let mut rest = desc.ops;
    for _ in 0..desc.op_count {
        // The model validated every op at load, so decoding cannot fail here.
        let Ok((op, tail)) = postcard::take_from_bytes::<Op<'_>>(rest) else {
            break;
        };
        rest = tail;
        let label = match op {
            Op::Dense {
                input,
                output,
                ref layer,
            } => {
                let label = dense_label(len(input), len(output), layer);
                dense.push(label.clone());
                format!("dense {label}")
            }
            Op::Activation { buffer, function } => {
                format!("{} {}", activation_label(function), len(buffer))
            }
            Op::LayerNorm { buffer, .. } => format!("layer-norm {}", len(buffer)),
            Op::Add { output, .. } => format!("add {}", len(output)),
            Op::Concat { first, second, .. } => format!("concat {}+{}", len(first), len(second)),
            Op::TimestepEmbedding { output, .. } => format!("timestep-embedding {}", len(output)),
            Op::Quantize { output, .. } => format!("quantize {}", len(output)),
            Op::Dequantize { output, .. } => format!("dequantize {}", len(output)),
            Op::Copy { output, .. } => format!("copy {}", len(output)),
            Op::Lookup { output, .. } => format!("lookup {}", len(output)),
        };
        op_labels.push(label);
    }
    let network = model.network(desc.name).ok();
    NetworkSummary {
        name: desc.name.to_owned(),
        inputs: desc.inputs.iter().map(|i| len(i.buffer)).collect(),
        outputs: desc.outputs.iter().map(|&o| len(o)).collect(),
        buffers: desc.buffers.len(),
        int8_buffers: desc
            .buffers
            .iter()
            .filter(|b| matches!(b.element, Element::I8 { .. }))
            .count(),
        ops: usize::from(desc.op_count),
        dense,
        op_labels,
        op_bytes: desc.ops.len(),
        scratch_bytes: network.map_or(0, |n| n.scratch_len()),
    }
}

impl BlobSummary {
    /// Loads `blob` (every check of the runtime) and describes it.
    pub fn of(blob: &[u8]) -> Result<Self, microvalue_runtime::Error> {
        let model = Model::from_bytes(blob)?;
        let u16_at = |at: usize| {
            blob.get(at..at + 2)
                .and_then(|b| <[u8; 2]>::try_from(b).ok())
                .map_or(0, u16::from_le_bytes)
        };
        let u32_at = |at: usize| {
            blob.get(at..at + 4)
                .and_then(|b| <[u8; 4]>::try_from(b).ok())
                .map_or(0, u32::from_le_bytes)
        };
        let payload = model.payload();
        let meta = model.metadata();
        Ok(BlobSummary {
            blob_bytes: blob.len(),
            format_version: u16_at(4),
            payload_bytes: u32_at(8) as usize,
            payload_crc32: u32_at(12),
            producer: meta.producer.to_owned(),
            gamma: meta.gamma,
            dims: [meta.observation_dim, meta.action_dim, meta.goal_dim],
            goal_in_observation: meta.goal_in_observation.to_vec(),
            success_distance: meta.success_distance,
            action_table: (0..model.actions().len())
                .filter_map(|i| model.actions().point(i).map(|p| p.to_vec()))
                .collect(),
            scratch_bytes: model.scratch_len(),
            networks: payload
                .networks
                .iter()
                .map(|desc| summarise_network(&model, desc))
                .collect(),
            sampler_steps: model
                .schedule()
                .iter()
                .map(|s| StepSummary {
                    timestep: s.timestep,
                    abar_t: s.abar_t,
                    abar_prev: s.abar_prev,
                })
                .collect(),
            actions: model.actions().len(),
            goals: model.goals().len(),
            regions: model
                .regions()
                .iter()
                .map(|r| RegionSummary {
                    name: char::from(r.name),
                    centre: r.centre.to_vec(),
                    radius: r.radius,
                })
                .collect(),
            controller: ControllerSummary::of(model.controller()),
        })
    }
}

impl fmt::Display for BlobSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "model blob v{}: {} bytes (payload {}, CRC-32 {:08x})",
            self.format_version, self.blob_bytes, self.payload_bytes, self.payload_crc32
        )?;
        writeln!(f, "producer: {}", self.producer)?;
        writeln!(
            f,
            "gamma {}, observation {}, action {}, goal {}; scratch {} bytes",
            self.gamma, self.dims[0], self.dims[1], self.dims[2], self.scratch_bytes
        )?;
        if !self.goal_in_observation.is_empty() {
            writeln!(
                f,
                "achieved goal: observation values {:?}; success within {}",
                self.goal_in_observation, self.success_distance
            )?;
        }
        for n in &self.networks {
            writeln!(
                f,
                "network {}: inputs {:?}, outputs {:?}, {} buffers ({} int8), {} ops, {} bytes, scratch {} bytes",
                n.name, n.inputs, n.outputs, n.buffers, n.int8_buffers, n.ops, n.op_bytes, n.scratch_bytes
            )?;
            writeln!(f, "  dense: {}", n.dense.join(", "))?;
        }
        write!(f, "sampler: {} steps", self.sampler_steps.len())?;
        for s in &self.sampler_steps {
            write!(
                f,
                " (t {}: {:.3e} -> {:.3e})",
                s.timestep, s.abar_t, s.abar_prev
            )?;
        }
        writeln!(f)?;
        write!(f, "actions {}, goals {}, regions", self.actions, self.goals)?;
        if self.regions.is_empty() {
            write!(f, " none")?;
        }
        for r in &self.regions {
            let centre: Vec<String> = r.centre.iter().map(|c| format!("{c:.3}")).collect();
            write!(f, " {} ({}) r {:.3}", r.name, centre.join(", "), r.radius)?;
        }
        writeln!(f)?;
        write!(f, "{}", self.controller)
    }
}
