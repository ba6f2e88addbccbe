//! Closest points and ray hits on a triangle mesh (a BVH2 from `obvhs`).

use std::time::Duration;

use glam::{Vec3, Vec3A};
use obvhs::BvhBuildParams;
use obvhs::aabb::Aabb;
use obvhs::bvh2::Bvh2;
use obvhs::bvh2::builder::build_bvh2;
use obvhs::ray::{Ray, RayHit as ObvhsHit};
use rayon::prelude::*;

use super::bvh::{bvh_nearest, point_aabb_dist2};
use super::ray::ray_triangle_intersect;
use super::triangle::{closest_point_on_triangle, point_triangle_dist2};
use crate::error::{GeomError, Result};
use crate::mesh::TriMesh;

/// The point of a mesh closest to a query.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClosestPoint {
    /// The face it lies on (index into the mesh's faces).
    pub face: u32,
    /// Its barycentric coordinates on that face's corners, in face order (sum 1, all ≥ 0).
    pub bary: [f32; 3],
    /// The point itself.
    pub point: Vec3,
    /// `‖point − q‖²`.
    pub dist2: f32,
}

impl ClosestPoint {
    /// What a non-finite query gets: no face (`u32::MAX`) and NaN everywhere else.
    pub const NONE: ClosestPoint = ClosestPoint {
        face: u32::MAX,
        bary: [f32::NAN; 3],
        point: Vec3::NAN,
        dist2: f32::NAN,
    };
}

/// Where a ray first meets a mesh.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayHit {
    /// The face hit.
    pub face: u32,
    /// Barycentric coordinates of the hit on that face's corners, in face order.
    pub bary: [f32; 3],
    /// Ray parameter: `point = origin + t·dir`, in units of `dir`.
    pub t: f32,
    /// The hit point, `origin + t·dir`.
    pub point: Vec3,
}

/// A BVH over a mesh's triangles for closest-point and ray queries.
///
/// Built with obvhs's PLOC builder (`medium_build`: reinsertion, ≤ 8 triangles a leaf).
/// The triangles are stored in BVH leaf order so a leaf reads contiguous memory;
/// `face_ids` maps back to the mesh's face indices. The index owns a copy of the
/// triangles: it stays valid if the mesh is dropped, and goes stale if it is deformed
/// (rebuild it: 202 ms for
/// 160K faces on 2 threads in `benches/spatial.rs`).
pub struct MeshIndex {
    bvh: Bvh2,
    /// `[F]` triangle corners, in BVH slot order.
    tris: Vec<[Vec3; 3]>,
    /// `[F]` mesh face index of each slot.
    face_ids: Vec<u32>,
}

impl std::fmt::Debug for MeshIndex {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MeshIndex")
            .field("faces", &self.tris.len())
            .finish()
    }
}

impl MeshIndex {
    /// Build the BVH over `mesh`'s faces. Errors on a mesh without faces.
    ///
    /// Degenerate (zero-area) faces are kept: closest points treat them as segments or
    /// points, and rays never hit them.
    pub fn build(mesh: &TriMesh) -> Result<Self> {
        if mesh.num_faces() == 0 {
            return Err(GeomError::InvalidMesh(
                "cannot build a mesh index over a mesh without faces".into(),
            ));
        }
        if u32::try_from(mesh.num_faces()).is_err() {
            return Err(GeomError::InvalidMesh(format!(
                "{} faces exceed the u32 index range",
                mesh.num_faces()
            )));
        }
        // Boxes are padded by ~8 ulps of the mesh's largest coordinate so that the f32
        // slab test of the ray traversal cannot reject a box whose triangle the f64
        // intersection test would hit (a grazing ray through a corner). Padding only
        // loosens the bounds: closest points stay exact.
        let scale = mesh
            .bounding_box()
            .map_or(0.0, |bb| bb.min.abs().max(bb.max.abs()).max_element());
        let pad = Vec3A::splat(1e-6 * scale);
        let aabbs: Vec<Aabb> = (0..mesh.num_faces())
            .map(|f| {
                let [a, b, c] = mesh.triangle(f).map(Vec3A::from);
                Aabb::new(a.min(b).min(c) - pad, a.max(b).max(c) + pad)
            })
            .collect();
        let bvh = build_bvh2(
            &aabbs,
            BvhBuildParams::medium_build(),
            &mut Duration::default(),
        );
        let face_ids = bvh.primitive_indices.clone();
        let tris = face_ids
            .iter()
            .map(|&f| mesh.triangle(f as usize))
            .collect();
        Ok(MeshIndex {
            bvh,
            tris,
            face_ids,
        })
    }

