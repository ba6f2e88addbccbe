//! PCA baseline over the same maps: a Gaussian in the span of the top principal components,
//! `x = μ + Σ_k √λ_k ε_k v_k`, `ε ~ N(0, I)` (HeadCraft compares against it).
//!
//! The decompositions are nalgebra's (`SymmetricEigen`, `QR`); the passes over the data
//! (`N` maps of `D` values, gigabytes at thousands of maps) are streaming products here,
//! parallel over rows or columns, so the centred data is never copied. Three routes to the
//! same thin SVD `X̃ = U Σ Vᵀ` of the centred data, chosen by size:
//! - `D ≤ N`: the `D × D` scatter matrix `X̃ᵀX̃ = V Σ² Vᵀ`;
//! - `N < D`, `N ≤ EXACT_MAX`: the `N × N` Gram matrix `X̃X̃ᵀ = U Σ² Uᵀ`, `v_k = X̃ᵀu_k/σ_k`;
//! - otherwise the randomized range finder with power iterations (Halko, Martinsson &
//!   Tropp 2011, algorithms 4.4 and 5.1): `Q` spans `X̃Ω` for a Gaussian `Ω` (`D × l`,
//!   `l = K + OVERSAMPLING`), re-orthonormalised after every product with `X̃` or `X̃ᵀ`;
//!   then the small `B = QᵀX̃` is decomposed through `BBᵀ`. Exact when the data has rank
//!   `≤ l`; otherwise the error is governed by `σ_{l+1}` shrunk by the power iterations.
//!
//! The covariance eigenvalues are `σ_k² / (N − 1)`.

use std::path::Path;

use nalgebra::{DMatrix, SymmetricEigen};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rayon::prelude::*;

use crate::error::{GanError, Result};
use crate::rng::{normal_vec, standard_normal};

/// Up to this many maps (with more values per map than maps) the `N × N` Gram matrix is
/// decomposed exactly: `N²D/2` multiply-adds, against `≈ 2(q+1)·N·D·l` for the randomized
/// route.
pub const EXACT_MAX: usize = 512;
/// Extra random directions of the range finder (Halko et al. recommend 5–10).
pub const OVERSAMPLING: usize = 10;
/// Power iterations of the range finder: each multiplies the decay of the spectrum.
pub const POWER_ITERATIONS: usize = 2;
/// The range finder's random matrix is drawn from this seed: a fit is a function of the
/// data alone.
const RANGE_SEED: u64 = 0x5ca1_ab1e;

/// Mean, principal directions (unit, row `k` is `v_k`, `[K][D]`) and variances `[K]`.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Pca {
    pub mean: Vec<f64>,
    pub components: Vec<Vec<f64>>,
    pub variances: Vec<f64>,
}

/// The centred data `X̃` (`N × D`) as the maps and their mean, never materialised.
struct Centred<'a> {
    maps: &'a [Vec<f64>],
    mean: &'a [f64],
}

