//! The `--device` choice over Burn's backends: `auto`, `cpu`, `ndarray`, `libtorch`, `wgpu[:N]`
//! (alias `gpu[:N]`) and `cuda[:N]`, one device or a comma-separated list of them
//! (`cuda:0,cuda:1`), and the listing `recoat devices` prints.
//!
//! `auto` is the first hardware GPU (CUDA, then wgpu), else the CPU: never a software rasteriser
//! such as Mesa's llvmpipe, which wgpu offers on a machine without GPU and which runs the paper
//! network far slower than the CPU backend (name `wgpu` to use it anyway).
//!
//! `cpu` is burn-flex, Burn's pure-Rust CPU backend with its default SIMD kernels and rayon
//! threads: the fastest correct CPU backend measured for this model (see `benches/model.rs`).
//! `ndarray` (deprecated by Burn) needs this crate's `ndarray` feature, `wgpu` its `wgpu`
//! feature (on by default) and a graphics adapter (Mesa's lavapipe provides one on CPU), `cuda`
//! its `cuda` feature and an NVIDIA driver at run time (the driver library is loaded
//! dynamically, so the feature builds on a machine without CUDA). `libtorch` is Burn's LibTorch
//! backend on the CPU: PyTorch's own kernels under Burn's autodiff (its `libtorch` feature links
//! the libtorch of a pip-installed PyTorch: docs/devices.md; its speed beside flex's is in
//! docs/benchmarks.md).

use burn::tensor::Device;
#[cfg(any(feature = "wgpu", feature = "cuda"))]
use burn::tensor::DeviceType;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// A compute backend.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum DeviceKind {
    /// The first hardware GPU, else the CPU ([`resolve`]).
    Auto,
    /// burn-flex on the CPU.
    #[default]
    Cpu,
    /// burn-ndarray on the CPU.
    Ndarray,
    /// Burn's LibTorch backend on the CPU.
    LibTorch,
    /// wgpu on a graphics adapter (`gpu` is accepted too).
    Wgpu,
    /// Burn's CUDA backend on an NVIDIA GPU.
    Cuda,
}

impl DeviceKind {
    /// The name used on the command line and in configs.
    pub fn name(self) -> &'static str {
        match self {
            DeviceKind::Auto => "auto",
            DeviceKind::Cpu => "cpu",
            DeviceKind::Ndarray => "ndarray",
            DeviceKind::LibTorch => "libtorch",
            DeviceKind::Wgpu => "wgpu",
            DeviceKind::Cuda => "cuda",
        }
    }

    /// Whether the backend has more than one device, so that `:N` means something.
    fn indexed(self) -> bool {
        matches!(self, DeviceKind::Wgpu | DeviceKind::Cuda)
    }
}

/// One device: a backend and, for wgpu and CUDA, which of its devices (the first if `None`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct DeviceSpec {
    pub kind: DeviceKind,
    pub index: Option<usize>,
}

impl From<DeviceKind> for DeviceSpec {
    fn from(kind: DeviceKind) -> Self {
        Self { kind, index: None }
    }
}

impl fmt::Display for DeviceSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.index {
            Some(index) => write!(f, "{}:{index}", self.kind.name()),
            None => f.write_str(self.kind.name()),
        }
    }
}

impl FromStr for DeviceSpec {
    type Err = DeviceError;

    fn from_str(text: &str) -> Result<Self, DeviceError> {
        let bad = |reason: &str| DeviceError::Parse {
            text: text.to_string(),
            reason: reason.to_string(),
        };
        let (name, index) = match text.trim().split_once(':') {
            Some((name, index)) => (name, Some(index)),
            None => (text.trim(), None),
        };
        let kind = match name {
            "auto" => DeviceKind::Auto,
            "cpu" => DeviceKind::Cpu,
            "ndarray" => DeviceKind::Ndarray,
            "libtorch" => DeviceKind::LibTorch,
            "wgpu" | "gpu" => DeviceKind::Wgpu,
            "cuda" => DeviceKind::Cuda,
            _ => {
                return Err(bad(
                    "expected auto, cpu, ndarray, libtorch, wgpu[:N], gpu[:N] or cuda[:N]",
                ));
            }
        };
        let index = match index {
            None => None,
            Some(_) if !kind.indexed() => {
                return Err(bad(&format!("{} has a single device: give no index", name)));
            }
            Some(index) => Some(
                index
                    .parse::<usize>()
                    .map_err(|_| bad("the index after `:` must be a whole number"))?,
            ),
        };
        Ok(Self { kind, index })
    }
}

