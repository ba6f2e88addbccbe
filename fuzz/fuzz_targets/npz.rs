//! NumPy `.npz` archives: open, then every array as each dtype family the readers ask for.
#![no_main]

use headcraft_fuzz::{assert_names_file, write_input};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = write_input("input.npz", data);
    let mut npz = match hc_geom::io::Npz::open(&path) {
        Ok(npz) => npz,
        Err(e) => return assert_names_file(&e, &path),
    };
    for name in npz.names().to_vec() {
        if let Err(e) = npz.f64(&name) {
            assert_names_file(&e, &path);
        }
        if let Err(e) = npz.f32(&name) {
            assert_names_file(&e, &path);
        }
        if let Err(e) = npz.i64(&name) {
            assert_names_file(&e, &path);
        }
        if let Err(e) = npz.strings(&name) {
            assert_names_file(&e, &path);
        }
    }
    // A name the archive lacks is an error too, never a panic.
    assert!(npz.f64("\u{0}absent").is_err());
});
