//! What every bench shares: the device it times.

use burn::tensor::Device;

/// The device the benches time: `HEADCRAFT_DEVICE` (`cpu`, `wgpu`, `wgpu:N`), else the CPU,
/// named on stderr so no GPU figure is silently a CPU one. A bad value ends the run with
/// its one-line reason.
pub fn device() -> Device {
    match hc_geom::backend::open_from_env() {
        Ok(d) => {
            eprintln!("benches on {}", d.description);
            d.device
        }
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2)
        }
    }
}
