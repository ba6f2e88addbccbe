//! The flex kernel behind [`super::depthwise_fir`] for separable kernels: a depthwise
//! correlation with `kernel[c, 0] = a bᵀ` (the same for every channel) as a vertical pass with
//! `a` and a horizontal pass with `b`, `2K` multiply-adds per output instead of `K²`.
//!
//! `y[n, c, i, j] = Σ_{s,t} a[s] · b[t] · x[n, c, i + s − p₀, j + t − p₀]` (zero outside `x`),
//! output `[N, C, H + p₀ + p₁ − K + 1, W + p₀ + p₁ − K + 1]`. Every StyleGAN2 FIR filter is
//! `t tᵀ` and so separable. Planes run in parallel; each pass is an `axpy` over contiguous
//! rows, which the compiler vectorises.
//!
//! Why: flex's depthwise convolution — the blur of every resampling layer and, through the
//! adjoint, of its gradient — was 7 % of a discriminator step (`perf`, its vectorised inner
//! loop over all `K²` taps). Measured in [`super::depthwise_fir`]'s module doc.

use burn::backend::TensorMetadata;
use burn::tensor::{DType, Shape, TensorData};
use burn_flex::FlexTensor;
use rayon::prelude::*;

use super::conv_gemm::{Scalar, by_dtype};
use super::shape;
use crate::error::KernelShapeError;

/// `kernel` `[C, 1, K, K]` → its factors `(a, b)` when every channel holds the same `a bᵀ` (to
/// 64 ulps of its largest entry), else `None` (or for a dtype other than f32 / f64).
pub(super) fn separable_factors(kernel: &FlexTensor) -> Option<(FlexTensor, FlexTensor)> {
    by_dtype!(kernel.dtype(), factors_typed(kernel))?
}

fn factors_typed<T: Scalar>(kernel: &FlexTensor) -> Option<(FlexTensor, FlexTensor)> {
    let [c, one, k, k2] = kernel.shape().dims();
    if one != 1 || k != k2 || c == 0 || k == 0 {
        return None;
    }
    let kernel = kernel.to_contiguous();
    let data: &[T] = kernel.storage();
    let first = &data[..k * k];
    if data.chunks_exact(k * k).any(|other| other != first) {
        return None;
    }
    // The largest entry (i₀, j₀) fixes the factors: a = column j₀, b = row i₀ / m[i₀, j₀].
    let (top, peak) = first.iter().enumerate().max_by(|x, y| {
        x.1.abs()
            .partial_cmp(&y.1.abs())
            .unwrap_or(std::cmp::Ordering::Equal)
    })?;
    if *peak == T::zero() || !peak.is_finite() {
        return None;
    }
    let (i0, j0) = (top / k, top % k);
    let a: Vec<T> = (0..k).map(|i| first[i * k + j0]).collect();
    let b: Vec<T> = (0..k).map(|j| first[i0 * k + j] / *peak).collect();
    let sixty_four = (T::one() + T::one()).powi(6);
    let tolerance = sixty_four * T::epsilon() * peak.abs();
    let rank_one = (0..k * k).all(|ij| (first[ij] - a[ij / k] * b[ij % k]).abs() <= tolerance);
    rank_one.then(|| {
        let tensor = |v: Vec<T>| FlexTensor::from_data(TensorData::new(v, [k]));
        (tensor(a), tensor(b))
    })
}