    /// Number of indexed faces `F`.
    pub fn num_faces(&self) -> usize {
        self.tris.len()
    }

    /// The point of the mesh closest to `q` (exact: BVH branch and bound on box
    /// distances, then [`closest_point_on_triangle`] per candidate). Ties between faces
    /// (e.g. a query closest to a shared vertex or edge) may pick any of them. A
    /// non-finite `q` gets [`ClosestPoint::NONE`].
    pub fn closest_point(&self, q: Vec3) -> ClosestPoint {
        if !q.is_finite() {
            return ClosestPoint::NONE;
        }
        let qa = Vec3A::from(q);
        let found = bvh_nearest(&self.bvh, q, f32::INFINITY, |slot, bound| {
            let [a, b, c] = self.tris[slot as usize];
            // The triangle's own box is a lower bound: skip the exact test when it
            // cannot beat the best so far (most candidates in a visited leaf).
            let (a3, b3, c3) = (Vec3A::from(a), Vec3A::from(b), Vec3A::from(c));
            let tri_box = Aabb::new(a3.min(b3).min(c3), a3.max(b3).max(c3));
            if point_aabb_dist2(qa, &tri_box) >= bound {
                return f32::INFINITY;
            }
            point_triangle_dist2(q, a, b, c)
        });
        let Some((slot, _)) = found else {
            return ClosestPoint::NONE; // unreachable for finite q: the BVH is not empty
        };
        let [a, b, c] = self.tris[slot as usize];
        let (point, bary) = closest_point_on_triangle(q, a, b, c);
        ClosestPoint {
            face: self.face_ids[slot as usize],
            bary,
            point,
            dist2: (point - q).length_squared(),
        }
    }

    /// [`MeshIndex::closest_point`] for every query, `[Q]` → `[Q]`, in parallel (rayon).
    pub fn closest_points(&self, qs: &[Vec3]) -> Vec<ClosestPoint> {
        qs.par_iter()
            .with_min_len(128)
            .map(|&q| self.closest_point(q))
            .collect()
    }

    /// The first hit of the ray `origin + t·dir` with `0 ≤ t < t_max`, both triangle
    /// sides counting (obvhs's BVH2 ray traversal, Möller–Trumbore per triangle).
    /// `None` on a miss, a zero or non-finite `dir`, or a non-finite `origin`.
    pub fn raycast(&self, origin: Vec3, dir: Vec3, t_max: f32) -> Option<RayHit> {
        if !origin.is_finite()
            || !dir.is_finite()
            || dir == Vec3::ZERO
            || t_max.is_nan()
            || t_max <= 0.0
        {
            return None;
        }
        let ray = make_ray(origin, dir, t_max);
        let mut hit = ObvhsHit::none();
        let any = self.bvh.ray_traverse(ray, &mut hit, |r, slot| {
            let [a, b, c] = self.tris[slot];
            ray_triangle_intersect(origin, dir, a, b, c, 0.0, r.tmax)
                .map_or(f32::INFINITY, |(t, _)| t)
        });
        if !any {
            return None;
        }
        let slot = hit.primitive_id as usize;
        let [a, b, c] = self.tris[slot];
        let (t, bary) = ray_triangle_intersect(origin, dir, a, b, c, 0.0, t_max)?;
        Some(RayHit {
            face: self.face_ids[slot],
            bary,
            t,
            point: origin + t * dir,
        })
    }

    /// [`MeshIndex::raycast`] for every `(origin, dir)`, `[R]` → `[R]`, in parallel.
    pub fn raycast_batch(&self, rays: &[(Vec3, Vec3)], t_max: f32) -> Vec<Option<RayHit>> {
        rays.par_iter()
            .with_min_len(128)
            .map(|&(o, d)| self.raycast(o, d, t_max))
            .collect()
    }
}

/// An obvhs ray with an exact reciprocal direction wherever it is representable.
///
/// obvhs's `Ray::new` clamps `1/d` to `±1/ε` for `|d| ≤ f32::EPSILON`; for a tiny but
/// non-zero component that underestimates the slab distances and can make a box test
/// miss. Only exact zeros (and subnormals, whose reciprocal overflows) keep the clamp,
/// where it is conservative: such a ray never enters a slab it starts outside of.
fn make_ray(origin: Vec3, dir: Vec3, t_max: f32) -> Ray {
    let mut ray = Ray::new(origin.into(), dir.into(), 0.0, t_max);
    let inv = |d: f32| {
        if d.abs() >= f32::MIN_POSITIVE {
            1.0 / d
        } else {
            obvhs::ray::safe_inverse(d)
        }
    };
    ray.inv_direction = Vec3A::new(inv(dir.x), inv(dir.y), inv(dir.z));
    ray
}