impl Centred<'_> {
    fn n(&self) -> usize {
        self.maps.len()
    }

    fn d(&self) -> usize {
        self.mean.len()
    }

    /// `X̃ M` for `M` `D × l`: `N × l`.
    fn times(&self, m: &DMatrix<f64>) -> DMatrix<f64> {
        let l = m.ncols();
        let rows: Vec<Vec<f64>> = self
            .maps
            .par_iter()
            .map(|x| {
                let c: Vec<f64> = x.iter().zip(self.mean).map(|(a, b)| a - b).collect();
                (0..l)
                    .map(|j| c.iter().zip(m.column(j).iter()).map(|(a, b)| a * b).sum())
                    .collect()
            })
            .collect();
        DMatrix::from_fn(self.n(), l, |i, j| rows[i][j])
    }

    /// `X̃ᵀ M` for `M` `N × l`: `D × l`, parallel over column blocks of the data.
    fn transpose_times(&self, m: &DMatrix<f64>) -> DMatrix<f64> {
        const BLOCK: usize = 4096;
        let (d, l) = (self.d(), m.ncols());
        let blocks: Vec<Vec<f64>> = (0..d.div_ceil(BLOCK))
            .into_par_iter()
            .map(|b| {
                let span = b * BLOCK..((b + 1) * BLOCK).min(d);
                let width = span.len();
                // Row-major `[width][l]` partial sums of this block.
                let mut acc = vec![0.0; width * l];
                for (i, x) in self.maps.iter().enumerate() {
                    let (xs, mu) = (&x[span.clone()], &self.mean[span.clone()]);
                    for j in 0..l {
                        let q = m[(i, j)];
                        if q == 0.0 {
                            continue;
                        }
                        for t in 0..width {
                            acc[t * l + j] += (xs[t] - mu[t]) * q;
                        }
                    }
                }
                acc
            })
            .collect();
        let mut out = DMatrix::zeros(d, l);
        for (b, acc) in blocks.iter().enumerate() {
            for (t, row) in acc.chunks(l).enumerate() {
                for (j, v) in row.iter().enumerate() {
                    out[(b * BLOCK + t, j)] = *v;
                }
            }
        }
        out
    }

    /// The `N × N` Gram matrix `X̃X̃ᵀ`.
    fn gram(&self) -> DMatrix<f64> {
        let n = self.n();
        let centred: Vec<Vec<f64>> = self
            .maps
            .par_iter()
            .map(|x| x.iter().zip(self.mean).map(|(a, b)| a - b).collect())
            .collect();
        let rows: Vec<Vec<f64>> = (0..n)
            .into_par_iter()
            .map(|i| {
                (0..n)
                    .map(|j| centred[i].iter().zip(&centred[j]).map(|(a, b)| a * b).sum())
                    .collect()
            })
            .collect();
        DMatrix::from_fn(n, n, |i, j| rows[i][j])
    }

    /// The `D × D` scatter matrix `X̃ᵀX̃`.
    fn scatter(&self) -> DMatrix<f64> {
        let d = self.d();
        let mut s = DMatrix::zeros(d, d);
        let mut c = vec![0.0; d];
        for x in self.maps {
            c.iter_mut()
                .zip(x.iter().zip(self.mean))
                .for_each(|(v, (a, b))| *v = a - b);
            for j in 0..d {
                for i in 0..d {
                    s[(i, j)] += c[i] * c[j];
                }
            }
        }
        s
    }
}

/// Eigenpairs of a symmetric matrix (nalgebra's `SymmetricEigen`), largest first.
fn eigen_descending(m: DMatrix<f64>) -> Vec<(f64, Vec<f64>)> {
    let e = SymmetricEigen::new(m);
    let mut pairs: Vec<(f64, Vec<f64>)> = e
        .eigenvalues
        .iter()
        .zip(e.eigenvectors.column_iter())
        .map(|(&v, col)| (v, col.iter().copied().collect()))
        .collect();
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
    pairs
}

/// Unit columns `X̃ᵀ u / σ` for the left singular vectors `u` (columns of `u`).
fn right_vectors(x: &Centred, u: &DMatrix<f64>, sigma: &[f64]) -> Vec<Vec<f64>> {
    let v = x.transpose_times(u);
    v.column_iter()
        .zip(sigma)
        .map(|(col, s)| col.iter().map(|a| a / s).collect())
        .collect()
}

