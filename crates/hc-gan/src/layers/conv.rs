//! Dense convolution and transposed convolution (groups 1, dilation 1, the same stride and
//! padding on both axes) as autodiff operations that run our own flex kernels.
//!
//! Both weight gradients are one correlation. For `y = conv(x, w)` with stride `s` and
//! padding `p`, `∂L/∂w[o, i, u, v] = Σ_{b,h,w} g[b, o, h, w] · x[b, i, s·h + u − p, s·w + v − p]`;
//! for `y = convᵀ(x, w)`, `∂L/∂w[i, o, u, v] = Σ_{b,h,w} x[b, i, h, w] · g[b, o, s·h + u − p,
//! s·w + v − p]`. The input gradients are each other: `∂L/∂x` of a convolution is the
//! transposed convolution of `g` with the same weight, and vice versa; at stride 1 a
//! transposed convolution is the convolution with the flipped, transposed kernel and padding
//! `k − 1 − p`.
//!
//! On flex (all three kernels are tiled im2col gemms on NCHW planes, the tiles in parallel
//! with a single-threaded gemm each):
//! - every forward convolution, every stride-1 transposed convolution and every stride-1
//!   input gradient is [`super::conv_gemm`]'s: flex's own convolution re-lays input and
//!   kernel channel-last on one thread per call, zeroes a column and a result tile per 512
//!   outputs and scatters the results back. Forward, batch 8, medians of 7 alternating
//!   rounds: 3 × 3 64 → 64 at 64² 42.4 → 22.4 ms, 128 → 128 at 32² 26.3 → 16.5 ms,
//!   256 → 256 at 16² 18.5 → 15.3 ms, 3 × 3 stride 2 64 → 128 at 65² 30.6 → 12.5 ms;
//! - both weight gradients are [`super::conv_weight_grad`]'s correlation (burn's generic
//!   weight gradient — flex has no override — runs one `n = k²` gemm per input channel after a
//!   single-threaded channel-last re-layout of the output gradient: 2–4× slower);
//! - the stride-2 transposed convolution (G's upsampling) and the stride-2 input gradient
//!   stay flex's (`conv_transpose2d`, col2im; 81–102 GF/s against our stride-1
//!   convolution's 100–112 at the same FLOPs, measured).
//!
//! Every entry checks its arguments' shapes in O(1) first (`layers::shape`): shapes that make
//! no convolution panic with a [`KernelShapeError`] on every device, before a kernel reads
//! data, and valid ones our kernels do not take (non-square kernels) take flex's operations.
//!
//! Registered as a burn backend extension for flex, with and without autodiff; other backends
//! (and dtypes other than f32 / f64) take burn's operations. The backward passes are
//! first-order: a gradient of a gradient through these nodes is not available (the exact R1
//! and path-length terms differentiate hand-written VJP graphs instead, which only need first
//! derivatives of their convolutions).

use burn::backend::ops::ModuleOps;
use burn::backend::tensor::FloatTensor;
use burn::backend::{Backend, Flex, TensorMetadata, backend_extension};
use burn::tensor::Tensor;
use burn::tensor::ops::{ConvOptions, ConvTransposeOptions};
use burn_autodiff::Autodiff;
use burn_autodiff::checkpoint::base::Checkpointer;
use burn_autodiff::checkpoint::strategy::CheckpointStrategy;
use burn_autodiff::grads::Gradients;
use burn_autodiff::ops::{Backward, Ops, OpsKind, binary};
use burn_flex::FlexTensor;

use super::on_flex;
use super::shape::{self, ConvGeometry, or_panic};
use super::{conv_gemm, conv_weight_grad};
use crate::error::KernelShapeError;

fn conv_options(stride: usize, padding: usize) -> ConvOptions<2> {
    ConvOptions::new([stride, stride], [padding, padding], [1, 1], 1)
}

fn conv_transpose_options(stride: usize, padding: usize) -> ConvTransposeOptions<2> {
    ConvTransposeOptions::new([stride, stride], [padding, padding], [0, 0], [1, 1], 1)
}

/// The two convolutions and their gradients as backend operations.
#[backend_extension(Flex, Autodiff)]
pub trait DenseConvOps: Backend {
    /// `x` `[B, I, H, W]`, `weight` `[O, I, k, k]` → `[B, O, (H + 2p − k)/s + 1, …]`.
    fn dense_conv2d(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        stride: usize,
        padding: usize,
    ) -> FloatTensor<Self> {
        Self::conv2d(x, weight, None, conv_options(stride, padding))
    }

