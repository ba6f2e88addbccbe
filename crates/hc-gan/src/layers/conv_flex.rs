//! The flex kernel behind [`super::conv`]'s weight gradients: the correlation
//! `out[p, q, u, v] = Σ_{b,h,w} a[b, p, h, w] · src[b, q, s·h + u − p_, s·w + v − p_]`.
//!
//! **Stride 1: shifted gemms on a padded grid.** `src` zero-padded to `H_p × W_p` and flattened
//! per channel over `(b, h, w)` as `j = (b·H_p + h)·W_p + w` turns the 2-D shift by a kernel tap
//! `(u, v)` into the 1-D offset `u·W_p + v`: with `a` padded to the same grid,
//! `out[:, :, u, v] = A [P, J] × S [J, Q]` where `S` is a strided *view* of the padded `src` at
//! that offset — `k²` gemms with inner dimension `J = B·H_p·W_p`, on buffers the size of the
//! operands (no `k²`-fold im2col copy). Grid positions outside `a` are zero in `A` and add
//! nothing; they cost `H_p·W_p / (H·W)` more multiply-adds (1.06× at 64², 2.25× at 4²).
//!
//! **Other strides, and maps where the grid wastes more than a third: one gemm over an im2col
//! buffer** of `src`, `[Q·k², B·H·W]`.
//!
//! (Measured and dropped: the same shifted-gemm form for the forward and input-gradient
//! convolutions — `k²` accumulating gemms with inner dimension `I` — was up to 40 % slower
//! than flex's tiled im2col convolution at 64…16², each gemm streaming the whole output.)
//!
//! Returns `None` for a dtype other than f32 / f64 (the caller falls back to burn's
//! operation).

use burn::backend::Flex;
use burn::backend::TensorMetadata;
use burn::backend::ops::FloatTensorOps;
use burn::tensor::{DType, Shape, TensorData};
use burn_flex::{FlexTensor, Layout};
use rayon::prelude::*;

use super::conv_gemm::{Scalar, by_dtype, im2col_row};

/// `out[p, q, u, v] = Σ_{b,h,w} a[b, p, h, w] · src[b, q, s·h + u − p_, s·w + v − p_]` (zero
/// outside `src`): `a` `[B, P, H, W]`, `src` `[B, Q, H_s, W_s]` → `[P, Q, k, k]`, where
/// `H = (H_s + 2p_ − k)/s + 1` (likewise `W`). Both convolutions' weight gradients are this
/// correlation (see [`super::conv`]).
pub(super) fn weight_correlation(
    a: &FlexTensor,
    src: &FlexTensor,
    k: usize,
    stride: usize,
    pad: usize,
) -> Option<FlexTensor> {
    let [_, _, h, w] = a.shape().dims();
    let grid = (h + k - 1) * (w + k - 1);
    // The padded grid wastes more as the map shrinks: 1.27× at 16², 1.56× at 8², where the
    // im2col buffer (small by then) is cheaper.
    if stride == 1 && 3 * grid <= 4 * h * w {
        by_dtype!(src.dtype(), shifted_correlation(a, src, k, pad))
    } else {
        by_dtype!(src.dtype(), im2col_correlation(a, src, k, stride, pad))
    }
}

/// Stride 1 on the padded grid (module doc): the `k²` gemms as one batched matmul.
fn shifted_correlation<T: Scalar>(
    a: &FlexTensor,
    src: &FlexTensor,
    k: usize,
    pad: usize,
) -> FlexTensor {
    let [b, p, h, w] = a.shape().dims();
    let [_, q, hs, ws] = src.shape().dims();
    let (hp, wp) = (hs + 2 * pad, ws + 2 * pad);
    debug_assert!(h + k - 1 == hp && w + k - 1 == wp);
    let j = b * hp * wp;
    let row = j + (k - 1) * (wp + 1);
    let src_pad = pad_to_grid::<T>(src, [hp, wp], [pad, pad], row);
    let a_pad = pad_to_grid::<T>(a, [hp, wp], [0, 0], j);
    // [k, k, J, Q] view: tap (u, v) starts u·W_p + v into every padded source row.
    let taps = Layout::new(
        Shape::new([k, k, j, q]),
        vec![wp as isize, 1, 1, row as isize],
        0,
    );
    let lhs = FlexTensor::from_data(TensorData::new(a_pad, [p, j]));
    let rhs = FlexTensor::from_data(TensorData::new(src_pad, [q, row])).with_layout(taps);
    Flex::float_matmul(lhs, rhs) // [k, k, P, Q]
        .permute(&[2, 3, 0, 1])
        .to_contiguous()
}

/// `x` `[B, C, H, W]` → `[C, row_len]`: channel `c`'s planes side by side, each with its
/// top-left corner at `(oh, ow)` in a zero `H_p × W_p` grid, then zeros up to `row_len`; rows
/// filled in parallel.
fn pad_to_grid<T: Scalar>(
    x: &FlexTensor,
    [hp, wp]: [usize; 2],
    [oh, ow]: [usize; 2],
    row_len: usize,
) -> Vec<T> {
    let [b, c, h, w] = x.shape().dims();
    let x = x.to_contiguous();
    let data: &[T] = x.storage();
    let mut out = vec![T::default(); c * row_len];
    out.par_chunks_mut(row_len)
        .enumerate()
        .for_each(|(ci, row)| {
            for bi in 0..b {
                let plane = &data[(bi * c + ci) * h * w..][..h * w];
                let grid = &mut row[bi * hp * wp..][..hp * wp];
                for (hi, line) in plane.chunks_exact(w).enumerate() {
                    grid[(hi + oh) * wp + ow..][..w].copy_from_slice(line);
                }
            }
        });
    out
}

