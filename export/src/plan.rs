//! What an export builds before it chooses a mode: the networks as graphs, their inputs for
//! calibration and for the report, and what the blob's controller section will say.
use microvalue_model::dataset::Region;
use microvalue_model::dvf::sampler::Prediction;
use microvalue_model::dvf::schedule::DdimStep;
use microvalue_model::wvf::Head;

use crate::blob::BlobMetadata;
use crate::graph::Graph;

/// Inputs of one network: cases, each one slice per input port.
pub type Cases = Vec<Vec<Vec<f32>>>;

/// Everything about a model the blob needs, before a mode is chosen.
pub(crate) struct Plan {
    pub graphs: Vec<Graph>,
    pub calibration: Vec<Cases>,
    pub held_out: Vec<Cases>,
    pub metadata: BlobMetadata,
    pub schedule: Vec<DdimStep>,
    pub actions: Vec<Vec<f32>>,
    pub goals: Vec<Vec<f32>>,
    pub regions: Vec<Region>,
    pub controller: ControllerPlan,
}

/// What the blob's controller section will say.
#[derive(Debug, Clone, PartialEq)]
pub enum ControllerPlan {
    /// A WVF: its heads, and BCQ's tau when it has a behaviour network.
    Wvf {
        /// Heads of `q`'s output, in order.
        heads: Vec<Head>,
        /// BCQ's threshold (with the behaviour network).
        tau: Option<f32>,
    },
    /// A DVF.
    Dvf {
        /// What the denoiser's output predicts.
        prediction: Prediction,
        /// Whether the condition carries the behaviour's goal.
        uses_goal: bool,
        /// Samples per action.
        samples: u8,
        /// Behaviour goals per task.
        behaviour_goals: u8,
        /// The goal-space point of the unit cube's corner (-1, .., -1).
        position_low: Vec<f32>,
        /// The point of the corner (1, .., 1).
        position_high: Vec<f32>,
        /// Weight of the exploration bonus.
        explore: f32,
        /// Whether the blob holds the learned reward network.
        learned_reward: bool,
    },
}
