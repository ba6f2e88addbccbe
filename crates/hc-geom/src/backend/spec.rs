//! Naming a device (`cpu`, `wgpu`, `wgpu:N`) and opening it with typed errors.

use std::fmt;
use std::str::FromStr;

use burn::tensor::Device;

use super::BackendKind;

/// The environment variable a command reads when no `--device` flag is given.
pub const DEVICE_ENV: &str = "HEADCRAFT_DEVICE";

/// A device as a user names it: `cpu`, `wgpu` (wgpu's preferred adapter) or `wgpu:N` (the
/// `N`-th adapter of [`adapters`](super::adapters), counted from 0).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct DeviceSpec {
    /// Which backend.
    pub kind: BackendKind,
    /// Which adapter of a GPU backend; `None` lets wgpu choose. Always `None` for the CPU.
    pub adapter: Option<usize>,
}

impl DeviceSpec {
    /// The CPU (`flex`).
    pub const CPU: DeviceSpec = DeviceSpec {
        kind: BackendKind::Cpu,
        adapter: None,
    };

    /// The device a command runs on: `flag` when given, else [`DEVICE_ENV`], else the CPU.
    /// A malformed value is an error naming where it came from.
    pub fn from_flag_or_env(flag: Option<&str>) -> Result<DeviceSpec, DeviceError> {
        if let Some(value) = flag {
            return value
                .parse()
                .map_err(|e: DeviceError| e.from_source("--device"));
        }
        match std::env::var(DEVICE_ENV) {
            Ok(value) if !value.trim().is_empty() => value
                .parse()
                .map_err(|e: DeviceError| e.from_source(DEVICE_ENV)),
            Ok(_) | Err(std::env::VarError::NotPresent) => Ok(DeviceSpec::CPU),
            Err(std::env::VarError::NotUnicode(_)) => Err(DeviceError::Unknown {
                source_name: DEVICE_ENV.into(),
                value: "(not UTF-8)".into(),
            }),
        }
    }
}

impl FromStr for DeviceSpec {
    type Err = DeviceError;

    fn from_str(s: &str) -> Result<Self, DeviceError> {
        let unknown = || DeviceError::Unknown {
            source_name: "device".into(),
            value: s.into(),
        };
        let (name, adapter) = match s.trim().split_once(':') {
            Some((name, index)) => {
                let index: usize = index.trim().parse().map_err(|_| unknown())?;
                (name, Some(index))
            }
            None => (s.trim(), None),
        };
        let kind: BackendKind = name.parse().map_err(|_| unknown())?;
        if kind == BackendKind::Cpu && adapter.is_some() {
            return Err(unknown());
        }
        Ok(DeviceSpec { kind, adapter })
    }
}

impl fmt::Display for DeviceSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.adapter {
            Some(i) => write!(f, "{}:{i}", self.kind),
            None => write!(f, "{}", self.kind),
        }
    }
}

impl serde::Serialize for DeviceSpec {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

impl<'de> serde::Deserialize<'de> for DeviceSpec {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let s = String::deserialize(deserializer)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// Why a device could not be named or opened. Each message is one line that says what to do.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DeviceError {
    /// The name is not `cpu`, `wgpu` or `wgpu:N`.
    #[error("{source_name}: unknown device `{value}` (expected cpu, wgpu or wgpu:N)")]
    Unknown { source_name: String, value: String },
    /// The binary was built without the GPU backend.
    #[error(
        "{spec}: this build has no GPU backend; rebuild with `cargo build --release --features wgpu`"
    )]
    NotBuilt { spec: DeviceSpec },
    /// wgpu found no adapter at all.
    #[error(
        "{spec}: no GPU adapter found ({detail}); install the GPU's Vulkan driver, or Mesa's software Vulkan (`apt-get install mesa-vulkan-drivers`)"
    )]
    NoAdapter { spec: DeviceSpec, detail: String },
    /// `wgpu:N` past the adapters this machine has.
    #[error("{spec}: this machine has {available} GPU adapter(s): {listed}")]
    NoSuchAdapter {
        spec: DeviceSpec,
        available: usize,
        listed: String,
    },
    /// The adapter exists but the runtime could not start on it.
    #[error("{spec}: the GPU runtime could not start: {detail}")]
    Init { spec: DeviceSpec, detail: String },
}

