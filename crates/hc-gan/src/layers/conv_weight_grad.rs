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
//! Returns an error for shapes that do not make the correlation and `None` for a dtype other
//! than f32 / f64 (the caller falls back to burn's operation).

use std::ops::Range;

use burn::backend::TensorMetadata;
use burn::tensor::{DType, Shape, TensorData};
use burn_flex::FlexTensor;
use rayon::prelude::*;

use super::conv_gemm::{OutPtr, Scalar, TILE_ELEMS, by_dtype, im2col_row};
use super::shape::{self, ConvGeometry};
use crate::error::KernelShapeError;

/// The number of column slices of `out` (fewer for short columns): enough tasks to keep the
/// workers busy, a fixed number so that the sums do not depend on the thread count.
const DEPTH_SLICES: usize = 8;

/// The fewest positions a tile holds (whole rows, fewer only where `a` has fewer): the inner
/// dimension of each gemm.
const MIN_TILE_POSITIONS: usize = 512;

/// The operation name in shape errors.
const OP: &str = "conv weight gradient";

/// How many positions a tile takes: about `elems` column-buffer elements of a column slice,
/// and at least `min_positions`. The kernel uses [`TILING`]; the tests force small tiles.
#[derive(Clone, Copy, Debug)]
struct Tiling {
    elems: usize,
    min_positions: usize,
}

const TILING: Tiling = Tiling {
    elems: TILE_ELEMS,
    min_positions: MIN_TILE_POSITIONS,
};

/// `out[p, q, u, v] = Σ_{b,h,w} a[b, p, h, w] · src[b, q, s·h + u − p_, s·w + v − p_]` (zero
/// outside `src`): `a` `[B, P, H, W]`, `src` `[B, Q, H_s, W_s]` → `[P, Q, k, k]`, where
/// `H = (H_s + 2p_ − k)/s + 1` (likewise `W`). Both convolutions' weight gradients are this
/// correlation (see [`super::conv`]). An error where `a`'s shape is not the convolution's
/// output shape of `src` (or `k = 0`, `s = 0`, `src` smaller than the kernel, other dtypes).
pub(super) fn weight_correlation(
    a: &FlexTensor,
    src: &FlexTensor,
    k: usize,
    stride: usize,
    pad: usize,
) -> Result<Option<FlexTensor>, KernelShapeError> {
    correlation_with_tiles(a, src, k, stride, pad, TILING)
}

/// [`weight_correlation`] with the tiles `tiling` gives.
fn correlation_with_tiles(
    a: &FlexTensor,
    src: &FlexTensor,
    k: usize,
    stride: usize,
    pad: usize,
    tiling: Tiling,
) -> Result<Option<FlexTensor>, KernelShapeError> {
    let a_shape = shape::rank4(OP, "output gradient", &a.shape())?;
    let src_shape = shape::rank4(OP, "input", &src.shape())?;
    let weight = [a_shape[1], src_shape[1], k, k];
    let geometry = ConvGeometry::conv2d(OP, &src_shape, &weight, stride, pad)?;
    shape::same_shape(OP, "output gradient", &a_shape, &geometry.output_shape())?;
    shape::same_dtype(OP, "output gradient", a.dtype(), src.dtype())?;
    // Bounds every column buffer (`slice_len · n ≤ Q·k² · B·H·W`).
    let [b, _, h, w] = a_shape;
    shape::product(OP, &[src_shape[1], k, k, b, h, w])?;
    Ok(by_dtype!(
        src.dtype(),
        tiled_correlation(a, src, &geometry, tiling)
    ))
}

/// The bands of whole rows of the `rows = B·H` stacked rows (`w` positions each) that the
/// tiles take for column slices `slice_len` long: consecutive, covering every row, crossing
/// image borders wherever a band does not end on one.
fn row_bands(rows: usize, w: usize, slice_len: usize, tiling: Tiling) -> Vec<Range<usize>> {
    let positions = (tiling.elems / slice_len.max(1)).max(tiling.min_positions);
    let rows_per_tile = (positions / w.max(1)).clamp(1, rows.max(1));
    (0..rows)
        .step_by(rows_per_tile)
        .map(|r| r..(r + rows_per_tile).min(rows))
        .collect()
}

/// The length of each column slice for columns `depth` long.
fn slice_len(depth: usize) -> usize {
    depth.div_ceil(DEPTH_SLICES).max(depth.min(16))
}

