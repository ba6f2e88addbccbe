//! UV maps through `hc_geom::uv::read_map` and `read_map_with_holes`; the first byte picks
//! the format (`.npy` or the official 16-bit `.png`), the rest is the file.
#![no_main]

use hc_geom::uv::{WORKING_UNITS, read_map, read_map_with_holes};
use headcraft_fuzz::{assert_names_file, write_input};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&pick, file)) = data.split_first() else {
        return;
    };
    let name = if pick & 1 == 0 { "map.npy" } else { "map.png" };
    let path = write_input(name, file);
    // FLAME metres (the working scale) as well as working units.
    for units in [WORKING_UNITS, 120.0] {
        match read_map(&path, units) {
            Ok(map) => assert!(map.first_non_finite().is_none()),
            Err(e) => assert_names_file(&e, &path),
        }
        if let Err(e) = read_map_with_holes(&path, units) {
            assert_names_file(&e, &path);
        }
    }
});
