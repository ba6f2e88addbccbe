//! Normals of a point set without faces: local PCA, oriented by propagation.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use glam::{DVec3, Vec3};
use nalgebra::{Matrix3, SymmetricEigen};

use crate::error::{GeomError, Result};
use crate::spatial::{Neighbor, PointIndex};

/// Unit normals of a point cloud, `[N]`, oriented consistently and pointing away from
/// the centroid: [`pca_normals`] over the `k` nearest neighbours, then
/// [`orient_normals`] over the symmetric k-NN graph.
///
/// Hoppe et al. 1992, "Surface reconstruction from unorganized points", §3.2–3.3.
/// Errors on fewer than 3 points or `k < 3`.
pub fn estimate_point_normals(points: &[Vec3], k: usize) -> Result<Vec<Vec3>> {
    if points.len() < 3 || k < 3 {
        return Err(GeomError::InvalidArgument(format!(
            "point normals need at least 3 points and 3 neighbours, got {} points and k = {k}",
            points.len()
        )));
    }
    let index = PointIndex::build(points)?;
    let knn = index.knn_batch(points, k);
    let mut normals = pca_normals(points, &knn);
    orient_normals(points, &knn, &mut normals);
    Ok(normals)
}

/// The unit eigenvector of the smallest eigenvalue of each point's neighbourhood
/// covariance `C = Σ (q − q̄)(q − q̄)ᵀ` over its neighbours `knn[i]` (in f64; sign
/// arbitrary), `[N]`. A neighbourhood with no spread gets `+z`.
pub fn pca_normals(points: &[Vec3], knn: &[Vec<Neighbor>]) -> Vec<Vec3> {
    knn.iter()
        .map(|nb| {
            let q: Vec<DVec3> = nb
                .iter()
                .map(|n| points[n.index as usize].as_dvec3())
                .collect();
            let mean = q.iter().copied().sum::<DVec3>() / q.len().max(1) as f64;
            let mut c = Matrix3::<f64>::zeros();
            for p in &q {
                let d = *p - mean;
                let d = nalgebra::Vector3::new(d.x, d.y, d.z);
                c += d * d.transpose();
            }
            let eigen = SymmetricEigen::new(c);
            let smallest = eigen.eigenvalues.imin();
            let v = eigen.eigenvectors.column(smallest);
            let n = DVec3::new(v[0], v[1], v[2]).as_vec3().normalize_or_zero();
            if n == Vec3::ZERO || eigen.eigenvalues.max() <= 0.0 {
                Vec3::Z
            } else {
                n
            }
        })
        .collect()
}

/// A graph edge on the propagation frontier, ordered by cost (then indices) for a
/// min-heap.
#[derive(Clone, Copy, PartialEq)]
struct Frontier {
    cost: f32,
    from: u32,
    to: u32,
}

impl Eq for Frontier {}

impl Ord for Frontier {
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .cost
            .total_cmp(&self.cost)
            .then(other.to.cmp(&self.to))
            .then(other.from.cmp(&self.from))
    }
}

impl PartialOrd for Frontier {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// Flip `normals` in place into one consistent orientation per connected component of
/// the symmetric k-NN graph `knn`, pointing away from the cloud's centroid.
///
/// Hoppe et al. 1992 §3.3: a minimum spanning tree of the graph with edge cost
/// `1 − |n_i · n_j|` (Prim's algorithm), traversed from a seed; each vertex takes the
/// sign that agrees with its parent's (`n_i · n_j ≥ 0`). Hoppe seeds at the point of
/// largest `z`; here the seed of each component is its point farthest from the centroid,
/// turned outward, and a component whose normals end up pointing inward on the whole
/// (`Σ n · (p − c)/‖p − c‖ < 0`) is flipped.
pub fn orient_normals(points: &[Vec3], knn: &[Vec<Neighbor>], normals: &mut [Vec3]) {
    let n = points.len();
    let mut adjacency: Vec<Vec<u32>> = vec![Vec::new(); n];
    for (i, nb) in knn.iter().enumerate() {
        for m in nb {
            if m.index as usize != i {
                adjacency[i].push(m.index);
                adjacency[m.index as usize].push(i as u32);
            }
        }
    }
    for a in &mut adjacency {
        a.sort_unstable();
        a.dedup();
    }
    let centroid = points.iter().map(|p| p.as_dvec3()).sum::<DVec3>() / n.max(1) as f64;
    let outward = |i: usize| (points[i].as_dvec3() - centroid).normalize_or_zero();
    let mut order: Vec<usize> = (0..n).collect();
    let far = |i: usize| (points[i].as_dvec3() - centroid).length_squared();
    order.sort_by(|&a, &b| far(b).total_cmp(&far(a)).then(a.cmp(&b)));
    let mut visited = vec![false; n];
    let mut heap = BinaryHeap::new();
    for &seed in &order {
        if visited[seed] {
            continue;
        }
        if normals[seed].as_dvec3().dot(outward(seed)) < 0.0 {
            normals[seed] = -normals[seed];
        }
        visited[seed] = true;
        let mut component = vec![seed];
        let push =
            |heap: &mut BinaryHeap<Frontier>, i: usize, normals: &[Vec3], visited: &[bool]| {
                for &j in &adjacency[i] {
                    if !visited[j as usize] {
                        let cost = 1.0 - normals[i].dot(normals[j as usize]).abs();
                        heap.push(Frontier {
                            cost,
                            from: i as u32,
                            to: j,
                        });
                    }
                }
            };
        push(&mut heap, seed, normals, &visited);
        while let Some(Frontier { from, to, .. }) = heap.pop() {
            let (from, to) = (from as usize, to as usize);
            if visited[to] {
                continue;
            }
            visited[to] = true;
            if normals[to].dot(normals[from]) < 0.0 {
                normals[to] = -normals[to];
            }
            component.push(to);
            push(&mut heap, to, normals, &visited);
        }
        let agreement: f64 = component
            .iter()
            .map(|&i| normals[i].as_dvec3().dot(outward(i)))
            .sum();
        if agreement < 0.0 {
            for &i in &component {
                normals[i] = -normals[i];
            }
        }
    }
}
