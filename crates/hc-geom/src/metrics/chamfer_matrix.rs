//! Chamfer distances between every pair of clouds of two sets, on k-d trees built once.

use glam::Vec3;
use rayon::prelude::*;

use crate::error::{GeomError, Result};
use crate::spatial::PointIndex;

/// A cloud with its nearest-neighbour index, built once and queried by every pair.
///
/// The points are stored in Morton (Z-order) order: Chamfer sums do not depend on the
/// order, and consecutive queries from such a cloud land in nearby tree nodes (memory
/// locality; not separately benchmarked).
#[derive(Debug)]
pub struct IndexedCloud {
    index: PointIndex,
}

/// Interleave the low 10 bits of `v` with two zero bits between each.
fn spread_bits(mut v: u32) -> u32 {
    v &= 0x3ff;
    v = (v | (v << 16)) & 0x0300_00ff;
    v = (v | (v << 8)) & 0x0300_f00f;
    v = (v | (v << 4)) & 0x030c_30c3;
    v = (v | (v << 2)) & 0x0924_9249;
    v
}

impl IndexedCloud {
    /// Index `points` (`[n]`, n ≥ 1, finite).
    ///
    /// Errors: as [`PointIndex::build`] (empty cloud, non-finite coordinate).
    pub fn new(points: &[Vec3]) -> Result<Self> {
        let mut sorted = points.to_vec();
        if let Some(first) = points.first() {
            let (lo, hi) = points
                .iter()
                .fold((*first, *first), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
            let extent = (hi - lo).max_element();
            if extent.is_finite() && extent > 0.0 {
                let scale = 1023.0 / extent;
                let key = |p: &Vec3| {
                    let q = ((*p - lo) * scale).clamp(Vec3::ZERO, Vec3::splat(1023.0));
                    spread_bits(q.x as u32)
                        | (spread_bits(q.y as u32) << 1)
                        | (spread_bits(q.z as u32) << 2)
                };
                sorted.sort_by_cached_key(key);
            }
        }
        Ok(IndexedCloud {
            index: PointIndex::build(&sorted)?,
        })
    }

    /// The points (`[n]`, Morton order).
    pub fn points(&self) -> &[Vec3] {
        self.index.points()
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.index.len()
    }

    /// Always false (an index is never empty).
    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    /// `Σ_{x ∈ X} min_{y ∈ self} ‖x − y‖²` over the points of `x`, in `f64`.
    fn sum_nearest_dist2(&self, x: &IndexedCloud) -> f64 {
        x.points()
            .iter()
            .map(|&q| self.index.nearest(q).dist2 as f64)
            .sum()
    }
}

/// The Chamfer distance PointFlow reports (squared, mean per direction):
/// `CD(X, Y) = 1/|X| Σ_{x∈X} min_{y∈Y} ‖x − y‖² + 1/|Y| Σ_{y∈Y} min_{x∈X} ‖x − y‖²`.
/// Symmetric, zero for identical clouds. Sequential: [`pairwise_chamfer`] parallelises
/// over pairs.
pub fn chamfer_cd(x: &IndexedCloud, y: &IndexedCloud) -> f64 {
    y.sum_nearest_dist2(x) / x.len() as f64 + x.sum_nearest_dist2(y) / y.len() as f64
}

/// A dense `rows × cols` matrix of distances, row-major.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DistanceMatrix {
    pub rows: usize,
    pub cols: usize,
    /// `[rows·cols]`, entry `(i, j)` at `i·cols + j`.
    pub data: Vec<f64>,
}

impl DistanceMatrix {
    /// Entry `(i, j)`.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.data[i * self.cols + j]
    }

    /// Row `i`, `[cols]`.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.cols..(i + 1) * self.cols]
    }

    /// The transpose, `cols × rows`.
    pub fn transpose(&self) -> DistanceMatrix {
        let mut data = vec![0.0; self.data.len()];
        for i in 0..self.rows {
            for j in 0..self.cols {
                data[j * self.rows + i] = self.get(i, j);
            }
        }
        DistanceMatrix {
            rows: self.cols,
            cols: self.rows,
            data,
        }
    }

    /// For each row, the column of its smallest entry (the first on ties), `[rows]`.
    /// `None` when there are no columns.
    pub fn row_argmin(&self) -> Option<Vec<usize>> {
        (self.cols > 0).then(|| {
            (0..self.rows)
                .map(|i| {
                    let r = self.row(i);
                    (0..self.cols).fold(0, |b, j| if r[j] < r[b] { j } else { b })
                })
                .collect()
        })
    }
}

/// `CD(aᵢ, bⱼ)` for every pair, `[|A|] × [|B|]` → `|A| × |B|`, all pairs in parallel
/// (rayon; each pair is `|aᵢ| + |bⱼ|` sequential k-d tree queries).
///
/// Errors: an empty set.
pub fn pairwise_chamfer(a: &[IndexedCloud], b: &[IndexedCloud]) -> Result<DistanceMatrix> {
    if a.is_empty() || b.is_empty() {
        return Err(GeomError::InvalidArgument(format!(
            "pairwise Chamfer of sets of {} and {} clouds: both need at least one",
            a.len(),
            b.len()
        )));
    }
    let cols = b.len();
    let data = (0..a.len() * cols)
        .into_par_iter()
        .map(|k| chamfer_cd(&a[k / cols], &b[k % cols]))
        .collect();
    Ok(DistanceMatrix {
        rows: a.len(),
        cols,
        data,
    })
}

/// `CD(aᵢ, aⱼ)` within one set, `|A| × |A|`: only `i < j` is computed (in parallel), the
/// matrix is filled symmetrically and its diagonal is zero.
///
/// Errors: an empty set.
pub fn self_chamfer(a: &[IndexedCloud]) -> Result<DistanceMatrix> {
    if a.is_empty() {
        return Err(GeomError::InvalidArgument(
            "self Chamfer of an empty set".into(),
        ));
    }
    let n = a.len();
    let pairs: Vec<(usize, usize)> = (0..n)
        .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
        .collect();
    let values: Vec<f64> = pairs
        .par_iter()
        .map(|&(i, j)| chamfer_cd(&a[i], &a[j]))
        .collect();
    let mut data = vec![0.0; n * n];
    for (&(i, j), v) in pairs.iter().zip(values) {
        data[i * n + j] = v;
        data[j * n + i] = v;
    }
    Ok(DistanceMatrix {
        rows: n,
        cols: n,
        data,
    })
}