    /// `x` `[B, I, H, W]`, `weight` `[I, O, k, k]` → `[B, O, (H − 1)·s − 2p + k, …]`.
    fn dense_conv_transpose2d(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        stride: usize,
        padding: usize,
    ) -> FloatTensor<Self> {
        Self::conv_transpose2d(x, weight, None, conv_transpose_options(stride, padding))
    }

    /// `∂L/∂x` `[B, I, H, W]` of [`Self::dense_conv2d`] (`x` gives its shape).
    fn dense_conv2d_x_grad(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        stride: usize,
        padding: usize,
    ) -> FloatTensor<Self> {
        Self::conv2d_x_backward(x, weight, grad, conv_options(stride, padding))
    }

    /// `∂L/∂weight` `[O, I, k, k]` of [`Self::dense_conv2d`].
    fn dense_conv2d_weight_grad(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        stride: usize,
        padding: usize,
    ) -> FloatTensor<Self> {
        Self::conv2d_weight_backward(x, weight, grad, conv_options(stride, padding))
    }

    /// `∂L/∂weight` `[I, O, k, k]` of [`Self::dense_conv_transpose2d`].
    fn dense_conv_transpose2d_weight_grad(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        stride: usize,
        padding: usize,
    ) -> FloatTensor<Self> {
        let options = conv_transpose_options(stride, padding);
        Self::conv_transpose2d_weight_backward(x, weight, grad, options)
    }
}

/// The operation names in shape errors.
const CONV: &str = "conv2d";
const CONV_T: &str = "conv_transpose2d";

/// The stride-1 transposed convolution of `x` with `weight` `[A, C, k, k]` and padding `p`,
/// as the convolution with the flipped, transposed kernel and padding `k − 1 − p`; an error
/// for shapes that make no transposed convolution, `None` where that route does not apply
/// (another stride, `p ≥ k`, a non-square kernel, another dtype).
fn flex_transposed_as_conv(
    x: &FlexTensor,
    weight: &FlexTensor,
    stride: usize,
    padding: usize,
) -> Result<Option<FlexTensor>, KernelShapeError> {
    let geometry =
        ConvGeometry::conv_transpose2d(CONV_T, &x.shape(), &weight.shape(), stride, padding)?;
    shape::same_dtype(CONV_T, "weight", weight.dtype(), x.dtype())?;
    match geometry.square_kernel() {
        // Valid: the transposed output `H + k − 1 − 2p ≥ 1` is the convolution's with padding
        // `k − 1 − p`, so the convolution's own checks pass.
        Some(k) if stride == 1 && padding < k => match conv_gemm::flip_transpose(weight) {
            Some(flipped) => conv_gemm::conv2d(x, &flipped, 1, k - 1 - padding),
            None => Ok(None),
        },
        _ => Ok(None),
    }
}

/// `geometry` of the forward operation `op`, checked against the output gradient `grad` (its
/// shape must be the forward output's) and the dtypes of all three tensors.
fn backward_geometry(
    op: &'static str,
    geometry: Result<ConvGeometry, KernelShapeError>,
    x: &FlexTensor,
    weight: &FlexTensor,
    grad: &FlexTensor,
) -> Result<ConvGeometry, KernelShapeError> {
    let geometry = geometry?;
    shape::same_shape(
        op,
        "output gradient",
        &grad.shape(),
        &geometry.output_shape(),
    )?;
    shape::same_dtype(op, "weight", weight.dtype(), x.dtype())?;
    shape::same_dtype(op, "output gradient", grad.dtype(), x.dtype())?;
    Ok(geometry)
}

/// The flex operations validate their arguments' shapes (O(1), `ConvGeometry`) and panic
/// with the [`KernelShapeError`] for ones that make no convolution, before any kernel reads
/// data; valid shapes our kernels do not take (a non-square kernel, the stride-2 transposed
/// convolution, dtypes other than f32 / f64) go to flex's own operation.
impl DenseConvOps for Flex {
    fn dense_conv2d(
        x: FlexTensor,
        weight: FlexTensor,
        stride: usize,
        padding: usize,
    ) -> FlexTensor {
        or_panic(conv_gemm::conv2d(&x, &weight, stride, padding))
            .unwrap_or_else(|| Flex::conv2d(x, weight, None, conv_options(stride, padding)))
    }

