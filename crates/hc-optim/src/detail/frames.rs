//! Per-vertex tangent frames and displacements expressed in them (HeadCraft §3.3: the
//! displacements are rotated with the changing normals when the head is animated).

use glam::{Mat3, Vec3};

use crate::error::{OptimError, Result};

/// `[V]` orthonormal frames `[t, b, n]` (columns) of a mesh with vertices `positions` and
/// `faces`: `n` the area-weighted vertex normal `Σ_f (e₁ × e₂)` normalised, `t` the edge to
/// the first one-ring neighbour (`rings[i]`, a topological choice) projected onto the
/// tangent plane (the next neighbour when that one is parallel to `n`), `b = n × t`.
///
/// Built from positions alone by cross products and projections, so under a rigid motion
/// `x ↦ Rx + c` every frame becomes `R·F`: displacements carried by the frames move with
/// the surface exactly (up to rounding). Vertices in no face get the identity.
pub fn tangent_frames(
    positions: &[Vec3],
    faces: &[[u32; 3]],
    rings: &[Vec<u32>],
) -> Result<Vec<Mat3>> {
    let n = positions.len();
    if rings.len() != n {
        return Err(OptimError::InvalidArgument(format!(
            "{} one-rings for {n} vertices",
            rings.len()
        )));
    }
    let mut normals = vec![Vec3::ZERO; n];
    for f in faces {
        let [a, b, c] = f.map(|v| positions[v as usize]);
        let w = (b - a).cross(c - a);
        f.iter().for_each(|&v| normals[v as usize] += w);
    }
    Ok((0..n)
        .map(|i| {
            let nrm = normals[i].normalize_or_zero();
            if nrm == Vec3::ZERO {
                return Mat3::IDENTITY;
            }
            let t = rings[i]
                .iter()
                .map(|&j| {
                    let e = positions[j as usize] - positions[i];
                    e - nrm * nrm.dot(e)
                })
                .find(|t| t.length_squared() > 1e-20 * (1.0 + positions[i].length_squared()))
                .map(Vec3::normalize)
                .unwrap_or_else(|| nrm.any_orthonormal_vector());
            Mat3::from_cols(t, nrm.cross(t), nrm)
        })
        .collect())
}

/// Displacements in local coordinates: `l_i = F_iᵀ d_i`.
pub fn to_local(frames: &[Mat3], d: &[Vec3]) -> Vec<Vec3> {
    frames
        .iter()
        .zip(d)
        .map(|(f, d)| f.transpose() * *d)
        .collect()
}

/// World displacements from local ones: `d_i = F_i l_i`.
pub fn from_local(frames: &[Mat3], l: &[Vec3]) -> Vec<Vec3> {
    frames.iter().zip(l).map(|(f, l)| *f * *l).collect()
}
