//! Statistical outlier removal for point clouds.

use glam::Vec3;

use crate::error::Result;
use crate::spatial::PointIndex;

/// Points whose mean distance to their `k` nearest neighbours exceeds `μ + ratio·σ`, the
/// mean and standard deviation of that distance over the cloud (true = outlier), `[N]`.
///
/// Rusu et al. 2008, "Towards 3D point cloud based object maps for household
/// environments" (PCL's `StatisticalOutlierRemoval`, Open3D's
/// `remove_statistical_outlier`). A cloud of at most `k` points has no outliers.
pub fn statistical_outliers(points: &[Vec3], k: usize, ratio: f32) -> Result<Vec<bool>> {
    if points.len() <= k || k == 0 {
        return Ok(vec![false; points.len()]);
    }
    let index = PointIndex::build(points)?;
    let knn = index.knn_batch(points, k + 1);
    let mean_distance: Vec<f64> = knn
        .iter()
        .enumerate()
        .map(|(i, nb)| {
            let others = nb.iter().filter(|n| n.index as usize != i).take(k);
            others.map(|n| (n.dist2 as f64).sqrt()).sum::<f64>() / k as f64
        })
        .collect();
    let n = mean_distance.len() as f64;
    let mu = mean_distance.iter().sum::<f64>() / n;
    let var = mean_distance
        .iter()
        .map(|d| (d - mu) * (d - mu))
        .sum::<f64>()
        / n;
    let limit = mu + ratio as f64 * var.sqrt();
    Ok(mean_distance.iter().map(|&d| d > limit).collect())
}