/// The top `k` singular triplets' `(σ², v)` of `X̃`, largest first.
fn top_singular(x: &Centred, k: usize) -> Vec<(f64, Vec<f64>)> {
    let (n, d) = (x.n(), x.d());
    if d <= n {
        return eigen_descending(x.scatter()).into_iter().take(k).collect();
    }
    let l = (k + OVERSAMPLING).min(n);
    if n <= EXACT_MAX || l == n {
        let pairs: Vec<(f64, Vec<f64>)> = eigen_descending(x.gram())
            .into_iter()
            .take(k)
            .filter(|(s2, _)| *s2 > 0.0)
            .collect();
        let u = DMatrix::from_fn(n, pairs.len(), |i, j| pairs[j].1[i]);
        let sigma: Vec<f64> = pairs.iter().map(|(s2, _)| s2.sqrt()).collect();
        let v = right_vectors(x, &u, &sigma);
        return pairs.into_iter().map(|(s2, _)| s2).zip(v).collect();
    }
    let mut rng = StdRng::seed_from_u64(RANGE_SEED);
    let omega = DMatrix::from_vec(d, l, normal_vec(&mut rng, d * l));
    let mut q = x.times(&omega).qr().q();
    for _ in 0..POWER_ITERATIONS {
        let z = x.transpose_times(&q).qr().q();
        q = x.times(&z).qr().q();
    }
    // B = QᵀX̃ = Zᵀ with Z = X̃ᵀQ (D × l); BBᵀ = ZᵀZ = W S² Wᵀ, v = Z w / s.
    let z = x.transpose_times(&q);
    let pairs: Vec<(f64, Vec<f64>)> = eigen_descending(z.transpose() * &z)
        .into_iter()
        .take(k)
        .filter(|(s2, _)| *s2 > 0.0)
        .collect();
    pairs
        .into_iter()
        .map(|(s2, w)| {
            let s = s2.sqrt();
            let v = &z * nalgebra::DVector::from_vec(w);
            (s2, v.iter().map(|a| a / s).collect())
        })
        .collect()
}

