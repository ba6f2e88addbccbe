//! Laplacian smoothing on vertex subsets: seam bands and region pre-smoothing.

use glam::Vec3;
use hc_geom::mesh::{VertexRegions, vertex_one_rings};
use hc_geom::uv::{SEAM_TOLERANCE, UvLayout, seam_vertices};

use super::RegionSmoothing;
use crate::error::{OptimError, Result};

/// Uniform umbrella smoothing `x_i ← x_i + λ (mean_{j∈N(i)} x_j − x_i)` on the vertices
/// flagged in `mask` (`[V]`), the others held fixed, `iterations` Jacobi sweeps (the update
/// of `hc_geom::diff::laplacian_smooth`, restricted to a set; Taubin 1995). `rings`: the
/// one-rings `[V]`. Every output is an affine combination of inputs, so the smoothing
/// commutes with rigid motions.
pub fn smooth_subset(
    positions: &[Vec3],
    rings: &[Vec<u32>],
    mask: &[bool],
    lambda: f32,
    iterations: usize,
) -> Result<Vec<Vec3>> {
    if rings.len() != positions.len() || mask.len() != positions.len() {
        return Err(OptimError::InvalidArgument(format!(
            "smoothing: {} positions, {} one-rings, {} mask flags",
            positions.len(),
            rings.len(),
            mask.len()
        )));
    }
    if !(lambda > 0.0 && lambda <= 1.0) {
        return Err(OptimError::InvalidArgument(format!(
            "smoothing step λ must be in (0, 1], got {lambda}"
        )));
    }
    let active: Vec<usize> = (0..positions.len())
        .filter(|&i| mask[i] && !rings[i].is_empty())
        .collect();
    let mut x = positions.to_vec();
    let mut next = x.clone();
    for _ in 0..iterations {
        for &i in &active {
            let mean =
                rings[i].iter().map(|&j| x[j as usize]).sum::<Vec3>() / rings[i].len() as f32;
            next[i] = x[i] + lambda * (mean - x[i]);
        }
        std::mem::swap(&mut x, &mut next);
        for &i in &active {
            next[i] = x[i];
        }
    }
    Ok(x)
}

/// `mask` grown by `k` rings (a vertex joins when a one-ring neighbour is in).
pub fn dilate(mask: &[bool], rings: &[Vec<u32>], k: usize) -> Vec<bool> {
    let mut m = mask.to_vec();
    for _ in 0..k {
        let prev = m.clone();
        for (i, r) in rings.iter().enumerate() {
            if !prev[i] && r.iter().any(|&j| prev[j as usize]) {
                m[i] = true;
            }
        }
    }
    m
}

/// `[V]` the vertices of seam-straddling triangles: every triangle with a corner on a
/// seam vertex (one with several distinct UVs in `layout`) contributes its three vertices.
pub fn seam_band(num_vertices: usize, faces: &[[u32; 3]], layout: &UvLayout) -> Result<Vec<bool>> {
    let seam = seam_vertices(num_vertices, faces, layout, SEAM_TOLERANCE)?;
    let mut band = vec![false; num_vertices];
    for f in faces {
        if f.iter().any(|&v| seam[v as usize]) {
            f.iter().for_each(|&v| band[v as usize] = true);
        }
    }
    Ok(band)
}

/// The largest offset difference `‖d_i − d_j‖` over mesh edges with an endpoint in `at`
/// (`[V]` flags, e.g. the seam vertices): how far a map jumps across a seam.
pub fn seam_jump(offsets: &[Vec3], rings: &[Vec<u32>], at: &[bool]) -> f32 {
    (0..offsets.len())
        .filter(|&i| at[i])
        .flat_map(|i| rings[i].iter().map(move |&j| (i, j as usize)))
        .map(|(i, j)| (offsets[i] - offsets[j]).length())
        .fold(0.0, f32::max)
}

/// The dense template pre-smoothed region by region (`passes` in order, λ = 1). Returns the
/// positions and the names of regions `regions` lacks (their passes skip those names).
pub fn presmooth(
    positions: &[Vec3],
    faces: &[[u32; 3]],
    regions: &VertexRegions,
    passes: &[RegionSmoothing],
) -> Result<(Vec<Vec3>, Vec<String>)> {
    let n = positions.len();
    let rings = vertex_one_rings(n, faces);
    let mut missing = Vec::new();
    let mut x = positions.to_vec();
    let set = |names: &[String], missing: &mut Vec<String>| -> Vec<bool> {
        let mut m = vec![false; n];
        for name in names {
            match regions.get(name) {
                Some(ids) => ids.iter().for_each(|&i| m[i as usize] = true),
                None => {
                    if !missing.contains(name) {
                        missing.push(name.clone());
                    }
                }
            }
        }
        m
    };
    for pass in passes {
        let mut mask = set(&pass.regions, &mut missing);
        let minus = set(&pass.minus, &mut missing);
        mask.iter_mut().zip(&minus).for_each(|(m, o)| *m &= !o);
        x = smooth_subset(&x, &rings, &mask, 1.0, pass.iterations)?;
    }
    Ok((x, missing))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subset_smoothing_moves_only_the_mask_and_dilation_grows_by_rings() {
        // A path 0-1-2-3-4.
        let rings: Vec<Vec<u32>> = vec![vec![1], vec![0, 2], vec![1, 3], vec![2, 4], vec![3]];
        let x: Vec<Vec3> = [0.0, 0.0, 5.0, 0.0, 0.0]
            .iter()
            .map(|&y| Vec3::new(0.0, y, 0.0))
            .collect();
        let mask = [false, false, true, false, false];
        let y = smooth_subset(&x, &rings, &mask, 1.0, 1).unwrap();
        assert_eq!(y[2].y, 0.0);
        assert_eq!(y[1], x[1]);
        assert!(smooth_subset(&x, &rings, &mask, 0.0, 1).is_err());
        let d = dilate(&mask, &rings, 1);
        assert_eq!(d, vec![false, true, true, true, false]);
        assert_eq!(seam_jump(&x, &rings, &mask), 5.0);
    }
}
