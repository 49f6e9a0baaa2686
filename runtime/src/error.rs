//! The runtime's one error type.

use core::fmt;

/// Result with the runtime's [`Error`].
pub type Result<T> = core::result::Result<T, Error>;

/// The part of a model blob an error is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Section {
    /// The 16-byte header (magic, version, length, checksum).
    Header,
    /// The postcard-encoded payload as a whole.
    Payload,
    /// The metadata record.
    Metadata,
    /// The DDIM sampler's (abar_t, abar_prev) pairs.
    Schedule,
    /// The discrete action table.
    Actions,
    /// The goal set.
    Goals,
    /// The region table.
    Regions,
    /// The network at this index (its buffers, inputs and outputs).
    Network(u8),
    /// The controller description (which networks act, and how).
    Controller,
    /// The operation `op` of the network `network`.
    Op {
        /// Index of the network in the blob.
        network: u8,
        /// Index of the operation in the network's op sequence.
        op: u16,
    },
}

/// Why a decodable blob is still not a valid model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Invalid {
    /// A buffer index points past the network's buffer list.
    NoSuchBuffer {
        /// The index found in the blob.
        buffer: u8,
    },
    /// A buffer holds the wrong element type (f32 where int8 is needed or back).
    WrongElementType {
        /// The buffer in question.
        buffer: u8,
    },
    /// Two lengths that must agree do not.
    LengthMismatch {
        /// The length the other parts imply.
        expected: usize,
        /// The length found.
        found: usize,
    },
    /// An operation reads and writes the same buffer where it may not.
    Aliasing {
        /// The buffer used twice.
        buffer: u8,
    },
    /// A float is NaN or infinite, or outside its allowed range.
    BadValue,
    /// A weight, shift or clamp range lies outside what the arithmetic allows.
    OutOfRange,
    /// The int32 accumulator of a `w8a8` layer could overflow for some input.
    AccumulatorOverflow,
    /// Two entries share one name.
    DuplicateName,
    /// A required list is empty, or a buffer has length zero.
    Empty,
    /// The controller names a network the blob does not have.
    NoSuchNetwork,
    /// A network has fewer inputs or outputs than its role needs.
    MissingPort {
        /// Ports the role needs.
        needed: usize,
        /// Ports the network has.
        found: usize,
    },
    /// A count or value outside the format's capacity for it (`FORMAT.md`, "Capacities").
    OutsideCapacity {
        /// Which capacity.
        capacity: Capacity,
        /// The value in the blob (saturated at `u32::MAX`).
        found: u32,
    },
}

/// A bounded count or value of the format (`FORMAT.md`, "Capacities"). One byte, so that
/// errors stay small on the stack of a microcontroller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Capacity {
    /// `observation_dim` of a controller blob.
    ObservationDim,
    /// `goal_dim` of a controller blob.
    GoalDim,
    /// `action_dim` of a controller blob.
    ActionDim,
    /// The action table's length.
    Actions,
    /// The WVF goal set's length.
    Goals,
    /// A DVF schedule's training timestep.
    Timestep,
    /// A DVF's samples per action (N).
    Samples,
    /// A DVF's behaviour goals per task.
    BehaviourGoals,
    /// A DVF's context length (L).
    Context,
}

impl Capacity {
    /// The field's name in words.
    pub fn name(self) -> &'static str {
        match self {
            Capacity::ObservationDim => "observation_dim",
            Capacity::GoalDim => "goal_dim",
            Capacity::ActionDim => "action_dim",
            Capacity::Actions => "the action table's length",
            Capacity::Goals => "the goal set's length",
            Capacity::Timestep => "a schedule timestep",
            Capacity::Samples => "samples",
            Capacity::BehaviourGoals => "behaviour_goals",
            Capacity::Context => "context",
        }
    }

    /// The smallest and the largest value the format allows.
    pub fn range(self) -> (usize, usize) {
        use crate::format::{
            MAX_ACTIONS, MAX_ACTION_DIM, MAX_BEHAVIOUR_GOALS, MAX_CONTEXT, MAX_GOALS, MAX_GOAL_DIM,
            MAX_OBSERVATION_DIM, MAX_SAMPLES, MAX_TIMESTEPS,
        };
        match self {
            Capacity::ObservationDim => (1, MAX_OBSERVATION_DIM),
            Capacity::GoalDim => (1, MAX_GOAL_DIM),
            Capacity::ActionDim => (1, MAX_ACTION_DIM),
            Capacity::Actions => (1, MAX_ACTIONS),
            Capacity::Goals => (0, MAX_GOALS),
            Capacity::Timestep => (0, MAX_TIMESTEPS - 1),
            Capacity::Samples => (1, MAX_SAMPLES),
            Capacity::BehaviourGoals => (1, MAX_BEHAVIOUR_GOALS),
            Capacity::Context => (0, MAX_CONTEXT),
        }
    }
}

