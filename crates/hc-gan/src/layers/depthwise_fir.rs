//! A stride-1 depthwise filter with a constant kernel as one autodiff operation whose input
//! gradient is itself a forward depthwise convolution (stylegan2-ada-pytorch has its custom
//! `upfirdn2d` operation for the same reason).
//!
//! `y = corr(pad(x, p₀, p₁), k)`, one `K × K` kernel per channel. Its adjoint is
//! `∂L/∂x = corr(pad(∂L/∂y, K−1−p₀, K−1−p₁), flip(k))`: the same kind of operation.
//!
//! Why an operation of our own: burn's generic convolution backward computes the input
//! gradient with `conv_transpose2d`, which flex runs for a depthwise kernel as one gemm per
//! channel into a `K²×` column buffer followed by col2im — several times the forward's time.
//! Measured (`[8, 64, 65, 65]`, the blur after the 64² generator's up-sampling convolution,
//! release, 2 threads, medians of 15): forward + backward 25.7 ms with burn's backward,
//! 7.7 ms with this one. (A stride-2 version, the adjoint then acting on a zero-stuffed
//! gradient, was slower than burn's: flex's strided `slice_assign` costs more than it saves;
//! the resampling filters stay burn convolutions.)
//!
//! On flex, a kernel that is the same `a bᵀ` in every channel — every FIR filter here — runs
//! as two 1-D passes ([`super::separable_fir`]); others take flex's depthwise convolution.
//! Measured (release, 2 threads, medians of 15, alternating in one process), the blur at the
//! discriminator's shapes, forward: `[8, 64, 65, 65]` 6.09 → 4.39 ms, `[8, 64, 64, 64]`
//! padded (1, 2) 6.03 → 3.58 ms, `[8, 256, 17, 17]` 2.16 → 1.23 ms; forward + backward
//! 15.5 → 13.7, 16.8 → 9.9, 5.0 → 3.2 ms.
//!
//! Registered as a burn backend extension for flex, with and without autodiff; other
//! backends take burn's convolution. The kernel is a constant: it receives no gradient.

use burn::backend::ops::ModuleOps;
use burn::backend::tensor::FloatTensor;
use burn::backend::{Backend, Flex, TensorMetadata, backend_extension};
use burn::tensor::Tensor;
use burn::tensor::ops::ConvOptions;
use burn_autodiff::Autodiff;
use burn_autodiff::checkpoint::base::Checkpointer;
use burn_autodiff::checkpoint::strategy::CheckpointStrategy;
use burn_autodiff::grads::Gradients;
use burn_autodiff::ops::{Backward, Ops, OpsKind, unary};

use burn_flex::FlexTensor;

use super::on_flex;
use super::separable_fir::{separable_factors, separable_fir2d};

/// The depthwise filter as a backend operation.
#[backend_extension(Flex, Autodiff)]
pub trait DepthwiseFirOps: Backend {
    /// `x` `[N, C, H, W]`, `kernel` `[C, 1, K, K]` → `[N, C, H + p₀ + p₁ − K + 1, …]` (the same
    /// padding on both spatial axes).
    fn depthwise_fir2d(
        x: FloatTensor<Self>,
        kernel: FloatTensor<Self>,
        pad_begin: usize,
        pad_end: usize,
    ) -> FloatTensor<Self> {
        let options = depthwise_options(kernel.shape()[0], pad_begin, pad_end);
        Self::conv2d(x, kernel, None, options)
    }
}

impl DepthwiseFirOps for Flex {
    fn depthwise_fir2d(
        x: FlexTensor,
        kernel: FlexTensor,
        pad_begin: usize,
        pad_end: usize,
    ) -> FlexTensor {
        separable_factors(&kernel)
            .and_then(|(a, b)| separable_fir2d(&x, &a, &b, pad_begin, pad_end))
            .unwrap_or_else(|| {
                let options = depthwise_options(kernel.shape()[0], pad_begin, pad_end);
                Flex::conv2d(x, kernel, None, options)
            })
    }
}

/// Stride 1, padding `(begin, end)` on both axes, one group per channel.
fn depthwise_options(channels: usize, begin: usize, end: usize) -> ConvOptions<2> {
    ConvOptions::new_with_padding([1, 1], [(begin, end), (begin, end)], [1, 1], channels)
}

impl<B: Backend + DepthwiseFirOps, C: CheckpointStrategy> DepthwiseFirOps for Autodiff<B, C> {
    fn depthwise_fir2d(
        x: FloatTensor<Self>,
        kernel: FloatTensor<Self>,
        pad_begin: usize,
        pad_end: usize,
    ) -> FloatTensor<Self> {
        #[derive(Debug)]
        struct DepthwiseFirBackward;

        impl<B: Backend + DepthwiseFirOps> Backward<B, 1> for DepthwiseFirBackward {
            /// The kernel and `(p₀, p₁)`.
            type State = (B::FloatTensorPrimitive, usize, usize);

            fn backward(
                self,
                ops: Ops<Self::State, 1>,
                grads: &mut Gradients,
                _checkpointer: &mut Checkpointer,
            ) {
                let (kernel, pad_begin, pad_end) = ops.state;
                unary::<B, _>(ops.parents, ops.node, grads, |grad| {
                    let k = kernel.shape()[2];
                    let flipped = B::float_flip(kernel, &[2, 3]);
                    B::depthwise_fir2d(grad, flipped, k - 1 - pad_begin, k - 1 - pad_end)
                });
            }
        }

        let x_node = x.node();
        let kernel = kernel.into_primitive();
        let y = B::depthwise_fir2d(x.into_primitive(), kernel.clone(), pad_begin, pad_end);
        match DepthwiseFirBackward
            .prepare::<C>([x_node])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => prep.finish((kernel, pad_begin, pad_end), y),
            OpsKind::UnTracked(prep) => prep.finish(y),
        }
    }
}

/// Depthwise correlation of `x` `[N, C, H, W]` with the constant `kernel` `[C, 1, K, K]` after
/// zero padding by `(pad_begin, pad_end)` on both spatial axes, stride 1:
/// `[N, C, H + p₀ + p₁ − K + 1, W + p₀ + p₁ − K + 1]`. Equal to burn's grouped `conv2d`; on
/// flex, with `p₀, p₁ < K`, its input gradient is a forward depthwise convolution (see the
/// module doc). The kernel is detached.
pub fn depthwise_fir2d(
    x: Tensor<4>,
    kernel: Tensor<4>,
    pad_begin: usize,
    pad_end: usize,
) -> Tensor<4> {
    let k = kernel.dims()[2];
    // The adjoint's padding K − 1 − p must not be negative; otherwise burn's convolution.
    if !on_flex(&x) || pad_begin >= k || pad_end >= k {
        let options = depthwise_options(kernel.dims()[0], pad_begin, pad_end);
        return burn::tensor::module::conv2d(x, kernel.detach(), None, options);
    }
    let y = <burn::backend::Dispatch as DepthwiseFirOps>::depthwise_fir2d(
        x.into_dispatch(),
        kernel.detach().into_dispatch(),
        pad_begin,
        pad_end,
    );
    Tensor::from_dispatch(y)
}
