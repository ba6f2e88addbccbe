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
use super::shape::{self, DepthwiseGeometry, or_panic};
#[cfg(doc)]
use crate::error::KernelShapeError;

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

/// The operation name in shape errors.
const FIR: &str = "depthwise_fir2d";

/// Validates the shapes as burn's grouped convolution takes them (`DepthwiseGeometry`; a
/// panic with the [`KernelShapeError`] message otherwise, before any data is read), then runs
/// the two 1-D passes for a separable `[C, 1, K, K]` kernel and flex's grouped convolution for
/// any other.
impl DepthwiseFirOps for Flex {
    fn depthwise_fir2d(
        x: FlexTensor,
        kernel: FlexTensor,
        pad_begin: usize,
        pad_end: usize,
    ) -> FlexTensor {
        or_panic(DepthwiseGeometry::new(
            FIR,
            &x.shape(),
            &kernel.shape(),
            pad_begin,
            pad_end,
        ));
        or_panic(shape::same_dtype(FIR, "kernel", kernel.dtype(), x.dtype()));
        // The factors are one filter for all channels: the check above has matched the
        // channels to the kernel's.
        let separable = separable_factors(&kernel)
            .map(|(a, b)| or_panic(separable_fir2d(&x, &a, &b, pad_begin, pad_end)));
        separable.flatten().unwrap_or_else(|| {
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
        // The backward pass below is the operation's own adjoint: it needs a `[C, 1, K, K]`
        // kernel and paddings below `K`.
        let geometry = DepthwiseGeometry::new(FIR, &x.shape(), &kernel.shape(), pad_begin, pad_end);
        or_panic(geometry.and_then(|g| g.require_own_adjoint(FIR)));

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
/// `[N, C, H + p₀ + p₁ − K + 1, W + p₀ + p₁ − K + 1]`. Equal to burn's grouped `conv2d`
/// (`groups = kernel[0]`); on flex, with `p₀, p₁ < K`, its input gradient is a forward
/// depthwise convolution (see the module doc). Other kernels burn's grouped convolution takes
/// (non-square, several channels per group) and larger paddings take burn's convolution. The
/// kernel is detached.
///
/// # Panics
/// With the [`KernelShapeError`] message, on every device, where the shapes make no grouped
/// convolution: `C ≠ kernel[0] · kernel[1]` (burn's `conv2d` panics there too), an empty
/// kernel, or `H + p₀ + p₁ < K` (likewise for `W`).
pub fn depthwise_fir2d(
    x: Tensor<4>,
    kernel: Tensor<4>,
    pad_begin: usize,
    pad_end: usize,
) -> Tensor<4> {
    let geometry = or_panic(DepthwiseGeometry::new(
        FIR,
        &x.dims(),
        &kernel.dims(),
        pad_begin,
        pad_end,
    ));
    // The adjoint's padding K − 1 − p must not be negative; otherwise burn's convolution.
    if !on_flex(&x) || geometry.own_adjoint_kernel().is_none() {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::KernelShapeError;
    use crate::layers::conv::tests::panic_message;
    use crate::rng::{tensor_from_f64, to_f64_vec};
    use burn::tensor::{Device, TensorData};

    fn dev() -> Device {
        hc_geom::backend::cpu_autodiff()
    }

    /// `[C, 1, K, K]` holding the separable `t tᵀ` (the blur's) in every channel.
    fn fir(channels: usize) -> Tensor<4> {
        let t = [1.0, 3.0, 3.0, 1.0];
        let one: Vec<f64> = (0..16).map(|ij| t[ij / 4] * t[ij % 4] / 64.0).collect();
        tensor_from_f64(one.repeat(channels), [channels, 1, 4, 4], &dev())
    }

    fn ramp(shape: [usize; 4]) -> Tensor<4> {
        let n = shape.iter().product();
        tensor_from_f64(
            (0..n).map(|v| (v % 7) as f64 - 3.0).collect(),
            shape,
            &dev(),
        )
    }

    /// Every kind of shape that makes no grouped convolution panics with its
    /// [`KernelShapeError`], through the public function and the flex operation alike — a
    /// separable kernel of other channels than the input's included, which the two 1-D passes
    /// (one filter for all channels) would otherwise take without a word.
    #[test]
    fn depthwise_filter_panics_on_every_bad_shape() {
        let cases: [([usize; 4], Tensor<4>, usize, usize, KernelShapeError); 4] = [
            (
                [2, 3, 6, 5],
                fir(2),
                1,
                2,
                KernelShapeError::Channels {
                    op: FIR,
                    got: 3,
                    expected: 2,
                },
            ),
            (
                [2, 3, 6, 5],
                fir(4),
                1,
                2,
                KernelShapeError::Channels {
                    op: FIR,
                    got: 3,
                    expected: 4,
                },
            ),
            (
                [2, 3, 2, 5],
                fir(3),
                1,
                0,
                KernelShapeError::InputSmallerThanKernel {
                    op: FIR,
                    size: 2,
                    padding: 1,
                    kernel: 4,
                },
            ),
            (
                [2, 3, 6, 5],
                ramp([3, 1, 0, 0]),
                0,
                0,
                KernelShapeError::EmptyKernel {
                    op: FIR,
                    height: 0,
                    width: 0,
                },
            ),
        ];
        for (shape, kernel, p0, p1, expected) in cases {
            let x = ramp(shape);
            let (x1, k1) = (x.clone(), kernel.clone());
            let message = panic_message(|| depthwise_fir2d(x1, k1, p0, p1));
            assert_eq!(message, expected.to_string());
            let (x1, k1) = (flex(&x), flex(&kernel));
            let message = panic_message(|| Flex::depthwise_fir2d(x1, k1, p0, p1));
            assert_eq!(message, expected.to_string());
        }
        let x = ramp([2, 3, 6, 5]);
        // The autodiff operation's adjoint needs a `[C, 1, K, K]` kernel and paddings below K.
        let x1 = x.clone().require_grad().into_dispatch();
        let padding = panic_message(|| {
            <burn::backend::Dispatch as DepthwiseFirOps>::depthwise_fir2d(
                x1,
                fir(3).into_dispatch(),
                4,
                0,
            )
        });
        let expected = KernelShapeError::Padding {
            op: FIR,
            padding: 4,
            kernel: 4,
        };
        assert_eq!(padding, expected.to_string());
    }

    /// Kernels burn's grouped convolution takes but the operation's own adjoint does not —
    /// non-square, two channels per group, a padding of K — give burn's values and input
    /// gradient.
    #[test]
    fn other_grouped_kernels_take_burns_convolution() {
        let x = ramp([2, 4, 6, 5]);
        let square = fir(4);
        let cases = [
            (square.clone().slice([0..4, 0..1, 0..4, 0..2]), 1, 1),
            (ramp([2, 2, 3, 3]) * 0.1, 1, 1),
            (square, 4, 1),
        ];
        for (kernel, p0, p1) in cases {
            let run = |f: &dyn Fn(Tensor<4>) -> Tensor<4>| {
                let xg = x.clone().require_grad();
                let y = f(xg.clone());
                let grads = (y.clone() * y.clone()).sum().backward();
                (
                    to_f64_vec(y).unwrap(),
                    to_f64_vec(xg.grad(&grads).unwrap()).unwrap(),
                )
            };
            let groups = kernel.dims()[0];
            let options = depthwise_options(groups, p0, p1);
            let ours = run(&|x| depthwise_fir2d(x, kernel.clone(), p0, p1));
            let burns =
                run(&|x| burn::tensor::module::conv2d(x, kernel.clone(), None, options.clone()));
            assert_eq!(ours, burns);
        }
    }

    fn flex(t: &Tensor<4>) -> FlexTensor {
        let values = to_f64_vec(t.clone()).unwrap();
        let values: Vec<f32> = values.iter().map(|&v| v as f32).collect();
        FlexTensor::from_data(TensorData::new(values, t.dims()))
    }
}