/// Everything that can go wrong in the runtime.
///
/// Loading ([`crate::Model::from_bytes`]) reports every problem of a blob; after
/// a successful load only the caller's inputs (wrong length, NaN, infinity),
/// the caller's scratch buffer or a wrong name can give an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Error {
    /// The blob is shorter than its header says or than a header.
    Truncated {
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        found: usize,
    },
    /// The blob is longer than its header says.
    TrailingBytes {
        /// Bytes the header accounts for.
        expected: usize,
        /// Bytes given.
        found: usize,
    },
    /// The first four bytes are not the model-blob magic `MVBL`.
    BadMagic {
        /// The four bytes found.
        found: [u8; 4],
    },
    /// The blob's format version is not the one this runtime reads.
    UnsupportedVersion {
        /// Version in the blob.
        found: u16,
        /// Version this runtime reads.
        supported: u16,
    },
    /// The payload's CRC-32 differs from the header's: the blob is damaged.
    ChecksumMismatch {
        /// CRC-32 stored in the header.
        stored: u32,
        /// CRC-32 of the payload as read.
        computed: u32,
    },
    /// The payload could not be decoded, or holds more entries than this
    /// runtime's fixed capacities (see [`crate::format`]).
    Malformed {
        /// Where decoding stopped.
        section: Section,
    },
    /// The payload decodes but is not a consistent model.
    Invalid {
        /// Where the inconsistency is.
        section: Section,
        /// What is wrong.
        reason: Invalid,
    },
    /// The model has no network of the requested name.
    NoSuchNetwork,
    /// An input or output index past the network's list.
    NoSuchPort {
        /// The index asked for.
        index: usize,
        /// How many the network has.
        count: usize,
    },
    /// A slice handed to the runtime has the wrong length.
    WrongLength {
        /// Length the network needs.
        expected: usize,
        /// Length given.
        found: usize,
    },
    /// An op range past the network's op sequence.
    NoSuchOps {
        /// End of the range asked for.
        end: usize,
        /// Ops in the network.
        count: usize,
    },
    /// The scratch buffer is smaller than the network needs.
    ScratchTooSmall {
        /// Bytes needed (see `Network::scratch_len`).
        needed: usize,
        /// Bytes given.
        available: usize,
    },
    /// An input value is NaN or infinite.
    NonFiniteInput {
        /// Position of the value in the input slice.
        position: usize,
    },
    /// An input value is finite but so far outside the model's range that normalising it
    /// overflows f32.
    InputOutOfRange {
        /// Position of the value in the input slice.
        position: usize,
    },
    /// A computed output is NaN or infinite (the inputs drove the network out
    /// of the f32 range).
    NonFiniteOutput {
        /// Position of the value in the output.
        position: usize,
    },
    /// The model's controller section is not the kind asked for (or none).
    ControllerMismatch,
    /// The task names a region the model has no WVF head for.
    UnknownRegion {
        /// The region's name.
        name: char,
    },
    /// The task uses NOT, and the WVF lacks the SUP or INF head it needs.
    NoBounds,
    /// The model cannot act on this objective: a goal for a WVF without a
    /// `Reach` head, a task for a WVF without a goal set, or a learned reward
    /// without a reward network or without a goal.
    UnsupportedObjective,
}

impl fmt::Display for Section {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Section::Header => f.write_str("header"),
            Section::Payload => f.write_str("payload"),
            Section::Metadata => f.write_str("metadata"),
            Section::Schedule => f.write_str("sampler schedule"),
            Section::Actions => f.write_str("action table"),
            Section::Goals => f.write_str("goal set"),
            Section::Regions => f.write_str("region table"),
            Section::Controller => f.write_str("controller"),
            Section::Network(n) => write!(f, "network {n}"),
            Section::Op { network, op } => write!(f, "network {network}, op {op}"),
        }
    }
}

