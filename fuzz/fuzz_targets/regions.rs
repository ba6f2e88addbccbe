//! Vertex regions JSON (`{name: [vertex indices]}`) for a FLAME-sized mesh.
#![no_main]

use hc_geom::mesh::VertexRegions;
use headcraft_fuzz::{assert_names_file, write_input};
use libfuzzer_sys::fuzz_target;

const FLAME_VERTICES: usize = 5023;

fuzz_target!(|data: &[u8]| {
    let path = write_input("regions.json", data);
    match VertexRegions::load_json(&path, FLAME_VERTICES) {
        Ok(r) => {
            for name in r.names() {
                let idx = r.require(name).unwrap();
                assert!(idx.iter().all(|&i| (i as usize) < FLAME_VERTICES));
            }
        }
        Err(e) => assert_names_file(&e, &path),
    }
});
