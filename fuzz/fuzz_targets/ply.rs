//! Stanford PLY (ascii, binary little- and big-endian: the header says which) through the
//! readers `headcraft` uses: a mesh and a point set.
#![no_main]

use headcraft_fuzz::{assert_names_file, write_input};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = write_input("input.ply", data);
    if let Err(e) = hc_geom::io::read_mesh(&path) {
        assert_names_file(&e, &path);
    }
    if let Err(e) = hc_geom::io::read_point_cloud(&path) {
        assert_names_file(&e, &path);
    }
});
