//! StyleGAN2 building blocks: equalised layers, FIR resampling, modulated convolutions,
//! noise inputs, minibatch standard deviation.

pub mod act;
pub mod conv;
mod conv_flex;
pub mod depthwise_fir;
pub mod equalized;
pub mod fir;
pub mod mbstd;
pub mod modconv;
pub mod modconv_vjp;
pub mod noise;
pub mod scaled_lrelu;

pub use equalized::{EqualizedConv2d, EqualizedLinear};
pub use noise::NoiseMode;
