//! NumPy `.npy` arrays, read as f32 and as f64.
#![no_main]

use headcraft_fuzz::{assert_names_file, write_input};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = write_input("input.npy", data);
    if let Err(e) = hc_geom::io::read_npy_f32(&path) {
        assert_names_file(&e, &path);
    }
    if let Err(e) = hc_geom::io::read_npy_f64(&path) {
        assert_names_file(&e, &path);
    }
});
