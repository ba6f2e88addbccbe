//! Triangle–triangle intersection and a BVH-based self-intersection check.
//!
//! Two triangles intersect when an edge of one crosses the other (Möller's "edge against
//! triangle" formulation of the segment tests; *A fast triangle-triangle intersection
//! test*, JGT 2(2), 1997, discusses the equivalent interval form). For non-coplanar
//! triangles that is exact: if the two intersect, their intersection segment has its end
//! points on edges, so some edge of one meets the other. Coplanar overlapping pairs (zero
//! volume between them) are not reported; a closed surface cannot reach that state without
//! also having a crossing pair, and the check is meant for such surfaces.
//!
//! Pairs that share vertices are adjacent in the mesh and touch by construction: sharing
//! an edge is never an intersection; sharing one vertex `s`, they intersect only if the
//! edge opposite `s` in one crosses the other (an edge through `s` meets the other's plane
//! only at `s` unless the two are coplanar).

use glam::{Vec3, Vec3A};
use obvhs::BvhBuildParams;
use obvhs::aabb::Aabb;
use obvhs::bvh2::builder::build_bvh2;
use rayon::prelude::*;

use super::ray::ray_triangle_intersect;
use crate::error::{GeomError, Result};
use crate::mesh::TriMesh;

/// Whether segment `p → q` meets triangle `t` (end points and triangle boundary included).
pub fn segment_intersects_triangle(p: Vec3, q: Vec3, t: [Vec3; 3]) -> bool {
    ray_triangle_intersect(p, q - p, t[0], t[1], t[2], 0.0, 1.0).is_some()
}

/// Whether triangles `a` and `b` (no shared vertices assumed) intersect: some edge of one
/// meets the other.
pub fn triangles_intersect(a: [Vec3; 3], b: [Vec3; 3]) -> bool {
    let edges = |t: [Vec3; 3]| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])];
    edges(a)
        .iter()
        .any(|&(p, q)| segment_intersects_triangle(p, q, b))
        || edges(b)
            .iter()
            .any(|&(p, q)| segment_intersects_triangle(p, q, a))
}

/// Whether faces `fa` and `fb` of `mesh` intersect other than where they share vertices
/// (see the module docs for the rules on shared vertices and edges).
pub fn faces_intersect(mesh: &TriMesh, fa: usize, fb: usize) -> bool {
    let (ia, ib) = (mesh.faces()[fa], mesh.faces()[fb]);
    let shared: Vec<u32> = ia.iter().copied().filter(|v| ib.contains(v)).collect();
    let (ta, tb) = (mesh.triangle(fa), mesh.triangle(fb));
    match shared.len() {
        0 => triangles_intersect(ta, tb),
        1 => {
            let s = shared[0];
            let opposite = |ids: [u32; 3], t: [Vec3; 3]| {
                let k = ids.iter().position(|&v| v == s).unwrap_or(0);
                (t[(k + 1) % 3], t[(k + 2) % 3])
            };
            let (p, q) = opposite(ia, ta);
            let (r, u) = opposite(ib, tb);
            segment_intersects_triangle(p, q, tb) || segment_intersects_triangle(r, u, ta)
        }
        // Sharing an edge (or, for a duplicated face, all three vertices).
        _ => false,
    }
}

/// All pairs `(i, j)`, `i < j`, of intersecting faces of `mesh`, sorted.
///
/// Candidate pairs come from a BVH over the faces' boxes (obvhs BVH2, box-overlap
/// traversal), then [`faces_intersect`] decides. `O(F log F)` for a surface without
/// intersections; runs in parallel over faces (rayon).
pub fn self_intersections(mesh: &TriMesh) -> Result<Vec<[u32; 2]>> {
    if mesh.num_faces() == 0 {
        return Ok(Vec::new());
    }
    if u32::try_from(mesh.num_faces()).is_err() {
        return Err(GeomError::InvalidMesh(format!(
            "{} faces exceed the u32 index range",
            mesh.num_faces()
        )));
    }
    let boxes: Vec<Aabb> = (0..mesh.num_faces())
        .map(|f| {
            let [a, b, c] = mesh.triangle(f).map(Vec3A::from);
            Aabb::new(a.min(b).min(c), a.max(b).max(c))
        })
        .collect();
    let bvh = build_bvh2(
        &boxes,
        BvhBuildParams::fast_build(),
        &mut std::time::Duration::default(),
    );
    let mut pairs: Vec<[u32; 2]> = (0..mesh.num_faces())
        .into_par_iter()
        .with_min_len(256)
        .flat_map_iter(|fa| {
            let mut found = Vec::new();
            bvh.aabb_traverse(boxes[fa], |bvh, node| {
                let node = &bvh.nodes[node as usize];
                for slot in node.first_index..node.first_index + node.prim_count {
                    let fb = bvh.primitive_indices[slot as usize] as usize;
                    if fb > fa
                        && boxes[fb].intersect_aabb(&boxes[fa])
                        && faces_intersect(mesh, fa, fb)
                    {
                        found.push([fa as u32, fb as u32]);
                    }
                }
                true
            });
            found
        })
        .collect();
    pairs.sort_unstable();
    Ok(pairs)
}
