//! C ABI over the microvalue runtime, for C firmware.
//!
//! The library allocates nothing: a loaded model lives in storage the caller
//! provides ([`mv_model_storage_size`] bytes), borrows the blob (which must stay
//! in place while the model is used), and every network runs in a scratch
//! buffer the caller provides ([`mv_model_scratch_size`] bytes). Every function
//! returns an [`MvStatus`]; [`mv_status_message`] gives its text. The header
//! `include/microvalue.h` is generated from this file by cbindgen.
//!
//! [`mv_act`] runs the blob's controller (WVF or DVF) for one observation and
//! a goal or a task text; [`mv_network_run`] runs any one network.
#![cfg_attr(target_os = "none", no_std)]
#![deny(missing_docs)]
#![deny(unsafe_op_in_unsafe_fn, clippy::undocumented_unsafe_blocks)]

use core::ffi::{c_char, CStr};
use core::mem::{align_of, size_of};

use microvalue_runtime::control::{required_scratch, BlobController, DvfReward, Objective};
use microvalue_runtime::format::ControllerDesc;
use microvalue_runtime::task::TaskExpr;
use microvalue_runtime::{Error, Model};

/// A loaded model (opaque to C), placed in caller storage by [`mv_model_load`].
pub struct MvModel {
    model: Model<'static>,
}

/// What a call did: `MV_STATUS_OK`, or why it failed.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MvStatus {
    /// Success.
    Ok = 0,
    /// A pointer argument was null.
    NullPointer = 1,
    /// The model storage is smaller than `mv_model_storage_size()`.
    StorageTooSmall = 2,
    /// The network name or task text is not UTF-8.
    BadName = 3,
    /// The task text does not parse as a task expression.
    BadTask = 4,
    /// Neither or both of a goal and a task were given, or an unknown reward.
    BadObjective = 5,
    /// The blob is shorter than its header says.
    Truncated = 10,
    /// The blob is longer than its header says.
    TrailingBytes = 11,
    /// The blob does not start with the model-blob magic.
    BadMagic = 12,
    /// The blob's format version is not the one this runtime reads.
    UnsupportedVersion = 13,
    /// The blob's checksum does not match: it is damaged.
    ChecksumMismatch = 14,
    /// The blob could not be decoded or exceeds the runtime's capacities.
    Malformed = 15,
    /// The blob decodes but is not a consistent model.
    Invalid = 16,
    /// The model has no network of that name.
    NoSuchNetwork = 20,
    /// An input or output index past the network's list.
    NoSuchPort = 21,
    /// A buffer has the wrong length for the network.
    WrongLength = 22,
    /// The scratch buffer is smaller than the network needs.
    ScratchTooSmall = 23,
    /// An input value is NaN or infinite.
    NonFiniteInput = 24,
    /// A computed output is NaN or infinite.
    NonFiniteOutput = 25,
    /// The blob's controller section does not fit the call.
    ControllerMismatch = 26,
    /// The task names a region the blob does not have.
    UnknownRegion = 27,
    /// The controller lacks the bounds (SUP/INF heads) the task's negation needs.
    NoBounds = 28,
    /// The controller cannot pursue this kind of objective.
    UnsupportedObjective = 29,
    /// An input value is finite but overflows f32 when normalised.
    InputOutOfRange = 30,
    /// Any other runtime error (op ranges, controller descriptions).
    Other = 99,
}

impl From<&Error> for MvStatus {
    fn from(error: &Error) -> Self {
        match error {
            Error::Truncated { .. } => Self::Truncated,
            Error::TrailingBytes { .. } => Self::TrailingBytes,
            Error::BadMagic { .. } => Self::BadMagic,
            Error::UnsupportedVersion { .. } => Self::UnsupportedVersion,
            Error::ChecksumMismatch { .. } => Self::ChecksumMismatch,
            Error::Malformed { .. } => Self::Malformed,
            Error::Invalid { .. } => Self::Invalid,
            Error::NoSuchNetwork => Self::NoSuchNetwork,
            Error::NoSuchPort { .. } => Self::NoSuchPort,
            Error::WrongLength { .. } => Self::WrongLength,
            Error::ScratchTooSmall { .. } => Self::ScratchTooSmall,
            Error::NonFiniteInput { .. } => Self::NonFiniteInput,
            Error::NonFiniteOutput { .. } => Self::NonFiniteOutput,
            Error::ControllerMismatch => Self::ControllerMismatch,
            Error::UnknownRegion { .. } => Self::UnknownRegion,
            Error::NoBounds => Self::NoBounds,
            Error::UnsupportedObjective => Self::UnsupportedObjective,
            Error::InputOutOfRange { .. } => Self::InputOutOfRange,
            _ => Self::Other,
        }
    }
}

