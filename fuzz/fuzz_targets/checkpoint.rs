//! A checkpoint's EMA generator record (`g_ema.bpk`, burnpack) through
//! `checkpoint::load_generator`, as `generate`, `sample` and `invert` load it, in a run
//! folder whose config is the trained test fixture's (`hc-invert/tests/data/blobs16`).
#![no_main]

use std::sync::OnceLock;

use burn::tensor::Device;
use hc_gan::checkpoint::load_generator;
use headcraft_fuzz::{assert_names_file, write_input};
use libfuzzer_sys::fuzz_target;

const CONFIG: &str = include_str!("../../crates/hc-invert/tests/data/blobs16/config.json");
const LATEST: &str = r#"{"step": 1, "dir": "checkpoints/step-00000001", "pl_mean": 0.0}"#;

fn device() -> &'static Device {
    static DEVICE: OnceLock<Device> = OnceLock::new();
    DEVICE.get_or_init(|| hc_geom::backend::device(hc_geom::backend::BackendKind::Cpu).unwrap())
}

fuzz_target!(|data: &[u8]| {
    let config = write_input("ckpt/config.json", CONFIG.as_bytes());
    let run = config.parent().unwrap();
    write_input("ckpt/latest.json", LATEST.as_bytes());
    let path = write_input("ckpt/checkpoints/step-00000001/g_ema.bpk", data);
    if let Err(e) = load_generator(run, device()) {
        assert_names_file(&e, &path);
    }
});