/// The depthwise correlation of `x` `[N, C, H, W]` with `a bᵀ` (`a`, `b` `[K]`) after zero
/// padding `(p₀, p₁)` on both axes: `[N, C, H + p₀ + p₁ − K + 1, …]`. An error where `a` and
/// `b` are not two `[K]` factors (`K ≥ 1`) of `x`'s dtype or the padded input is smaller than
/// `K`; `None` for a dtype other than f32 / f64. The filter is the same in every channel: the
/// caller matches the channels to its kernel's.
pub(super) fn separable_fir2d(
    x: &FlexTensor,
    a: &FlexTensor,
    b: &FlexTensor,
    pad_begin: usize,
    pad_end: usize,
) -> Result<Option<FlexTensor>, KernelShapeError> {
    let [n, c, h, w] = shape::rank4(OP, "input", &x.shape())?;
    let &[k] = &a.shape()[..] else {
        return Err(KernelShapeError::Rank {
            op: OP,
            argument: "vertical factor",
            expected: 1,
            got: a.shape().to_vec(),
        });
    };
    shape::same_shape(OP, "horizontal factor", &b.shape(), &[k])?;
    if k == 0 {
        return Err(KernelShapeError::EmptyKernel {
            op: OP,
            height: 0,
            width: 0,
        });
    }
    let padding = pad_begin
        .checked_add(pad_end)
        .ok_or(KernelShapeError::TooLarge { op: OP })?;
    let mut out = [0; 2];
    for (o, size) in out.iter_mut().zip([h, w]) {
        let padded = size
            .checked_add(padding)
            .ok_or(KernelShapeError::TooLarge { op: OP })?;
        if padded < k {
            return Err(KernelShapeError::InputSmallerThanKernel {
                op: OP,
                size,
                padding,
                kernel: k,
            });
        }
        *o = padded - k + 1;
    }
    shape::product(OP, &[n, c, out[0], out[1]])?;
    shape::same_dtype(OP, "vertical factor", a.dtype(), x.dtype())?;
    shape::same_dtype(OP, "horizontal factor", b.dtype(), x.dtype())?;
    Ok(by_dtype!(x.dtype(), fir_typed(x, a, b, pad_begin, pad_end)))
}

/// The operation name in shape errors.
const OP: &str = "separable_fir2d";

