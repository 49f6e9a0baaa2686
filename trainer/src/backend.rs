//! Which burn device the trainer computes on.
//!
//! The default is burn's pure-Rust `flex` CPU backend (SIMD kernels, rayon threads). With the
//! cargo feature `cuda` the trainer runs on the first CUDA GPU instead.
use burn::tensor::Device;

/// The device training runs on, with autodiff enabled.
pub fn training_device() -> Device {
    #[cfg(feature = "cuda")]
    let device = Device::cuda(0);
    #[cfg(not(feature = "cuda"))]
    let device = Device::flex();
    device.autodiff()
}

/// Name of the compute backend compiled in, for manifests and reports.
pub fn backend_name() -> &'static str {
    if cfg!(feature = "cuda") {
        "burn-cuda"
    } else {
        "burn-flex"
    }
}
