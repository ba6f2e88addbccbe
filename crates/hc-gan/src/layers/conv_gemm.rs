//! The flex kernel behind [`super::conv`]'s forward convolutions: a tiled im2col convolution in
//! NCHW, `y[b, o, h, w] = Σ_{i,u,v} w[o, i, u, v] · x[b, i, s·h + u − p, s·w + v − p]` (zero
//! outside `x`).
//!
//! Per tile — one image, a band of output rows — the columns `col[(i, u, v), (h, w)]` are
//! built from contiguous row copies of the NCHW planes (stride 1; a gather otherwise) into a
//! buffer each worker keeps, and one gemm `W [O, I·k²] × col [I·k², n]` writes the band of
//! every output plane in place (row stride `H_o·W_o`). The weight is used as laid out
//! (`[O, I, k, k]` is `[O, I·k²]`), a 1 × 1 stride-1 convolution multiplies the input planes
//! directly, and tiles run in parallel with a single-threaded gemm each.
//!
//! Why: flex's convolution re-lays the whole input out channel-last and the kernel
//! `[O, k, k, I]` on one thread per call, allocates and zeroes a column tile and a result
//! tile per 512 outputs, and scatters each result back across the output planes. Measured in
//! [`super::conv`]'s module doc.
//!
//! The same kernel serves the stride-1 transposed convolution and the stride-1 input
//! gradient: both are this convolution with [`flip_transpose`]d weights and padding
//! `k − 1 − p`.

use std::ops::Range;

use burn::backend::TensorMetadata;
use burn::tensor::{DType, Shape, TensorData};
use burn_flex::FlexTensor;
use rayon::prelude::*;

use super::shape::{self, ConvGeometry};
use crate::error::KernelShapeError;

/// Element types the flex kernels run on.
pub(super) trait Scalar:
    burn::tensor::Element
    + num_traits::Float
    + bytemuck::Pod
    + Default
    + std::ops::AddAssign
    + Send
    + Sync
    + 'static
{
    const ONE: Self;
}
impl Scalar for f32 {
    const ONE: Self = 1.0;
}
impl Scalar for f64 {
    const ONE: Self = 1.0;
}

/// `by_dtype!(dtype, f(args…))`: `Some(f::<f32>(args…))` or `Some(f::<f64>(args…))` by the
/// tensor's dtype, `None` for any other (the caller falls back to burn's operation).
macro_rules! by_dtype {
    ($dtype:expr, $f:ident ( $($arg:expr),* )) => {
        match $dtype {
            DType::F32 => Some($f::<f32>($($arg),*)),
            DType::F64 => Some($f::<f64>($($arg),*)),
            _ => None,
        }
    };
}
pub(super) use by_dtype;

/// Column-buffer elements per tile (1 MiB in f32, an L2 here). Measured, forward only, batch
/// 8, medians of 7 alternating rounds: from 2¹⁵ to 2²⁰ the time changes by under 10 % at 64²
/// and 32², 2¹⁸ is the fastest or within 3 % of it everywhere, and tiles under 2¹⁶ lose up
/// to 2× on 8² maps (a gemm per output row).
pub(super) const TILE_ELEMS: usize = 1 << 18;

/// Convolution of `x` `[B, I, H, W]` with `weight` `[O, I, k, k]`, stride `s`, zero padding
/// `p`: `[B, O, (H + 2p − k)/s + 1, (W + 2p − k)/s + 1]`. An error for shapes or dtypes that
/// do not make a convolution ([`ConvGeometry::conv2d`]); `None` for a valid one this kernel
/// does not run (a non-square kernel, a dtype other than f32 / f64: the caller takes burn's
/// operation).
pub(super) fn conv2d(
    x: &FlexTensor,
    weight: &FlexTensor,
    stride: usize,
    pad: usize,
) -> Result<Option<FlexTensor>, KernelShapeError> {
    conv2d_with_tiles(x, weight, stride, pad, TILE_ELEMS)
}

/// [`conv2d`] with tiles of about `tile_elems` column-buffer elements (at least one row); the
/// tests force many small tiles through it.
fn conv2d_with_tiles(
    x: &FlexTensor,
    weight: &FlexTensor,
    stride: usize,
    pad: usize,
    tile_elems: usize,
) -> Result<Option<FlexTensor>, KernelShapeError> {
    let geometry = ConvGeometry::conv2d(OP, &x.shape(), &weight.shape(), stride, pad)?;
    shape::same_dtype(OP, "weight", weight.dtype(), x.dtype())?;
    if geometry.square_kernel().is_none() {
        return Ok(None);
    }
    Ok(by_dtype!(
        x.dtype(),
        conv2d_tiled(x, weight, &geometry, tile_elems)
    ))
}