impl Serialize for DeviceSpec {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for DeviceSpec {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let text = String::deserialize(deserializer)?;
        text.parse().map_err(serde::de::Error::custom)
    }
}

/// The devices of a run, one replica per entry (`cpu`, `cuda:0,cuda:1`); never empty.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DeviceList(Vec<DeviceSpec>);

impl DeviceList {
    pub fn specs(&self) -> &[DeviceSpec] {
        &self.0
    }

    /// The device that holds the model, the optimiser and validation: the first one.
    pub fn main(&self) -> DeviceSpec {
        self.0[0]
    }

    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// Never true: a list holds at least one device.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

impl Default for DeviceList {
    fn default() -> Self {
        DeviceKind::Cpu.into()
    }
}

impl From<DeviceKind> for DeviceList {
    fn from(kind: DeviceKind) -> Self {
        Self(vec![kind.into()])
    }
}

impl From<DeviceSpec> for DeviceList {
    fn from(spec: DeviceSpec) -> Self {
        Self(vec![spec])
    }
}

impl fmt::Display for DeviceList {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, spec) in self.0.iter().enumerate() {
            if i > 0 {
                f.write_str(",")?;
            }
            write!(f, "{spec}")?;
        }
        Ok(())
    }
}

impl FromStr for DeviceList {
    type Err = DeviceError;

    fn from_str(text: &str) -> Result<Self, DeviceError> {
        let specs = text
            .split(',')
            .map(str::parse)
            .collect::<Result<Vec<DeviceSpec>, _>>()?;
        if specs.len() > 1 && specs.iter().any(|s| s.kind == DeviceKind::Auto) {
            return Err(DeviceError::Parse {
                text: text.to_string(),
                reason: "auto stands alone: list the devices to use several".into(),
            });
        }
        Ok(Self(specs))
    }
}

impl Serialize for DeviceList {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for DeviceList {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let text = String::deserialize(deserializer)?;
        text.parse().map_err(serde::de::Error::custom)
    }
}

/// Why a device cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum DeviceError {
    #[error("device `{text}`: {reason}")]
    Parse { text: String, reason: String },
    /// The backend was compiled out.
    #[error("the {kind} backend needs recoat built with `--features {kind}`")]
    NotCompiled { kind: &'static str },
    /// wgpu found no adapter.
    #[error(
        "wgpu found no graphics adapter (on a machine without GPU, install Mesa's lavapipe: mesa-vulkan-drivers)"
    )]
    NoAdapter,
    /// No NVIDIA driver, or it sees no GPU.
    #[error("no CUDA device: {0}")]
    NoCuda(&'static str),
    /// An index past the backend's devices.
    #[error("{spec}: there are only {count} {kind} devices (`recoat devices` lists them)")]
    NoSuchIndex {
        spec: DeviceSpec,
        count: usize,
        kind: &'static str,
    },
}

