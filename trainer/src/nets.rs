//! The burn helpers every learner shares: a seeded device, tensors from host rows, and
//! networks and optimisers as the bytes of a checkpoint's training state.
use burn::module::Module;
use burn::optim::{AdamConfig, ModuleOptimizer};
use burn::store::ModuleRecord;
use burn::tensor::{Bytes, Device, Tensor, TensorData};

use crate::{Result, TrainerError};
use microvalue_model::checkpoint::TrainState;

/// Held while a learner seeds the device and initialises its networks: the device's generator
/// is shared by every learner in the process, so two learners built at once (tests run in
/// parallel threads) would otherwise interleave their draws and break "same seed, same weights".
static INIT_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The training device seeded with `seed`, and the [`INIT_LOCK`] guard to hold while the
/// learner's networks are initialised.
pub(crate) fn seeded_device(
    seed: u64,
) -> (burn::tensor::Device, std::sync::MutexGuard<'static, ()>) {
    let init = INIT_LOCK
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let device = crate::backend::training_device();
    device.seed(seed);
    (device, init)
}

/// Draws the initial weights of `nets` now. burn initialises parameters lazily, on first use,
/// which would be outside [`INIT_LOCK`].
pub(crate) fn initialise(nets: &[&crate::mlp::Mlp]) {
    for net in nets {
        let _ = net.to_dense();
    }
}

/// A `[rows, cols]` tensor from row-major host values.
pub(crate) fn tensor2(values: Vec<f32>, rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(values, [rows, cols]), device)
}

pub(crate) fn module_bytes<M: Module + Clone>(module: &M) -> Result<Vec<u8>> {
    let bytes = module
        .clone()
        .into_record()
        .into_bytes()
        .map_err(|e| TrainerError::Record(e.to_string()))?;
    Ok(bytes.to_vec())
}

pub(crate) fn load_module<M: Module>(module: M, bytes: &[u8]) -> Result<M> {
    let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(bytes.to_vec()))
        .map_err(|e| TrainerError::Record(e.to_string()))?;
    module
        .try_load_record(record)
        .map_err(|e| TrainerError::Record(e.to_string()))
}

pub(crate) fn optimiser_bytes(optimiser: &ModuleOptimizer) -> Result<Vec<u8>> {
    let bytes = optimiser
        .into_bytes()
        .map_err(|e| TrainerError::Record(e.to_string()))?;
    Ok(bytes.to_vec())
}

/// An Adam optimiser (the trainer's only kind) with the state saved in `bytes`.
pub(crate) fn load_optimiser(bytes: &[u8]) -> Result<ModuleOptimizer> {
    AdamConfig::new()
        .init()
        .from_bytes(Bytes::from_bytes_vec(bytes.to_vec()))
        .map_err(|e| TrainerError::Record(e.to_string()))
}

pub(crate) fn state_blob<'a>(state: &'a TrainState, name: &str) -> Result<&'a [u8]> {
    state
        .iter()
        .find(|(n, _)| n == name)
        .map(|(_, b)| b.as_slice())
        .ok_or_else(|| TrainerError::Record(format!("training state has no {name:?}")))
}