impl fmt::Display for Invalid {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Invalid::NoSuchBuffer { buffer } => write!(f, "buffer {buffer} does not exist"),
            Invalid::WrongElementType { buffer } => {
                write!(f, "buffer {buffer} has the wrong element type")
            }
            Invalid::LengthMismatch { expected, found } => {
                write!(f, "length {found} where {expected} is needed")
            }
            Invalid::Aliasing { buffer } => {
                write!(f, "buffer {buffer} is both read and written")
            }
            Invalid::BadValue => f.write_str("a value is NaN, infinite or out of its range"),
            Invalid::OutOfRange => f.write_str("a weight, shift or clamp is out of range"),
            Invalid::AccumulatorOverflow => f.write_str(
                "the int32 accumulator could overflow (too many inputs or too large a bias)",
            ),
            Invalid::DuplicateName => f.write_str("two entries share a name"),
            Invalid::Empty => f.write_str("an entry is empty"),
            Invalid::NoSuchNetwork => f.write_str("it names a network the blob does not have"),
            Invalid::MissingPort { needed, found } => {
                write!(
                    f,
                    "a network has {found} ports where its role needs {needed}"
                )
            }
            Invalid::OutsideCapacity { capacity, found } => {
                let (min, max) = capacity.range();
                write!(
                    f,
                    "{} is {found}; the format allows {min} to {max}",
                    capacity.name()
                )
            }
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Truncated { needed, found } => write!(
                f,
                "model blob truncated: {found} bytes, {needed} needed; copy the whole file again"
            ),
            Error::TrailingBytes { expected, found } => write!(
                f,
                "model blob has {found} bytes, its header accounts for {expected}; pass exactly the blob"
            ),
            Error::BadMagic { found } => write!(
                f,
                "not a microvalue model blob (magic {found:02x?}, expected \"MVBL\"); pass a file written by microvalue-export"
            ),
            Error::UnsupportedVersion { found, supported } => write!(
                f,
                "model blob format version {found}, this runtime reads version {supported}; re-export the model with a matching microvalue-export"
            ),
            Error::ChecksumMismatch { stored, computed } => write!(
                f,
                "model blob damaged: CRC-32 {computed:08x}, header says {stored:08x}; copy or flash the file again"
            ),
            Error::Malformed { section } => write!(
                f,
                "model blob {section} cannot be decoded or exceeds this runtime's capacities; re-export it with a matching microvalue-export"
            ),
            Error::Invalid { section, reason } => write!(
                f,
                "model blob {section} is inconsistent: {reason}; re-export the model"
            ),
            Error::NoSuchNetwork => f.write_str(
                "the model has no network of that name; list the names with Model::networks",
            ),
            Error::NoSuchPort { index, count } => write!(
                f,
                "port {index} asked for, the network has {count}; use an index below {count}"
            ),
            Error::WrongLength { expected, found } => write!(
                f,
                "slice of length {found}, the network needs {expected}"
            ),
            Error::NoSuchOps { end, count } => write!(
                f,
                "ops up to {end} asked for, the network has {count}"
            ),
            Error::ScratchTooSmall { needed, available } => write!(
                f,
                "scratch buffer of {available} bytes, the network needs {needed}; give a larger one"
            ),
            Error::NonFiniteInput { position } => write!(
                f,
                "input value {position} is NaN or infinite; pass finite values"
            ),
            Error::InputOutOfRange { position } => write!(
                f,
                "input value {position} is outside the model's range: normalised, it overflows f32"
            ),
            Error::NonFiniteOutput { position } => write!(
                f,
                "output value {position} is NaN or infinite: the inputs are far outside the trained range"
            ),
            Error::ControllerMismatch => f.write_str(
                "the model's controller section is not of this kind; check Model::controller",
            ),
            Error::UnknownRegion { name } => write!(
                f,
                "the task names region {name}, which this model has no WVF head for"
            ),
            Error::NoBounds => f.write_str(
                "the task uses NOT, which needs the SUP and INF heads this WVF lacks",
            ),
            Error::UnsupportedObjective => f.write_str(
                "this model cannot act on that objective (a goal needs a Reach head, a task a goal set, a learned reward a reward network and a goal)",
            ),
        }
    }
}

impl core::error::Error for Error {}