fn fir_typed<T: Scalar>(
    x: &FlexTensor,
    a: &FlexTensor,
    b: &FlexTensor,
    p0: usize,
    p1: usize,
) -> FlexTensor {
    let [n, c, h, w] = x.shape().dims();
    let (a, b) = (a.to_contiguous(), b.to_contiguous());
    let (a, b): (&[T], &[T]) = (a.storage(), b.storage());
    let k = a.len();
    let (ho, wo) = (
        (h + p0 + p1 + 1).saturating_sub(k),
        (w + p0 + p1 + 1).saturating_sub(k),
    );
    let x = x.to_contiguous();
    let xd: &[T] = x.storage();
    let mut out = vec![T::zero(); n * c * ho * wo];
    if !out.is_empty() {
        out.par_chunks_mut(ho * wo).enumerate().for_each_init(
            || (Vec::new(), Vec::new()),
            |(rows, line): &mut (Vec<T>, Vec<T>), (plane_index, y)| {
                let plane = &xd[plane_index * h * w..][..h * w];
                // Vertical: rows[i, :] = Σ_s a[s] · x[i + s − p₀, :].
                rows.clear();
                rows.resize(ho * w, T::zero());
                for (i, row) in rows.chunks_exact_mut(w).enumerate() {
                    for (s, &weight) in a.iter().enumerate() {
                        let source = (i + s).wrapping_sub(p0);
                        if source < h {
                            let src = &plane[source * w..][..w];
                            row.iter_mut()
                                .zip(src)
                                .for_each(|(r, &v)| *r = *r + weight * v);
                        }
                    }
                }
                // Horizontal, on each row zero-padded to p₀ + W + p₁.
                line.clear();
                line.resize(wo + k - 1, T::zero());
                for (row, y_row) in rows.chunks_exact(w).zip(y.chunks_exact_mut(wo)) {
                    let inside = w.min(line.len() - p0);
                    line[p0..p0 + inside].copy_from_slice(&row[..inside]);
                    for (t, &weight) in b.iter().enumerate() {
                        let shifted = &line[t..t + wo];
                        y_row
                            .iter_mut()
                            .zip(shifted)
                            .for_each(|(o, &v)| *o = *o + weight * v);
                    }
                }
            },
        );
    }
    FlexTensor::from_data(TensorData::new(out, Shape::new([n, c, ho, wo])))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layers::conv_gemm::tests::{abs, assert_within_f32_rounding, to_f32, values};
    use proptest::prelude::*;

    /// Uniform values in (−1, 1) that are f32 numbers (so that [`to_f32`] is exact).
    fn random(seed: u64, n: usize) -> Vec<f64> {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        (0..n)
            .map(|_| f64::from(rng.random_range(-1.0f32..1.0)))
            .collect()
    }

    fn tensor<const D: usize>(data: Vec<f64>, shape: [usize; D]) -> FlexTensor {
        FlexTensor::from_data(TensorData::new(data, shape))
    }

    /// `[C, 1, K, K]` holding `a bᵀ` in every channel.
    fn outer(a: &[f64], b: &[f64], channels: usize) -> FlexTensor {
        let k = a.len();
        let one: Vec<f64> = (0..k * k).map(|ij| a[ij / k] * b[ij % k]).collect();
        tensor(one.repeat(channels), [channels, 1, k, k])
    }

    /// The depthwise correlation as its definition's sums, with the full 2-D kernel.
    fn naive(x: &FlexTensor, kernel: &FlexTensor, p0: usize, p1: usize) -> Vec<f64> {
        let [n, c, h, w] = x.shape().dims();
        let k = kernel.shape()[2];
        let (ho, wo) = (h + p0 + p1 + 1 - k, w + p0 + p1 + 1 - k);
        let (xd, kd) = (values(x), values(kernel));
        let mut out = vec![0.0; n * c * ho * wo];
        for (idx, y) in out.iter_mut().enumerate() {
            let (plane, i, j) = (idx / (ho * wo), (idx / wo) % ho, idx % wo);
            for (s, t) in (0..k).flat_map(|s| (0..k).map(move |t| (s, t))) {
                let (r, q) = (
                    (i + s) as isize - p0 as isize,
                    (j + t) as isize - p0 as isize,
                );
                if r >= 0 && q >= 0 && (r as usize) < h && (q as usize) < w {
                    let v = xd[plane * h * w + r as usize * w + q as usize];
                    *y += kd[(plane % c) * k * k + s * k + t] * v;
                }
            }
        }
        out
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 32,
            rng_seed: proptest::test_runner::RngSeed::Fixed(0x4649_5232),
            failure_persistence: None,
            ..ProptestConfig::default()
        })]

        /// The two passes equal the 2-D correlation with `a bᵀ`, for every kernel width 1…5 and
        /// paddings up to `K` on either side (outputs smaller and larger than the input); the
        /// factors found for `a bᵀ` reproduce it.
        #[test]
        fn two_passes_equal_the_two_dimensional_correlation(
            seed in 0u64..1000, n in 1usize..3, c in 1usize..4, h in 1usize..9, w in 1usize..9,
            k in 1usize..6, p0 in 0usize..6, p1 in 0usize..6,
        ) {
            let (p0, p1) = (p0 % (k + 1), p1 % (k + 1));
            prop_assume!(h + p0 + p1 >= k && w + p0 + p1 >= k);
            let (a, b) = (random(seed, k), random(seed + 1, k));
            let kernel = outer(&a, &b, c);
            let x = tensor(random(seed + 2, n * c * h * w), [n, c, h, w]);
            let (fa, fb) = separable_factors(&kernel).expect("a bᵀ is separable");
            let got = separable_fir2d(&x, &fa, &fb, p0, p1).unwrap().unwrap();
            let expected = naive(&x, &kernel, p0, p1);
            let got = values(&got);
            prop_assert_eq!(got.len(), expected.len());
            for (g, e) in got.iter().zip(&expected) {
                prop_assert!((g - e).abs() < 1e-12, "{g} vs {e}");
            }
        }

        /// In f32 (the training path), the two passes with factors `a`, `b` are within `γ_{2K}`
        /// of the f64 correlation with `a bᵀ`, relative to `Σ |a_s|·|b_t|·|x|` (each term takes
        /// two products and at most `2(K − 1)` additions, one pass each).
        #[test]
        fn two_passes_in_f32_are_within_their_rounding_bound(
            seed in 0u64..1000, n in 1usize..3, c in 1usize..4, h in 1usize..9, w in 1usize..9,
            k in 1usize..6, p0 in 0usize..6, p1 in 0usize..6,
        ) {
            let (p0, p1) = (p0 % (k + 1), p1 % (k + 1));
            prop_assume!(h + p0 + p1 >= k && w + p0 + p1 >= k);
            let (a, b) = (random(seed, k), random(seed + 1, k));
            let x = tensor(random(seed + 2, n * c * h * w), [n, c, h, w]);
            let (fa, fb) = (tensor(a.clone(), [k]), tensor(b.clone(), [k]));
            let got = separable_fir2d(&to_f32(&x), &to_f32(&fa), &to_f32(&fb), p0, p1)
                .unwrap()
                .unwrap();
            let expected = naive(&x, &outer(&a, &b, c), p0, p1);
            let abs_of = |v: &[f64]| v.iter().map(|v| v.abs()).collect::<Vec<_>>();
            let abs_sums = naive(&abs(&x), &outer(&abs_of(&a), &abs_of(&b), c), p0, p1);
            assert_within_f32_rounding(&got, &expected, &abs_sums, 2 * k)?;
        }
    }

    /// Every kind of argument that makes no separable filter is an error before any data is
    /// read.
    #[test]
    fn bad_shapes_are_errors_not_reads() {
        let x = tensor(random(1, 2 * 3 * 5 * 5), [2, 3, 5, 5]);
        let f = |k: usize| tensor(random(2, k), [k]);
        assert!(separable_fir2d(&x, &f(4), &f(4), 1, 2).unwrap().is_some());
        let err = |x: &FlexTensor, a: &FlexTensor, b: &FlexTensor, p0, p1| {
            separable_fir2d(x, a, b, p0, p1).unwrap_err()
        };
        assert!(matches!(
            err(&x, &f(4), &f(3), 1, 1),
            KernelShapeError::Shape {
                argument: "horizontal factor",
                ..
            }
        ));
        assert!(matches!(
            err(&x, &f(0), &f(0), 1, 1),
            KernelShapeError::EmptyKernel { .. }
        ));
        assert!(matches!(
            err(&x, &f(7), &f(7), 0, 1),
            KernelShapeError::InputSmallerThanKernel {
                size: 5,
                padding: 1,
                kernel: 7,
                ..
            }
        ));
        let square = tensor(random(3, 16), [4, 4]);
        assert!(matches!(
            err(&x, &square, &f(4), 0, 0),
            KernelShapeError::Rank { .. }
        ));
        let flat = tensor(random(3, 75), [3, 25]);
        assert!(matches!(
            err(&flat, &f(4), &f(4), 0, 0),
            KernelShapeError::Rank { .. }
        ));
        assert!(matches!(
            err(&x, &to_f32(&f(4)), &f(4), 0, 0),
            KernelShapeError::DType { .. }
        ));
        assert_eq!(
            err(&x, &f(4), &f(4), usize::MAX, 1),
            KernelShapeError::TooLarge { op: OP }
        );
    }

    /// A kernel of rank 2, or a different kernel in one channel, is not taken for separable.
    #[test]
    fn only_one_rank_one_kernel_for_all_channels_is_separable() {
        let fir = [1.0, 3.0, 3.0, 1.0];
        assert!(separable_factors(&outer(&fir, &fir, 3)).is_some());
        let mut rank_two: Vec<f64> = (0..16).map(|ij| fir[ij / 4] * fir[ij % 4]).collect();
        rank_two[5] += 1e-6;
        assert!(separable_factors(&tensor(rank_two, [1, 1, 4, 4])).is_none());
        let mut channels = outer(&fir, &fir, 2).storage::<f64>().to_vec();
        channels[16..].iter_mut().for_each(|v| *v *= 2.0);
        assert!(separable_factors(&tensor(channels, [2, 1, 4, 4])).is_none());
        assert!(separable_factors(&tensor(vec![0.0; 16], [1, 1, 4, 4])).is_none());
    }
}