/// The operation name in shape errors.
const OP: &str = "conv2d";

/// `weight` `[A, C, k, k]` → `[C, A, k, k]` with both kernel axes reversed:
/// `out[c, a, u, v] = weight[a, c, k − 1 − u, k − 1 − v]`. A stride-1 transposed convolution
/// with `weight` and padding `p` is the convolution with this kernel and padding `k − 1 − p`;
/// so is a stride-1 convolution's input gradient.
pub(super) fn flip_transpose(weight: &FlexTensor) -> Option<FlexTensor> {
    by_dtype!(weight.dtype(), flip_transpose_typed(weight))
}

fn flip_transpose_typed<T: Scalar>(weight: &FlexTensor) -> FlexTensor {
    let [a, c, k, _] = weight.shape().dims();
    let weight = weight.to_contiguous();
    let wd: &[T] = weight.storage();
    let taps = k * k;
    let mut out = vec![T::default(); a * c * taps];
    for (ci, block) in out.chunks_exact_mut(a * taps).enumerate() {
        for (ai, kernel) in block.chunks_exact_mut(taps).enumerate() {
            let src = &wd[(ai * c + ci) * taps..][..taps];
            for (dst, value) in kernel.iter_mut().zip(src.iter().rev()) {
                *dst = *value;
            }
        }
    }
    FlexTensor::from_data(TensorData::new(out, [c, a, k, k]))
}

/// Output rows per tile for `H_o × W_o` maps whose columns are `depth` long: as many as fit
/// `tile_elems` column-buffer elements (at least one), balanced over the tiles that takes — 8
/// rows in tiles of at most 7 are 4 + 4, not 7 + 1.
pub(super) fn tile_rows(ho: usize, wo: usize, depth: usize, tile_elems: usize) -> usize {
    let most = (tile_elems / (depth * wo).max(1)).clamp(1, ho.max(1));
    ho.div_ceil(ho.div_ceil(most).max(1)).max(1)
}

/// A pointer the tasks write disjoint parts of the output through.
#[derive(Clone, Copy)]
pub(super) struct OutPtr<T>(pub(super) *mut T);
// SAFETY: the pointer is only written through, and every task writes a disjoint set of
// elements (its users' SAFETY notes say which), so sending it to another thread races nothing.
unsafe impl<T: Send> Send for OutPtr<T> {}
// SAFETY: as for `Send`: shared across tasks, it is used for disjoint writes only.
unsafe impl<T: Send> Sync for OutPtr<T> {}

impl<T> OutPtr<T> {
    /// The pointer `offset` elements in (a method, so closures capture the `Sync` wrapper).
    ///
    /// # Safety
    /// `offset` must lie inside the allocation.
    pub(super) unsafe fn at(self, offset: usize) -> *mut T {
        // SAFETY: the caller guarantees `offset` lies inside the allocation.
        unsafe { self.0.add(offset) }
    }
}