    fn dense_conv_transpose2d(
        x: FlexTensor,
        weight: FlexTensor,
        stride: usize,
        padding: usize,
    ) -> FlexTensor {
        or_panic(flex_transposed_as_conv(&x, &weight, stride, padding)).unwrap_or_else(|| {
            let options = conv_transpose_options(stride, padding);
            Flex::conv_transpose2d(x, weight, None, options)
        })
    }

    fn dense_conv2d_x_grad(
        x: FlexTensor,
        weight: FlexTensor,
        grad: FlexTensor,
        stride: usize,
        padding: usize,
    ) -> FlexTensor {
        let geometry = ConvGeometry::conv2d(CONV, &x.shape(), &weight.shape(), stride, padding);
        or_panic(backward_geometry(CONV, geometry, &x, &weight, &grad));
        // At stride 1 the input gradient is the transposed convolution of `grad`, whose output
        // `H_o + k − 1 − 2p` is then `x`'s size.
        or_panic(flex_transposed_as_conv(&grad, &weight, stride, padding)).unwrap_or_else(|| {
            Flex::conv2d_x_backward(x, weight, grad, conv_options(stride, padding))
        })
    }

    fn dense_conv2d_weight_grad(
        x: FlexTensor,
        weight: FlexTensor,
        grad: FlexTensor,
        stride: usize,
        padding: usize,
    ) -> FlexTensor {
        let geometry = ConvGeometry::conv2d(CONV, &x.shape(), &weight.shape(), stride, padding);
        let geometry = or_panic(backward_geometry(CONV, geometry, &x, &weight, &grad));
        let ours = match geometry.square_kernel() {
            Some(k) => or_panic(conv_weight_grad::weight_correlation(
                &grad, &x, k, stride, padding,
            )),
            None => None,
        };
        ours.unwrap_or_else(|| {
            Flex::conv2d_weight_backward(x, weight, grad, conv_options(stride, padding))
        })
    }

    fn dense_conv_transpose2d_weight_grad(
        x: FlexTensor,
        weight: FlexTensor,
        grad: FlexTensor,
        stride: usize,
        padding: usize,
    ) -> FlexTensor {
        let geometry =
            ConvGeometry::conv_transpose2d(CONV_T, &x.shape(), &weight.shape(), stride, padding);
        let geometry = or_panic(backward_geometry(CONV_T, geometry, &x, &weight, &grad));
        // `x` is the convolution of `grad`'s shape: the correlation's own checks pass.
        let ours = match geometry.square_kernel() {
            Some(k) => or_panic(conv_weight_grad::weight_correlation(
                &x, &grad, k, stride, padding,
            )),
            None => None,
        };
        ours.unwrap_or_else(|| {
            let options = conv_transpose_options(stride, padding);
            Flex::conv_transpose2d_weight_backward(x, weight, grad, options)
        })
    }
}

/// `x`, the weight, stride and padding: what both backward passes keep.
type ConvState<B> = (FloatTensor<B>, FloatTensor<B>, usize, usize);

impl<B: Backend + DenseConvOps, C: CheckpointStrategy> DenseConvOps for Autodiff<B, C> {
    fn dense_conv2d(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        stride: usize,
        padding: usize,
    ) -> FloatTensor<Self> {
        #[derive(Debug)]
        struct DenseConv2dBackward;

        impl<B: Backend + DenseConvOps> Backward<B, 2> for DenseConv2dBackward {
            type State = ConvState<B>;

            fn backward(
                self,
                ops: Ops<Self::State, 2>,
                grads: &mut Gradients,
                _checkpointer: &mut Checkpointer,
            ) {
                let (x, weight, s, p) = ops.state;
                let (x2, w2) = (x.clone(), weight.clone());
                binary::<B, _, _>(
                    ops.parents,
                    ops.node,
                    grads,
                    |g| B::dense_conv2d_x_grad(x, weight, g, s, p),
                    |g| B::dense_conv2d_weight_grad(x2, w2, g, s, p),
                );
            }
        }

        let nodes = [x.node(), weight.node()];
        let (x, weight) = (x.into_primitive(), weight.into_primitive());
        let y = B::dense_conv2d(x.clone(), weight.clone(), stride, padding);
        match DenseConv2dBackward
            .prepare::<C>(nodes)
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => prep.finish((x, weight, stride, padding), y),
            OpsKind::UnTracked(prep) => prep.finish(y),
        }
    }

    fn dense_conv_transpose2d(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        stride: usize,
        padding: usize,
    ) -> FloatTensor<Self> {
        #[derive(Debug)]
        struct DenseConvTranspose2dBackward;

        impl<B: Backend + DenseConvOps> Backward<B, 2> for DenseConvTranspose2dBackward {
            type State = ConvState<B>;

            fn backward(
                self,
                ops: Ops<Self::State, 2>,
                grads: &mut Gradients,
                _checkpointer: &mut Checkpointer,
            ) {
                let (x, weight, s, p) = ops.state;
                let w2 = weight.clone();
                binary::<B, _, _>(
                    ops.parents,
                    ops.node,
                    grads,
                    // The adjoint of a transposed convolution is the convolution.
                    |g| B::dense_conv2d(g, w2, s, p),
                    |g| B::dense_conv_transpose2d_weight_grad(x, weight, g, s, p),
                );
            }
        }

        let nodes = [x.node(), weight.node()];
        let (x, weight) = (x.into_primitive(), weight.into_primitive());
        let y = B::dense_conv_transpose2d(x.clone(), weight.clone(), stride, padding);
        match DenseConvTranspose2dBackward
            .prepare::<C>(nodes)
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => prep.finish((x, weight, stride, padding), y),
            OpsKind::UnTracked(prep) => prep.finish(y),
        }
    }
}

