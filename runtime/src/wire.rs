//! The serial wire protocol between a host and a controller on a device
//! (processor in the loop): one request per control step, one response.
//!
//! A frame is `COBS(body) 0x00`, where `body` is the protocol version byte
//! ([`VERSION`]), the postcard encoding of a [`Request`] or [`Response`],
//! and the CRC-32 ([`crate::crc32`]) of everything before it, little-endian.
//! COBS removes every zero byte from the body, so `0x00` only ever ends a
//! frame: a receiver that lost its place drops bytes up to the next zero and
//! is in step again. `WIRE.md` beside this file specifies the bytes.
//!
//! No allocation: frames are encoded into and decoded in place from caller
//! buffers of at most [`MAX_FRAME`] bytes; a decoded request's task text
//! borrows from the frame. Decoding never panics, whatever the bytes.

use heapless::Vec;
use serde::{Deserialize, Serialize};

use crate::control::{
    required_scratch, Action, Controller, DvfController, DvfReward, Objective, WvfController,
};
use crate::crc32;
use crate::format::ControllerDesc;
use crate::task::TaskExpr;

/// The protocol version this module speaks; a frame of another version is
/// rejected with [`WireError::UnsupportedVersion`].
pub const VERSION: u8 = 2;
/// Longest frame on the wire, delimiter included.
pub const MAX_FRAME: usize = 256;
/// Most observation values a request carries.
pub const MAX_OBSERVATION: usize = 16;
/// Longest task expression text, in bytes.
pub const MAX_TASK: usize = 96;
/// How the serial firmware's DVF values futures (`microvalue eval`'s default).
pub const SERIAL_REWARD: DvfReward = DvfReward::Dense;
/// The frame delimiter.
pub const DELIMITER: u8 = 0;

/// What the controller is asked to achieve in this step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Target<'a> {
    /// A goal position (reach tasks).
    Goal([f32; 3]),
    /// A task expression over the blob's region names, e.g. `A|!B`
    /// (`crate::task::TaskExpr` syntax).
    Task(&'a str),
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
}

impl<'a> Request<'a> {
    /// A request within an episode (`reset` false); fails with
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
        })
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
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Response {
    /// The request's sequence number (0 for an undecodable request).
    pub sequence: u32,
    /// Whether the step ran.
    pub status: Status,
    /// Further detail of a failure; 0 with [`Status::Ok`].
    pub detail: u16,
    /// Index of the chosen action in the blob's action table.
    pub action_index: u8,
    /// The chosen action.
    pub action: [f32; 3],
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
            action: [0.0; 3],
            instructions: 0,
        }
    }
}

/// Why a frame was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WireError {
    /// The output buffer cannot hold the frame, or a frame is longer than
    /// [`MAX_FRAME`].
    TooLong,
    /// The COBS encoding is broken (a zero inside, a block past the end).
    Cobs,
    /// Too short to hold a version byte and a CRC.
    TooShort,
    /// The CRC-32 does not match the body: the frame was damaged.
    Checksum,
    /// Another protocol version.
    UnsupportedVersion(u8),
    /// The body does not decode as the message, or has bytes left over.
    Malformed,
}

impl WireError {
    /// A stable number for the error, carried in [`Response::detail`].
    pub fn code(self) -> u16 {
        match self {
            WireError::TooLong => 1,
            WireError::Cobs => 2,
            WireError::TooShort => 3,
            WireError::Checksum => 4,
            WireError::UnsupportedVersion(_) => 5,
            WireError::Malformed => 6,
        }
    }
}

impl core::fmt::Display for WireError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            WireError::TooLong => write!(f, "frame longer than {MAX_FRAME} bytes"),
            WireError::Cobs => f.write_str("broken COBS encoding"),
            WireError::TooShort => f.write_str("frame too short for version and CRC"),
            WireError::Checksum => f.write_str("CRC-32 mismatch: frame damaged"),
            WireError::UnsupportedVersion(v) => {
                write!(f, "wire protocol version {v}, this side speaks {VERSION}")
            }
            WireError::Malformed => f.write_str("frame body does not decode"),
        }
    }
}

