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

    /// [`PointIndex::nearest`] warm-started from a previous answer: `hint` is an index
    /// (`< N`) believed to be near `q` — typically `q`'s nearest point in the previous
    /// iteration of an optimisation, when the points or the queries have moved a little.
    ///
    /// `cutoff2`: a squared distance at which the caller stops caring (a Chamfer that
    /// prunes pairs with `d² ≥ cutoff2`). When the hint is farther than that, the search is
    /// bounded by `cutoff2` (kiddo's `nearest_n(1).within(cutoff2)`), which prunes every
    /// cell beyond it — cheap for a query far from the cloud, the case the warm start is
    /// for (scan points with no template nearby).
    ///
    /// Returns, exactly as [`PointIndex::nearest`] does (up to ties): the nearest point,
    /// whenever its distance is `< cutoff2` (always, without a cutoff). Otherwise (only
    /// with a cutoff) some point at distance `> cutoff2 · (1 + 1e-5)` — `hint`, or the
    /// nearest point; callers that prune pairs at `d² ≥ cutoff2` cannot tell the
    /// difference (the margin covers recomputing `d²` in another order or in f64). `dist2`
    /// is always the returned point's own distance (our rounding, as in [`Neighbor`]).
    /// Kiddo's distance may differ from ours by a few ulps, so the bound is widened by a
    /// relative `1e-5` (≫ the ≤ 6ε difference of two f32 sums of three squares). A
    /// `hint ≥ N` (e.g. `u32::MAX`, "none") gives the cold query. A non-finite `q` gets
    /// [`Neighbor::NONE`].
    ///
    /// Why the hint does not bound every search: kiddo's `nearest_one` finds a near-final
    /// bound in the query's own leaf anyway, and its bounded `nearest_n` path costs more per
    /// node (a result collection, a sort): with the hint's distance as the bound of every
    /// query, `register_stage1_step` took 142–147 ms against 119–129 ms cold (alternating
    /// runs, 2026-12-17, loaded 2-core machine).
    pub fn nearest_warm(&self, q: Vec3, hint: u32, cutoff2: Option<f32>) -> Neighbor {
        if !q.is_finite() {
            return Neighbor::NONE;
        }
        if hint as usize >= self.points.len() {
            return self.nearest(q);
        }
        let start = self.neighbor(hint, q);
        match cutoff2 {
            // Nothing within the cutoff: the hint (farther than the cutoff) stands in.
            Some(c) if start.dist2 > widen(c) => self.nearest_within(q, c).unwrap_or(start),
            _ => self.nearest(q),
        }
    }

    /// The nearest point to `q` if its (kiddo) squared distance is within `bound2`
    /// widened by a relative `1e-5`; `None` when no point is that close.
    fn nearest_within(&self, q: Vec3, bound2: f32) -> Option<Neighbor> {
        let widened = widen(bound2);
        self.tree
            .query(&q.to_array())
            .nearest_n::<SquaredEuclidean<f32>>(NonZeroUsize::MIN)
            .within(widened)
            .execute()
            .first()
            .map(|hit| self.neighbor(hit.item, q))
    }

    /// [`PointIndex::nearest_warm`] for every query, `[Q]` with hints `[Q]` → `[Q]`, in
    /// parallel (rayon). Errors when the lengths differ.
    pub fn nearest_batch_warm(
        &self,
        qs: &[Vec3],
        hints: &[u32],
        cutoff2: Option<f32>,
    ) -> Result<Vec<Neighbor>> {
        if qs.len() != hints.len() {
            return Err(GeomError::ShapeMismatch(format!(
                "{} queries but {} warm-start hints",
                qs.len(),
                hints.len()
            )));
        }
        Ok(qs
            .par_iter()
            .zip(hints.par_iter())
            .with_min_len(256)
            .map(|(&q, &h)| self.nearest_warm(q, h, cutoff2))
            .collect())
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

    /// The indices of every point whose squared distance to `q` is at most `radius2`
    /// (kiddo's rounding, widened by a relative `1e-5` so no point at our rounding's
    /// `≤ radius2` is missed), in no particular order. None for a non-finite `q`.
    pub fn within(&self, q: Vec3, radius2: f32) -> Vec<u32> {
        if !q.is_finite() || !(radius2 >= 0.0) {
            return Vec::new();
        }
        self.tree
            .query(&q.to_array())
            .within::<SquaredEuclidean<f32>>(widen(radius2))
            .unsorted()
            .execute()
            .into_iter()
            .map(|hit| hit.item)
            .collect()
    }

    /// [`PointIndex::knn`] for every query, `[Q]` → `[Q][min(k, N)]`, in parallel.
    pub fn knn_batch(&self, qs: &[Vec3], k: usize) -> Vec<Vec<Neighbor>> {
        qs.par_iter()
            .with_min_len(64)
            .map(|&q| self.knn(q, k))
            .collect()
    }
}

/// `b · (1 + 1e-5) + f32::MIN_POSITIVE`: a squared-distance bound widened past any rounding
/// difference between two f32 evaluations of the same distance.
fn widen(b: f32) -> f32 {
    b * (1.0 + 1e-5) + f32::MIN_POSITIVE
}
