//! StyleGAN2 building blocks: equalised layers, FIR resampling, modulated convolutions,
//! noise inputs, minibatch standard deviation.

pub mod act;
pub mod conv;
mod conv_gemm;
mod conv_weight_grad;
pub mod depthwise_fir;
pub mod equalized;
pub mod fir;
pub mod mbstd;
pub mod modconv;
pub mod modconv_vjp;
pub mod noise;
pub mod scaled_lrelu;
mod separable_fir;
mod shape;

pub use equalized::{EqualizedConv2d, EqualizedLinear};
pub use noise::NoiseMode;

/// Whether `x` lives on flex (with or without autodiff), where the backend extensions
/// (`conv`, `depthwise_fir`, `scaled_lrelu`) are registered; other devices take burn's
/// operations.
fn on_flex<const D: usize>(x: &burn::tensor::Tensor<D>) -> bool {
    matches!(
        x.device().inner().as_dispatch(),
        burn::backend::DispatchDevice::Flex(_)
    )
}