/// The message of status `code` (any integer; unknown codes get a message
/// saying so), a static NUL-terminated string.
#[no_mangle]
pub extern "C" fn mv_status_message(code: i32) -> *const c_char {
    let message: &'static CStr = match code {
        0 => c"ok",
        1 => c"a pointer argument is null",
        2 => c"model storage is smaller than mv_model_storage_size()",
        3 => c"network name or task text is not UTF-8",
        4 => c"task text is not a task expression",
        5 => c"give exactly one of a goal and a task, and a known MvReward",
        10 => c"blob is truncated",
        11 => c"blob is longer than its header says",
        12 => c"not a model blob (bad magic)",
        13 => c"unsupported blob format version",
        14 => c"blob checksum mismatch: the blob is damaged",
        15 => c"blob payload is malformed or exceeds the runtime's capacities",
        16 => c"blob is not a consistent model",
        20 => c"no network of that name",
        21 => c"no input or output of that index",
        22 => c"buffer length does not match the network",
        23 => c"scratch buffer is smaller than mv_model_scratch_size()",
        24 => c"input value is NaN or infinite",
        25 => c"computed output is NaN or infinite",
        26 => c"the blob's controller does not fit the call",
        27 => c"the task names a region the blob does not have",
        28 => c"the controller lacks the bounds a negated task needs",
        29 => c"the controller cannot pursue this objective",
        30 => c"input value overflows f32 when normalised",
        99 => c"runtime error",
        _ => c"unknown status code",
    };
    message.as_ptr()
}

/// Bytes of storage [`mv_model_load`] needs, alignment slack included.
#[no_mangle]
pub extern "C" fn mv_model_storage_size() -> usize {
    size_of::<MvModel>() + align_of::<MvModel>() - 1
}

/// Checks the blob and places a model over it in `storage`; on success
/// `*model` points at it. The blob must stay unchanged and in place while
/// the model is used; the model needs no freeing (it owns no memory).
///
/// # Safety
/// `blob` must point at `blob_len` readable bytes, `storage` at `storage_len`
/// writable bytes, and `model` at a writable pointer; the blob and the storage
/// must outlive every use of `*model`.
#[no_mangle]
pub unsafe extern "C" fn mv_model_load(
    blob: *const u8,
    blob_len: usize,
    storage: *mut u8,
    storage_len: usize,
    model: *mut *const MvModel,
) -> MvStatus {
    if blob.is_null() || storage.is_null() || model.is_null() {
        return MvStatus::NullPointer;
    }
    if storage_len < mv_model_storage_size() {
        return MvStatus::StorageTooSmall;
    }
    // SAFETY: the caller guarantees `blob_len` readable bytes that outlive
    // the model, so borrowing them for the model's whole life is sound.
    let bytes: &'static [u8] = unsafe { core::slice::from_raw_parts(blob, blob_len) };
    let loaded = match Model::from_bytes(bytes) {
        Ok(loaded) => loaded,
        Err(error) => return MvStatus::from(&error),
    };
    let offset = storage.align_offset(align_of::<MvModel>());
    if offset > storage_len - size_of::<MvModel>() {
        return MvStatus::StorageTooSmall;
    }
    // SAFETY: `offset + size_of::<MvModel>() <= storage_len` (checked above),
    // so the aligned slot lies inside the caller's writable storage.
    let slot = unsafe { storage.add(offset) }.cast::<MvModel>();
    // SAFETY: `slot` is aligned for MvModel and writable; `model` is a
    // writable pointer (caller's contract).
    unsafe {
        slot.write(MvModel { model: loaded });
        model.write(slot);
    }
    MvStatus::Ok
}

/// Bytes of scratch every network of the model runs in.
///
/// # Safety
/// `model` must be null or a model from [`mv_model_load`] still in place.
#[no_mangle]
pub unsafe extern "C" fn mv_model_scratch_size(model: *const MvModel) -> usize {
    // SAFETY: null or a live model (caller's contract).
    match unsafe { model.as_ref() } {
        Some(model) => model.model.scratch_len(),
        None => 0,
    }
}