/// COBS-encodes `body` into `out` and appends the delimiter; returns the
/// frame length. Each block is a code byte `n` (1..=255) then `n - 1`
/// non-zero bytes; a code below 255 stands for a zero after its block.
fn cobs_encode(body: &[u8], out: &mut [u8]) -> Result<usize, WireError> {
    // The worst case: one code byte per 254 body bytes, plus one, plus the delimiter.
    if body.len() + body.len() / 254 + 2 > out.len() {
        return Err(WireError::TooLong);
    }
    let mut code_at = 0;
    let mut write = 1;
    let mut code = 1u8;
    for &byte in body {
        if byte == 0 {
            *out.get_mut(code_at).ok_or(WireError::TooLong)? = code;
            code_at = write;
            write += 1;
            code = 1;
        } else {
            *out.get_mut(write).ok_or(WireError::TooLong)? = byte;
            write += 1;
            code += 1;
            if code == 0xFF {
                *out.get_mut(code_at).ok_or(WireError::TooLong)? = code;
                code_at = write;
                write += 1;
                code = 1;
            }
        }
    }
    *out.get_mut(code_at).ok_or(WireError::TooLong)? = code;
    *out.get_mut(write).ok_or(WireError::TooLong)? = DELIMITER;
    Ok(write + 1)
}

/// Decodes a COBS frame (without its delimiter) in place; returns the
/// body's length (the body is `frame[..length]`).
fn cobs_decode(frame: &mut [u8]) -> Result<usize, WireError> {
    let mut read = 0;
    let mut write = 0;
    while read < frame.len() {
        let code = *frame.get(read).ok_or(WireError::Cobs)?;
        if code == 0 {
            return Err(WireError::Cobs);
        }
        read += 1;
        let end = read + usize::from(code) - 1;
        if end > frame.len() {
            return Err(WireError::Cobs);
        }
        while read < end {
            let byte = *frame.get(read).ok_or(WireError::Cobs)?;
            if byte == 0 {
                return Err(WireError::Cobs);
            }
            *frame.get_mut(write).ok_or(WireError::Cobs)? = byte;
            read += 1;
            write += 1;
        }
        // A short block stands for a zero, except at the very end.
        if code < 0xFF && read < frame.len() {
            *frame.get_mut(write).ok_or(WireError::Cobs)? = 0;
            write += 1;
        }
    }
    Ok(write)
}

/// Encodes `message` as a frame into `out`; returns the frame's length,
/// delimiter included.
fn encode<T: Serialize>(message: &T, out: &mut [u8]) -> Result<usize, WireError> {
    let mut body = [0u8; MAX_FRAME];
    let (version, rest) = body.split_first_mut().ok_or(WireError::TooLong)?;
    *version = VERSION;
    let used = postcard::to_slice(message, rest)
        .map_err(|_| WireError::TooLong)?
        .len();
    let crc_at = 1 + used;
    let crc = crc32(body.get(..crc_at).ok_or(WireError::TooLong)?);
    body.get_mut(crc_at..crc_at + 4)
        .ok_or(WireError::TooLong)?
        .copy_from_slice(&crc.to_le_bytes());
    let frame = cobs_encode(body.get(..crc_at + 4).ok_or(WireError::TooLong)?, out)?;
    if frame > MAX_FRAME {
        return Err(WireError::TooLong);
    }
    Ok(frame)
}

/// Checks and unwraps a frame (without its delimiter) in place; returns
/// the postcard bytes of the message.
fn unwrap_frame(frame: &mut [u8]) -> Result<&[u8], WireError> {
    if frame.len() >= MAX_FRAME {
        return Err(WireError::TooLong);
    }
    let len = cobs_decode(frame)?;
    let body = frame.get(..len).ok_or(WireError::Cobs)?;
    let crc_at = len.checked_sub(4).filter(|&at| at >= 1);
    let crc_at = crc_at.ok_or(WireError::TooShort)?;
    let (checked, crc) = body.split_at_checked(crc_at).ok_or(WireError::TooShort)?;
    let stored = u32::from_le_bytes(crc.try_into().map_err(|_| WireError::TooShort)?);
    if crc32(checked) != stored {
        return Err(WireError::Checksum);
    }
    match checked.split_first() {
        Some((&VERSION, message)) => Ok(message),
        Some((&other, _)) => Err(WireError::UnsupportedVersion(other)),
        None => Err(WireError::TooShort),
    }
}

