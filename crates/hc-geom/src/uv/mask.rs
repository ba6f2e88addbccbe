//! Region masks both ways: a vertex region → a UV mask, a UV mask image → a vertex mask.

use super::bake::{BakeOptions, bake_vertex_values};
use super::layout::{SEAM_TOLERANCE, UvLayout, vertex_corner_uvs};
use crate::error::{GeomError, Result};
use crate::io::Image;

/// `[H·W]` UV mask of a vertex region (`[V]` flags): the 0/1 indicator is baked like any
/// per-vertex value and thresholded at ½ (a texel is in when the nearer corners of its face
/// are), then padded by `options.padding` texels.
pub fn rasterise_vertex_mask(
    num_vertices: usize,
    faces: &[[u32; 3]],
    layout: &UvLayout,
    region: &[bool],
    options: &BakeOptions,
) -> Result<Vec<bool>> {
    if region.len() != num_vertices {
        return Err(GeomError::ShapeMismatch(format!(
            "region has {} flags for {num_vertices} vertices",
            region.len()
        )));
    }
    let values: Vec<f32> = region.iter().map(|&r| if r { 1.0 } else { 0.0 }).collect();
    let baked = bake_vertex_values(num_vertices, faces, layout, &values, 1, options)?;
    Ok(baked
        .map
        .data()
        .iter()
        .zip(&baked.filled)
        .map(|(&v, &f)| f && v >= 0.5)
        .collect())
}

/// `[V]` vertex mask from a UV mask image (HeadCraft's stage-1/2 masks): channel `channel`
/// scaled to `[0, 1]` is read at the texel containing each of the vertex's UVs
/// (`row = ⌊(1 − v)·H⌋`, `col = ⌊u·W⌋`, clamped, as the official code does), and the vertex
/// is in when every one of its distinct UVs reads `≥ threshold` (a seam vertex is free
/// only if it is free on both sides). Vertices in no face are out.
pub fn vertex_mask_from_uv_mask(
    image: &Image,
    channel: u8,
    threshold: f32,
    num_vertices: usize,
    faces: &[[u32; 3]],
    layout: &UvLayout,
) -> Result<Vec<bool>> {
    let plane = image.channel_f32(channel)?;
    let (w, h) = (image.width as usize, image.height as usize);
    let uvs = vertex_corner_uvs(num_vertices, faces, layout, SEAM_TOLERANCE)?;
    Ok(uvs
        .iter()
        .map(|list| {
            !list.is_empty()
                && list.iter().all(|uv| {
                    let col = ((uv.x * w as f32).floor().max(0.0) as usize).min(w - 1);
                    let row = (((1.0 - uv.y) * h as f32).floor().max(0.0) as usize).min(h - 1);
                    plane[row * w + col] >= threshold
                })
        })
        .collect())
}