/// Any stride, through an im2col buffer: `a` as `[P, B·H·W]` times the columns of `src`.
fn im2col_correlation<T: Scalar>(
    a: &FlexTensor,
    src: &FlexTensor,
    k: usize,
    stride: usize,
    pad: usize,
) -> FlexTensor {
    let [b, p, h, w] = a.shape().dims();
    let [_, q, _, _] = src.shape().dims();
    let src = src.to_contiguous();
    let col = im2col::<T>(src.storage(), src.shape().dims(), k, stride, pad, [h, w]);
    // [B, P, H, W] → [P, B·H·W], the column order of `col`.
    let a = a
        .permute(&[1, 0, 2, 3])
        .to_contiguous()
        .reshape(Shape::new([p, b * h * w]));
    let col = FlexTensor::from_data(TensorData::new(col, [q * k * k, b * h * w]));
    Flex::float_matmul(a, col.transpose(0, 1)).reshape(Shape::new([p, q, k, k]))
}

/// `col[(q, u, v), (b, h, w)] = src[b, q, s·h + u − p, s·w + v − p]`, zero outside:
/// `[Q·k·k, B·H_o·W_o]`, rows filled in parallel.
fn im2col<T: Scalar>(
    src: &[T],
    [b, q, hs, ws]: [usize; 4],
    k: usize,
    s: usize,
    p: usize,
    [ho, wo]: [usize; 2],
) -> Vec<T> {
    let row_len = b * ho * wo;
    let mut col = vec![T::default(); q * k * k * row_len];
    col.par_chunks_mut(row_len)
        .enumerate()
        .for_each(|(row, out)| {
            let (c, u, v) = (row / (k * k), (row / k) % k, row % k);
            for (bi, dst) in out.chunks_exact_mut(ho * wo).enumerate() {
                let plane = &src[(bi * q + c) * hs * ws..][..hs * ws];
                im2col_row(plane, [hs, ws], [u, v], s, p, 0..ho, dst);
            }
        });
    col
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn tensor(seed: u64, shape: [usize; 4]) -> FlexTensor {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let n = shape.iter().product();
        let data: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        FlexTensor::from_data(TensorData::new(data, shape))
    }

    /// The correlation as its definition's four nested sums.
    fn naive(a: &FlexTensor, src: &FlexTensor, k: usize, s: usize, p: usize) -> Vec<f64> {
        let [b, pc, h, w] = a.shape().dims();
        let [_, q, hs, ws] = src.shape().dims();
        let (ad, sd): (&[f64], &[f64]) = (a.storage(), src.storage());
        let mut out = vec![0.0; pc * q * k * k];
        for (idx, o) in out.iter_mut().enumerate() {
            let (pi, qi, u, v) = (
                idx / (q * k * k),
                (idx / (k * k)) % q,
                (idx / k) % k,
                idx % k,
            );
            for bi in 0..b {
                for hi in 0..h {
                    for wi in 0..w {
                        let (ih, iw) = (
                            (s * hi + u) as isize - p as isize,
                            (s * wi + v) as isize - p as isize,
                        );
                        if ih < 0 || iw < 0 || ih >= hs as isize || iw >= ws as isize {
                            continue;
                        }
                        let x = sd[((bi * q + qi) * hs + ih as usize) * ws + iw as usize];
                        *o += ad[((bi * pc + pi) * h + hi) * w + wi] * x;
                    }
                }
            }
        }
        out
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 24,
            rng_seed: proptest::test_runner::RngSeed::Fixed(0x434f_5256),
            failure_persistence: None,
            ..ProptestConfig::default()
        })]

        /// Both routes (shifted gemms, im2col) equal the definition, on non-square maps, every
        /// padding up to `k − 1` and strides 1…3.
        #[test]
        fn both_routes_equal_the_definition(
            seed in 0u64..1000, b in 1usize..3, pc in 1usize..4, q in 1usize..4,
            hs in 3usize..9, ws in 3usize..9, k in 1usize..4, s in 1usize..4, p in 0usize..3,
        ) {
            let p = p % k;
            let (h, w) = ((hs + 2 * p - k) / s + 1, (ws + 2 * p - k) / s + 1);
            let src = tensor(seed, [b, q, hs, ws]);
            let a = tensor(seed + 1, [b, pc, h, w]);
            let expected = naive(&a, &src, k, s, p);
            let mut routes = vec![im2col_correlation::<f64>(&a, &src, k, s, p)];
            if s == 1 {
                routes.push(shifted_correlation::<f64>(&a, &src, k, p));
            }
            for out in routes {
                prop_assert_eq!(out.shape().dims::<4>(), [pc, q, k, k]);
                let out = out.to_contiguous();
                let got: &[f64] = out.storage();
                for (g, e) in got.iter().zip(&expected) {
                    prop_assert!((g - e).abs() < 1e-12, "{g} vs {e}");
                }
            }
        }
    }
}