/// Convolution of `x` `[B, I, H, W]` with `weight` `[O, I, kh, kw]`, stride `s` and zero
/// padding `p` on both axes: `[B, O, (H + 2p − kh)/s + 1, (W + 2p − kw)/s + 1]`. Equal to
/// burn's `conv2d` up to rounding; on flex it runs our kernels for square kernels (module doc)
/// and flex's operation otherwise.
///
/// # Panics
/// With the [`KernelShapeError`] message, on every device, where the shapes make no
/// convolution: the input's channels are not the weight's (burn's `conv2d` panics there too),
/// `s = 0`, an empty kernel, or `H + 2p < kh` (or `W + 2p < kw`).
pub fn conv2d(x: Tensor<4>, weight: Tensor<4>, stride: usize, padding: usize) -> Tensor<4> {
    or_panic(ConvGeometry::conv2d(
        CONV,
        &x.dims(),
        &weight.dims(),
        stride,
        padding,
    ));
    if !on_flex(&x) {
        let options = conv_options(stride, padding);
        return burn::tensor::module::conv2d(x, weight, None, options);
    }
    let y = <burn::backend::Dispatch as DenseConvOps>::dense_conv2d(
        x.into_dispatch(),
        weight.into_dispatch(),
        stride,
        padding,
    );
    Tensor::from_dispatch(y)
}