impl DeviceError {
    /// The same error, saying which flag or variable held the value.
    fn from_source(self, name: &str) -> DeviceError {
        match self {
            DeviceError::Unknown { value, .. } => DeviceError::Unknown {
                source_name: name.into(),
                value,
            },
            other => other,
        }
    }
}

/// A device ready for tensors, with what it is in words (for summaries and `config.json`).
#[derive(Clone, Debug)]
pub struct OpenedDevice {
    /// What was asked for.
    pub spec: DeviceSpec,
    /// The device, without autodiff (call `.autodiff()` for optimisation).
    pub device: Device,
    /// The backend and adapter, e.g. `cpu (flex)` or `wgpu:0 llvmpipe (Vulkan, Cpu)`.
    pub description: String,
}

/// Open the device `spec` names. A GPU is probed first (its adapter listed and its runtime
/// started), so a missing driver, a wrong index or a CPU-only build is a [`DeviceError`].
/// Opening the same spec again in one process returns the same device.
pub fn open(spec: DeviceSpec) -> Result<OpenedDevice, DeviceError> {
    match spec.kind {
        BackendKind::Cpu => Ok(OpenedDevice {
            spec,
            device: Device::flex(),
            description: "cpu (flex)".into(),
        }),
        #[cfg(feature = "wgpu")]
        BackendKind::Wgpu => super::wgpu_adapters::open_wgpu(spec),
        #[cfg(not(feature = "wgpu"))]
        BackendKind::Wgpu => Err(DeviceError::NotBuilt { spec }),
    }
}

/// The device [`DEVICE_ENV`] names (else the CPU), opened: for programs without flags, such
/// as the `cargo bench` kernels, which time whichever device the variable picks.
pub fn open_from_env() -> Result<OpenedDevice, DeviceError> {
    open(DeviceSpec::from_flag_or_env(None)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_prints_every_form() {
        for (text, kind, adapter) in [
            ("cpu", BackendKind::Cpu, None),
            ("wgpu", BackendKind::Wgpu, None),
            ("wgpu:0", BackendKind::Wgpu, Some(0)),
            ("wgpu:3", BackendKind::Wgpu, Some(3)),
        ] {
            let spec: DeviceSpec = text.parse().unwrap();
            assert_eq!(spec, DeviceSpec { kind, adapter });
            assert_eq!(spec.to_string(), text);
            let json = serde_json::to_string(&spec).unwrap();
            assert_eq!(serde_json::from_str::<DeviceSpec>(&json).unwrap(), spec);
        }
        assert_eq!("GPU:1".parse::<DeviceSpec>().unwrap().adapter, Some(1));
    }

    #[test]
    fn refuses_malformed_names_naming_the_source() {
        for bad in [
            "", "cuda", "cpu:0", "wgpu:", "wgpu:-1", "wgpu:x", "wgpu:1:2",
        ] {
            let err = bad.parse::<DeviceSpec>().unwrap_err();
            assert!(matches!(err, DeviceError::Unknown { .. }), "{bad}: {err}");
        }
        let err = DeviceSpec::from_flag_or_env(Some("tpu")).unwrap_err();
        assert!(
            err.to_string()
                .starts_with("--device: unknown device `tpu`"),
            "{err}"
        );
        assert!(!err.to_string().contains('\n'));
    }

    #[test]
    fn flag_wins_and_cpu_opens() {
        let spec = DeviceSpec::from_flag_or_env(Some("cpu")).unwrap();
        let opened = open(spec).unwrap();
        assert_eq!(opened.spec, DeviceSpec::CPU);
        assert!(opened.description.starts_with("cpu"));
    }

    #[cfg(not(feature = "wgpu"))]
    #[test]
    fn gpu_in_a_cpu_build_names_the_fix() {
        let err = open("wgpu:7".parse().unwrap()).unwrap_err();
        assert!(matches!(err, DeviceError::NotBuilt { .. }));
        assert!(err.to_string().contains("--features wgpu"), "{err}");
    }
}
