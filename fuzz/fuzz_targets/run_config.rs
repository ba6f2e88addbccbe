//! A run's `config.json` through `checkpoint::load_config`, then what `generate`,
//! `sample` and `invert` do with it before reading weights: validate it and build the
//! generator it describes. The same bytes are also read as `latest.json`.
#![no_main]

use hc_gan::checkpoint::{latest, load_config};
use hc_gan::generator::Generator;
use headcraft_fuzz::{assert_names_file, write_input};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = write_input("run/config.json", data);
    let run = path.parent().unwrap();
    match load_config(run) {
        Ok(config) => {
            if config.validate().is_ok() {
                let device = hc_geom::backend::device(hc_geom::backend::BackendKind::Cpu).unwrap();
                let g = Generator::new(&config.generator, config.seed, &device);
                assert!(g.is_ok(), "a validated config builds its generator");
            }
        }
        Err(e) => assert_names_file(&e, &path),
    }
    let path = write_input("run/latest.json", data);
    if let Err(e) = latest(run) {
        assert_names_file(&e, &path);
    }
});
