//! Distribution distance between sets of maps: squared MMD (Gretton et al. 2012) with a
//! Gaussian kernel on a fixed random feature map `φ(x) = tanh(P x / √D)` (P ~ N(0, 1),
//! seeded), so that comparisons between models use the same features.
//!
//! The kernel bandwidth matters: with 64 features and a unit bandwidth every pair of
//! distinct maps had `k ≈ 0` (squared feature distances ~10–40), so MMD² read ~0.016 for
//! both an untrained and a trained generator. [`median_bandwidth`] (the median heuristic,
//! Gretton et al. 2012, §8) puts the kernel's scale at the typical distance of the reference
//! set; compute it once on the real maps and reuse it for every comparison.

use rand::SeedableRng;
use rand::rngs::StdRng;

use crate::rng::normal_vec;

/// Fixed random features of maps of `dim` values.
pub struct RandomFeatures {
    proj: Vec<Vec<f64>>,
}

impl RandomFeatures {
    pub fn new(dim: usize, features: usize, seed: u64) -> Self {
        let mut rng = StdRng::seed_from_u64(seed);
        let s = 1.0 / (dim as f64).sqrt();
        let proj = (0..features)
            .map(|_| {
                normal_vec(&mut rng, dim)
                    .into_iter()
                    .map(|v| v * s)
                    .collect()
            })
            .collect();
        RandomFeatures { proj }
    }

    pub fn apply(&self, x: &[f64]) -> Vec<f64> {
        self.proj
            .iter()
            .map(|p| p.iter().zip(x).map(|(a, b)| a * b).sum::<f64>().tanh())
            .collect()
    }
}

fn kernel(a: &[f64], b: &[f64], bandwidth: f64) -> f64 {
    let d2: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum();
    (-d2 / (2.0 * bandwidth * bandwidth)).exp()
}

/// Unbiased MMD² between feature sets `x` and `y` with a Gaussian kernel of `bandwidth`.
pub fn mmd2(x: &[Vec<f64>], y: &[Vec<f64>], bandwidth: f64) -> f64 {
    let mean_within = |s: &[Vec<f64>]| {
        let n = s.len();
        let mut t = 0.0;
        for i in 0..n {
            for j in 0..n {
                if i != j {
                    t += kernel(&s[i], &s[j], bandwidth);
                }
            }
        }
        t / (n * (n - 1)).max(1) as f64
    };
    let mut cross = 0.0;
    for a in x {
        for b in y {
            cross += kernel(a, b, bandwidth);
        }
    }
    mean_within(x) + mean_within(y) - 2.0 * cross / (x.len() * y.len()).max(1) as f64
}

/// Median pairwise Euclidean distance of a feature set (the median heuristic for the Gaussian
/// kernel's bandwidth). `x`: `[N][F]`, N ≥ 2.
pub fn median_bandwidth(x: &[Vec<f64>]) -> f64 {
    let mut d: Vec<f64> = Vec::with_capacity(x.len() * x.len() / 2);
    for i in 0..x.len() {
        for j in i + 1..x.len() {
            let d2: f64 = x[i].iter().zip(&x[j]).map(|(a, b)| (a - b).powi(2)).sum();
            d.push(d2.sqrt());
        }
    }
    if d.is_empty() {
        return 1.0;
    }
    d.sort_by(f64::total_cmp);
    d[d.len() / 2].max(f64::MIN_POSITIVE)
}

/// [`median_bandwidth`] of maps through `features`. `maps`: `[N][D]`.
pub fn map_median_bandwidth(features: &RandomFeatures, maps: &[Vec<f64>]) -> f64 {
    let f: Vec<Vec<f64>> = maps.iter().map(|m| features.apply(m)).collect();
    median_bandwidth(&f)
}

/// MMD² of two sets of maps through `features`.
pub fn map_mmd2(features: &RandomFeatures, a: &[Vec<f64>], b: &[Vec<f64>], bandwidth: f64) -> f64 {
    let fa: Vec<Vec<f64>> = a.iter().map(|m| features.apply(m)).collect();
    let fb: Vec<Vec<f64>> = b.iter().map(|m| features.apply(m)).collect();
    mmd2(&fa, &fb, bandwidth)
}
