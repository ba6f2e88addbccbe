//! `--device`: the one place a command picks where its tensors live.

use hc_geom::backend::{DEVICE_ENV, DeviceSpec, OpenedDevice};

/// The device flag every computing command flattens in.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct DeviceArg {
    /// Where to compute: `cpu`, `wgpu` (the preferred GPU adapter) or `wgpu:N` (the N-th);
    /// default: $HEADCRAFT_DEVICE, else cpu.
    #[arg(long, value_name = "DEVICE")]
    pub device: Option<String>,
}

impl DeviceArg {
    /// The device the flag (or the environment) names, started and described; errors are
    /// one line naming `--device` or `HEADCRAFT_DEVICE` and the fix.
    pub fn open(&self) -> anyhow::Result<OpenedDevice> {
        let spec = DeviceSpec::from_flag_or_env(self.device.as_deref())?;
        hc_geom::backend::open(spec).map_err(|e| {
            // `e` starts with the device's name: `--device wgpu:7: …`, `HEADCRAFT_DEVICE=wgpu:7: …`.
            if self.device.is_some() {
                anyhow::anyhow!("--device {e}")
            } else {
                anyhow::anyhow!("{DEVICE_ENV}={e}")
            }
        })
    }
}
