//! Nearest neighbours in a fixed point cloud (a k-d tree from `kiddo`).

use std::num::NonZeroUsize;

use glam::Vec3;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

use crate::error::{GeomError, Result};

/// One neighbour of a query: the point's index in the cloud and its squared distance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Neighbor {
    /// Index into [`PointIndex::points`].
    pub index: u32,
    /// `‖points[index] − q‖²`, computed as `(p − q).length_squared()` in `f32`.
    pub dist2: f32,
}

impl Neighbor {
    /// What a non-finite query gets: no index (`u32::MAX`) and a NaN distance.
    pub const NONE: Neighbor = Neighbor {
        index: u32::MAX,
        dist2: f32::NAN,
    };
}

/// A nearest-neighbour index over a fixed cloud of `N` points, built once, queried many
/// times (Chamfer correspondences, registration, metrics).
///
/// Backed by kiddo's `ImmutableKdTree<f32, 3>` (Eytzinger stems, buckets of 32). Chosen
/// over a BVH over the points built with obvhs (branch and bound, [`super::bvh_nearest`])
/// by `benches/spatial.rs` (100K random queries against 100K random points in the unit
/// cube, 2 rayon threads, release, one run on the shared 2-core dev machine under load):
/// median **kiddo 78.9 ms vs obvhs 426.6 ms** (kiddo 5.4× faster; building: 11.7 ms vs
/// 141.5 ms). Brute force took 405 ms for 1K queries, ≈ 510× kiddo's time per query.
///
/// Exact: `nearest` returns a point at the minimum distance (when several points tie,
/// any of them). Distances are recomputed here as `(p − q).length_squared()` so every
/// caller sees the same rounding as a brute-force loop would.
pub struct PointIndex {
    points: Vec<Vec3>,
    tree: ImmutableKdTree<f32, 3>,
}

impl std::fmt::Debug for PointIndex {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PointIndex")
            .field("len", &self.points.len())
            .finish()
    }
}

impl PointIndex {
    /// Build the index over `points` (`[N]`, copied).
    ///
    /// Errors: an empty cloud, a non-finite coordinate, a coordinate of magnitude
    /// `f32::MAX` (kiddo's sentinel), or more than `u32::MAX` points.
    pub fn build(points: &[Vec3]) -> Result<Self> {
        if points.is_empty() {
            return Err(GeomError::InvalidArgument(
                "cannot build a point index over an empty point cloud".into(),
            ));
        }
        if let Some(i) = points
            .iter()
            .position(|p| !p.is_finite() || p.abs().max_element() >= f32::MAX)
        {
            return Err(GeomError::InvalidArgument(format!(
                "point {i} of the cloud has a non-finite coordinate {:?}",
                points[i]
            )));
        }
        if u32::try_from(points.len()).is_err() {
            return Err(GeomError::InvalidArgument(format!(
                "{} points exceed the u32 index range",
                points.len()
            )));
        }
        let coords: Vec<[f32; 3]> = points.iter().map(|p| p.to_array()).collect();
        let tree = ImmutableKdTree::new_from_slice(&coords).map_err(|e| {
            GeomError::InvalidArgument(format!("k-d tree construction failed: {e}"))
        })?;
        Ok(PointIndex {
            points: points.to_vec(),
            tree,
        })
    }

    /// Number of points `N`.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Always false: an index is never built over an empty cloud.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The indexed points, `[N]`.
    pub fn points(&self) -> &[Vec3] {
        &self.points
    }

    fn neighbor(&self, index: u32, q: Vec3) -> Neighbor {
        Neighbor {
            index,
            dist2: (self.points[index as usize] - q).length_squared(),
        }
    }

    /// The point nearest to `q`. A non-finite `q` gets [`Neighbor::NONE`].
    pub fn nearest(&self, q: Vec3) -> Neighbor {
        if !q.is_finite() {
            return Neighbor::NONE;
        }
        let hit = self
            .tree
            .query(&q.to_array())
            .nearest_one::<SquaredEuclidean<f32>>()
            .execute();
        self.neighbor(hit.item, q)
    }

    /// [`PointIndex::nearest`] for every query, `[Q]` → `[Q]`, in parallel (rayon).
    pub fn nearest_batch(&self, qs: &[Vec3]) -> Vec<Neighbor> {
        qs.par_iter()
            .with_min_len(256)
            .map(|&q| self.nearest(q))
            .collect()
    }

    /// The `k` points nearest to `q`, sorted by increasing distance (`min(k, N)` of them;
    /// none for `k = 0` or a non-finite `q`). Ties at the k-th distance may pick any.
    pub fn knn(&self, q: Vec3, k: usize) -> Vec<Neighbor> {
        let Some(k) = NonZeroUsize::new(k.min(self.points.len())) else {
            return Vec::new();
        };
        if !q.is_finite() {
            return Vec::new();
        }
        let mut out: Vec<Neighbor> = self
            .tree
            .query(&q.to_array())
            .nearest_n::<SquaredEuclidean<f32>>(k)
            .execute()
            .into_iter()
            .map(|hit| self.neighbor(hit.item, q))
            .collect();
        // Re-sort on our own rounding of the distance (kiddo's may differ by an ulp).
        out.sort_by(|a, b| a.dist2.total_cmp(&b.dist2));
        out
    }

    /// [`PointIndex::knn`] for every query, `[Q]` → `[Q][min(k, N)]`, in parallel.
    pub fn knn_batch(&self, qs: &[Vec3], k: usize) -> Vec<Vec<Neighbor>> {
        qs.par_iter()
            .with_min_len(64)
            .map(|&q| self.knn(q, k))
            .collect()
    }
}