/// What `spec` stands for on this machine, and for `auto` why: the first CUDA device, else the
/// first wgpu adapter that is a card (a software rasteriser reports no physical device), else
/// the CPU. Any other spec stands for itself.
pub fn resolve(spec: DeviceSpec) -> (DeviceSpec, Option<String>) {
    if spec.kind != DeviceKind::Auto {
        return (spec, None);
    }
    let first_card = |kind: DeviceKind| {
        let devices = enumerate(kind).unwrap_or_default();
        let index = devices.iter().position(is_card)?;
        let spec = DeviceSpec {
            kind,
            index: Some(index),
        };
        Some((spec, describe(kind, &devices[index])))
    };
    if let Some((spec, name)) =
        first_card(DeviceKind::Cuda).or_else(|| first_card(DeviceKind::Wgpu))
    {
        return (spec, Some(format!("auto: the first hardware GPU, {name}")));
    }
    let software: Vec<String> = enumerate(DeviceKind::Wgpu)
        .unwrap_or_default()
        .iter()
        .map(|d| gpu_name(d))
        .collect();
    let why = if software.is_empty() {
        "auto: no GPU found".to_string()
    } else {
        format!(
            "auto: no hardware GPU (wgpu offers only {}, a software rasteriser: name `wgpu` to use it)",
            software.join(", ")
        )
    };
    (
        DeviceKind::Cpu.into(),
        Some(format!(
            "{why}; the CPU, {}",
            describe(DeviceKind::Cpu, &Device::flex())
        )),
    )
}

/// The adapter's name when `spec` (`auto` resolved) is a wgpu software rasteriser such as Mesa's
/// llvmpipe; `None` for a card, the CPU backends, or a device that does not exist.
pub fn software_rasteriser(spec: DeviceSpec) -> Option<String> {
    let (spec, _) = resolve(spec);
    if spec.kind != DeviceKind::Wgpu {
        return None;
    }
    let devices = enumerate(spec.kind).ok()?;
    let device = devices.get(spec.index.unwrap_or(0))?;
    (!is_card(device)).then(|| gpu_name(device))
}

/// Whether a GPU device is a card rather than a CPU or a software rasteriser.
#[cfg(any(feature = "wgpu", feature = "cuda"))]
fn is_card(device: &Device) -> bool {
    device
        .identity()
        .is_some_and(|identity| identity.physical.is_some())
}

#[cfg(not(any(feature = "wgpu", feature = "cuda")))]
fn is_card(_: &Device) -> bool {
    false
}

/// The inference device of `spec` (`auto` resolved, see [`resolve`]): tensors on it record no
/// gradients, and modules built on it run batch norm and dropout in inference mode.
pub fn device(spec: impl Into<DeviceSpec>) -> Result<Device, DeviceError> {
    let (spec, _) = resolve(spec.into());
    let devices = enumerate(spec.kind)?;
    devices
        .get(spec.index.unwrap_or(0))
        .cloned()
        .ok_or(DeviceError::NoSuchIndex {
            spec,
            count: devices.len(),
            kind: spec.kind.name(),
        })
}

/// The training device of `spec`: `device(spec)` with automatic differentiation.
pub fn autodiff_device(spec: impl Into<DeviceSpec>) -> Result<Device, DeviceError> {
    device(spec).map(Device::autodiff)
}

/// One line of `recoat devices`: what to pass to `--device`, and what it is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeviceListing {
    /// `cpu`, `wgpu:0`, ... or the bare backend name when it has no device.
    pub spec: String,
    pub description: String,
}

/// Every backend this build knows, with its devices or the reason it has none.
pub fn list_devices() -> Vec<DeviceListing> {
    let mut lines = Vec::new();
    let (auto, why) = resolve(DeviceKind::Auto.into());
    lines.push(DeviceListing {
        spec: DeviceKind::Auto.name().into(),
        description: format!("{auto} ({})", why.unwrap_or_default()),
    });
    for kind in [
        DeviceKind::Cpu,
        DeviceKind::Ndarray,
        DeviceKind::LibTorch,
        DeviceKind::Wgpu,
        DeviceKind::Cuda,
    ] {
        match enumerate(kind) {
            Ok(devices) => {
                for (index, device) in devices.iter().enumerate() {
                    let spec = DeviceSpec {
                        kind,
                        index: kind.indexed().then_some(index),
                    };
                    lines.push(DeviceListing {
                        spec: spec.to_string(),
                        description: describe(kind, device),
                    });
                }
            }
            Err(e) => lines.push(DeviceListing {
                spec: kind.name().into(),
                description: format!("unavailable: {e}"),
            }),
        }
    }
    lines
}

