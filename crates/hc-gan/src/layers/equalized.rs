//! Layers with equalised learning rate (Karras et al. 2018, §4.1): weights are stored as
//! `N(0, 1) / lr_mul` and scaled at run time by `lr_mul / √fan_in`, so that Adam's
//! per-parameter step size acts alike on every layer.

use burn::module::{Module, Param};
use burn::tensor::{Device, Tensor};
use rand::rngs::StdRng;

use super::act::{LRELU_GAIN, bias_act, lrelu_slope_mask};
use super::conv::{conv_transpose2d, conv2d};
use super::fir::{FIR_WIDTH, blur, blur_input_vjp};
use crate::rng::{normal_tensor, tensor_from_f64};

/// Fully connected layer `y = act(x (g_w W)ᵀ + g_b b)` with `g_w = lr_mul / √in`,
/// `g_b = lr_mul`; `act` is leaky ReLU × √2 or identity.
#[derive(Module, Debug)]
pub struct EqualizedLinear {
    /// `[out, in]`, initialised `N(0, 1) / lr_mul`.
    pub weight: Param<Tensor<2>>,
    /// `[out]`, stored as `bias_init` and scaled by `g_b` at run time (the reference's
    /// convention: the effective initial bias is `lr_mul · bias_init`).
    pub bias: Option<Param<Tensor<1>>>,
    pub weight_gain: f64,
    pub bias_gain: f64,
    pub lrelu: bool,
}

impl EqualizedLinear {
    /// A layer `in_features → out_features`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        in_features: usize,
        out_features: usize,
        bias: bool,
        bias_init: f64,
        lr_mul: f64,
        lrelu: bool,
        rng: &mut StdRng,
        device: &Device,
    ) -> Self {
        let weight = normal_tensor(rng, [out_features, in_features], device) / lr_mul;
        let bias = bias.then(|| {
            Param::from_tensor(tensor_from_f64(
                vec![bias_init; out_features],
                [out_features],
                device,
            ))
        });
        EqualizedLinear {
            weight: Param::from_tensor(weight),
            bias,
            weight_gain: lr_mul / (in_features as f64).sqrt(),
            bias_gain: lr_mul,
            lrelu,
        }
    }

    /// Effective weight `g_w W`, `[out, in]`.
    pub fn effective_weight(&self) -> Tensor<2> {
        self.weight.val() * self.weight_gain
    }

    /// Pre-activation `x (g_w W)ᵀ + g_b b`. `x`: `[N, in]` → `[N, out]`.
    pub fn pre_activation(&self, x: Tensor<2>) -> Tensor<2> {
        let y = x.matmul(self.effective_weight().transpose());
        match &self.bias {
            Some(b) => y + (b.val() * self.bias_gain).unsqueeze_dim::<2>(0),
            None => y,
        }
    }

    /// `x`: `[N, in]` → `[N, out]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let a = self.pre_activation(x);
        if self.lrelu {
            bias_act(a, None, true, LRELU_GAIN, None)
        } else {
            a
        }
    }

    /// Vector–Jacobian product w.r.t. the input, given the output gradient `dy` and the
    /// saved pre-activation (for the leaky-ReLU mask). `dy`: `[N, out]` → `[N, in]`.
    pub fn input_vjp(&self, dy: Tensor<2>, pre: &Tensor<2>) -> Tensor<2> {
        let da = if self.lrelu {
            dy * lrelu_slope_mask(pre) * LRELU_GAIN
        } else {
            dy
        };
        da.matmul(self.effective_weight())
    }
}

/// 2-D convolution layer with equalised learning rate, optional FIR-blurred stride-2
/// downsampling (blur, then strided conv, as in StyleGAN2's discriminator), bias and
/// leaky ReLU × √2.
#[derive(Module, Debug)]
pub struct EqualizedConv2d {
    /// `[out, in, k, k]`, initialised `N(0, 1)`.
    pub weight: Param<Tensor<4>>,
    /// `[out]`, initialised to zero.
    pub bias: Option<Param<Tensor<1>>>,
    pub weight_gain: f64,
    pub lrelu: bool,
    pub down: bool,
    pub kernel: usize,
}

impl EqualizedConv2d {
    /// A `kernel × kernel` convolution `in_channels → out_channels`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        in_channels: usize,
        out_channels: usize,
        kernel: usize,
        bias: bool,
        lrelu: bool,
        down: bool,
        rng: &mut StdRng,
        device: &Device,
    ) -> Self {
        let weight = normal_tensor(rng, [out_channels, in_channels, kernel, kernel], device);
        let bias = bias.then(|| {
            Param::from_tensor(tensor_from_f64(
                vec![0.0; out_channels],
                [out_channels],
                device,
            ))
        });
        EqualizedConv2d {
            weight: Param::from_tensor(weight),
            bias,
            weight_gain: 1.0 / ((in_channels * kernel * kernel) as f64).sqrt(),
            lrelu,
            down,
            kernel,
        }
    }

    fn effective_weight(&self) -> Tensor<4> {
        self.weight.val() * self.weight_gain
    }

    /// Blur padding before the stride-2 convolution (`conv2d_resample` with `down = 2`).
    fn down_pad(&self) -> (usize, usize) {
        let p = self.kernel / 2;
        (p + (FIR_WIDTH - 1) / 2, p + (FIR_WIDTH - 2) / 2)
    }

    /// Convolution plus bias, before the activation.
    /// `x`: `[N, in, H, W]` → `[N, out, H, W]` (or `H/2, W/2` when downsampling).
    pub fn pre_activation(&self, x: Tensor<4>) -> Tensor<4> {
        let w = self.effective_weight();
        let y = if self.down {
            conv2d(blur(x, self.down_pad(), 1.0), w, 2, 0)
        } else {
            conv2d(x, w, 1, self.kernel / 2)
        };
        match &self.bias {
            Some(b) => {
                let b = b.val();
                let o = b.dims()[0];
                y + b.reshape([1, o, 1, 1])
            }
            None => y,
        }
    }

    /// `gain · act(conv(x) + b)`; `gain` multiplies the activation gain (√0.5 in residual
    /// branches).
    pub fn forward(&self, x: Tensor<4>, gain: f64) -> Tensor<4> {
        let a = self.pre_activation(x);
        self.activate(a, gain)
    }

    /// The activation applied to a saved pre-activation.
    pub fn activate(&self, pre: Tensor<4>, gain: f64) -> Tensor<4> {
        if self.lrelu {
            bias_act(pre, None, true, LRELU_GAIN * gain, None)
        } else if gain != 1.0 {
            pre * gain
        } else {
            pre
        }
    }

    /// Vector–Jacobian product of [`Self::forward`] w.r.t. its input: the activation's
    /// derivative (mask from the saved pre-activation), then the transposed convolution
    /// (and the transposed blur when downsampling). `dy`: output-shaped → input-shaped.
    pub fn input_vjp(&self, dy: Tensor<4>, pre: &Tensor<4>, gain: f64) -> Tensor<4> {
        let da = if self.lrelu {
            dy * lrelu_slope_mask(pre) * (LRELU_GAIN * gain)
        } else if gain != 1.0 {
            dy * gain
        } else {
            dy
        };
        let w = self.effective_weight();
        if self.down {
            blur_input_vjp(conv_transpose2d(da, w, 2, 0), self.down_pad(), 1.0)
        } else {
            conv_transpose2d(da, w, 1, self.kernel / 2)
        }
    }
}
