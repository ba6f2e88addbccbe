//! The flex kernel behind [`super::conv`]'s weight gradients: the correlation
//! `out[p, q, u, v] = Σ_{b,h,w} a[b, p, h, w] · src[b, q, s·h + u − p_, s·w + v − p_]` (zero
//! outside `src`), as im2col gemms that accumulate over tiles of positions.
//!
//! `out` is `[P, Q·k²]`; its columns are cut into [`DEPTH_SLICES`] slices, one task each. A task
//! walks the tiles — bands of whole rows of the `B·H` stacked rows of `a`, across image
//! borders, so that small maps still give long gemms — and per tile copies `a`'s band
//! `[P, n]` and builds its slice of the im2col rows `col[(q, u, v), n]` of `src` (the rows
//! [`super::conv_gemm`] builds, by the same function), then adds `a_band × col_sliceᵀ` to its
//! columns of `out`. Every output element is summed by one task in tile order: the result
//! does not depend on the number of threads or on scheduling (the bitwise-resume tests rely
//! on that), and no partial sums are kept.
//!
//! (Measured and replaced: `k²` shifted gemms on a zero-padded grid — one batched matmul with
//! inner dimension `B·H_p·W_p` that packs `a` once per tap — and an im2col buffer of the whole
//! batch for the other strides. Training steps at the benchmark config, both kernels in one
//! process, alternating, medians of 12: G 878 → 806 ms, D 1286 → 1126 ms, D + R1 1759 →
//! 1493 ms; a second run 1166 → 1038, 1433 → 1344, 2043 → 2022 ms.)
//!
//! Returns `None` for a dtype other than f32 / f64 (the caller falls back to burn's
//! operation).

use std::ops::Range;

use burn::backend::TensorMetadata;
use burn::tensor::{DType, Shape, TensorData};
use burn_flex::FlexTensor;
use rayon::prelude::*;

use super::conv_gemm::{OutPtr, Scalar, TILE_ELEMS, by_dtype, im2col_row};

/// The number of column slices of `out` (fewer for short columns): enough tasks to keep the
/// workers busy, a fixed number so that the sums do not depend on the thread count.
const DEPTH_SLICES: usize = 8;

/// The fewest positions a tile holds (whole rows, fewer only where `a` has fewer): the inner
/// dimension of each gemm.
const MIN_TILE_POSITIONS: usize = 512;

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
    by_dtype!(
        src.dtype(),
        tiled_correlation(a, src, k, stride, pad, MIN_TILE_POSITIONS)
    )
}

/// [`weight_correlation`] with tiles of at least `min_positions` positions.
fn tiled_correlation<T: Scalar>(
    a: &FlexTensor,
    src: &FlexTensor,
    k: usize,
    s: usize,
    pad: usize,
    min_positions: usize,
) -> FlexTensor {
    let [b, p, h, w] = a.shape().dims();
    let [_, q, hs, ws] = src.shape().dims();
    let (a, src) = (a.to_contiguous(), src.to_contiguous());
    let (ad, sd): (&[T], &[T]) = (a.storage(), src.storage());
    let depth = q * k * k;
    let mut out = vec![T::default(); p * depth];
    if out.is_empty() || b * h * w == 0 {
        return FlexTensor::from_data(TensorData::new(out, [p, q, k, k]));
    }
    let slice_len = depth.div_ceil(DEPTH_SLICES).max(depth.min(16));
    // A tile's slice of columns about fills the column-buffer budget, and holds at least
    // `min_positions` positions.
    let positions = (TILE_ELEMS / slice_len).max(min_positions);
    let rows_per_tile = (positions / w).clamp(1, b * h);
    let tiles: Vec<Range<usize>> = (0..b * h)
        .step_by(rows_per_tile)
        .map(|r| r..(r + rows_per_tile).min(b * h))
        .collect();
    let dst = OutPtr(out.as_mut_ptr());
    (0..depth.div_ceil(slice_len))
        .into_par_iter()
        .for_each_init(
            || (Vec::new(), Vec::new()),
            |(band, col): &mut (Vec<T>, Vec<T>), slice| {
                let cols = slice * slice_len..((slice + 1) * slice_len).min(depth);
                for (nth, rows) in tiles.iter().enumerate() {
                    let n = rows.len() * w;
                    band.resize(p * n, T::default());
                    col.resize(cols.len() * n, T::default());
                    // The band's rows, image by image.
                    let mut row = rows.start;
                    while row < rows.end {
                        let (bi, hi) = (row / h, row % h);
                        let local = hi..(h.min(hi + rows.end - row));
                        let (at, len) = ((row - rows.start) * w, local.len() * w);
                        for (pi, dst_row) in band.chunks_exact_mut(n).enumerate() {
                            let plane = &ad[(bi * p + pi) * h * w..][..h * w];
                            dst_row[at..at + len].copy_from_slice(&plane[local.start * w..][..len]);
                        }
                        for (r, dst_row) in cols.clone().zip(col.chunks_exact_mut(n)) {
                            let (c, u, v) = (r / (k * k), (r / k) % k, r % k);
                            let plane = &sd[(bi * q + c) * hs * ws..][..hs * ws];
                            let dst = &mut dst_row[at..at + len];
                            im2col_row(plane, [hs, ws], [u, v], s, pad, local.clone(), dst);
                        }
                        row += local.len();
                    }
                    // SAFETY: `dst` + `cols.start` is this task's `[p, cols.len()]` block of
                    // `out` (row stride `depth`), written by no other task; `band` is
                    // `[p, n]`, `col` `[cols.len(), n]` read transposed as `[n, cols.len()]`.
                    unsafe {
                        gemm::gemm(
                            p,
                            cols.len(),
                            n,
                            dst.at(cols.start),
                            1,
                            depth as isize,
                            nth > 0,
                            band.as_ptr(),
                            1,
                            n as isize,
                            col.as_ptr(),
                            n as isize,
                            1,
                            T::ONE,
                            T::ONE,
                            false,
                            false,
                            false,
                            gemm::Parallelism::None,
                        );
                    }
                }
            },
        );
    FlexTensor::from_data(TensorData::new(out, Shape::new([p, q, k, k])))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layers::conv_gemm::tests::tensor;
    use proptest::prelude::*;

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

        /// The tiled correlation equals the definition on non-square maps, every padding up to
        /// `k − 1`, strides 1…3, batches of up to 9 images, and tiles from one row to the
        /// whole batch (bands that cross image borders included).
        #[test]
        fn correlation_equals_the_definition(
            seed in 0u64..1000, b in prop_oneof![1usize..3, Just(9)], pc in 1usize..4, q in 1usize..4,
            hs in 3usize..9, ws in 3usize..9, k in 1usize..4, s in 1usize..4, p in 0usize..3,
        ) {
            let p = p % k;
            let (h, w) = ((hs + 2 * p - k) / s + 1, (ws + 2 * p - k) / s + 1);
            let src = tensor(seed, [b, q, hs, ws]);
            let a = tensor(seed + 1, [b, pc, h, w]);
            let expected = naive(&a, &src, k, s, p);
            for min_positions in [1, 7, 40, MIN_TILE_POSITIONS] {
                let out = tiled_correlation::<f64>(&a, &src, k, s, p, min_positions);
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
