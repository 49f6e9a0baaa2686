//! The device side: a [`Server`] decodes a request, runs one control step of the blob's
//! controller and encodes the response; the failure codes a response carries.
use super::frame::WireError;
use super::message::{decode_request, encode_response, Request, Response, Status, Target};
use crate::control::{required_scratch, Action, BlobController, Controller, DvfReward, Objective};
use crate::task::TaskExpr;
use heapless::Vec;

/// Why a step could not run, as carried in a failure [`Response`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StepFailure {
    /// The kind of failure.
    pub status: Status,
    /// [`Response::detail`].
    pub detail: u16,
}

/// [`Status::BadRequest`] details.
pub mod bad_request {
    /// The task text does not parse.
    pub const TASK_SYNTAX: u16 = 1;
    /// The task names a region the blob does not have.
    pub const UNKNOWN_REGION: u16 = 2;
    /// The observation or the goal does not have the blob's width.
    pub const OBSERVATION_LENGTH: u16 = 3;
    /// The blob has no controller section to act with.
    pub const NO_CONTROLLER: u16 = 4;
    /// The controller cannot act on this target (a goal for a WVF without a
    /// `Reach` head, a task for one without a goal set, `!` without bounds).
    pub const UNSUPPORTED_TARGET: u16 = 5;
}

/// [`Status::Runtime`] details: the runtime failed on an acceptable request.
pub mod runtime_failure {
    /// The controller needs more scratch than the device has.
    pub const SCRATCH_TOO_SMALL: u16 = 1;
    /// An observation or goal value is NaN or infinite.
    pub const NON_FINITE_INPUT: u16 = 2;
    /// A network output overflowed to NaN or infinity.
    pub const NON_FINITE_OUTPUT: u16 = 3;
    /// Any other runtime error (an inconsistent blob).
    pub const OTHER: u16 = 4;
    /// An observation or goal value is finite but overflows when normalised.
    pub const INPUT_OUT_OF_RANGE: u16 = 5;
}

impl From<crate::Error> for StepFailure {
    fn from(error: crate::Error) -> Self {
        use crate::Error;
        let runtime = |detail| StepFailure {
            status: Status::Runtime,
            detail,
        };
        match error {
            Error::WrongLength { .. } => bad_request(bad_request::OBSERVATION_LENGTH),
            Error::ControllerMismatch => bad_request(bad_request::NO_CONTROLLER),
            Error::UnknownRegion { .. } => bad_request(bad_request::UNKNOWN_REGION),
            Error::NoBounds | Error::UnsupportedObjective => {
                bad_request(bad_request::UNSUPPORTED_TARGET)
            }
            Error::ScratchTooSmall { .. } => runtime(runtime_failure::SCRATCH_TOO_SMALL),
            Error::NonFiniteInput { .. } => runtime(runtime_failure::NON_FINITE_INPUT),
            Error::InputOutOfRange { .. } => runtime(runtime_failure::INPUT_OUT_OF_RANGE),
            Error::NonFiniteOutput { .. } => runtime(runtime_failure::NON_FINITE_OUTPUT),
            _ => runtime(runtime_failure::OTHER),
        }
    }
}

fn bad_request(detail: u16) -> StepFailure {
    StepFailure {
        status: Status::BadRequest,
        detail,
    }
}

/// The device side of the protocol, the same code in process and on the
/// device: decodes a request frame, runs one control step of the blob's
/// controller (WVF or DVF, per its controller section) and encodes the
/// response. The controller lives across requests, so a DVF keeps its
/// observation history; a request with `reset` set starts a new episode.
/// A repeated sequence number (a retry after a lost response) is answered
/// from the last response without running again, so a retry never adds an
/// observation twice.
pub struct Server<'m, 'a, 's> {
    model: &'m crate::Model<'a>,
    active: Result<BlobController<'m, 'a, 's>, StepFailure>,
    last: Option<Response>,
}

impl<'m, 'a, 's> Server<'m, 'a, 's> {
    /// A server acting with `model`'s controller in `scratch` (at least
    /// [`Server::required_scratch`] bytes); a DVF values futures with each
    /// request's reward. A blob it cannot act with (no controller section,
    /// too little scratch) is reported in every response.
    pub fn new(model: &'m crate::Model<'a>, scratch: &'s mut [u8]) -> Self {
        Server {
            model,
            active: BlobController::new(model, scratch, DvfReward::Dense)
                .map_err(StepFailure::from),
            last: None,
        }
    }

    /// Bytes of scratch the controller of `model` needs.
    pub fn required_scratch(model: &crate::Model<'_>) -> crate::Result<usize> {
        required_scratch(model)
    }

    /// Why the server cannot act, if it cannot (then every step fails so).
    pub fn startup_failure(&self) -> Option<StepFailure> {
        self.active.as_ref().err().copied()
    }

    /// Answers one request frame (without its delimiter) into `out`;
    /// returns the response frame's length. `measure` runs the step it is
    /// given and returns its result with the instructions it took (the
    /// device counts them; in process, 0).
    pub fn answer(
        &mut self,
        frame: &mut [u8],
        out: &mut [u8],
        measure: impl FnOnce(&mut dyn FnMut() -> Response) -> (Response, u32),
    ) -> Result<usize, WireError> {
        let failure;
        let response: &Response = match decode_request(frame) {
            Err(error) => {
                failure = Response::failure(0, Status::BadFrame, error.code());
                &failure
            }
            Ok(request) => match self.last.take() {
                Some(last) if last.sequence == request.sequence => self.last.insert(last),
                _ => {
                    let (mut response, instructions) = measure(&mut || self.respond(&request));
                    response.instructions = instructions;
                    self.last.insert(response)
                }
            },
        };
        encode_response(response, out)
    }

    /// The response to a decoded request (instructions 0).
    pub fn respond(&mut self, request: &Request<'_>) -> Response {
        match self.step(request) {
            Ok(action) => Response {
                sequence: request.sequence,
                status: Status::Ok,
                detail: 0,
                // The runtime holds at most 255 actions (`format::MAX_ACTIONS`).
                action_index: u8::try_from(action.index).unwrap_or(u8::MAX),
                action: Vec::from_slice(&action.vector).unwrap_or_default(),
                instructions: 0,
            },
            Err(failure) => Response::failure(request.sequence, failure.status, failure.detail),
        }
    }

    /// One control step of the controller.
    fn step(&mut self, request: &Request<'_>) -> Result<Action, StepFailure> {
        let controller = self.active.as_mut().map_err(|failure| *failure)?;
        if request.reset {
            controller.reset();
        }
        controller.set_reward(request.reward)?;
        match &request.target {
            Target::Goal(goal) => {
                Ok(controller.act(&request.observation, Objective::Goal(goal), request.seed)?)
            }
            Target::Task(text) => {
                let task =
                    TaskExpr::parse(text).map_err(|_| bad_request(bad_request::TASK_SYNTAX))?;
                if task.mentioned().bits() >> self.model.regions().len() != 0 {
                    return Err(bad_request(bad_request::UNKNOWN_REGION));
                }
                Ok(controller.act(&request.observation, Objective::Task(&task), request.seed)?)
            }
        }
    }
}
