//! UV layouts, baking and sampling: the HeadCraft UV pipeline (`docs/method.md` §4).
//!
//! Conventions (`docs/formats.md`, "UV maps"): UVs are per face corner, u right, v up, in `[0, 1]`;
//! texel `(row, col)` has its centre at `u = (col + ½)/W`, `v = 1 − (row + ½)/H`, so
//! texel row = `(1 − v)·H`. Maps are `[C, H, W]` row-major f32 ([`UvMap`]).
//!
//! - [`layout`]: face-corner layouts, seam detection, seam-vertex duplication
//!   ([`split_seams`]), unambiguous vertex UVs, the FLAME layouts from files.
//! - [`transfer`]: a coarse layout carried to a dense (subdivided) mesh through the coarse
//!   face and barycentrics of every dense corner; seam-straddling dense faces excluded.
//! - [`raster`]: texel coverage of a UV mesh (texel-centre rule, exact fixed-point edge
//!   functions, top-left tie-breaking, lowest face index wins overlaps).
//! - [`bake`]: per-vertex values → `[C, H, W]` maps, offset maps, padding, seam checks.
//! - [`sampler`]: the differentiable bilinear sampler (burn graph) and its CPU twin.
//! - [`mask`]: vertex regions ↔ UV masks.
//! - [`map`]: `.npy` and 16-bit PNG map files, the 6-channel training layout.
//! - [`preview`]: colour-coded images of maps and layouts.

pub mod bake;
pub mod layout;
pub mod map;
pub mod mask;
pub mod pad;
pub mod preview;
pub mod raster;
pub mod sampler;
pub mod transfer;

pub use bake::{
    BakeOptions, Baked, SeamReport, bake_offset_map, bake_vertex_values, interpolate_coverage,
    sample_vertex_values, seam_report,
};
pub use layout::{
    SEAM_TOLERANCE, UvLayout, UvMesh, read_layout_npy, read_layout_obj, seam_vertices, split_seams,
    uv_islands, vertex_corner_uvs, vertex_uvs,
};
pub use map::{
    PNG_RANGE, UvMap, WORKING_UNITS, decode_png16, encode_png16, from_training_sample, is_map_file,
    join_halves, read_map, read_map_with_holes, resize, split_halves, to_training_sample,
    write_map,
};
pub use mask::{rasterise_vertex_mask, vertex_mask_from_uv_mask};
pub use pad::pad_islands;
pub use preview::{preview_layout, preview_map};
pub use raster::{Coverage, rasterise};
pub use sampler::{map_to_tensor, sample_bilinear, sample_bilinear_cpu, uv_to_pixel};
pub use transfer::{
    CornerParents, corner_parents_from_locations, locate_vertices, subdivide_with_parents,
    transfer_layout,
};