/// The correlation of `a` and `src` whose validated geometry is `geometry` (`src` the
/// convolution's input, `a` its output gradient, a square kernel), in the tiles `tiling` gives.
fn tiled_correlation<T: Scalar>(
    a: &FlexTensor,
    src: &FlexTensor,
    geometry: &ConvGeometry,
    tiling: Tiling,
) -> FlexTensor {
    let [b, p, h, w] = geometry.output_shape();
    let [_, q, hs, ws] = geometry.input_shape();
    let k = geometry.square_kernel().expect("a square kernel");
    let (s, pad) = (geometry.stride(), geometry.padding());
    let (a, src) = (a.to_contiguous(), src.to_contiguous());
    let ad: &[T] = &a.storage()[..b * p * h * w];
    let sd: &[T] = &src.storage()[..b * q * hs * ws];
    let depth = q * k * k;
    let mut out = vec![T::default(); p * depth];
    if out.is_empty() || b * h * w == 0 {
        return FlexTensor::from_data(TensorData::new(out, [p, q, k, k]));
    }
    let slice_len = slice_len(depth);
    let tiles = row_bands(b * h, w, slice_len, tiling);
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
                    // SAFETY: the pointers' extents depend only on buffers sized here (the
                    // validated geometry keeps every length below free of overflow). Writes:
                    // `out` is `p·depth` long; `dst` + `cols.start` is this task's
                    // `[p, cols.len()]` block at row stride `depth`, its last element
                    // `(p − 1)·depth + cols.end − 1 < p·depth`; the slices `cols` of different
                    // tasks are disjoint, so no two tasks write one element. Reads: `band` was
                    // resized to `p·n` and is read as `[p, n]` at row stride `n`; `col` was
                    // resized to `cols.len()·n` and is read transposed, `[n, cols.len()]` with
                    // column stride `n`, its last element `(cols.len() − 1)·n + n − 1`.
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
    use crate::layers::conv_gemm::tests::{
        abs, assert_within_f32_rounding, tensor, to_f32, values,
    };
    use proptest::prelude::*;

    /// The correlation as its definition's four nested sums.
    fn naive(a: &FlexTensor, src: &FlexTensor, k: usize, s: usize, p: usize) -> Vec<f64> {
        let [b, pc, h, w] = a.shape().dims();
        let [_, q, hs, ws] = src.shape().dims();
        let (ad, sd) = (values(a), values(src));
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
        /// `k − 1`, strides 1…3, batches of up to 9 images, and tiles of 1, 2, 3 and `H + 1`
        /// rows, of whole-batch size and of the kernel's own size: many tiles accumulated into
        /// one output, and (with two images or more) bands that cross image borders — checked
        /// on the bands themselves, so the test cannot silently stop tiling. In f32 (the
        /// training path) every tiling is within `γ_{B·H·W}` of the definition (each output
        /// sums `B·H·W` products).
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
            let abs_sums = naive(&abs(&a), &abs(&src), k, s, p);
            let slice = slice_len(q * k * k);
            let mut tilings: Vec<(Option<usize>, Tiling)> = [1, 2, 3, h + 1]
                .into_iter()
                .map(|rows| (Some(rows), Tiling { elems: rows * w * slice, min_positions: 1 }))
                .collect();
            tilings.push((None, Tiling { elems: 1, min_positions: b * h * w }));
            tilings.push((None, TILING));
            for (rows, tiling) in tilings {
                let bands = row_bands(b * h, w, slice, tiling);
                if let Some(rows) = rows {
                    // The forced tiling is the one the kernel takes.
                    prop_assert!(bands.iter().all(|band| band.len() <= rows));
                    prop_assert_eq!(bands.len(), (b * h).div_ceil(rows));
                    let crosses = bands.iter().any(|band| band.start / h != (band.end - 1) / h);
                    if b > 1 && rows == h + 1 {
                        prop_assert!(crosses, "{bands:?} never crosses an image border");
                    }
                }
                let out = correlation_with_tiles(&a, &src, k, s, p, tiling).unwrap().unwrap();
                prop_assert_eq!(out.shape().dims::<4>(), [pc, q, k, k]);
                for (g, e) in values(&out).iter().zip(&expected) {
                    prop_assert!((g - e).abs() < 1e-12, "{g} vs {e} ({tiling:?})");
                }
                let out = correlation_with_tiles(&to_f32(&a), &to_f32(&src), k, s, p, tiling)
                    .unwrap()
                    .unwrap();
                assert_within_f32_rounding(&out, &expected, &abs_sums, b * h * w)?;
            }
        }
    }

    /// The real tiling at the smallest shapes of the tests above is one tile: the forced
    /// tilings are what exercises the accumulation.
    #[test]
    fn the_default_tiling_is_one_tile_at_test_shapes() {
        assert_eq!(row_bands(9 * 8, 8, slice_len(3 * 9), TILING), vec![0..72]);
    }

    /// Every kind of shape that makes no correlation is an error before any data is read.
    #[test]
    fn bad_shapes_are_errors_not_reads() {
        let src = tensor(1, [2, 3, 6, 5]);
        let a = tensor(2, [2, 4, 4, 3]);
        let ok = weight_correlation(&a, &src, 3, 1, 0).unwrap().unwrap();
        assert_eq!(ok.shape().dims::<4>(), [4, 3, 3, 3]);
        let err = |a: &FlexTensor, src: &FlexTensor, k, s, p| {
            weight_correlation(a, src, k, s, p).unwrap_err()
        };
        // `a` of another batch, height or width than the convolution's output.
        for bad in [[3, 4, 4, 3], [2, 4, 5, 3], [2, 4, 4, 2]] {
            assert_eq!(
                err(&tensor(2, bad), &src, 3, 1, 0),
                KernelShapeError::Shape {
                    op: OP,
                    argument: "output gradient",
                    got: bad.to_vec(),
                    expected: vec![2, 4, 4, 3],
                }
            );
        }
        assert_eq!(err(&a, &src, 3, 0, 0), KernelShapeError::Stride { op: OP });
        assert!(matches!(
            err(&a, &src, 0, 1, 0),
            KernelShapeError::EmptyKernel { .. }
        ));
        assert!(matches!(
            err(&a, &src, 7, 1, 0),
            KernelShapeError::InputSmallerThanKernel {
                size: 6,
                kernel: 7,
                ..
            }
        ));
        assert!(matches!(
            err(&to_f32(&a), &src, 3, 1, 0),
            KernelShapeError::DType { .. }
        ));
        let flat = FlexTensor::from_data(TensorData::new(vec![0.0f64; 12], [4, 3]));
        assert!(matches!(
            err(&flat, &src, 3, 1, 0),
            KernelShapeError::Rank { .. }
        ));
        assert!(matches!(
            err(&a, &flat, 3, 1, 0),
            KernelShapeError::Rank { .. }
        ));
    }
}
