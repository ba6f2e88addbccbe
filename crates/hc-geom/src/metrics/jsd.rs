//! Jensen–Shannon divergence between the occupancy histograms of two sets of clouds, on a
//! sparse grid (HeadCraft uses 512³ voxels: a dense grid would hold 134 M counters).

use std::collections::HashMap;

use glam::Vec3;

use crate::error::{GeomError, Result};

/// A cube of `resolution³` voxels: `min` corner and `side` length.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GridBox {
    pub min: Vec3,
    pub side: f32,
    pub resolution: u32,
}

impl GridBox {
    /// The cube `[-1, 1]³` (clouds normalised to the unit sphere).
    pub fn unit(resolution: u32) -> Result<Self> {
        GridBox::new(Vec3::splat(-1.0), 2.0, resolution)
    }

    /// A cube with `min` corner and `side`. Errors: `resolution` outside `1..=2²⁰`, a
    /// non-positive or non-finite side, a non-finite corner.
    pub fn new(min: Vec3, side: f32, resolution: u32) -> Result<Self> {
        if !(1..=1 << 20).contains(&resolution) {
            return Err(GeomError::InvalidArgument(format!(
                "grid resolution must be in 1..=1048576, got {resolution}"
            )));
        }
        if !(side.is_finite() && side > 0.0 && min.is_finite()) {
            return Err(GeomError::InvalidArgument(format!(
                "grid box needs a finite corner and a positive side, got {min:?} and {side}"
            )));
        }
        Ok(GridBox {
            min,
            side,
            resolution,
        })
    }

    /// The smallest cube around `points`' bounding box, centred on it and grown by the
    /// fraction `margin` of its side (so boundary points fall inside). Errors: no points.
    pub fn enclosing<'a>(
        points: impl IntoIterator<Item = &'a Vec3>,
        margin: f32,
        resolution: u32,
    ) -> Result<Self> {
        let mut it = points.into_iter();
        let first = *it
            .next()
            .ok_or_else(|| GeomError::InvalidArgument("a grid box around no points".into()))?;
        let (lo, hi) = it.fold((first, first), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
        let side = (hi - lo).max_element().max(f32::MIN_POSITIVE) * (1.0 + margin.max(0.0));
        GridBox::new(0.5 * (lo + hi) - Vec3::splat(0.5 * side), side, resolution)
    }

    /// The voxel `(i, j, k)` of `p` packed as `i·R² + j·R + k`. Points outside the cube go to
    /// the nearest boundary voxel, as PointFlow's nearest-grid-centre assignment does.
    /// `None` for a non-finite point.
    pub fn voxel(&self, p: Vec3) -> Option<u64> {
        if !p.is_finite() {
            return None;
        }
        let r = self.resolution as f32;
        let q = ((p - self.min) / self.side * r).floor();
        let c = |v: f32| v.clamp(0.0, r - 1.0) as u64;
        let r = self.resolution as u64;
        Some((c(q.x) * r + c(q.y)) * r + c(q.z))
    }
}

/// Point counts per occupied voxel (a sparse histogram).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OccupancyGrid {
    pub counts: HashMap<u64, u64>,
    pub total: u64,
}

impl OccupancyGrid {
    /// Counts of every point of every cloud of `clouds` in `grid` (PointFlow's
    /// `grid_counters`); non-finite points are skipped.
    pub fn from_clouds(clouds: &[Vec<Vec3>], grid: &GridBox) -> Self {
        let mut out = OccupancyGrid::default();
        for p in clouds.iter().flatten() {
            if let Some(v) = grid.voxel(*p) {
                *out.counts.entry(v).or_insert(0) += 1;
                out.total += 1;
            }
        }
        out
    }

    /// Add `other`'s counts to these.
    pub fn add(&mut self, other: &OccupancyGrid) {
        for (&v, &c) in &other.counts {
            *self.counts.entry(v).or_insert(0) += c;
        }
        self.total += other.total;
    }
}

/// `JSD(P ‖ Q) = H((P + Q)/2) − (H(P) + H(Q))/2` in bits (base-2 entropies, as PointFlow's
/// `jensen_shannon_divergence`), of the histograms normalised to sum 1. In `[0, 1]`: 0 for
/// equal histograms, 1 for disjoint supports; symmetric. Errors: an empty histogram.
pub fn jensen_shannon_divergence(p: &OccupancyGrid, q: &OccupancyGrid) -> Result<f64> {
    if p.total == 0 || q.total == 0 {
        return Err(GeomError::InvalidArgument(
            "JSD of an empty occupancy histogram".into(),
        ));
    }
    let (tp, tq) = (p.total as f64, q.total as f64);
    // The same quantity as ½ KL(P ‖ M) + ½ KL(Q ‖ M), M = (P + Q)/2, summed voxel by voxel:
    // every term of a voxel where P = Q is exactly 0, so equal histograms give exactly 0.
    let half_kl = |mine: &OccupancyGrid, t_mine: f64, other: &OccupancyGrid, t_other: f64| {
        mine.counts
            .iter()
            .map(|(v, &c)| {
                let a = c as f64 / t_mine;
                let b = other.counts.get(v).map_or(0.0, |&c| c as f64 / t_other);
                0.5 * a * (2.0 * a / (a + b)).log2()
            })
            .sum::<f64>()
    };
    let jsd = half_kl(p, tp, q, tq) + half_kl(q, tq, p, tp);
    // Rounding may leave a tiny negative value or overshoot 1.
    Ok(jsd.clamp(0.0, 1.0))
}

/// [`jensen_shannon_divergence`] of the occupancy histograms of two sets of clouds
/// (`[M][n]` each) in `grid`.
pub fn occupancy_jsd(a: &[Vec<Vec3>], b: &[Vec<Vec3>], grid: &GridBox) -> Result<f64> {
    jensen_shannon_divergence(
        &OccupancyGrid::from_clouds(a, grid),
        &OccupancyGrid::from_clouds(b, grid),
    )
}
