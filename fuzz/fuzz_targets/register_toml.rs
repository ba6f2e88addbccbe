//! A registration config (`headcraft register --config`, TOML) through
//! `RegisterOptions::load`: what it accepts is within the bounds the flags enforce.
#![no_main]

use headcraft::pipeline::register::{MAP_RESOLUTIONS, RegisterOptions};
use headcraft_fuzz::{assert_names_file, write_input};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = write_input("registration.toml", data);
    match RegisterOptions::load(&path) {
        Ok(o) => {
            assert!(MAP_RESOLUTIONS.contains(&o.map_resolution));
            assert!((1..=o.map_resolution).contains(&o.training_size));
            assert!(o.input_scale.is_finite() && o.input_scale > 0.0);
            o.registration.validate().unwrap();
        }
        Err(e) => assert_names_file(&format!("{e:#}"), &path),
    }
});
