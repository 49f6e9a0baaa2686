//! The messages: a [`Request`] per control step and its [`Response`], and their frames.
use heapless::Vec;
use serde::{Deserialize, Serialize};

use super::frame::{decode_exact, encode, unwrap_frame, WireError};
use super::{MAX_OBSERVATION, MAX_TASK};
use crate::control::DvfReward;
use crate::format::{MAX_ACTION_DIM, MAX_GOAL_DIM};

/// What the controller is asked to achieve in this step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Target<'a> {
    /// A point of goal space (the blob's `goal_dim` values).
    Goal(Vec<f32, MAX_GOAL_DIM>),
    /// A task expression over the blob's region names, e.g. `A|!B`
    /// (`crate::task::TaskExpr` syntax).
    Task(&'a str),
}

impl Target<'_> {
    /// The target of reaching `goal`; fails with [`WireError::TooLong`] for more than
    /// [`MAX_GOAL_DIM`] values.
    pub fn goal(goal: &[f32]) -> Result<Self, WireError> {
        Vec::from_slice(goal)
            .map(Target::Goal)
            .map_err(|_| WireError::TooLong)
    }
}

/// One control step asked of the device.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Request<'a> {
    /// Chosen by the host; the response carries it back. A repeated
    /// sequence number is a retry of the same step.
    pub sequence: u32,
    /// Seed of the step's randomness (the DVF sampler's noise).
    pub seed: u64,
    /// The observation, as the controller's first input takes it.
    pub observation: Vec<f32, MAX_OBSERVATION>,
    /// The goal or task.
    #[serde(borrow)]
    pub target: Target<'a>,
    /// Whether this step starts an episode: the controller forgets the
    /// observations of earlier steps (a DVF's history) before acting.
    pub reset: bool,
    /// What a DVF values its sampled futures with (a WVF ignores it).
    pub reward: DvfReward,
}

impl<'a> Request<'a> {
    /// A request within an episode (`reset` false, the dense reward); fails with
    /// [`WireError::TooLong`] for more than [`MAX_OBSERVATION`] observation
    /// values.
    pub fn new(
        sequence: u32,
        seed: u64,
        observation: &[f32],
        target: Target<'a>,
    ) -> Result<Self, WireError> {
        Ok(Request {
            sequence,
            seed,
            observation: Vec::from_slice(observation).map_err(|_| WireError::TooLong)?,
            target,
            reset: false,
            reward: DvfReward::Dense,
        })
    }

    /// The same request, valuing a DVF's futures with `reward`.
    pub fn valuing(self, reward: DvfReward) -> Self {
        Request { reward, ..self }
    }

    /// The same request, marked as the first step of an episode.
    pub fn starting_episode(self) -> Self {
        Request {
            reset: true,
            ..self
        }
    }
}

/// How a step went on the device.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Status {
    /// The action is the controller's choice.
    Ok,
    /// The request frame failed its CRC, COBS or postcard decoding, or had
    /// another version; `detail` is the [`WireError::code`]. The host resends.
    BadFrame,
    /// The request decoded but the controller cannot act on it (a task that
    /// does not parse or names unknown regions, a wrong observation length);
    /// `detail` says which, per the device's documentation.
    BadRequest,
    /// The runtime failed (a NaN input, an inconsistent blob); `detail` is
    /// the runtime's error code.
    Runtime,
}

/// The device's answer to one [`Request`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Response {
    /// The request's sequence number (0 for an undecodable request).
    pub sequence: u32,
    /// Whether the step ran.
    pub status: Status,
    /// Further detail of a failure; 0 with [`Status::Ok`].
    pub detail: u16,
    /// Index of the chosen action in the blob's action table.
    pub action_index: u8,
    /// The chosen action (the blob's `action_dim` values; empty on failure).
    pub action: Vec<f32, MAX_ACTION_DIM>,
    /// Instructions the step took on the device (0 where it is not counted).
    pub instructions: u32,
}

impl Response {
    /// A failure response: no action.
    pub fn failure(sequence: u32, status: Status, detail: u16) -> Self {
        Response {
            sequence,
            status,
            detail,
            action_index: 0,
            action: Vec::new(),
            instructions: 0,
        }
    }
}

/// Encodes a request frame into `out`; returns its length.
pub fn encode_request(request: &Request<'_>, out: &mut [u8]) -> Result<usize, WireError> {
    if let Target::Task(text) = &request.target {
        if text.len() > MAX_TASK {
            return Err(WireError::TooLong);
        }
    }
    encode(request, out)
}

/// Decodes a request frame (without its delimiter) in place.
pub fn decode_request(frame: &mut [u8]) -> Result<Request<'_>, WireError> {
    let request: Request<'_> = decode_exact(unwrap_frame(frame)?)?;
    match request.target {
        Target::Task(text) if text.len() > MAX_TASK => Err(WireError::Malformed),
        _ => Ok(request),
    }
}

/// Encodes a response frame into `out`; returns its length.
pub fn encode_response(response: &Response, out: &mut [u8]) -> Result<usize, WireError> {
    encode(response, out)
}

/// Decodes a response frame (without its delimiter) in place.
pub fn decode_response(frame: &mut [u8]) -> Result<Response, WireError> {
    decode_exact(unwrap_frame(frame)?)
}
