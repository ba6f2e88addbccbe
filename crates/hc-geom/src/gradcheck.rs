//! Central-difference gradient checker (f64) used by every crate's property tests.
//!
//! For a scalar function `f: ℝⁿ → ℝ` written as a burn graph, compares the autodiff gradient
//! `∇f(x)` with central differences `(f(x + εeᵢ) − f(x − εeᵢ)) / 2ε`, whose truncation error
//! is `O(ε²)`. In f64 with `ε = 1e-6` the rounding error is about `1e-16·|f| / ε`, so
//! agreement to ~1e-8 relative is expected away from kinks (max, abs, pruning thresholds).
//!
//! Large inputs (network weights) can be checked along random directions instead:
//! `⟨∇f(x), v⟩` against `(f(x + εv) − f(x − εv)) / 2ε`.
//!
//! Inputs must be `f64` tensors on an autodiff device (see
//! [`crate::backend::cpu_f64_autodiff`]); the checker refuses anything else, because an f32
//! check cannot reach the tolerances that make it meaningful.

use burn::tensor::{DType, Device, Tensor, TensorData};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use crate::error::{GeomError, Result};

/// How to check.
#[derive(Clone, Debug)]
pub struct GradCheckOptions {
    /// Finite-difference step. Default `1e-6`.
    pub eps: f64,
    /// Check at most this many coordinates (chosen with `seed`); `None` checks all.
    pub max_coords: Option<usize>,
    /// Relative errors are `|a − n| / max(|a|, |n|, rel_floor)`; the floor keeps
    /// coordinates whose true gradient is zero from dominating. Default `1e-8`.
    pub rel_floor: f64,
    /// Seed for the coordinate subset and random directions.
    pub seed: u64,
}

impl Default for GradCheckOptions {
    fn default() -> Self {
        GradCheckOptions {
            eps: 1e-6,
            max_coords: None,
            rel_floor: 1e-8,
            seed: 0,
        }
    }
}

/// What the check found. `analytic[k]` and `numeric[k]` belong to input coordinate
/// `coords[k]` (flat, row-major), or to random direction `k` in directional mode.
#[derive(Clone, Debug)]
pub struct GradCheckReport {
    pub coords: Vec<usize>,
    pub analytic: Vec<f64>,
    pub numeric: Vec<f64>,
    pub max_abs_error: f64,
    pub max_rel_error: f64,
    /// Index into `coords` / `analytic` / `numeric` of the worst relative error.
    pub worst: usize,
}

impl GradCheckReport {
    fn new(coords: Vec<usize>, analytic: Vec<f64>, numeric: Vec<f64>, rel_floor: f64) -> Self {
        let (mut max_abs, mut max_rel, mut worst) = (0.0f64, 0.0f64, 0);
        for (k, (a, n)) in analytic.iter().zip(&numeric).enumerate() {
            let abs = (a - n).abs();
            let rel = abs / a.abs().max(n.abs()).max(rel_floor);
            max_abs = max_abs.max(abs);
            if rel > max_rel || rel.is_nan() {
                max_rel = rel;
                worst = k;
            }
        }
        GradCheckReport {
            coords,
            analytic,
            numeric,
            max_abs_error: max_abs,
            max_rel_error: max_rel,
            worst,
        }
    }

    /// `Ok` when the worst relative error is below `tol`, else a message naming the worst
    /// coordinate with both values (for `prop_assert!` / `assert!`).
    pub fn within(&self, tol: f64) -> std::result::Result<(), String> {
        if self.max_rel_error <= tol {
            Ok(())
        } else {
            let k = self.worst;
            Err(format!(
                "gradient mismatch: max relative error {:.3e} > {tol:.1e} at coordinate {} \
                 (autodiff {:.12e}, finite differences {:.12e}); max abs error {:.3e}",
                self.max_rel_error,
                self.coords.get(k).copied().unwrap_or(k),
                self.analytic[k],
                self.numeric[k],
                self.max_abs_error
            ))
        }
    }
}

/// Flat f64 values and shape of an f64 tensor, refusing other dtypes and non-autodiff devices.
fn f64_values<const D: usize>(x: &Tensor<D>) -> Result<(Vec<f64>, [usize; D], Device)> {
    if x.dtype() != DType::F64 {
        return Err(GeomError::InvalidArgument(format!(
            "gradient checks need an f64 input, got {:?} (use backend::cpu_f64_autodiff)",
            x.dtype()
        )));
    }
    let device = x.device();
    if !device.is_autodiff() {
        return Err(GeomError::InvalidArgument(
            "gradient checks need a tensor on an autodiff device".into(),
        ));
    }
    let values = x
        .to_data()
        .try_into_vec_as::<f64>()
        .map_err(|e| GeomError::InvalidArgument(format!("readback failed: {e:?}")))?;
    Ok((values, x.dims(), device))
}

fn make<const D: usize>(values: Vec<f64>, shape: [usize; D], device: &Device) -> Tensor<D> {
    Tensor::from_data(TensorData::new(values, shape), (device, DType::F64))
}

