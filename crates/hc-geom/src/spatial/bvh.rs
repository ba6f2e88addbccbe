//! Nearest-primitive search over an `obvhs` BVH2 (branch and bound on box distances).
//!
//! obvhs ships ray and box-overlap traversals but no distance query, so this adds one:
//! depth-first with the nearer child first, pruning every node whose box is no closer
//! than the best primitive found so far. Used by [`super::MeshIndex`] for closest points
//! on triangles and by the point-index benchmark for an obvhs BVH over points.

use glam::{Vec3, Vec3A};
use obvhs::aabb::Aabb;
use obvhs::bvh2::Bvh2;

/// Squared distance from `p` to box `b`: `‖max(min − p, 0, p − max)‖²` (0 inside).
#[inline(always)]
pub fn point_aabb_dist2(p: Vec3A, b: &Aabb) -> f32 {
    let d = (b.min - p).max(p - b.max).max(Vec3A::ZERO);
    d.length_squared()
}

/// The primitive nearest to `q`: `(slot, dist2)` minimising `dist2_fn(slot)`, where `slot`
/// indexes `bvh.primitive_indices` (the BVH's primitive order) and `dist2_fn` returns the
/// exact squared distance from `q` to that primitive. `None` when the BVH is empty or no
/// primitive is closer than `max_dist2` (pass `f32::INFINITY` for no bound).
///
/// Exact as long as each primitive lies inside its leaf's box: a node is skipped only
/// when its box distance (a lower bound for everything inside) is `≥` the best so far.
pub fn bvh_nearest<F: FnMut(u32) -> f32>(
    bvh: &Bvh2,
    q: Vec3,
    max_dist2: f32,
    mut dist2_fn: F,
) -> Option<(u32, f32)> {
    let nodes = &bvh.nodes;
    if nodes.is_empty() {
        return None;
    }
    let q = Vec3A::from(q);
    let mut best: Option<(u32, f32)> = None;
    let mut best_d2 = max_dist2;
    // (node, lower bound); depth is ≤ bvh.max_depth, so the stack rarely grows.
    let mut stack: Vec<(u32, f32)> = Vec::with_capacity(bvh.max_depth.max(64));
    stack.push((0, point_aabb_dist2(q, nodes[0].aabb())));
    while let Some((id, bound)) = stack.pop() {
        if bound >= best_d2 {
            continue;
        }
        let node = &nodes[id as usize];
        if node.is_leaf() {
            for slot in node.first_index..node.first_index + node.prim_count {
                let d2 = dist2_fn(slot);
                if d2 < best_d2 {
                    best_d2 = d2;
                    best = Some((slot, d2));
                }
            }
            continue;
        }
        let (l, r) = (node.first_index, node.first_index + 1);
        let dl = point_aabb_dist2(q, nodes[l as usize].aabb());
        let dr = point_aabb_dist2(q, nodes[r as usize].aabb());
        // Push the farther child first so the nearer one is explored first.
        let (near, far) = if dl <= dr {
            ((l, dl), (r, dr))
        } else {
            ((r, dr), (l, dl))
        };
        if far.1 < best_d2 {
            stack.push(far);
        }
        if near.1 < best_d2 {
            stack.push(near);
        }
    }
    best
}