/// The devices of a backend, in the order `:N` counts them; an error where there are none.
fn enumerate(kind: DeviceKind) -> Result<Vec<Device>, DeviceError> {
    match kind {
        DeviceKind::Auto => enumerate(resolve(kind.into()).0.kind),
        DeviceKind::Cpu => Ok(vec![Device::flex()]),
        DeviceKind::Ndarray => ndarray_device().map(|d| vec![d]),
        DeviceKind::LibTorch => libtorch_device().map(|d| vec![d]),
        DeviceKind::Wgpu => wgpu_devices(),
        DeviceKind::Cuda => cuda_devices(),
    }
}

fn describe(kind: DeviceKind, device: &Device) -> String {
    match kind {
        DeviceKind::Cpu => {
            let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
            format!("burn-flex on the CPU ({threads} threads)")
        }
        DeviceKind::Ndarray => "burn-ndarray on the CPU".into(),
        DeviceKind::LibTorch => "LibTorch (PyTorch's C++ library) on the CPU".into(),
        DeviceKind::Auto | DeviceKind::Wgpu | DeviceKind::Cuda => gpu_name(device),
    }
}

#[cfg(any(feature = "wgpu", feature = "cuda"))]
fn gpu_name(device: &Device) -> String {
    device
        .identity()
        .map_or_else(|| format!("{device:?}"), |identity| identity.name)
}

#[cfg(not(any(feature = "wgpu", feature = "cuda")))]
fn gpu_name(device: &Device) -> String {
    format!("{device:?}")
}

#[cfg(feature = "wgpu")]
fn wgpu_devices() -> Result<Vec<Device>, DeviceError> {
    // Enumerating asks wgpu for its adapters; a device made without one would panic on first use.
    let devices: Vec<Device> = Device::enumerate(DeviceType::Wgpu).into_iter().collect();
    if devices.is_empty() {
        return Err(DeviceError::NoAdapter);
    }
    Ok(devices)
}

#[cfg(not(feature = "wgpu"))]
fn wgpu_devices() -> Result<Vec<Device>, DeviceError> {
    Err(DeviceError::NotCompiled { kind: "wgpu" })
}

#[cfg(feature = "cuda")]
fn cuda_devices() -> Result<Vec<Device>, DeviceError> {
    // Burn's CUDA runtime looks for libcuda before counting devices, so this does not panic on a
    // machine without the driver: it finds none.
    let devices: Vec<Device> = Device::enumerate(DeviceType::Cuda).into_iter().collect();
    if devices.is_empty() {
        return Err(DeviceError::NoCuda(
            "the NVIDIA driver (libcuda) is not installed or sees no GPU",
        ));
    }
    Ok(devices)
}

#[cfg(not(feature = "cuda"))]
fn cuda_devices() -> Result<Vec<Device>, DeviceError> {
    Err(DeviceError::NotCompiled { kind: "cuda" })
}

/// Whether NCCL, which Burn's CUDA collectives (the gradient all-reduce) run on, can be loaded.
#[cfg(feature = "cuda")]
pub fn nccl_available() -> bool {
    // SAFETY: only tries to dlopen the library under its usual names.
    unsafe { cudarc::nccl::sys::is_culib_present() }
}

/// Whether NCCL, which Burn's CUDA collectives (the gradient all-reduce) run on, can be loaded.
#[cfg(not(feature = "cuda"))]
pub fn nccl_available() -> bool {
    false
}

#[cfg(feature = "ndarray")]
#[allow(deprecated)] // Burn deprecates ndarray in favour of flex; it is here on request.
fn ndarray_device() -> Result<Device, DeviceError> {
    Ok(Device::ndarray())
}

#[cfg(not(feature = "ndarray"))]
fn ndarray_device() -> Result<Device, DeviceError> {
    Err(DeviceError::NotCompiled { kind: "ndarray" })
}

#[cfg(feature = "libtorch")]
#[allow(deprecated)] // Burn deprecates LibTorch in favour of its CubeCL backends; it is here on request.
fn libtorch_device() -> Result<Device, DeviceError> {
    Ok(Device::libtorch())
}

