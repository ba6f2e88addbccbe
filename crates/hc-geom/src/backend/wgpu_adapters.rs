//! The machine's wgpu adapters, and starting burn's wgpu runtime on one with typed errors.
//!
//! burn starts a wgpu client lazily on the first kernel and panics there when no adapter
//! exists. [`open_wgpu`] starts it up front through cubecl's fallible `try_init_setup`
//! instead, on the adapter a [`DeviceSpec`] names. Adapters are listed on the graphics API
//! cubecl's `Auto` settles on (the first of its chain with a hardware GPU, else the first
//! with any adapter), in wgpu's enumeration order, so `wgpu:N` and cubecl's per-type
//! selection (`DiscreteGpu(i)`: the `i`-th discrete GPU in that order) agree.

use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

use burn::backend::WgpuDeviceKind;
use burn::backend::wgpu::graphics::AutoGraphicsApi;
use burn::backend::wgpu::{RuntimeOptions, WgpuDevice, try_init_setup, wgpu};
use burn::tensor::{Device, DeviceKind};

use super::spec::{DeviceError, DeviceSpec, OpenedDevice};

/// One adapter as wgpu reports it.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct AdapterInfo {
    /// The driver's name for it (`NVIDIA H100`, `llvmpipe (LLVM 15.0.6, 256 bits)`).
    pub name: String,
    /// The graphics API (`Vulkan`, `Metal`, …).
    pub api: String,
    /// `DiscreteGpu`, `IntegratedGpu`, `VirtualGpu`, `Cpu` (software) or `Other`.
    pub device_type: String,
}

/// Adapters with the kind burn selects each one by, listed once per process.
fn listed() -> &'static [(AdapterInfo, DeviceKind)] {
    static LISTED: OnceLock<Vec<(AdapterInfo, DeviceKind)>> = OnceLock::new();
    LISTED.get_or_init(|| {
        let chain = AutoGraphicsApi::chain();
        let mut software_only = None;
        for api in chain {
            let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
                backends: api.into(),
                ..wgpu::InstanceDescriptor::new_without_display_handle()
            });
            let infos: Vec<wgpu::AdapterInfo> =
                futures_lite::future::block_on(instance.enumerate_adapters(api.into()))
                    .iter()
                    .map(wgpu::Adapter::get_info)
                    .collect();
            // Keep the instance: the Vulkan loader misbehaves when instances come and go.
            std::mem::forget(instance);
            if infos.iter().any(|i| i.device_type != wgpu::DeviceType::Cpu) {
                return with_kinds(&infos);
            }
            if software_only.is_none() && !infos.is_empty() {
                software_only = Some(infos);
            }
        }
        software_only
            .map(|infos: Vec<wgpu::AdapterInfo>| with_kinds(&infos))
            .unwrap_or_default()
    })
}

/// Each adapter's burn selector: its type and its rank among adapters of that type.
fn with_kinds(infos: &[wgpu::AdapterInfo]) -> Vec<(AdapterInfo, DeviceKind)> {
    let mut seen: HashMap<String, usize> = HashMap::new();
    infos
        .iter()
        .filter_map(|info| {
            let rank = seen.entry(format!("{:?}", info.device_type)).or_insert(0);
            let kind = match info.device_type {
                wgpu::DeviceType::DiscreteGpu => DeviceKind::DiscreteGpu(*rank),
                wgpu::DeviceType::IntegratedGpu => DeviceKind::IntegratedGpu(*rank),
                wgpu::DeviceType::VirtualGpu => DeviceKind::VirtualGpu(*rank),
                // cubecl reaches only the first software adapter, and has no selector
                // for `Other` through burn's `DeviceKind`.
                wgpu::DeviceType::Cpu if *rank == 0 => DeviceKind::Cpu,
                _ => return None,
            };
            *rank += 1;
            let adapter = AdapterInfo {
                name: info.name.clone(),
                api: format!("{:?}", info.backend),
                device_type: format!("{:?}", info.device_type),
            };
            Some((adapter, kind))
        })
        .collect()
}

/// The adapters `wgpu:N` indexes, in order.
pub fn adapters() -> Vec<AdapterInfo> {
    listed().iter().map(|(a, _)| a.clone()).collect()
}

fn wgpu_kind(kind: DeviceKind) -> WgpuDeviceKind {
    match kind {
        DeviceKind::DiscreteGpu(i) => WgpuDeviceKind::DiscreteGpu(i),
        DeviceKind::IntegratedGpu(i) => WgpuDeviceKind::IntegratedGpu(i),
        DeviceKind::VirtualGpu(i) => WgpuDeviceKind::VirtualGpu(i),
        DeviceKind::Cpu => WgpuDeviceKind::Cpu,
        _ => WgpuDeviceKind::DefaultDevice,
    }
}

/// Start burn's wgpu runtime on the adapter `spec` names (see the module doc).
pub(super) fn open_wgpu(spec: DeviceSpec) -> Result<OpenedDevice, DeviceError> {
    // Runtimes already started in this process, by selector: cubecl registers one client
    // per device id and refuses a second.
    static STARTED: Mutex<Vec<(DeviceKind, String)>> = Mutex::new(Vec::new());

    let adapters = listed();
    if adapters.is_empty() {
        return Err(DeviceError::NoAdapter {
            spec,
            detail: "wgpu lists no Vulkan, Metal, DX12 or GL adapter".into(),
        });
    }
    let (info, kind) = match spec.adapter {
        Some(i) => adapters
            .get(i)
            .cloned()
            .ok_or_else(|| DeviceError::NoSuchAdapter {
                spec,
                available: adapters.len(),
                listed: adapters
                    .iter()
                    .enumerate()
                    .map(|(j, (a, _))| format!("wgpu:{j} = {} ({})", a.name, a.device_type))
                    .collect::<Vec<_>>()
                    .join(", "),
            })?,
        // wgpu's preference: the first hardware GPU, else the software adapter.
        None => adapters
            .iter()
            .find(|(a, _)| a.device_type == "DiscreteGpu")
            .or_else(|| adapters.iter().find(|(a, _)| a.device_type != "Cpu"))
            .unwrap_or(&adapters[0])
            .clone(),
    };
    let description = format!("{spec} {} ({}, {})", info.name, info.api, info.device_type);
    let mut started = STARTED.lock().unwrap_or_else(|p| p.into_inner());
    if !started.iter().any(|(k, _)| *k == kind) {
        let device = WgpuDevice::new(wgpu_kind(kind.clone()));
        try_init_setup::<AutoGraphicsApi>(&device, RuntimeOptions::default()).map_err(|e| {
            DeviceError::Init {
                spec,
                detail: format!("{e:?}").replace('\n', " "),
            }
        })?;
        started.push((kind.clone(), description.clone()));
    }
    Ok(OpenedDevice {
        spec,
        device: Device::wgpu(kind),
        description,
    })
}
