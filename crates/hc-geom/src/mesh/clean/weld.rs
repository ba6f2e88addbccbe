//! Welding: vertices at the same position, or within a tolerance, become one.

use std::collections::HashMap;

use glam::Vec3;

use crate::mesh::Aabb;

use crate::mesh::DisjointSets;

/// Which vertex each vertex is merged into, and how many were merged.
#[derive(Clone, Debug, PartialEq)]
pub struct Weld {
    /// `[V]`: the representative of each vertex (the smallest index of its cluster; a
    /// vertex that is not merged is its own representative).
    pub representative: Vec<u32>,
    /// Vertices merged into another at exactly the same position.
    pub exact: usize,
    /// Vertices merged into another within the tolerance but not at the same position.
    pub close: usize,
}

/// Weld `positions`: first exact duplicates (bitwise equal after `−0 → +0`), then
/// vertices closer than `tolerance` (transitively: clusters are the connected components
/// of the graph `‖p_i − p_j‖ ≤ tolerance`, as MeshLab's "merge close vertices"). The
/// cluster keeps its smallest index and that vertex's position.
///
/// The close pairs come from a uniform grid of cell side `tolerance`: a vertex is compared
/// with the vertices of the 27 cells around it. `tolerance = 0` welds exact duplicates only,
/// and so does a tolerance below `1e-12` × the extent of the points (under f32's
/// resolution of their coordinates, and more cells than an `i64` counts).
pub fn weld_vertices(positions: &[Vec3], tolerance: f32) -> Weld {
    let n = positions.len();
    let mut sets = DisjointSets::new(n);
    let mut first: HashMap<[u32; 3], u32> = HashMap::with_capacity(n);
    let mut exact = 0;
    for (i, p) in positions.iter().enumerate() {
        let key = (*p + Vec3::ZERO).to_array().map(f32::to_bits);
        let j = *first.entry(key).or_insert(i as u32);
        if j != i as u32 {
            sets.union(j, i as u32);
            exact += 1;
        }
    }
    let mut close = 0;
    let bounds = Aabb::from_points(positions);
    let extent = bounds.map_or(0.0, |b| b.size().max_element());
    if tolerance.is_finite() && tolerance > 0.0 && tolerance >= 1e-12 * extent {
        let origin = bounds.map_or(Vec3::ZERO, |b| b.min);
        let cell = |p: Vec3| {
            ((p - origin) / tolerance)
                .floor()
                .to_array()
                .map(|c| c as i64)
        };
        let mut grid: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
        // Only one vertex per exact position enters the grid: its duplicates are welded.
        for (i, p) in positions.iter().enumerate() {
            if sets.find(i as u32) == i as u32 {
                grid.entry(cell(*p)).or_default().push(i as u32);
            }
        }
        let t2 = tolerance * tolerance;
        for (i, &p) in positions.iter().enumerate() {
            if sets.find(i as u32) != i as u32 && exact_duplicate(positions, &mut sets, i) {
                continue;
            }
            let c = cell(p);
            for dz in -1..=1 {
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let Some(bucket) = grid.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) else {
                            continue;
                        };
                        for &j in bucket {
                            if j as usize > i
                                && (positions[j as usize] - p).length_squared() <= t2
                                && sets.union(i as u32, j)
                            {
                                close += 1;
                            }
                        }
                    }
                }
            }
        }
    }
    Weld {
        representative: sets.roots(),
        exact,
        close,
    }
}

/// Whether vertex `i` sits exactly on its representative (an exact duplicate, already
/// welded, whose neighbours its representative visits).
fn exact_duplicate(positions: &[Vec3], sets: &mut DisjointSets, i: usize) -> bool {
    let r = sets.find(i as u32) as usize;
    positions[r] + Vec3::ZERO == positions[i] + Vec3::ZERO
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_and_close_duplicates_join_the_smallest_index() {
        let p = vec![
            Vec3::ZERO,
            Vec3::X,
            Vec3::new(-0.0, 0.0, 0.0),
            Vec3::X + Vec3::splat(1e-4),
            Vec3::Y,
        ];
        let w = weld_vertices(&p, 1e-3);
        assert_eq!(w.representative, vec![0, 1, 0, 1, 4]);
        assert_eq!((w.exact, w.close), (1, 1));
        let exact_only = weld_vertices(&p, 0.0);
        assert_eq!(exact_only.representative, vec![0, 1, 0, 3, 4]);
        assert_eq!((exact_only.exact, exact_only.close), (1, 0));
    }

    #[test]
    fn a_tolerance_below_float_resolution_welds_exact_duplicates_only() {
        let far = Vec3::splat(1e6);
        let p = vec![far, far + Vec3::X * 0.125, Vec3::ZERO];
        let w = weld_vertices(&p, 1e-7);
        assert_eq!(w.representative, vec![0, 1, 2]);
        assert_eq!(weld_vertices(&p, 0.2).representative, vec![0, 0, 2]);
    }

    #[test]
    fn chains_within_the_tolerance_form_one_cluster() {
        let p: Vec<Vec3> = (0..5).map(|i| Vec3::X * (i as f32 * 0.9e-3)).collect();
        let w = weld_vertices(&p, 1e-3);
        assert_eq!(w.representative, vec![0; 5]);
        assert_eq!(w.close, 4);
    }
}