/// The convolution of `x` and `weight` whose validated geometry is `geometry` (a square
/// kernel), in tiles of about `tile_elems` column-buffer elements (at least one row).
fn conv2d_tiled<T: Scalar>(
    x: &FlexTensor,
    weight: &FlexTensor,
    geometry: &ConvGeometry,
    tile_elems: usize,
) -> FlexTensor {
    let [b, i, h, w] = geometry.input_shape();
    let [_, o, ho, wo] = geometry.output_shape();
    let k = geometry.square_kernel().expect("a square kernel");
    let (s, p) = (geometry.stride(), geometry.padding());
    let (x, weight) = (x.to_contiguous(), weight.to_contiguous());
    let depth = i * k * k;
    let plane = ho * wo;
    // Exactly the elements the shapes promise (a contiguous flex tensor holds exactly these;
    // the slicing would panic on one that did not), so that the gemm's reads below are bounded
    // by these lengths alone.
    let xd: &[T] = &x.storage()[..b * i * h * w];
    let wd: &[T] = &weight.storage()[..o * depth];
    let direct = k == 1 && s == 1 && p == 0;
    let rows_per_tile = tile_rows(ho, wo, depth, tile_elems);
    let tiles = ho.div_ceil(rows_per_tile);
    let mut out = vec![T::default(); b * o * plane];
    if out.is_empty() || depth == 0 {
        return FlexTensor::from_data(TensorData::new(out, Shape::new([b, o, ho, wo])));
    }
    let dst = OutPtr(out.as_mut_ptr());
    (0..b * tiles)
        .into_par_iter()
        .for_each_init(Vec::new, |col: &mut Vec<T>, job| {
            let (bi, tile) = (job / tiles, job % tiles);
            let rows = tile * rows_per_tile..((tile + 1) * rows_per_tile).min(ho);
            let n = rows.len() * wo;
            let image = &xd[bi * i * h * w..][..i * h * w];
            let (rhs, rhs_rs) = if direct {
                (image[rows.start * w..].as_ptr(), h * w)
            } else {
                col.resize(depth * n, T::default());
                for (r, dst_row) in col[..depth * n].chunks_exact_mut(n).enumerate() {
                    let (c, u, v) = (r / (k * k), (r / k) % k, r % k);
                    let src_plane = &image[c * h * w..][..h * w];
                    im2col_row(src_plane, [h, w], [u, v], s, p, rows.clone(), dst_row);
                }
                (col.as_ptr(), n)
            };
            // SAFETY: the geometry was validated from `x` and `weight`'s shapes
            // (`ConvGeometry::conv2d`: equal input channels, a k × k kernel with k ≥ 1, s ≥ 1,
            // H + 2p ≥ k, and every product below without overflow), so H_o, W_o and the
            // lengths are the true ones. Writes: `out` is `b·o·plane` long; `dst` points at
            // row `rows.start` of image `bi`'s first output plane and the gemm writes `o` rows
            // of `n = rows.len()·W_o` elements at stride `plane`, the last ending at
            // `(bi·o + o − 1)·plane + rows.end·W_o ≤ b·o·plane`; the bands of different tiles
            // and images are disjoint, so no two tasks write one element. Reads: `lhs` is `wd`,
            // `[o, depth]` at row stride `depth`, exactly `o·depth` long (sliced above). `rhs`
            // is `[depth, n]` at row stride `rhs_rs`: `col`, resized to `depth·n`; or, on the
            // direct route (k = 1, s = 1, p = 0, so H_o = H, W_o = W and depth = i), `image`
            // (`i·H·W` long) from offset `rows.start·W`, whose last read
            // `(i − 1)·H·W + rows.end·W − 1` lies inside it.
            unsafe {
                gemm::gemm(
                    o,
                    n,
                    depth,
                    dst.at(bi * o * plane + rows.start * wo),
                    1,
                    plane as isize,
                    false,
                    wd.as_ptr(),
                    1,
                    depth as isize,
                    rhs,
                    1,
                    rhs_rs as isize,
                    T::default(),
                    T::ONE,
                    false,
                    false,
                    false,
                    gemm::Parallelism::None,
                );
            }
        });
    FlexTensor::from_data(TensorData::new(out, Shape::new([b, o, ho, wo])))
}