/// Runs network `name` on `input` (its input 0) and copies its output
/// `output_index` into `output`, whose length must match.
///
/// # Safety
/// `model` must be a model from [`mv_model_load`] still in place, `name` a
/// NUL-terminated string, `input` `input_len` readable floats, `scratch`
/// `scratch_len` writable bytes and `output` `output_len` writable floats.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn mv_network_run(
    model: *const MvModel,
    name: *const c_char,
    input: *const f32,
    input_len: usize,
    scratch: *mut u8,
    scratch_len: usize,
    output_index: usize,
    output: *mut f32,
    output_len: usize,
) -> MvStatus {
    if model.is_null() || name.is_null() || input.is_null() || scratch.is_null() || output.is_null()
    {
        return MvStatus::NullPointer;
    }
    // SAFETY: all pointers are non-null and, by the caller's contract, valid
    // for the lengths given; the slices do not outlive this call.
    let (model, name, input, scratch, output) = unsafe {
        (
            &*model,
            CStr::from_ptr(name),
            core::slice::from_raw_parts(input, input_len),
            core::slice::from_raw_parts_mut(scratch, scratch_len),
            core::slice::from_raw_parts_mut(output, output_len),
        )
    };
    let Ok(name) = name.to_str() else {
        return MvStatus::BadName;
    };
    match run(&model.model, name, input, scratch, output_index, output) {
        Ok(()) => MvStatus::Ok,
        Err(error) => MvStatus::from(&error),
    }
}

/// Which reward a DVF controller values its sampled futures with
/// (a WVF controller ignores it).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MvReward {
    /// Minus the distance to the goal or to the task's nearest region centre.
    Dense = 0,
    /// 0 within the model's success distance of the goal, else -1; task: 1 inside an
    /// accepted region.
    Sparse = 1,
    /// The blob's learned reward network (goals only).
    Learned = 2,
}

/// Most components of an action ([`MvAction::vector`]).
pub const MV_MAX_ACTION_DIM: usize = 8;

const _: () = assert!(MV_MAX_ACTION_DIM == microvalue_runtime::format::MAX_ACTION_DIM);

/// The action a controller chose.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MvAction {
    /// Index in the blob's action table.
    pub index: usize,
    /// The table's entry: its first `vector_len` values; the rest are 0.
    pub vector: [f32; MV_MAX_ACTION_DIM],
    /// How many values of `vector` the entry has: the model's action width.
    pub vector_len: usize,
    /// The value the choice maximised.
    pub value: f32,
}

/// The widths of a model's vectors, as [`mv_model_widths`] reports them.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MvWidths {
    /// Values per observation.
    pub observation: usize,
    /// Values per goal (the `goal` of [`mv_act`]).
    pub goal: usize,
    /// Values per action ([`MvAction::vector_len`]).
    pub action: usize,
}

/// The observation, goal and action widths of `model` (all 0 when it is null).
///
/// # Safety
/// `model` must be null or a model from [`mv_model_load`] still in place.
#[no_mangle]
pub unsafe extern "C" fn mv_model_widths(model: *const MvModel) -> MvWidths {
    // SAFETY: null or a live model (caller's contract).
    match unsafe { model.as_ref() } {
        Some(model) => {
            let meta = model.model.metadata();
            MvWidths {
                observation: usize::from(meta.observation_dim),
                goal: usize::from(meta.goal_dim),
                action: usize::from(meta.action_dim),
            }
        }
        None => MvWidths {
            observation: 0,
            goal: 0,
            action: 0,
        },
    }
}

/// Bytes of scratch [`mv_act`] needs for the model's controller (0 when the
/// model is null or has no controller).
///
/// # Safety
/// `model` must be null or a model from [`mv_model_load`] still in place.
#[no_mangle]
pub unsafe extern "C" fn mv_act_scratch_size(model: *const MvModel) -> usize {
    // SAFETY: null or a live model (caller's contract).
    match unsafe { model.as_ref() } {
        Some(model) => required_scratch(&model.model).unwrap_or(0),
        None => 0,
    }
}

/// How many observations the model's controller reads per step: `L + 1` for
/// a DVF whose condition spans the last `L` observations, 1 for a WVF, 0
/// when the model is null or has no controller. Size the history given to
/// [`mv_act`] with it.
///
/// # Safety
/// `model` must be null or a model from [`mv_model_load`] still in place.
#[no_mangle]
pub unsafe extern "C" fn mv_history_length(model: *const MvModel) -> usize {
    // SAFETY: null or a live model (caller's contract).
    match unsafe { model.as_ref() }.map(|m| m.model.controller()) {
        Some(ControllerDesc::Dvf(dvf)) => usize::from(dvf.context) + 1,
        Some(ControllerDesc::Wvf(_)) => 1,
        Some(ControllerDesc::None) | None => 0,
    }
}

