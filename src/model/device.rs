//! The `--device` choice over Burn's backends.
//!
//! `cpu` is burn-flex, Burn's pure-Rust CPU backend with its default SIMD kernels and rayon
//! threads: the fastest correct CPU backend measured for this model (see `benches/model.rs`).
//! `ndarray` (deprecated by Burn) needs this crate's `ndarray` feature, `wgpu` its `wgpu`
//! feature (on by default) and a graphics adapter; Mesa's lavapipe provides one on CPU.

use burn::tensor::Device;
use serde::{Deserialize, Serialize};

/// A compute backend.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum DeviceKind {
    /// burn-flex on the CPU.
    #[default]
    Cpu,
    /// burn-ndarray on the CPU.
    Ndarray,
    /// wgpu on the default graphics adapter (`gpu` is accepted too).
    #[value(alias = "gpu")]
    #[serde(alias = "gpu")]
    Wgpu,
}

/// Why a backend is not available.
#[derive(Debug, thiserror::Error)]
pub enum DeviceError {
    /// The backend was compiled out.
    #[error("the {kind:?} backend needs recoat built with `--features {feature}`")]
    NotCompiled {
        /// The backend asked for.
        kind: DeviceKind,
        /// The cargo feature that provides it.
        feature: &'static str,
    },
    /// wgpu found no adapter.
    #[error(
        "wgpu found no graphics adapter (on a machine without GPU, install Mesa's lavapipe: mesa-vulkan-drivers)"
    )]
    NoAdapter,
}

/// The inference device of `kind`: tensors on it record no gradients, and modules built on it
/// run batch norm and dropout in inference mode.
pub fn device(kind: DeviceKind) -> Result<Device, DeviceError> {
    match kind {
        DeviceKind::Cpu => Ok(Device::flex()),
        DeviceKind::Ndarray => ndarray_device(),
        DeviceKind::Wgpu => wgpu_device(),
    }
}

/// The training device of `kind`: `device(kind)` with automatic differentiation.
pub fn autodiff_device(kind: DeviceKind) -> Result<Device, DeviceError> {
    device(kind).map(Device::autodiff)
}

#[cfg(feature = "ndarray")]
#[allow(deprecated)] // Burn deprecates ndarray in favour of flex; it is here on request.
fn ndarray_device() -> Result<Device, DeviceError> {
    Ok(Device::ndarray())
}

#[cfg(not(feature = "ndarray"))]
fn ndarray_device() -> Result<Device, DeviceError> {
    Err(DeviceError::NotCompiled {
        kind: DeviceKind::Ndarray,
        feature: "ndarray",
    })
}

#[cfg(feature = "wgpu")]
fn wgpu_device() -> Result<Device, DeviceError> {
    use burn::tensor::DeviceType;
    // Enumerating asks wgpu for its adapters; a device made without one would panic on first use.
    Device::enumerate(DeviceType::Wgpu)
        .into_iter()
        .next()
        .ok_or(DeviceError::NoAdapter)
}

#[cfg(not(feature = "wgpu"))]
fn wgpu_device() -> Result<Device, DeviceError> {
    Err(DeviceError::NotCompiled {
        kind: DeviceKind::Wgpu,
        feature: "wgpu",
    })
}
