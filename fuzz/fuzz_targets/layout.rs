//! A coarse head's UV layout through `pipeline::register::read_coarse_layout` (what
//! `register --layout`, `uv bake` and `sample --layout` read): face-corner UVs as `.npy`
//! `[F, 3, 2]` (first byte even) or the `vt` of an `.obj` on the same faces (odd), for the
//! icosahedron; an accepted layout then goes through the seam code and the rasteriser every map user
//! runs.
#![no_main]

use hc_geom::mesh::primitives::icosahedron;
use hc_geom::uv::{SEAM_TOLERANCE, rasterise, seam_vertices, split_seams, vertex_uvs};
use headcraft::pipeline::register::read_coarse_layout;
use headcraft_fuzz::write_input;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&pick, file)) = data.split_first() else {
        return;
    };
    let name = if pick & 1 == 0 { "layout.npy" } else { "layout.obj" };
    let path = write_input(name, file);
    let coarse = icosahedron();
    match read_coarse_layout(&path, &coarse) {
        Ok(layout) => {
            let (v, f) = (coarse.num_vertices(), coarse.faces());
            assert_eq!(layout.corner_uvs().len(), f.len());
            assert!(
                layout
                    .corner_uvs()
                    .iter()
                    .flatten()
                    .all(|uv| uv.is_finite())
            );
            seam_vertices(v, f, &layout, SEAM_TOLERANCE).unwrap();
            vertex_uvs(v, f, &layout, SEAM_TOLERANCE).unwrap();
            let split = split_seams(v, f, &layout, SEAM_TOLERANCE).unwrap();
            // UVs far outside the unit square (finite, e.g. 1e30) rasterise to nothing,
            // not to a scan of their bounding box.
            rasterise(&split, 16, 16).unwrap();
        }
        Err(e) => {
            // The CLI prints the whole chain on one line; the file is named in it.
            let text = format!("{e:#}");
            assert!(text.contains(name), "error does not name {name}: {text:?}");
        }
    }
});