/// The action of the model's controller after `observations` and for
/// exactly one of `goal` (the model's goal width of floats, [`mv_model_widths`]) and `task` (a
/// NUL-terminated task expression such as `"A|B"`); `seed` seeds a DVF's
/// noise, so one call is a pure function of its arguments; `reward` is an
/// [`MvReward`] value.
///
/// `observations` holds the episode's last observations, oldest first and
/// the current one last, 1 to [`mv_history_length`] of them (a longer
/// history is cut, a shorter one is padded with its oldest observation, as
/// at an episode's start); a WVF reads only the current one. The caller
/// keeps the history, so the library holds no state between calls.
///
/// # Safety
/// `model` must be a model from [`mv_model_load`] still in place,
/// `observations` `observations_len` readable floats, `goal` null or
/// `mv_model_widths(model).goal` readable floats, `task` null or a NUL-terminated string, `scratch`
/// `scratch_len` writable bytes and `action` a writable [`MvAction`].
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn mv_act(
    model: *const MvModel,
    observations: *const f32,
    observations_len: usize,
    goal: *const f32,
    task: *const c_char,
    seed: u64,
    reward: u32,
    scratch: *mut u8,
    scratch_len: usize,
    action: *mut MvAction,
) -> MvStatus {
    if model.is_null() || observations.is_null() || scratch.is_null() || action.is_null() {
        return MvStatus::NullPointer;
    }
    // SAFETY: the pointers are non-null and, by the caller's contract, valid
    // for the lengths given; the borrows end with this call.
    let (model, observations, scratch) = unsafe {
        (
            &*model,
            core::slice::from_raw_parts(observations, observations_len),
            core::slice::from_raw_parts_mut(scratch, scratch_len),
        )
    };
    // A blob without a controller cannot act; refused before the goal is read, so that no
    // goal slice is formed over a width the blob does not use.
    if matches!(model.model.controller(), ControllerDesc::None) {
        return MvStatus::from(&Error::ControllerMismatch);
    }
    let parsed;
    let goal_dim = usize::from(model.model.metadata().goal_dim);
    let objective = match (goal.is_null(), task.is_null()) {
        // SAFETY: a non-null goal points at `goal_dim` readable floats (contract).
        (false, true) => Objective::Goal(unsafe { core::slice::from_raw_parts(goal, goal_dim) }),
        (true, false) => {
            // SAFETY: a non-null task is NUL-terminated (contract).
            let Ok(text) = unsafe { CStr::from_ptr(task) }.to_str() else {
                return MvStatus::BadName;
            };
            let Ok(expr) = TaskExpr::parse(text) else {
                return MvStatus::BadTask;
            };
            parsed = expr;
            Objective::Task(&parsed)
        }
        _ => return MvStatus::BadObjective,
    };
    // An integer, not the enum: C may pass any value, and an out-of-range
    // enum would be undefined behaviour on the Rust side.
    let reward = match reward {
        r if r == MvReward::Dense as u32 => DvfReward::Dense,
        r if r == MvReward::Sparse as u32 => DvfReward::Sparse,
        r if r == MvReward::Learned as u32 => DvfReward::Learned,
        _ => return MvStatus::BadObjective,
    };
    match act(&model.model, observations, objective, seed, reward, scratch) {
        Ok(chosen) => {
            let mut vector = [0.0; MV_MAX_ACTION_DIM];
            for (slot, value) in vector.iter_mut().zip(chosen.vector.iter()) {
                *slot = *value;
            }
            // SAFETY: `action` is a writable MvAction (contract).
            unsafe {
                action.write(MvAction {
                    index: chosen.index,
                    vector,
                    vector_len: chosen.vector.len(),
                    value: chosen.value,
                });
            }
            MvStatus::Ok
        }
        Err(error) => MvStatus::from(&error),
    }
}

fn act(
    model: &Model<'_>,
    observations: &[f32],
    objective: Objective<'_>,
    seed: u64,
    reward: DvfReward,
    scratch: &mut [u8],
) -> Result<microvalue_runtime::control::Action, Error> {
    BlobController::new(model, scratch, reward)?.act_after(observations, objective, seed)
}

fn run(
    model: &Model<'_>,
    name: &str,
    input: &[f32],
    scratch: &mut [u8],
    output_index: usize,
    output: &mut [f32],
) -> Result<(), Error> {
    let network = model.network(name)?;
    let mut executor = network.executor(scratch)?;
    executor.set_input(0, input)?;
    executor.run()?;
    executor.read_output(output_index, output)
}

#[cfg(target_os = "none")]
#[panic_handler]
fn halt(_: &core::panic::PanicInfo) -> ! {
    // The runtime never panics on any blob or input (its no-panic lints);
    // should it anyway, stopping is all a C host can be offered.
    loop {}
}
