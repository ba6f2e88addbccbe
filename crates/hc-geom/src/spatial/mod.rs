//! Spatial queries: nearest points, closest points on meshes, ray casting.
//!
//! - [`PointIndex`]: exact nearest / k-nearest neighbours in a fixed cloud (kiddo k-d tree).
//! - [`TrackedNearest`]: the same answers across an optimisation's iterations, certified
//!   from a snapshot where both clouds moved little.
//! - [`MeshIndex`]: closest point on a triangle mesh and first ray hit (obvhs BVH2).
//! - [`closest_point_on_triangle`], [`ray_triangle_intersect`]: the per-triangle kernels.
//! - [`self_intersections`], [`triangles_intersect`]: intersecting face pairs (BVH candidates).
//!
//! Everything here is discrete (indices, barycentrics) and runs outside the autodiff
//! graph; batch queries run in parallel with rayon.

mod bvh;
mod intersect;
mod mesh_index;
mod point_index;
mod ray;
mod tracked_nearest;
mod triangle;

pub use bvh::{bvh_nearest, point_aabb_dist2};
pub use intersect::{
    faces_intersect, segment_intersects_triangle, self_intersections, triangles_intersect,
};
pub use mesh_index::{ClosestPoint, MeshIndex, RayHit};
pub use point_index::{Neighbor, PointIndex};
pub use ray::ray_triangle_intersect;
pub use tracked_nearest::{TrackedNearest, TrackingStats};
pub use triangle::{closest_point_on_triangle, point_triangle_dist2};

/// The BVH crate behind [`MeshIndex`], re-exported so that callers of [`bvh_nearest`]
/// name the same `Bvh2` type (and version).
pub use obvhs;