impl Pca {
    /// Fit on `maps` (`[N][D]`), keeping at most `max_components` directions (and only
    /// those with positive variance). Deterministic.
    pub fn fit(maps: &[Vec<f64>], max_components: usize) -> Result<Self> {
        let n = maps.len();
        if n < 2 {
            return Err(GanError::Config("PCA needs at least two maps".into()));
        }
        let d = maps[0].len();
        if maps.iter().any(|m| m.len() != d) {
            return Err(GanError::Shape("PCA maps differ in size".into()));
        }
        if let Some((i, j)) = maps
            .iter()
            .enumerate()
            .find_map(|(i, m)| m.iter().position(|v| !v.is_finite()).map(|j| (i, j)))
        {
            return Err(GanError::Data(format!(
                "PCA: map {i}, value {j} is {}",
                maps[i][j]
            )));
        }
        let mut mean = vec![0.0; d];
        for m in maps {
            mean.iter_mut().zip(m).for_each(|(a, b)| *a += b / n as f64);
        }
        let x = Centred { maps, mean: &mean };
        let triplets = top_singular(&x, max_components.min(n.min(d)));
        let top = triplets.first().map_or(0.0, |t| t.0);
        let mut components = Vec::new();
        let mut variances = Vec::new();
        for (s2, v) in triplets {
            // Below this the direction is round-off of a rank-deficient matrix.
            if s2 <= 1e-12 * top.max(1e-300) {
                break;
            }
            components.push(v);
            variances.push(s2 / (n as f64 - 1.0));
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

#[cfg(test)]
mod tests {
    use super::*;

    /// `x_i = μ + Σ_k σ_k u_k(i) v_k` with orthonormal, zero-mean cosine columns `u_k` (over
    /// the `n` maps) and orthonormal cosine rows `v_k` (over the `d` values): the thin SVD of
    /// the centred data is known exactly, so the PCA is `v_k` with variance `σ_k²/(n − 1)`.
    fn known(n: usize, d: usize, sigma: &[f64]) -> (Vec<Vec<f64>>, Vec<f64>, Vec<Vec<f64>>) {
        let tau = std::f64::consts::TAU;
        let u = |k: usize, i: usize| {
            (2.0 / n as f64).sqrt() * (tau * (k + 1) as f64 * i as f64 / n as f64).cos()
        };
        let v: Vec<Vec<f64>> = (0..sigma.len())
            .map(|k| {
                (0..d)
                    .map(|j| {
                        (2.0 / d as f64).sqrt() * (tau * (k + 2) as f64 * j as f64 / d as f64).cos()
                    })
                    .collect()
            })
            .collect();
        let mean: Vec<f64> = (0..d).map(|j| 0.3 + 0.01 * j as f64).collect();
        let maps = (0..n)
            .map(|i| {
                (0..d)
                    .map(|j| {
                        mean[j]
                            + (0..sigma.len())
                                .map(|k| sigma[k] * u(k, i) * v[k][j])
                                .sum::<f64>()
                    })
                    .collect()
            })
            .collect();
        (maps, mean, v)
    }

    fn check(n: usize, d: usize) {
        let sigma = [50.0, 30.0, 20.0, 10.0, 5.0];
        let (maps, mean, v) = known(n, d, &sigma);
        let pca = Pca::fit(&maps, 8).unwrap();
        assert_eq!(pca.components.len(), 5, "rank 5 ({n} × {d})");
        for (a, b) in pca.mean.iter().zip(&mean) {
            assert!((a - b).abs() < 1e-9);
        }
        for k in 0..5 {
            let want = sigma[k] * sigma[k] / (n as f64 - 1.0);
            let got = pca.variances[k];
            assert!(
                (got - want).abs() < 1e-9 * want,
                "{n} × {d}, σ_{k}²: {got} vs {want}"
            );
            let dot: f64 = pca.components[k]
                .iter()
                .zip(&v[k])
                .map(|(a, b)| a * b)
                .sum();
            assert!(
                (dot.abs() - 1.0).abs() < 1e-9,
                "{n} × {d}, v_{k}: |⟨v, v*⟩| = {dot}"
            );
        }
    }

    #[test]
    fn scatter_route_recovers_a_known_decomposition() {
        check(200, 40);
    }

    #[test]
    fn gram_route_recovers_a_known_decomposition() {
        check(60, 300);
    }

    #[test]
    fn randomized_route_recovers_a_known_decomposition() {
        // More maps than EXACT_MAX and more values than maps: the range finder.
        check(EXACT_MAX + 88, 900);
    }

    /// Full rank with a decaying tail: the randomized route's top directions and variances
    /// match the exact Gram route's closely (the power iterations at work).
    #[test]
    fn randomized_route_matches_the_exact_route_on_noisy_data() {
        let (n, d) = (EXACT_MAX + 40, 700);
        let (mut maps, _, _) = known(n, d, &[50.0, 30.0, 20.0, 10.0, 5.0]);
        let mut rng = StdRng::seed_from_u64(4);
        for m in &mut maps {
            m.iter_mut()
                .for_each(|x| *x += 0.01 * standard_normal(&mut rng));
        }
        let fast = Pca::fit(&maps, 5).unwrap();
        let x_mean = fast.mean.clone();
        let x = Centred {
            maps: &maps,
            mean: &x_mean,
        };
        // The exact route on the same data, forced through the Gram matrix.
        let exact: Vec<(f64, Vec<f64>)> = eigen_descending(x.gram()).into_iter().take(5).collect();
        for k in 0..5 {
            let want = exact[k].0 / (n as f64 - 1.0);
            assert!((fast.variances[k] - want).abs() < 1e-6 * want, "σ_{k}²");
        }
        let u = DMatrix::from_fn(n, 5, |i, j| exact[j].1[i]);
        let s: Vec<f64> = exact.iter().map(|e| e.0.sqrt()).collect();
        for (k, v) in right_vectors(&x, &u, &s).iter().enumerate() {
            let dot: f64 = fast.components[k].iter().zip(v).map(|(a, b)| a * b).sum();
            assert!(dot.abs() > 1.0 - 1e-6, "v_{k}: {dot}");
        }
    }

    #[test]
    fn non_finite_maps_are_refused() {
        let e = Pca::fit(&[vec![0.0, 1.0], vec![f64::NAN, 1.0]], 2).unwrap_err();
        assert!(e.to_string().contains("map 1, value 0 is NaN"), "{e}");
    }
}
