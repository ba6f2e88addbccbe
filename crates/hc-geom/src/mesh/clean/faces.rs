//! Face filters: degenerate, duplicated and overstretched triangles.

use std::collections::HashSet;

use glam::Vec3;

use crate::mesh::unique_edges;

/// Whether a face names one vertex twice (after welding, a collapsed edge).
pub fn repeats_vertex(f: [u32; 3]) -> bool {
    f[0] == f[1] || f[1] == f[2] || f[0] == f[2]
}

/// Faces whose area `½‖(b − a) × (c − a)‖` is below `min_area` (true = degenerate), `[F]`.
pub fn zero_area_faces(positions: &[Vec3], faces: &[[u32; 3]], min_area: f32) -> Vec<bool> {
    faces
        .iter()
        .map(|&[a, b, c]| {
            let (pa, pb, pc) = (
                positions[a as usize],
                positions[b as usize],
                positions[c as usize],
            );
            0.5 * (pb - pa).cross(pc - pa).length() < min_area
        })
        .collect()
}

/// Faces on the same three vertices as an earlier face, in either orientation (true =
/// duplicate; the first occurrence is kept), `[F]`.
pub fn duplicate_faces(faces: &[[u32; 3]]) -> Vec<bool> {
    let mut seen = HashSet::with_capacity(faces.len());
    faces
        .iter()
        .map(|f| {
            let mut key = *f;
            key.sort_unstable();
            !seen.insert(key)
        })
        .collect()
}

/// The median length of the unique edges of `faces` (`None` without faces).
pub fn median_edge_length(positions: &[Vec3], faces: &[[u32; 3]]) -> Option<f32> {
    let mut lengths: Vec<f32> = unique_edges(faces)
        .iter()
        .map(|&[a, b]| positions[a as usize].distance(positions[b as usize]))
        .collect();
    if lengths.is_empty() {
        return None;
    }
    let mid = lengths.len() / 2;
    let (_, m, _) = lengths.select_nth_unstable_by(mid, f32::total_cmp);
    Some(*m)
}

/// Faces with an edge longer than `factor` × the median edge length (true = too long),
/// `[F]`.
///
/// A range image triangulated on its pixel grid joins foreground and background pixels at
/// a silhouette with long, nearly view-aligned triangles ("flying pixels", "veils"); on a
/// scan whose sampling is otherwise even they are the faces whose edges are far above
/// the median (the maximum-edge-length test of range-image meshing, relative to the
/// median so that it holds in any unit).
pub fn long_edge_faces(positions: &[Vec3], faces: &[[u32; 3]], factor: f32) -> Vec<bool> {
    let Some(median) = median_edge_length(positions, faces) else {
        return vec![false; faces.len()];
    };
    let limit = factor * median;
    faces
        .iter()
        .map(|&[a, b, c]| {
            let p = |v: u32| positions[v as usize];
            p(a).distance(p(b)) > limit
                || p(b).distance(p(c)) > limit
                || p(c).distance(p(a)) > limit
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn duplicates_in_either_orientation_after_the_first() {
        let f = [[0, 1, 2], [2, 1, 0], [1, 2, 0], [0, 1, 3]];
        assert_eq!(duplicate_faces(&f), vec![false, true, true, false]);
    }

    #[test]
    fn zero_area_and_long_edges() {
        let p = [Vec3::ZERO, Vec3::X, Vec3::Y, 2.0 * Vec3::X, Vec3::X * 50.0];
        let f = [[0, 1, 2], [0, 1, 3], [1, 2, 4]];
        assert_eq!(zero_area_faces(&p, &f, 1e-9), vec![false, true, false]);
        assert_eq!(long_edge_faces(&p, &f, 10.0), vec![false, false, true]);
        assert!(repeats_vertex([3, 1, 3]) && !repeats_vertex([0, 1, 2]));
    }
}
