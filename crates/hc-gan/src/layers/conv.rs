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
use super::{conv_gemm, conv_weight_grad};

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

/// The stride-1 transposed convolution of `x` with `weight` `[A, C, k, k]` and padding `p`,
/// as the convolution with the flipped, transposed kernel and padding `k − 1 − p`; `None`
/// where that does not apply (another stride, `p ≥ k`, another dtype).
fn flex_transposed_as_conv(
    x: &FlexTensor,
    weight: &FlexTensor,
    stride: usize,
    padding: usize,
) -> Option<FlexTensor> {
    let k = weight.shape()[2];
    if stride != 1 || padding >= k {
        return None;
    }
    conv_gemm::conv2d(x, &conv_gemm::flip_transpose(weight)?, 1, k - 1 - padding)
}

impl DenseConvOps for Flex {
    fn dense_conv2d(
        x: FlexTensor,
        weight: FlexTensor,
        stride: usize,
        padding: usize,
    ) -> FlexTensor {
        conv_gemm::conv2d(&x, &weight, stride, padding)
            .unwrap_or_else(|| Flex::conv2d(x, weight, None, conv_options(stride, padding)))
    }

    fn dense_conv_transpose2d(
        x: FlexTensor,
        weight: FlexTensor,
        stride: usize,
        padding: usize,
    ) -> FlexTensor {
        flex_transposed_as_conv(&x, &weight, stride, padding).unwrap_or_else(|| {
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
        // At stride 1 the input gradient is the transposed convolution of `grad`.
        flex_transposed_as_conv(&grad, &weight, stride, padding).unwrap_or_else(|| {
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
        let k = weight.shape()[2];
        conv_weight_grad::weight_correlation(&grad, &x, k, stride, padding).unwrap_or_else(|| {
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
        let k = weight.shape()[2];
        conv_weight_grad::weight_correlation(&x, &grad, k, stride, padding).unwrap_or_else(|| {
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

/// Convolution of `x` `[B, I, H, W]` with `weight` `[O, I, k, k]`, stride `s` and zero padding
/// `p` on both axes: `[B, O, (H + 2p − k)/s + 1, (W + 2p − k)/s + 1]`. Equal to burn's
/// `conv2d` up to rounding; on flex it runs our kernels (module doc).
pub fn conv2d(x: Tensor<4>, weight: Tensor<4>, stride: usize, padding: usize) -> Tensor<4> {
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

/// Transposed convolution of `x` `[B, I, H, W]` with `weight` `[I, O, k, k]`, stride `s`,
/// padding `p`: `[B, O, (H − 1)·s − 2p + k, (W − 1)·s − 2p + k]`. Equal to burn's
/// `conv_transpose2d` up to rounding; on flex it runs our kernels (module doc).
pub fn conv_transpose2d(
    x: Tensor<4>,
    weight: Tensor<4>,
    stride: usize,
    padding: usize,
) -> Tensor<4> {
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
