//! Bootstrap over the reference set (Efron 1979): the spread of MMD, COV, 1-NNA and JSD
//! when the held-out reference heads are one draw from the population rather than the
//! population itself.
//!
//! A resample is `|S_r|` indices into the reference drawn with replacement. Every metric
//! is recomputed from the matrices already built (no cloud is sampled or indexed again),
//! treating the copies of one reference shape as that shape counted several times:
//!
//! * MMD averages the column minima over the resample's entries;
//! * COV counts the entries whose shape is the nearest reference of some generated shape
//!   (a copy never competes with its original for the nearest-neighbour slot);
//! * 1-NNA's leave-one-out skips *every* copy of the cloud left out, so a duplicated shape
//!   is not its own neighbour at distance 0;
//! * JSD sums the copies' occupancy histograms.
//!
//! Several methods scored on the *same* resamples give paired differences, whose interval
//! is the one that says whether one method beats another.

use rand::Rng;

use super::chamfer_matrix::DistanceMatrix;
use super::coverage::{minimum_matching_distance, one_nn_accuracy};
use super::jsd::{OccupancyGrid, jensen_shannon_divergence};
use crate::error::{GeomError, Result};

/// `n` indices drawn uniformly with replacement from `0..n`: one bootstrap resample of an
/// `n`-element set.
pub fn resample_indices(n: usize, rng: &mut impl Rng) -> Vec<usize> {
    (0..n).map(|_| rng.random_range(0..n)).collect()
}

fn check_indices(resample: &[usize], n: usize) -> Result<()> {
    if resample.is_empty() {
        return Err(GeomError::InvalidArgument("an empty resample".into()));
    }
    if let Some(&i) = resample.iter().find(|&&i| i >= n) {
        return Err(GeomError::InvalidArgument(format!(
            "resample index {i} is outside a reference set of {n}"
        )));
    }
    Ok(())
}

/// The columns `resample` of `gen_ref` (`|S_g| × |S_r|` → `|S_g| × |resample|`).
pub fn select_columns(gen_ref: &DistanceMatrix, resample: &[usize]) -> Result<DistanceMatrix> {
    check_indices(resample, gen_ref.cols)?;
    let mut data = Vec::with_capacity(gen_ref.rows * resample.len());
    for i in 0..gen_ref.rows {
        let row = gen_ref.row(i);
        data.extend(resample.iter().map(|&j| row[j]));
    }
    Ok(DistanceMatrix {
        rows: gen_ref.rows,
        cols: resample.len(),
        data,
    })
}

/// `ref_ref` restricted to the resample (`|resample|²`), copies of one shape at `+∞` from
/// each other so that a leave-one-out neighbour search skips all of them.
pub fn select_reference(ref_ref: &DistanceMatrix, resample: &[usize]) -> Result<DistanceMatrix> {
    if ref_ref.rows != ref_ref.cols {
        return Err(GeomError::ShapeMismatch(format!(
            "a reference self-distance matrix must be square, got {}×{}",
            ref_ref.rows, ref_ref.cols
        )));
    }
    check_indices(resample, ref_ref.cols)?;
    let n = resample.len();
    let mut data = Vec::with_capacity(n * n);
    for &a in resample {
        data.extend(resample.iter().map(|&b| {
            if a == b {
                f64::INFINITY
            } else {
                ref_ref.get(a, b)
            }
        }));
    }
    Ok(DistanceMatrix {
        rows: n,
        cols: n,
        data,
    })
}

/// COV on a resample: the fraction of the resample's entries whose shape is the nearest
/// (among the shapes the resample holds) of some generated shape. With the identity
/// resample this is [`super::coverage::coverage`]; ties go to the lowest reference index.
pub fn resampled_coverage(gen_ref: &DistanceMatrix, resample: &[usize]) -> Result<f64> {
    check_indices(resample, gen_ref.cols)?;
    if gen_ref.rows == 0 {
        return Err(GeomError::InvalidArgument("COV: no generated shape".into()));
    }
    let mut present = vec![false; gen_ref.cols];
    for &j in resample {
        present[j] = true;
    }
    let mut covered = vec![false; gen_ref.cols];
    for i in 0..gen_ref.rows {
        let row = gen_ref.row(i);
        let nearest = (0..gen_ref.cols).filter(|&j| present[j]).fold(
            None,
            |best: Option<usize>, j| match best {
                Some(b) if row[b] <= row[j] => Some(b),
                _ => Some(j),
            },
        );
        if let Some(j) = nearest {
            covered[j] = true;
        }
    }
    let hits = resample.iter().filter(|&&j| covered[j]).count();
    Ok(hits as f64 / resample.len() as f64)
}