#[cfg(not(feature = "libtorch"))]
fn libtorch_device() -> Result<Device, DeviceError> {
    Err(DeviceError::NotCompiled { kind: "libtorch" })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_and_print_back() {
        for (text, kind, index) in [
            ("cpu", DeviceKind::Cpu, None),
            ("wgpu", DeviceKind::Wgpu, None),
            ("wgpu:2", DeviceKind::Wgpu, Some(2)),
            ("cuda:1", DeviceKind::Cuda, Some(1)),
        ] {
            let spec: DeviceSpec = text.parse().unwrap();
            assert_eq!(spec, DeviceSpec { kind, index });
            assert_eq!(spec.to_string(), text);
        }
        let gpu: DeviceSpec = "gpu:3".parse().unwrap();
        assert_eq!(gpu.to_string(), "wgpu:3");
        let list: DeviceList = "cuda:0,cuda:1".parse().unwrap();
        assert_eq!(list.len(), 2);
        assert_eq!(list.main().to_string(), "cuda:0");
        assert_eq!(list.to_string(), "cuda:0,cuda:1");
    }

    #[test]
    fn bad_specs_say_why() {
        let error = |text: &str| text.parse::<DeviceList>().unwrap_err().to_string();
        assert_eq!(
            error("tpu"),
            "device `tpu`: expected auto, cpu, ndarray, libtorch, wgpu[:N], gpu[:N] or cuda[:N]"
        );
        assert_eq!(
            error("cpu:1"),
            "device `cpu:1`: cpu has a single device: give no index"
        );
        assert_eq!(
            error("cuda:0,cuda:x"),
            "device `cuda:x`: the index after `:` must be a whole number"
        );
        assert!(error("cuda:0,").contains("expected auto, cpu"));
        assert_eq!(
            error("auto,cpu"),
            "device `auto,cpu`: auto stands alone: list the devices to use several"
        );
    }

    /// `auto` takes a card when there is one and the CPU otherwise, never a software
    /// rasteriser: on a machine whose only wgpu adapter is llvmpipe it is the CPU.
    #[test]
    fn auto_takes_a_hardware_gpu_else_the_cpu() {
        let (spec, why) = resolve("auto".parse().unwrap());
        let why = why.expect("auto says why");
        let cards: Vec<DeviceSpec> = [DeviceKind::Cuda, DeviceKind::Wgpu]
            .into_iter()
            .flat_map(|kind| {
                let devices = enumerate(kind).unwrap_or_default();
                let first = devices.iter().position(is_card);
                first.map(|index| DeviceSpec {
                    kind,
                    index: Some(index),
                })
            })
            .collect();
        match cards.first() {
            Some(&card) => {
                assert_eq!(spec, card, "{why}");
                assert!(why.starts_with("auto: the first hardware GPU"), "{why}");
            }
            None => {
                assert_eq!(spec, DeviceKind::Cpu.into(), "{why}");
                assert!(why.contains("the CPU, burn-flex"), "{why}");
                for software in enumerate(DeviceKind::Wgpu).unwrap_or_default() {
                    assert!(why.contains(&gpu_name(&software)), "{why}");
                }
            }
        }
        // `resolve` leaves a named device alone.
        assert_eq!(
            resolve(DeviceKind::Wgpu.into()),
            (DeviceKind::Wgpu.into(), None)
        );
    }

    #[test]
    fn an_index_past_the_devices_is_an_error() {
        // A machine has far fewer than a thousand adapters; without wgpu compiled in, or without
        // any adapter, the error says that instead.
        let error = device("wgpu:999".parse::<DeviceSpec>().unwrap()).unwrap_err();
        assert!(
            matches!(
                error,
                DeviceError::NoSuchIndex { count, .. } if count < 999
            ) || matches!(
                error,
                DeviceError::NoAdapter | DeviceError::NotCompiled { .. }
            ),
            "{error}"
        );
    }
}