/// Transposed convolution of `x` `[B, I, H, W]` with `weight` `[I, O, kh, kw]`, stride `s`,
/// padding `p`: `[B, O, (H − 1)·s − 2p + kh, (W − 1)·s − 2p + kw]`. Equal to burn's
/// `conv_transpose2d` up to rounding; on flex it runs our kernels (module doc).
///
/// # Panics
/// With the [`KernelShapeError`] message, on every device, where the shapes make no
/// transposed convolution: the input's channels are not the weight's first axis (burn's
/// `conv_transpose2d` panics there too), `s = 0`, an empty kernel or input, or
/// `(H − 1)·s + kh ≤ 2p` (likewise for `W`).
pub fn conv_transpose2d(
    x: Tensor<4>,
    weight: Tensor<4>,
    stride: usize,
    padding: usize,
) -> Tensor<4> {
    or_panic(ConvGeometry::conv_transpose2d(
        CONV_T,
        &x.dims(),
        &weight.dims(),
        stride,
        padding,
    ));
    if !on_flex(&x) {
        let options = conv_transpose_options(stride, padding);
        return burn::tensor::module::conv_transpose2d(x, weight, None, options);
    }
    let y = <burn::backend::Dispatch as DenseConvOps>::dense_conv_transpose2d(
        x.into_dispatch(),
        weight.into_dispatch(),
        stride,
        padding,
    );
    Tensor::from_dispatch(y)
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::rng::{normal_tensor, to_f64_vec};
    use burn::tensor::{Device, TensorData};
    use rand::SeedableRng;

    fn dev() -> Device {
        hc_geom::backend::cpu_autodiff()
    }

    fn randn(seed: u64, shape: [usize; 4]) -> Tensor<4> {
        normal_tensor(&mut rand::rngs::StdRng::seed_from_u64(seed), shape, &dev())
    }

    /// An f32 flex tensor of uniform values in (−1, 1).
    fn flex(seed: u64, shape: [usize; 4]) -> FlexTensor {
        use rand::Rng;
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let n = shape.iter().product();
        let data: Vec<f32> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        FlexTensor::from_data(TensorData::new(data, shape))
    }

    /// The panic message of `f`, which must panic.
    pub(in crate::layers) fn panic_message<R>(f: impl FnOnce() -> R) -> String {
        let payload = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f))
            .err()
            .expect("a panic");
        match payload.downcast::<String>() {
            Ok(message) => *message,
            Err(payload) => payload.downcast_ref::<&str>().unwrap_or(&"").to_string(),
        }
    }

    /// `(y, ∂⟨y, 1⟩/∂x, ∂⟨y, 1⟩/∂w)` of `f`.
    fn value_and_grads(
        f: impl Fn(Tensor<4>, Tensor<4>) -> Tensor<4>,
        x: &Tensor<4>,
        w: &Tensor<4>,
    ) -> [Vec<f64>; 3] {
        let (x, w) = (x.clone().require_grad(), w.clone().require_grad());
        let y = f(x.clone(), w.clone());
        let grads = y.clone().sum().backward();
        [y, x.grad(&grads).unwrap(), w.grad(&grads).unwrap()].map(|t| to_f64_vec(t).unwrap())
    }

    fn assert_close(a: &[Vec<f64>; 3], e: &[Vec<f64>; 3]) {
        for (a, e) in a.iter().zip(e) {
            assert_eq!(a.len(), e.len());
            for (a, e) in a.iter().zip(e) {
                assert!((a - e).abs() <= 1e-4 * (1.0 + e.abs()), "{a} vs {e}");
            }
        }
    }

    /// Every kind of shape that makes no convolution panics with its [`KernelShapeError`]
    /// before a kernel runs — the input smaller than the kernel and a weight with other input
    /// channels included, which the gemm would read out of bounds.
    #[test]
    fn convolutions_panic_on_every_bad_shape() {
        let x = randn(1, [2, 3, 5, 5]);
        let cases: [([usize; 4], usize, usize, KernelShapeError); 5] = [
            (
                [4, 2, 3, 3],
                1,
                1,
                KernelShapeError::Channels {
                    op: CONV,
                    got: 3,
                    expected: 2,
                },
            ),
            (
                [4, 6, 3, 3],
                1,
                1,
                KernelShapeError::Channels {
                    op: CONV,
                    got: 3,
                    expected: 6,
                },
            ),
            ([4, 3, 3, 3], 0, 1, KernelShapeError::Stride { op: CONV }),
            (
                [4, 3, 9, 3],
                1,
                1,
                KernelShapeError::InputSmallerThanKernel {
                    op: CONV,
                    size: 5,
                    padding: 2,
                    kernel: 9,
                },
            ),
            (
                [4, 3, 3, 0],
                1,
                0,
                KernelShapeError::EmptyKernel {
                    op: CONV,
                    height: 3,
                    width: 0,
                },
            ),
        ];
        for (weight, stride, padding, error) in cases {
            let w = randn(2, weight);
            let message = panic_message(|| conv2d(x.clone(), w.clone(), stride, padding));
            assert_eq!(message, error.to_string());
        }
        let cases: [([usize; 4], usize, usize, KernelShapeError); 4] = [
            (
                [4, 3, 3, 3],
                1,
                1,
                KernelShapeError::Channels {
                    op: CONV_T,
                    got: 3,
                    expected: 4,
                },
            ),
            ([3, 4, 3, 3], 0, 1, KernelShapeError::Stride { op: CONV_T }),
            (
                [3, 4, 0, 3],
                1,
                0,
                KernelShapeError::EmptyKernel {
                    op: CONV_T,
                    height: 0,
                    width: 3,
                },
            ),
            (
                [3, 4, 3, 3],
                1,
                4,
                KernelShapeError::NoTransposedOutput {
                    op: CONV_T,
                    size: 5,
                    stride: 1,
                    kernel: 3,
                    padding: 4,
                },
            ),
        ];
        for (weight, stride, padding, error) in cases {
            let w = randn(2, weight);
            let message = panic_message(|| conv_transpose2d(x.clone(), w.clone(), stride, padding));
            assert_eq!(message, error.to_string());
        }
    }

    /// The flex operations themselves (public through the extension trait) check the output
    /// gradient's shape and every dtype against the forward convolution's before any kernel
    /// runs.
    #[test]
    fn flex_operations_panic_on_mismatched_gradients() {
        let (x, w) = (flex(1, [2, 3, 6, 5]), flex(2, [4, 3, 3, 3]));
        // The forward output is [2, 4, 4, 3]; each of these differs in one axis.
        for bad in [[1, 4, 4, 3], [2, 3, 4, 3], [2, 4, 5, 3], [2, 4, 4, 2]] {
            let grad = flex(3, bad);
            let expected = KernelShapeError::Shape {
                op: CONV,
                argument: "output gradient",
                got: bad.to_vec(),
                expected: vec![2, 4, 4, 3],
            }
            .to_string();
            let (x1, w1, g1) = (x.clone(), w.clone(), grad.clone());
            let message = panic_message(|| Flex::dense_conv2d_x_grad(x1, w1, g1, 1, 0));
            assert_eq!(message, expected);
            let (x1, w1, g1) = (x.clone(), w.clone(), grad.clone());
            let message = panic_message(|| Flex::dense_conv2d_weight_grad(x1, w1, g1, 1, 0));
            assert_eq!(message, expected);
        }
        // The transposed convolution of x by [3, 4, 3, 3] is [2, 4, 8, 7] at stride 1.
        let wt = flex(4, [3, 4, 3, 3]);
        for bad in [[2, 4, 8, 6], [2, 3, 8, 7], [3, 4, 8, 7]] {
            let grad = flex(5, bad);
            let (x1, w1) = (x.clone(), wt.clone());
            let message =
                panic_message(|| Flex::dense_conv_transpose2d_weight_grad(x1, w1, grad, 1, 0));
            let expected = KernelShapeError::Shape {
                op: CONV_T,
                argument: "output gradient",
                got: bad.to_vec(),
                expected: vec![2, 4, 8, 7],
            };
            assert_eq!(message, expected.to_string());
        }
        let x1 = x.clone();
        let bad_channels = panic_message(|| Flex::dense_conv2d(x1, flex(6, [4, 2, 3, 3]), 1, 0));
        assert!(
            bad_channels.contains("Number of channels"),
            "{bad_channels}"
        );
        let f64_weight = FlexTensor::from_data(TensorData::new(vec![0.5f64; 108], [4, 3, 3, 3]));
        let x1 = x.clone();
        let dtype = panic_message(|| Flex::dense_conv2d(x1, f64_weight, 1, 0));
        assert!(dtype.contains("dtype"), "{dtype}");
        let (x1, g1) = (x.clone(), flex(7, [2, 4, 1, 1]));
        let too_small =
            panic_message(|| Flex::dense_conv2d_x_grad(x1, flex(8, [4, 3, 7, 7]), g1, 1, 0));
        assert!(too_small.contains("smaller than the kernel"), "{too_small}");
        let x1 = x.clone();
        let too_small =
            panic_message(|| Flex::dense_conv_transpose2d(x1, flex(9, [3, 4, 3, 3]), 1, 4));
        assert!(too_small.contains("no output"), "{too_small}");
    }

    /// Valid shapes our kernels do not take — non-square kernels, in every forward and
    /// backward pass — give burn's values and gradients: the routes fall back to flex's
    /// operations instead of reading a `k × k` kernel.
    #[test]
    fn non_square_kernels_take_burns_operations() {
        let x = randn(1, [2, 3, 6, 5]);
        for (stride, padding) in [(1, 0), (1, 1), (2, 1)] {
            let w = randn(2, [4, 3, 3, 1]);
            let ours = value_and_grads(|x, w| conv2d(x, w, stride, padding), &x, &w);
            let burns = value_and_grads(
                |x, w| burn::tensor::module::conv2d(x, w, None, conv_options(stride, padding)),
                &x,
                &w,
            );
            assert_close(&ours, &burns);
            let w = randn(3, [3, 4, 1, 3]);
            let ours = value_and_grads(|x, w| conv_transpose2d(x, w, stride, padding), &x, &w);
            let burns = value_and_grads(
                |x, w| {
                    let options = conv_transpose_options(stride, padding);
                    burn::tensor::module::conv_transpose2d(x, w, None, options)
                },
                &x,
                &w,
            );
            assert_close(&ours, &burns);
        }
    }
}