/// The sum of the histograms `grids[resample[k]]` over `k`.
pub fn resampled_occupancy(grids: &[OccupancyGrid], resample: &[usize]) -> Result<OccupancyGrid> {
    check_indices(resample, grids.len())?;
    let mut out = OccupancyGrid::default();
    for &j in resample {
        out.add(&grids[j]);
    }
    Ok(out)
}

/// MMD, COV and 1-NNA of a generated set on one resample of the reference, and JSD against
/// the resample's summed histogram: `gen_ref` is `|S_g| × |S_r|`, `gen_gen` `|S_g|²`,
/// `ref_ref` `|S_r|²`, `ref_grids` one histogram per reference cloud.
pub fn resampled_metrics(
    gen_ref: &DistanceMatrix,
    gen_gen: &DistanceMatrix,
    ref_ref: &DistanceMatrix,
    gen_grid: &OccupancyGrid,
    ref_grids: &[OccupancyGrid],
    resample: &[usize],
) -> Result<super::evaluate::SetMetrics> {
    if ref_grids.len() != gen_ref.cols {
        return Err(GeomError::ShapeMismatch(format!(
            "{} reference histograms for {} reference clouds",
            ref_grids.len(),
            gen_ref.cols
        )));
    }
    let columns = select_columns(gen_ref, resample)?;
    Ok(super::evaluate::SetMetrics {
        mmd: minimum_matching_distance(&columns)?,
        cov: resampled_coverage(gen_ref, resample)?,
        nna: one_nn_accuracy(gen_gen, &select_reference(ref_ref, resample)?, &columns)?,
        jsd: jensen_shannon_divergence(gen_grid, &resampled_occupancy(ref_grids, resample)?)?,
    })
}

/// A two-sided percentile interval of bootstrap replicates, with their mean and standard
/// deviation.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Interval {
    pub mean: f64,
    pub std: f64,
    /// The `(1 − level)/2` and `(1 + level)/2` quantiles (linear interpolation between
    /// order statistics, numpy's default).
    pub lo: f64,
    pub hi: f64,
    /// Coverage of `[lo, hi]`, e.g. 0.95.
    pub level: f64,
}

impl Interval {
    /// The percentile interval of `samples` at `level` (in `(0, 1)`). Errors: no samples,
    /// a non-finite one, a level outside `(0, 1)`.
    pub fn percentile(samples: &[f64], level: f64) -> Result<Interval> {
        if !(level > 0.0 && level < 1.0) {
            return Err(GeomError::InvalidArgument(format!(
                "an interval level must be in (0, 1), got {level}"
            )));
        }
        if samples.is_empty() || samples.iter().any(|v| !v.is_finite()) {
            return Err(GeomError::InvalidArgument(
                "an interval needs finite samples".into(),
            ));
        }
        let mut sorted = samples.to_vec();
        sorted.sort_by(f64::total_cmp);
        let n = sorted.len() as f64;
        let mean = sorted.iter().sum::<f64>() / n;
        let var = sorted.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
        let quantile = |q: f64| {
            let x = q * (n - 1.0);
            let (i, t) = (x.floor() as usize, x - x.floor());
            let j = (i + 1).min(sorted.len() - 1);
            sorted[i] + t * (sorted[j] - sorted[i])
        };
        Ok(Interval {
            mean,
            std: var.sqrt(),
            lo: quantile(0.5 * (1.0 - level)),
            hi: quantile(0.5 * (1.0 + level)),
            level,
        })
    }

    /// Whether the two intervals share a point.
    pub fn overlaps(&self, other: &Interval) -> bool {
        self.lo <= other.hi && other.lo <= self.hi
    }

    /// Whether 0 lies outside `[lo, hi]` (for an interval of differences: a significant one).
    pub fn excludes_zero(&self) -> bool {
        self.lo > 0.0 || self.hi < 0.0
    }
}
