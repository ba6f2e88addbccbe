//! PCA baseline over the same maps: a Gaussian in the span of the top principal components,
//! `x = μ + Σ_k √λ_k ε_k v_k`, `ε ~ N(0, I)` (HeadCraft compares against it).
//!
//! Fitted through the `N × N` Gram matrix of the centred data (`N` maps ≪ `D` values per
//! map): `K = X̃ X̃ᵀ = U Λ Uᵀ` by cyclic Jacobi rotations, then `v_k = X̃ᵀ u_k / √λ_k`
//! and the covariance eigenvalues are `λ_k / (N − 1)`.

use std::path::Path;

use rand::rngs::StdRng;

use crate::error::{GanError, Result};
use crate::rng::standard_normal;

/// Mean, principal directions (unit, row `k` is `v_k`, `[K][D]`) and variances `[K]`.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Pca {
    pub mean: Vec<f64>,
    pub components: Vec<Vec<f64>>,
    pub variances: Vec<f64>,
}

/// Eigen-decomposition of a symmetric `n × n` matrix (row-major) by cyclic Jacobi sweeps.
/// Returns eigenvalues and eigenvectors as columns of the returned `n × n` matrix.
pub fn symmetric_eigen(mut a: Vec<f64>, n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut v = vec![0.0; n * n];
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    for _sweep in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i * n + j].powi(2))
            .sum();
        let diag: f64 = (0..n).map(|i| a[i * n + i].powi(2)).sum();
        if off <= 1e-30 * diag.max(1e-300) {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p * n + q];
                if apq.abs() < 1e-300 {
                    continue;
                }
                let theta = (a[q * n + q] - a[p * n + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (akp, akq) = (a[k * n + p], a[k * n + q]);
                    a[k * n + p] = c * akp - s * akq;
                    a[k * n + q] = s * akp + c * akq;
                }
                for k in 0..n {
                    let (apk, aqk) = (a[p * n + k], a[q * n + k]);
                    a[p * n + k] = c * apk - s * aqk;
                    a[q * n + k] = s * apk + c * aqk;
                }
                for k in 0..n {
                    let (vkp, vkq) = (v[k * n + p], v[k * n + q]);
                    v[k * n + p] = c * vkp - s * vkq;
                    v[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    ((0..n).map(|i| a[i * n + i]).collect(), v)
}

impl Pca {
    /// Fit on `maps` (`[N][D]`), keeping at most `max_components` directions (and only
    /// those with positive variance).
    pub fn fit(maps: &[Vec<f64>], max_components: usize) -> Result<Self> {
        let n = maps.len();
        if n < 2 {
            return Err(GanError::Config("PCA needs at least two maps".into()));
        }
        let d = maps[0].len();
        if maps.iter().any(|m| m.len() != d) {
            return Err(GanError::Shape("PCA maps differ in size".into()));
        }
        let mut mean = vec![0.0; d];
        for m in maps {
            mean.iter_mut().zip(m).for_each(|(a, b)| *a += b / n as f64);
        }
        let centred: Vec<Vec<f64>> = maps
            .iter()
            .map(|m| m.iter().zip(&mean).map(|(a, b)| a - b).collect())
            .collect();
        let mut gram = vec![0.0; n * n];
        for i in 0..n {
            for j in i..n {
                let g: f64 = centred[i].iter().zip(&centred[j]).map(|(a, b)| a * b).sum();
                gram[i * n + j] = g;
                gram[j * n + i] = g;
            }
        }
        let (vals, vecs) = symmetric_eigen(gram, n);
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| vals[b].total_cmp(&vals[a]));
        let top = vals.iter().cloned().fold(0.0f64, f64::max);
        let mut components = Vec::new();
        let mut variances = Vec::new();
        for &k in order.iter().take(max_components) {
            let lambda = vals[k];
            if lambda <= 1e-12 * top.max(1e-300) {
                break;
            }
            let mut v = vec![0.0; d];
            for (i, c) in centred.iter().enumerate() {
                let u = vecs[i * n + k];
                v.iter_mut().zip(c).for_each(|(a, b)| *a += u * b);
            }
            let norm = lambda.sqrt();
            v.iter_mut().for_each(|a| *a /= norm);
            components.push(v);
            variances.push(lambda / (n as f64 - 1.0));
        }
        Ok(Pca {
            mean,
            components,
            variances,
        })
    }

    /// `count` samples `μ + Σ_k √var_k ε_k v_k`, `[count][D]`.
    pub fn sample(&self, rng: &mut StdRng, count: usize) -> Vec<Vec<f64>> {
        (0..count)
            .map(|_| {
                let mut x = self.mean.clone();
                for (v, var) in self.components.iter().zip(&self.variances) {
                    let e = standard_normal(rng) * var.sqrt();
                    x.iter_mut().zip(v).for_each(|(a, b)| *a += e * b);
                }
                x
            })
            .collect()
    }

    pub fn save(&self, path: &Path) -> Result<()> {
        let text =
            serde_json::to_string(self).map_err(|e| GanError::format(path, e.to_string()))?;
        hc_geom::io::write_atomic(path, text.as_bytes())?;
        Ok(())
    }

    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| GanError::io(path, e))?;
        serde_json::from_str(&text).map_err(|e| GanError::format(path, e.to_string()))
    }
}