fn scalar(y: Tensor<1>) -> Result<f64> {
    if y.dims()[0] != 1 {
        return Err(GeomError::ShapeMismatch(format!(
            "the checked function must return a [1] tensor, got {:?}",
            y.dims()
        )));
    }
    let v = y
        .into_data()
        .try_into_vec_as::<f64>()
        .map_err(|e| GeomError::InvalidArgument(format!("readback failed: {e:?}")))?;
    Ok(v[0])
}

/// Autodiff gradient of `f` at `x`, flat (zeros where the input has no path to the output).
pub fn autodiff_gradient<const D: usize>(
    f: &impl Fn(Tensor<D>) -> Tensor<1>,
    x: &Tensor<D>,
) -> Result<Vec<f64>> {
    let (values, shape, device) = f64_values(x)?;
    let n = values.len();
    let xg = make(values, shape, &device).require_grad();
    let y = f(xg.clone());
    scalar(y.clone())?;
    if !y.is_tracked() {
        return Ok(vec![0.0; n]);
    }
    let grads = y.backward();
    match xg.grad(&grads) {
        Some(g) => g
            .into_data()
            .try_into_vec_as::<f64>()
            .map_err(|e| GeomError::InvalidArgument(format!("readback failed: {e:?}"))),
        None => Ok(vec![0.0; n]),
    }
}

/// Compare the autodiff gradient of `f` at `x` with central differences, coordinate by
/// coordinate (all of them, or a seeded subset of `options.max_coords`).
///
/// `x`: any shape, f64, on an autodiff device. `f` must return a `[1]` tensor.
pub fn check_gradient<const D: usize>(
    f: impl Fn(Tensor<D>) -> Tensor<1>,
    x: &Tensor<D>,
    options: &GradCheckOptions,
) -> Result<GradCheckReport> {
    let analytic_all = autodiff_gradient(&f, x)?;
    let (values, shape, device) = f64_values(x)?;
    let n = values.len();
    let coords: Vec<usize> = match options.max_coords {
        Some(m) if m < n => {
            let mut rng = StdRng::seed_from_u64(options.seed);
            let mut all: Vec<usize> = (0..n).collect();
            for i in 0..m {
                let j = rng.random_range(i..n);
                all.swap(i, j);
            }
            all.truncate(m);
            all.sort_unstable();
            all
        }
        _ => (0..n).collect(),
    };
    let eps = options.eps;
    let mut numeric = Vec::with_capacity(coords.len());
    for &i in &coords {
        let mut plus = values.clone();
        plus[i] += eps;
        let mut minus = values.clone();
        minus[i] -= eps;
        let fp = scalar(f(make(plus, shape, &device)))?;
        let fm = scalar(f(make(minus, shape, &device)))?;
        numeric.push((fp - fm) / (2.0 * eps));
    }
    let analytic = coords.iter().map(|&i| analytic_all[i]).collect();
    Ok(GradCheckReport::new(
        coords,
        analytic,
        numeric,
        options.rel_floor,
    ))
}

/// Compare `⟨∇f(x), v⟩` with `(f(x + εv) − f(x − εv)) / 2ε` along `num_directions` random
/// unit directions `v` (seeded). Cheap for large inputs: two evaluations per direction.
pub fn check_directional<const D: usize>(
    f: impl Fn(Tensor<D>) -> Tensor<1>,
    x: &Tensor<D>,
    num_directions: usize,
    options: &GradCheckOptions,
) -> Result<GradCheckReport> {
    let grad = autodiff_gradient(&f, x)?;
    let (values, shape, device) = f64_values(x)?;
    let mut rng = StdRng::seed_from_u64(options.seed);
    let (mut analytic, mut numeric) = (Vec::new(), Vec::new());
    for _ in 0..num_directions {
        let mut v: Vec<f64> = (0..values.len())
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let norm = v
            .iter()
            .map(|a| a * a)
            .sum::<f64>()
            .sqrt()
            .max(f64::MIN_POSITIVE);
        v.iter_mut().for_each(|a| *a /= norm);
        let step = |s: f64| -> Vec<f64> { values.iter().zip(&v).map(|(x, d)| x + s * d).collect() };
        let fp = scalar(f(make(step(options.eps), shape, &device)))?;
        let fm = scalar(f(make(step(-options.eps), shape, &device)))?;
        numeric.push((fp - fm) / (2.0 * options.eps));
        analytic.push(grad.iter().zip(&v).map(|(g, d)| g * d).sum());
    }
    let coords = (0..num_directions).collect();
    Ok(GradCheckReport::new(
        coords,
        analytic,
        numeric,
        options.rel_floor,
    ))
}

/// A `[shape]` f64 tensor with the given row-major values on `device` (for building check
/// inputs without going through f32).
pub fn f64_tensor<const D: usize>(
    values: Vec<f64>,
    shape: [usize; D],
    device: &Device,
) -> Tensor<D> {
    make(values, shape, device)
}
