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
//! Near a kink (a norm close to zero, a cotangent of a thin triangle) the function is
//! smooth but strongly curved, and no single step is both small enough for truncation and
//! large enough for rounding. [`Difference::Ridders`] then extrapolates a shrinking
//! sequence of central differences to step zero and keeps the estimate whose own error
//! estimate is smallest (Ridders 1982; Press et al., *Numerical Recipes* §5.7).
//!
//! Inputs must be `f64` tensors on an autodiff device (see
//! [`crate::backend::cpu_f64_autodiff`]); the checker refuses anything else, because an f32
//! check cannot reach the tolerances that make it meaningful.

use burn::tensor::{DType, Device, Tensor, TensorData};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use crate::error::{GeomError, Result};

/// Which finite-difference estimate to compare against.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Difference {
    /// One central difference with step `eps`: two evaluations per coordinate.
    Central,
    /// Ridders' extrapolation: central differences at `eps, eps/shrink, eps/shrink², …`
    /// (at most `levels` of them) in a Neville tableau; the entry with the smallest error
    /// estimate wins, and the sequence stops once the error grows. Start `eps` large
    /// (`1e-3`–`1e-2` of the input's scale). Up to `2·levels` evaluations per coordinate.
    Ridders { levels: usize, shrink: f64 },
}

impl Difference {
    /// Ridders with Numerical Recipes' constants (10 levels, shrink 1.4).
    pub const RIDDERS: Difference = Difference::Ridders {
        levels: 10,
        shrink: 1.4,
    };
}

/// How to check.
#[derive(Clone, Debug)]
pub struct GradCheckOptions {
    /// Finite-difference step (the first step for Ridders). Default `1e-6`.
    pub eps: f64,
    /// The finite-difference estimate. Default [`Difference::Central`].
    pub difference: Difference,
    /// Check at most this many coordinates (chosen with `seed`); `None` checks all.
    pub max_coords: Option<usize>,
    /// Relative errors are `|a − n| / max(|a|, |n|, rel_floor)`; the floor keeps
    /// coordinates whose true gradient is zero from dominating. Default `1e-8`.
    pub rel_floor: f64,
    /// Raises the floor to `scale_floor · max_k |∇f_k|`: rounding in `f(x ± h)` is about
    /// `1e-16·|f| / h` for every coordinate alike, so a component far below the gradient's
    /// scale is compared in absolute terms at that scale (PyTorch's `gradcheck` `atol`, made
    /// relative). Default `0` (off).
    pub scale_floor: f64,
    /// Seed for the coordinate subset and random directions.
    pub seed: u64,
}

impl Default for GradCheckOptions {
    fn default() -> Self {
        GradCheckOptions {
            eps: 1e-6,
            difference: Difference::Central,
            max_coords: None,
            rel_floor: 1e-8,
            scale_floor: 0.0,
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
    fn new(
        coords: Vec<usize>,
        analytic: Vec<f64>,
        numeric: Vec<f64>,
        options: &GradCheckOptions,
    ) -> Self {
        let scale = analytic.iter().fold(0.0f64, |m, a| m.max(a.abs()));
        let rel_floor = options.rel_floor.max(options.scale_floor * scale);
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
    let mut numeric = Vec::with_capacity(coords.len());
    for &i in &coords {
        let central = |h: f64| -> Result<f64> {
            let mut plus = values.clone();
            plus[i] += h;
            let mut minus = values.clone();
            minus[i] -= h;
            let fp = scalar(f(make(plus, shape, &device)))?;
            let fm = scalar(f(make(minus, shape, &device)))?;
            Ok((fp - fm) / (2.0 * h))
        };
        numeric.push(finite_difference(central, options)?);
    }
    let analytic = coords.iter().map(|&i| analytic_all[i]).collect();
    Ok(GradCheckReport::new(coords, analytic, numeric, options))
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
        let central = |h: f64| -> Result<f64> {
            let fp = scalar(f(make(step(h), shape, &device)))?;
            let fm = scalar(f(make(step(-h), shape, &device)))?;
            Ok((fp - fm) / (2.0 * h))
        };
        numeric.push(finite_difference(central, options)?);
        analytic.push(grad.iter().zip(&v).map(|(g, d)| g * d).sum());
    }
    let coords = (0..num_directions).collect();
    Ok(GradCheckReport::new(coords, analytic, numeric, options))
}

/// The derivative estimate `options.difference` asks for, from central differences
/// `central(h)` of one coordinate or direction.
fn finite_difference(
    central: impl Fn(f64) -> Result<f64>,
    options: &GradCheckOptions,
) -> Result<f64> {
    match options.difference {
        Difference::Central => central(options.eps),
        Difference::Ridders { levels, shrink } => ridders(central, options.eps, levels, shrink),
    }
}

/// Ridders' extrapolation of `central(h)` to `h → 0` (Numerical Recipes `dfridr`): row `i`
/// of the tableau holds the step `h₀/shrinkⁱ`; column `j` cancels the `h^{2j}` term.
fn ridders(
    central: impl Fn(f64) -> Result<f64>,
    h0: f64,
    levels: usize,
    shrink: f64,
) -> Result<f64> {
    if levels == 0 || shrink <= 1.0 || h0 <= 0.0 {
        return Err(GeomError::InvalidArgument(format!(
            "Ridders needs levels ≥ 1, shrink > 1 and a positive step (got {levels}, {shrink}, {h0})"
        )));
    }
    const SAFE: f64 = 2.0;
    let shrink2 = shrink * shrink;
    let mut h = h0;
    let mut previous = vec![central(h)?];
    let (mut best, mut best_error) = (previous[0], f64::INFINITY);
    for _ in 1..levels {
        h /= shrink;
        let mut row = vec![central(h)?];
        let mut factor = shrink2;
        for j in 1..=previous.len() {
            let value = (row[j - 1] * factor - previous[j - 1]) / (factor - 1.0);
            factor *= shrink2;
            let error = (value - row[j - 1])
                .abs()
                .max((value - previous[j - 1]).abs());
            if error <= best_error {
                (best, best_error) = (value, error);
            }
            row.push(value);
        }
        let n = row.len();
        // Higher order made it worse: rounding has taken over, stop shrinking.
        if (row[n - 1] - previous[n - 2]).abs() >= SAFE * best_error {
            break;
        }
        previous = row;
    }
    Ok(best)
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
