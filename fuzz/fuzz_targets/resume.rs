//! A training checkpoint through `checkpoint::resume` (what `train --resume` loads: G, the
//! EMA G, D and both Adam states) and `checkpoint::load_discriminator`. The run is a tiny
//! fixture (`fuzz/fixtures/tiny-run`, written by `cargo run --example fuzz_seeds`); the
//! first input byte picks which of its records is replaced by the rest of the input.
#![no_main]

use std::sync::OnceLock;

use burn::tensor::Device;
use hc_gan::checkpoint::{load_discriminator, resume};
use headcraft_fuzz::{assert_names_file, write_input};
use libfuzzer_sys::fuzz_target;

const STEP: &str = "checkpoints/step-00000001";
const CONFIG: &[u8] = include_bytes!("../fixtures/tiny-run/config.json");
const LATEST: &[u8] = include_bytes!("../fixtures/tiny-run/latest.json");
/// The records, in the order the first byte picks them.
const RECORDS: [(&str, &[u8]); 5] = [
    ("g.bpk", include_bytes!("../fixtures/tiny-run/checkpoints/step-00000001/g.bpk")),
    ("d.bpk", include_bytes!("../fixtures/tiny-run/checkpoints/step-00000001/d.bpk")),
    ("opt_g.bpk", include_bytes!("../fixtures/tiny-run/checkpoints/step-00000001/opt_g.bpk")),
    ("opt_d.bpk", include_bytes!("../fixtures/tiny-run/checkpoints/step-00000001/opt_d.bpk")),
    ("g_ema.bpk", include_bytes!("../fixtures/tiny-run/checkpoints/step-00000001/g_ema.bpk")),
];

fn device() -> &'static Device {
    static DEVICE: OnceLock<Device> = OnceLock::new();
    DEVICE.get_or_init(|| {
        hc_geom::backend::device(hc_geom::backend::BackendKind::Cpu)
            .unwrap()
            .autodiff()
    })
}

fuzz_target!(|data: &[u8]| {
    let Some((&pick, file)) = data.split_first() else {
        return;
    };
    let pick = pick as usize % RECORDS.len();
    let config = write_input("resume/config.json", CONFIG);
    let run = config.parent().unwrap();
    write_input("resume/latest.json", LATEST);
    let mut fuzzed = None;
    for (k, (name, bytes)) in RECORDS.iter().enumerate() {
        let path = format!("resume/{STEP}/{name}");
        if k == pick {
            fuzzed = Some(write_input(&path, file));
        } else {
            write_input(&path, bytes);
        }
    }
    let fuzzed = fuzzed.unwrap();
    if let Err(e) = resume(run, device()) {
        assert_names_file(&e, &fuzzed);
    }
    if let Err(e) = load_discriminator(run, device()) {
        assert_names_file(&e, &fuzzed);
    }
});