/// One row `(c, u, v)` of the im2col matrix of the plane `x[b, c]` (`[H_s, W_s]`), over the
/// output rows `rows`: `dst[(h − rows.start)·W_o + w] = plane[s·h + u − p, s·w + v − p]`, zero
/// outside the plane. Every element of `dst` (`rows.len()·W_o` long) is written.
pub(super) fn im2col_row<T: Scalar>(
    plane: &[T],
    [hs, ws]: [usize; 2],
    [u, v]: [usize; 2],
    s: usize,
    p: usize,
    rows: Range<usize>,
    dst: &mut [T],
) {
    let wo = dst.len() / rows.len();
    // The output columns whose input column s·w + v − p lies inside [0, W_s).
    let w_begin = p.saturating_sub(v).div_ceil(s).min(wo);
    let w_end = (ws + p).saturating_sub(v).div_ceil(s).clamp(w_begin, wo);
    for (hi, line_out) in rows.zip(dst.chunks_exact_mut(wo)) {
        let ih = (s * hi + u).wrapping_sub(p);
        if ih >= hs || w_begin == w_end {
            line_out.fill(T::default());
            continue;
        }
        let line = &plane[ih * ws..][..ws];
        line_out[..w_begin].fill(T::default());
        line_out[w_end..].fill(T::default());
        if s == 1 {
            line_out[w_begin..w_end].copy_from_slice(&line[w_begin + v - p..w_end + v - p]);
        } else {
            for (wi, value) in (w_begin..w_end).zip(&mut line_out[w_begin..w_end]) {
                *value = line[s * wi + v - p];
            }
        }
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A `[B, C, H, W]` f64 tensor of uniform values in (−1, 1), from `seed`. The values are
    /// f32 numbers, so that [`to_f32`] is exact and an f32 kernel sees the very inputs of the
    /// f64 definition: the only difference left is the f32 arithmetic.
    pub(in crate::layers) fn tensor(seed: u64, shape: [usize; 4]) -> FlexTensor {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let n = shape.iter().product();
        let data: Vec<f64> = (0..n)
            .map(|_| f64::from(rng.random_range(-1.0f32..1.0)))
            .collect();
        FlexTensor::from_data(TensorData::new(data, shape))
    }

    pub(in crate::layers) fn values(t: &FlexTensor) -> Vec<f64> {
        match t.dtype() {
            DType::F32 => t
                .to_contiguous()
                .storage::<f32>()
                .iter()
                .map(|&v| v.into())
                .collect(),
            _ => t.to_contiguous().storage::<f64>().to_vec(),
        }
    }

    /// `t` (f64) as an f32 tensor of the same shape.
    pub(in crate::layers) fn to_f32(t: &FlexTensor) -> FlexTensor {
        let data: Vec<f32> = values(t).iter().map(|&v| v as f32).collect();
        FlexTensor::from_data(TensorData::new(data, t.shape()))
    }

    /// `|t|` elementwise (f64).
    pub(in crate::layers) fn abs(t: &FlexTensor) -> FlexTensor {
        let data: Vec<f64> = values(t).iter().map(|v| v.abs()).collect();
        FlexTensor::from_data(TensorData::new(data, t.shape()))
    }

    /// `γ_n = n·u / (1 − n·u)` with f32's unit roundoff `u = 2⁻²⁴`: a sum of `n` products
    /// computed in f32, in any order and blocking (fused multiply-adds only round less), is
    /// within `γ_n · Σ|terms|` of the exact sum (Higham, *Accuracy and Stability of Numerical
    /// Algorithms*, §3.1). The f64 definition's own error is ~2²⁹× smaller; `exact_margin`
    /// covers it.
    pub(in crate::layers) fn gamma_f32(n: usize) -> f64 {
        let nu = n as f64 * f64::from(f32::EPSILON) / 2.0;
        nu / (1.0 - nu)
    }

    /// Each f32 result within `γ_n` of its f64 definition, relative to the sum of the
    /// absolute values of its terms (`abs_sums`: the definition on `|inputs|`).
    pub(in crate::layers) fn assert_within_f32_rounding(
        got: &FlexTensor,
        exact: &[f64],
        abs_sums: &[f64],
        n: usize,
    ) -> Result<(), TestCaseError> {
        prop_assert_eq!(got.dtype(), DType::F32);
        let got = values(got);
        prop_assert_eq!(got.len(), exact.len());
        let exact_margin = 4.0 * n as f64 * f64::EPSILON;
        for ((g, e), sum) in got.iter().zip(exact).zip(abs_sums) {
            let bound = (gamma_f32(n) + exact_margin) * sum;
            prop_assert!(
                (g - e).abs() <= bound,
                "{g} vs {e}: beyond γ_{n}·Σ|terms| = {bound}"
            );
        }
        Ok(())
    }

    /// [`conv2d_with_tiles`] for shapes that are valid and run here.
    fn conv(x: &FlexTensor, wt: &FlexTensor, s: usize, p: usize, tile: usize) -> FlexTensor {
        conv2d_with_tiles(x, wt, s, p, tile)
            .expect("valid shapes")
            .expect("a square kernel in f32 or f64")
    }

    /// The convolution as its definition's nested sums: `[B, O, H_o, W_o]`, flattened.
    fn naive_conv(x: &FlexTensor, wt: &FlexTensor, s: usize, p: usize) -> Vec<f64> {
        let [b, i, h, w] = x.shape().dims();
        let [o, _, k, _] = wt.shape().dims();
        let (ho, wo) = ((h + 2 * p - k) / s + 1, (w + 2 * p - k) / s + 1);
        let (xd, wd) = (values(x), values(wt));
        let mut out = vec![0.0; b * o * ho * wo];
        for (idx, y) in out.iter_mut().enumerate() {
            let (bi, oi, yh, yw) = (
                idx / (o * ho * wo),
                (idx / (ho * wo)) % o,
                (idx / wo) % ho,
                idx % wo,
            );
            for ci in 0..i {
                for u in 0..k {
                    for v in 0..k {
                        let (ih, iw) = (
                            (s * yh + u) as isize - p as isize,
                            (s * yw + v) as isize - p as isize,
                        );
                        if ih < 0 || iw < 0 || ih >= h as isize || iw >= w as isize {
                            continue;
                        }
                        let xv = xd[((bi * i + ci) * h + ih as usize) * w + iw as usize];
                        *y += wd[((oi * i + ci) * k + u) * k + v] * xv;
                    }
                }
            }
        }
        out
    }

    /// The stride-1 transposed convolution as its definition's scatter: `x` `[B, I, H, W]`,
    /// `wt` `[I, O, k, k]` → `[B, O, H + k − 1 − 2p, …]`, flattened.
    fn naive_conv_transpose(x: &FlexTensor, wt: &FlexTensor, p: usize) -> Vec<f64> {
        let [b, i, h, w] = x.shape().dims();
        let [_, o, k, _] = wt.shape().dims();
        let (ho, wo) = (h + k - 1 - 2 * p, w + k - 1 - 2 * p);
        let (xd, wd) = (values(x), values(wt));
        let mut out = vec![0.0; b * o * ho * wo];
        for bi in 0..b {
            for ci in 0..i {
                for (hi, wi) in (0..h).flat_map(|hi| (0..w).map(move |wi| (hi, wi))) {
                    let xv = xd[((bi * i + ci) * h + hi) * w + wi];
                    for (oi, u, v) in
                        (0..o).flat_map(|oi| (0..k * k).map(move |t| (oi, t / k, t % k)))
                    {
                        let (yh, yw) = (
                            (hi + u) as isize - p as isize,
                            (wi + v) as isize - p as isize,
                        );
                        if yh < 0 || yw < 0 || yh >= ho as isize || yw >= wo as isize {
                            continue;
                        }
                        let y = &mut out[((bi * o + oi) * ho + yh as usize) * wo + yw as usize];
                        *y += wd[((ci * o + oi) * k + u) * k + v] * xv;
                    }
                }
            }
        }
        out
    }

    fn assert_close(got: &[f64], expected: &[f64]) -> Result<(), TestCaseError> {
        prop_assert_eq!(got.len(), expected.len());
        for (g, e) in got.iter().zip(expected) {
            prop_assert!((g - e).abs() < 1e-12, "{g} vs {e}");
        }
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 32,
            rng_seed: proptest::test_runner::RngSeed::Fixed(0x4745_4d4d),
            failure_persistence: None,
            ..ProptestConfig::default()
        })]

        /// The tiled convolution equals the definition on non-square maps, strides 1…3, every
        /// padding up to `k − 1`, and tiles from one row to the whole map (tile sizes that do
        /// not divide the rows included); `k = 1, s = 1, p = 0` takes the direct route. In f32
        /// (the training path) on the same inputs, every output is within `γ_{I·k²}` of the
        /// definition, relative to the sum of its terms' absolute values.
        #[test]
        fn convolution_equals_the_definition(
            seed in 0u64..1000, b in 1usize..3, i in 1usize..4, o in 1usize..5,
            h in 3usize..10, w in 3usize..10, k in 1usize..4, s in 1usize..4, p in 0usize..3,
            tile_elems in prop_oneof![Just(1usize), 5usize..60, Just(TILE_ELEMS)],
        ) {
            let p = p % k;
            let x = tensor(seed, [b, i, h, w]);
            let wt = tensor(seed + 1, [o, i, k, k]);
            let got = conv(&x, &wt, s, p, tile_elems);
            let (ho, wo) = ((h + 2 * p - k) / s + 1, (w + 2 * p - k) / s + 1);
            prop_assert_eq!(got.shape().dims::<4>(), [b, o, ho, wo]);
            let exact = naive_conv(&x, &wt, s, p);
            assert_close(&values(&got), &exact)?;
            let got = conv(&to_f32(&x), &to_f32(&wt), s, p, tile_elems);
            let abs_sums = naive_conv(&abs(&x), &abs(&wt), s, p);
            assert_within_f32_rounding(&got, &exact, &abs_sums, i * k * k)?;
        }

        /// The convolution with the flipped, transposed kernel and padding `k − 1 − p` is the
        /// stride-1 transposed convolution, in single-row and larger tiles; in f32 within
        /// `γ_{I·k²}` of it (each output sums at most `I·k²` products).
        #[test]
        fn flipped_kernel_gives_the_transposed_convolution(
            seed in 0u64..1000, b in 1usize..3, i in 1usize..4, o in 1usize..5,
            h in 3usize..9, w in 3usize..9, k in 1usize..4, p in 0usize..3,
            tile_elems in prop_oneof![Just(1usize), 5usize..60, Just(TILE_ELEMS)],
        ) {
            let p = p % k;
            let x = tensor(seed, [b, i, h, w]);
            let wt = tensor(seed + 1, [i, o, k, k]);
            let flipped = flip_transpose(&wt).unwrap();
            prop_assert_eq!(flipped.shape().dims::<4>(), [o, i, k, k]);
            let got = conv(&x, &flipped, 1, k - 1 - p, tile_elems);
            let exact = naive_conv_transpose(&x, &wt, p);
            assert_close(&values(&got), &exact)?;
            let flipped = flip_transpose(&to_f32(&wt)).unwrap();
            let got = conv(&to_f32(&x), &flipped, 1, k - 1 - p, tile_elems);
            let abs_sums = naive_conv_transpose(&abs(&x), &abs(&wt), p);
            assert_within_f32_rounding(&got, &exact, &abs_sums, i * k * k)?;
        }
    }

    /// Every kind of shape that makes no convolution is an error before any data is read, and a
    /// valid one this kernel does not run (a non-square kernel) is `None`, for the caller to
    /// take flex's operation.
    #[test]
    fn bad_shapes_are_errors_not_reads() {
        let x = tensor(1, [2, 3, 5, 5]);
        let err = |x: &FlexTensor, wt: &FlexTensor, s, p| conv2d(x, wt, s, p).unwrap_err();
        assert_eq!(
            err(&x, &tensor(2, [4, 2, 3, 3]), 1, 1),
            KernelShapeError::Channels {
                op: OP,
                got: 3,
                expected: 2
            }
        );
        assert_eq!(
            err(&x, &tensor(2, [4, 4, 3, 3]), 1, 1),
            KernelShapeError::Channels {
                op: OP,
                got: 3,
                expected: 4
            }
        );
        assert_eq!(
            err(&x, &tensor(2, [4, 3, 3, 3]), 0, 1),
            KernelShapeError::Stride { op: OP }
        );
        assert!(matches!(
            err(&x, &tensor(2, [4, 3, 7, 7]), 1, 0),
            KernelShapeError::InputSmallerThanKernel {
                size: 5,
                kernel: 7,
                ..
            }
        ));
        assert!(matches!(
            err(&x, &tensor(2, [4, 3, 0, 0]), 1, 0),
            KernelShapeError::EmptyKernel { .. }
        ));
        let flat = FlexTensor::from_data(TensorData::new(vec![0.0f64; 27], [3, 9]));
        assert!(matches!(
            err(&x, &flat, 1, 0),
            KernelShapeError::Rank {
                argument: "weight",
                ..
            }
        ));
        assert!(matches!(
            err(&flat, &x, 1, 0),
            KernelShapeError::Rank {
                argument: "input",
                ..
            }
        ));
        assert!(matches!(
            err(&x, &to_f32(&tensor(2, [4, 3, 3, 3])), 1, 1),
            KernelShapeError::DType {
                argument: "weight",
                ..
            }
        ));
        // A 3 × 1 kernel would read `o·I·9` weights from a buffer of `o·I·3`: flex's route.
        assert!(
            conv2d(&x, &tensor(2, [4, 3, 3, 1]), 1, 1)
                .unwrap()
                .is_none()
        );
        // The padded input just fits the kernel: one output row and column.
        let one = conv(
            &tensor(3, [1, 1, 1, 1]),
            &tensor(4, [1, 1, 3, 3]),
            1,
            1,
            TILE_ELEMS,
        );
        assert_eq!(one.shape().dims::<4>(), [1, 1, 1, 1]);
    }
}
