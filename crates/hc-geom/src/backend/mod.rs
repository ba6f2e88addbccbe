//! Which burn backend runs the graphs.
//!
//! Library code never names a backend: it takes a [`Device`]. This module is the one place
//! that picks one, from cargo features and a run-time choice. `flex` is the CPU backend
//! (measured 30–40× faster than `ndarray` on a StyleGAN2 block and the one burn 0.22
//! recommends); `wgpu` is compiled in with the `wgpu` feature.
//!
//! Applications name a device with a [`DeviceSpec`] (`cpu`, `wgpu`, `wgpu:N`) and get a
//! ready [`Device`] from [`open`], which probes the adapter first so a missing GPU is a typed
//! [`DeviceError`], never a panic inside the first kernel launch.

mod spec;
#[cfg(feature = "wgpu")]
mod wgpu_adapters;

pub use spec::{DEVICE_ENV, DeviceError, DeviceSpec, OpenedDevice, open, open_from_env};
#[cfg(feature = "wgpu")]
pub use wgpu_adapters::{AdapterInfo, adapters};

use std::fmt;
use std::str::FromStr;

use burn::tensor::{DType, Device, FloatDType};

use crate::error::GeomError;

/// The backend-level CPU type, for the few kernels written against burn's backend traits
/// (e.g. nested autodiff for R1). Everything else uses [`Device`].
pub type CpuBackend = burn::backend::Flex;

/// A backend the user can ask for.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum BackendKind {
    /// burn's `flex` CPU backend (SIMD, rayon).
    #[default]
    Cpu,
    /// burn's `wgpu` backend (needs the `wgpu` cargo feature).
    Wgpu,
}

impl FromStr for BackendKind {
    type Err = GeomError;
    fn from_str(s: &str) -> Result<Self, GeomError> {
        match s.to_ascii_lowercase().as_str() {
            "cpu" | "flex" => Ok(BackendKind::Cpu),
            "wgpu" | "gpu" => Ok(BackendKind::Wgpu),
            other => Err(GeomError::InvalidArgument(format!(
                "unknown device `{other}` (expected `cpu` or `wgpu`)"
            ))),
        }
    }
}

impl fmt::Display for BackendKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            BackendKind::Cpu => "cpu",
            BackendKind::Wgpu => "wgpu",
        })
    }
}

/// A device of the requested kind, without autodiff.
pub fn device(kind: BackendKind) -> Result<Device, GeomError> {
    match kind {
        BackendKind::Cpu => Ok(Device::flex()),
        #[cfg(feature = "wgpu")]
        BackendKind::Wgpu => Ok(Device::wgpu(burn::tensor::DeviceKind::DefaultDevice)),
        #[cfg(not(feature = "wgpu"))]
        BackendKind::Wgpu => Err(GeomError::InvalidArgument(
            "this build has no GPU backend: rebuild with `--features wgpu`".into(),
        )),
    }
}

/// The CPU device with autodiff, the default for optimisation in tests and examples.
pub fn cpu_autodiff() -> Device {
    Device::flex().autodiff()
}

/// The CPU device configured for `f64` by default, with autodiff, for gradient checks.
///
/// Device settings are per process and fixed by the first tensor created, so every test
/// binary that checks gradients calls this before creating any tensor; calling it again is
/// harmless. Returns an error if the process already created `f32` tensors on flex.
pub fn cpu_f64_autodiff() -> Result<Device, GeomError> {
    // Test threads race here; configure once per process under a lock.
    static CONFIGURED: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _guard = CONFIGURED
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    let mut dev = Device::flex();
    if dev.settings().float_dtype != FloatDType::F64 {
        dev.configure(FloatDType::F64).map_err(|e| {
            GeomError::InvalidArgument(format!(
                "cannot switch the CPU device to f64 (tensors already exist in this process?): {e:?}"
            ))
        })?;
    }
    Ok(dev.autodiff())
}

/// The float dtype tensors get on `device` when none is given.
pub fn default_float_dtype(device: &Device) -> DType {
    device.settings().float_dtype.into()
}