/// Decodes postcard bytes that must be consumed exactly.
fn decode_exact<'a, T: Deserialize<'a>>(bytes: &'a [u8]) -> Result<T, WireError> {
    match postcard::take_from_bytes(bytes) {
        Ok((message, [])) => Ok(message),
        _ => Err(WireError::Malformed),
    }
}

/// Encodes a request frame into `out`; returns its length.
pub fn encode_request(request: &Request<'_>, out: &mut [u8]) -> Result<usize, WireError> {
    if let Target::Task(text) = request.target {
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

/// Collects bytes into frames: push every received byte; at each delimiter
/// it hands out the frame before it. A frame longer than [`MAX_FRAME`] is
/// dropped whole (reported once, at its delimiter), which resynchronises
/// the receiver on the next frame.
#[derive(Debug, Clone)]
pub struct FrameReader {
    buffer: [u8; MAX_FRAME],
    len: usize,
    overflowed: bool,
}

impl Default for FrameReader {
    fn default() -> Self {
        FrameReader {
            buffer: [0; MAX_FRAME],
            len: 0,
            overflowed: false,
        }
    }
}

impl FrameReader {
    /// An empty reader.
    pub fn new() -> Self {
        Self::default()
    }

    /// Takes one byte. At a delimiter returns the frame before it (without
    /// the delimiter; empty frames, such as a lone delimiter sent to flush a
    /// partial frame, are skipped), or [`WireError::TooLong`] for an
    /// overlong one.
    pub fn push(&mut self, byte: u8) -> Option<Result<&mut [u8], WireError>> {
        if byte != DELIMITER {
            match self.buffer.get_mut(self.len) {
                Some(slot) if !self.overflowed => {
                    *slot = byte;
                    self.len += 1;
                }
                _ => self.overflowed = true,
            }
            return None;
        }
        let (len, overflowed) = (self.len, self.overflowed);
        self.len = 0;
        self.overflowed = false;
        if overflowed {
            return Some(Err(WireError::TooLong));
        }
        if len == 0 {
            return None;
        }
        self.buffer.get_mut(..len).map(Ok)
    }
}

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
    /// The observation does not have the blob's `observation_dim` values.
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

/// The controller a blob's controller section names. The DVF variant holds
/// its observation history inline (no allocator to box it); a server holds
/// one, so the size difference costs nothing.
#[allow(clippy::large_enum_variant)]
enum Active<'m, 'a, 's> {
    Wvf(WvfController<'m, 'a, 's>),
    Dvf(DvfController<'m, 'a, 's>),
}

impl<'m, 'a, 's> Active<'m, 'a, 's> {
    fn of(
        model: &'m crate::Model<'a>,
        scratch: &'s mut [u8],
        reward: DvfReward,
    ) -> crate::Result<Self> {
        Ok(match model.controller() {
            ControllerDesc::Dvf(_) => Active::Dvf(DvfController::new(model, scratch, reward)?),
            _ => Active::Wvf(WvfController::new(model, scratch)?),
        })
    }

    fn controller(&mut self) -> &mut dyn Controller {
        match self {
            Active::Wvf(wvf) => wvf,
            Active::Dvf(dvf) => dvf,
        }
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
    active: Result<Active<'m, 'a, 's>, StepFailure>,
    last: Option<Response>,
}

impl<'m, 'a, 's> Server<'m, 'a, 's> {
    /// A server acting with `model`'s controller in `scratch` (at least
    /// [`Server::required_scratch`] bytes; a DVF values futures with
    /// `reward`). A blob it cannot act with (no controller section, too
    /// little scratch) is reported in every response.
    pub fn new(model: &'m crate::Model<'a>, scratch: &'s mut [u8], reward: DvfReward) -> Self {
        Server {
            model,
            active: Active::of(model, scratch, reward).map_err(StepFailure::from),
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
        let response = match decode_request(frame) {
            Err(error) => Response::failure(0, Status::BadFrame, error.code()),
            Ok(request) => match self.last {
                Some(last) if last.sequence == request.sequence => last,
                _ => {
                    let (mut response, instructions) = measure(&mut || self.respond(&request));
                    response.instructions = instructions;
                    self.last = Some(response);
                    response
                }
            },
        };
        encode_response(&response, out)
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
                action: action.vector,
                instructions: 0,
            },
            Err(failure) => Response::failure(request.sequence, failure.status, failure.detail),
        }
    }

    /// One control step of the controller.
    fn step(&mut self, request: &Request<'_>) -> Result<Action, StepFailure> {
        let active = self.active.as_mut().map_err(|failure| *failure)?;
        let controller = active.controller();
        if request.reset {
            controller.reset();
        }
        match request.target {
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

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn request(target: Target<'_>) -> Request<'_> {
        Request {
            sequence: 7,
            seed: 0x0102_0304_0506_0708,
            observation: Vec::from_slice(&[0.5, -1.0, 0.0, 2.0, 0.25, -0.125]).unwrap(),
            target,
            reset: true,
        }
    }

    fn frame_of(request: &Request<'_>) -> std::vec::Vec<u8> {
        let mut out = [0u8; MAX_FRAME];
        let len = encode_request(request, &mut out).unwrap();
        out[..len].to_vec()
    }

    fn hex(bytes: &[u8]) -> String {
        bytes.iter().map(|b| format!("{b:02x}")).collect()
    }

    /// WIRE.md's example request, byte for byte.
    #[test]
    fn golden_request_bytes() {
        let frame = frame_of(&request(Target::Task("A|!B")));
        assert_eq!(
            hex(&frame),
            "0d0207888e98a8c0e0808101060101023f010380bf01010101010102400103803e01010dbe0104417c2142015a57daf600"
        );
        let mut body = frame[..frame.len() - 1].to_vec();
        assert_eq!(
            decode_request(&mut body).unwrap(),
            request(Target::Task("A|!B"))
        );
    }

    /// WIRE.md's example response, byte for byte.
    #[test]
    fn golden_response_bytes() {
        let response = Response {
            sequence: 7,
            status: Status::Ok,
            detail: 0,
            action_index: 22,
            action: [1.0, 0.0, -1.0],
            instructions: 123_456,
        };
        let mut out = [0u8; MAX_FRAME];
        let len = encode_response(&response, &mut out).unwrap();
        assert_eq!(
            hex(&out[..len]),
            "0302070102160103803f01010101010a80bfc0c407a542eea800"
        );
        let mut body = out[..len - 1].to_vec();
        assert_eq!(decode_response(&mut body).unwrap(), response);
    }

    #[test]
    fn every_single_bit_flip_is_rejected() {
        let frame = frame_of(&request(Target::Goal([0.1, 0.2, 0.3])));
        let body = &frame[..frame.len() - 1];
        for i in 0..body.len() {
            for bit in 0..8 {
                let mut damaged = body.to_vec();
                damaged[i] ^= 1 << bit;
                assert!(decode_request(&mut damaged).is_err(), "byte {i} bit {bit}");
            }
        }
    }

    #[test]
    fn truncated_frames_and_other_versions_are_rejected() {
        let frame = frame_of(&request(Target::Goal([0.1, 0.2, 0.3])));
        let body = &frame[..frame.len() - 1];
        for len in 0..body.len() {
            assert!(decode_request(&mut body[..len].to_vec()).is_err(), "{len}");
        }
        let mut bytes = [0u8; MAX_FRAME];
        bytes[0] = VERSION + 1;
        let message = postcard::to_slice(&request(Target::Goal([0.0; 3])), &mut bytes[1..])
            .unwrap()
            .len();
        let crc = crc32(&bytes[..1 + message]);
        bytes[1 + message..5 + message].copy_from_slice(&crc.to_le_bytes());
        let mut out = [0u8; MAX_FRAME];
        let len = cobs_encode(&bytes[..5 + message], &mut out).unwrap();
        assert_eq!(
            decode_request(&mut out[..len - 1]),
            Err(WireError::UnsupportedVersion(VERSION + 1))
        );
    }

    #[test]
    fn reader_resynchronises_after_garbage_and_overlong_frames() {
        let frame = frame_of(&request(Target::Task("A&B")));
        let mut stream = vec![0x55, 0x13, 0x00];
        stream.extend(std::iter::repeat_n(0x77, MAX_FRAME + 10));
        stream.push(0);
        stream.extend(&frame[3..]);
        stream.extend(&frame);
        let mut reader = FrameReader::new();
        let mut results = std::vec::Vec::new();
        for byte in stream {
            if let Some(frame) = reader.push(byte) {
                results.push(frame.map(|f| decode_request(f).map(|r| r.sequence)));
            }
        }
        assert_eq!(results.len(), 4, "{results:?}");
        assert!(matches!(results[0], Ok(Err(_))));
        assert_eq!(results[1], Err(WireError::TooLong));
        assert!(matches!(results[2], Ok(Err(_))));
        assert_eq!(results[3], Ok(Ok(7)));
    }

    #[test]
    fn long_runs_without_zeros_use_full_blocks() {
        for len in [253, 254, 255, 300] {
            let body: std::vec::Vec<u8> = (0..len).map(|i| (i % 255 + 1) as u8).collect();
            let mut out = [0u8; 2 * MAX_FRAME];
            let n = cobs_encode(&body, &mut out).unwrap();
            assert!(!out[..n - 1].contains(&0));
            let mut frame = out[..n - 1].to_vec();
            let decoded = cobs_decode(&mut frame).unwrap();
            assert_eq!(&frame[..decoded], &body[..]);
        }
    }

    #[test]
    fn overlong_tasks_are_refused() {
        let text = "A|".repeat(60);
        let mut out = [0u8; MAX_FRAME];
        let long = request(Target::Task(&text));
        assert_eq!(encode_request(&long, &mut out), Err(WireError::TooLong));
    }

    proptest! {
        #[test]
        fn decoding_arbitrary_bytes_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
            let _ = decode_request(&mut bytes.clone());
            let _ = decode_response(&mut bytes.clone());
            let mut reader = FrameReader::new();
            for byte in bytes {
                if let Some(Ok(frame)) = reader.push(byte) {
                    let _ = decode_request(frame);
                }
            }
        }

        #[test]
        fn requests_round_trip(
            sequence in any::<u32>(),
            seed in any::<u64>(),
            observation in proptest::collection::vec(-1e3f32..1e3, 0..=MAX_OBSERVATION),
            task in "[A-H|&!() ]{0,40}",
            goal in proptest::array::uniform3(-2.0f32..2.0),
            use_goal in any::<bool>(),
        ) {
            let target = if use_goal { Target::Goal(goal) } else { Target::Task(&task) };
            let request = Request {
                sequence,
                seed,
                observation: Vec::from_slice(&observation).unwrap(),
                target,
                reset: use_goal,
            };
            let frame = frame_of(&request);
            prop_assert!(!frame[..frame.len() - 1].contains(&0));
            let mut body = frame[..frame.len() - 1].to_vec();
            prop_assert_eq!(decode_request(&mut body).unwrap(), request);
        }

        #[test]
        fn a_damaged_byte_is_rejected_or_decodes_to_the_same(
            index in any::<prop::sample::Index>(),
            value in any::<u8>(),
        ) {
            let request = request(Target::Task("(A|B)&!C"));
            let frame = frame_of(&request);
            let mut body = frame[..frame.len() - 1].to_vec();
            let i = index.index(body.len());
            let changed = body[i] != value;
            body[i] = value;
            let decoded = decode_request(&mut body);
            prop_assert!(!changed || decoded.is_err(), "{decoded:?}");
        }
    }
}
