//! Synthesis network (Karras et al. 2020, Fig. 2d and App. B): a learned 4×4 constant, then
//! per resolution a block of modulated 3×3 convolutions (the first upsampling 2×), each with
//! noise, bias, leaky ReLU × √2 and clamping; a skip architecture adds each block's toRGB
//! output to the FIR-upsampled image so far.

use burn::module::{Module, Param};
use burn::tensor::{Device, Tensor};
use rand::rngs::StdRng;

use crate::config::{GeneratorConfig, channels_at};
use crate::layers::act::{LRELU_GAIN, bias_act};
use crate::layers::fir::upsample2d;
use crate::layers::modconv::modulated_conv2d;
use crate::layers::noise::random_noise;
use crate::layers::{EqualizedLinear, NoiseMode};
use crate::rng::{normal_tensor, tensor_from_f64};

/// Modulated 3×3 convolution + noise + bias + leaky ReLU (`SynthesisLayer`).
#[derive(Module, Debug)]
pub struct SynthesisLayer {
    /// `w → s`, `[in, w_dim]`, bias initialised to 1.
    pub affine: EqualizedLinear,
    /// `[out, in, 3, 3]`.
    pub weight: Param<Tensor<4>>,
    /// `[out]`.
    pub bias: Param<Tensor<1>>,
    /// Fixed noise for [`NoiseMode::Const`], `[R, R]` (a buffer).
    pub noise_const: Param<Tensor<2>>,
    /// Learned noise strength, `[1]`, initialised to 0.
    pub noise_strength: Param<Tensor<1>>,
    pub up: bool,
    pub resolution: usize,
    /// Activation clamp (`+∞`: none).
    pub clamp: f64,
}

impl SynthesisLayer {
    #[allow(clippy::too_many_arguments)]
    fn new(
        in_ch: usize,
        out_ch: usize,
        w_dim: usize,
        resolution: usize,
        up: bool,
        clamp: Option<f64>,
        rng: &mut StdRng,
        device: &Device,
    ) -> Self {
        let affine = EqualizedLinear::new(w_dim, in_ch, true, 1.0, 1.0, false, rng, device);
        let weight = Param::from_tensor(normal_tensor(rng, [out_ch, in_ch, 3, 3], device));
        let bias = Param::from_tensor(tensor_from_f64(vec![0.0; out_ch], [out_ch], device));
        let noise_const = Param::from_tensor(normal_tensor(rng, [resolution, resolution], device))
            .set_require_grad(false);
        let noise_strength = Param::from_tensor(tensor_from_f64(vec![0.0], [1], device));
        SynthesisLayer {
            affine,
            weight,
            bias,
            noise_const,
            noise_strength,
            up,
            resolution,
            clamp: clamp.unwrap_or(f64::INFINITY),
        }
    }

    /// `x`: `[B, in, R/2 or R, …]`, `w`: `[B, w_dim]` → `[B, out, R, R]`.
    pub fn forward(
        &self,
        x: Tensor<4>,
        w: Tensor<2>,
        noise: NoiseMode,
        rng: &mut StdRng,
    ) -> Tensor<4> {
        let styles = self.affine.forward(w);
        let mut y = modulated_conv2d(x, self.weight.val(), styles, true, self.up);
        let [b, _, _, _] = y.dims();
        let r = self.resolution;
        let strength = self.noise_strength.val().reshape([1, 1, 1, 1]);
        match noise {
            NoiseMode::Random => {
                let device = y.device();
                y = y + random_noise(rng, b, r, &device) * strength;
            }
            NoiseMode::Const => {
                y = y + self.noise_const.val().reshape([1, 1, r, r]) * strength;
            }
            NoiseMode::None => {}
        }
        bias_act(y, Some(self.bias.val()), true, LRELU_GAIN, Some(self.clamp))
    }
}

/// Modulated 1×1 convolution without demodulation (`ToRGBLayer`).
#[derive(Module, Debug)]
pub struct ToRgbLayer {
    pub affine: EqualizedLinear,
    /// `[C, in, 1, 1]`.
    pub weight: Param<Tensor<4>>,
    /// `[C]`.
    pub bias: Param<Tensor<1>>,
    /// `1 / √in`, applied to the styles.
    pub weight_gain: f64,
    pub clamp: f64,
}

impl ToRgbLayer {
    fn new(
        in_ch: usize,
        out_ch: usize,
        w_dim: usize,
        clamp: Option<f64>,
        rng: &mut StdRng,
        device: &Device,
    ) -> Self {
        ToRgbLayer {
            affine: EqualizedLinear::new(w_dim, in_ch, true, 1.0, 1.0, false, rng, device),
            weight: Param::from_tensor(normal_tensor(rng, [out_ch, in_ch, 1, 1], device)),
            bias: Param::from_tensor(tensor_from_f64(vec![0.0; out_ch], [out_ch], device)),
            weight_gain: 1.0 / (in_ch as f64).sqrt(),
            clamp: clamp.unwrap_or(f64::INFINITY),
        }
    }

    /// `x`: `[B, in, R, R]`, `w`: `[B, w_dim]` → `[B, C, R, R]`.
    pub fn forward(&self, x: Tensor<4>, w: Tensor<2>) -> Tensor<4> {
        let styles = self.affine.forward(w) * self.weight_gain;
        let y = modulated_conv2d(x, self.weight.val(), styles, false, false);
        bias_act(y, Some(self.bias.val()), false, 1.0, Some(self.clamp))
    }
}

/// One resolution of the synthesis network.
#[derive(Module, Debug)]
pub struct SynthesisBlock {
    /// The learned input of the 4×4 block, `[C, 4, 4]` (the reference's `const`).
    pub const_input: Option<Param<Tensor<3>>>,
    /// Upsampling convolution (absent in the 4×4 block).
    pub conv0: Option<SynthesisLayer>,
    pub conv1: SynthesisLayer,
    pub torgb: ToRgbLayer,
    pub resolution: usize,
}

impl SynthesisBlock {
    /// Number of `w` inputs consumed by the convolutions (the toRGB's `w` is shared with the
    /// next block's first convolution).
    pub fn num_conv(&self) -> usize {
        if self.conv0.is_some() { 2 } else { 1 }
    }

    /// `x`: `[B, in, R/2, R/2]` (None for the first block), `img`: `[B, C, R/2, R/2]`,
    /// `ws`: `[B, num_conv + 1, w_dim]` → (`[B, out, R, R]`, `[B, C, R, R]`).
    pub fn forward(
        &self,
        x: Option<Tensor<4>>,
        img: Option<Tensor<4>>,
        ws: Tensor<3>,
        noise: NoiseMode,
        rng: &mut StdRng,
    ) -> (Tensor<4>, Tensor<4>) {
        let [b, n, d] = ws.dims();
        let w_at = |i: usize| ws.clone().narrow(1, i, 1).reshape([b, d]);
        let x = match (&self.const_input, &self.conv0, x) {
            (Some(c), _, _) => {
                let [ch, r, _] = c.val().dims();
                let x = c.val().unsqueeze_dim::<4>(0).expand([b, ch, r, r]);
                self.conv1.forward(x, w_at(0), noise, rng)
            }
            (None, Some(conv0), Some(x)) => {
                let x = conv0.forward(x, w_at(0), noise, rng);
                self.conv1.forward(x, w_at(1), noise, rng)
            }
            // Unreachable by construction: non-first blocks always get an input.
            (None, _, x) => x.unwrap_or_else(|| Tensor::zeros([b, 1, 1, 1], &ws.device())),
        };
        let y = self.torgb.forward(x.clone(), w_at(n - 1));
        let img = match img {
            Some(img) => upsample2d(img) + y,
            None => y,
        };
        (x, img)
    }
}

/// The synthesis network `ws → image`.
#[derive(Module, Debug)]
pub struct SynthesisNetwork {
    pub blocks: Vec<SynthesisBlock>,
    pub num_ws: usize,
    pub w_dim: usize,
}

impl SynthesisNetwork {
    pub fn new(config: &GeneratorConfig, rng: &mut StdRng, device: &Device) -> Self {
        let ch = |r: usize| channels_at(r, config.channel_base, config.channel_max);
        let mut blocks = Vec::new();
        for r in config.block_resolutions() {
            let out = ch(r);
            let (const_input, conv0) = if r == 4 {
                (
                    Some(Param::from_tensor(normal_tensor(rng, [out, 4, 4], device))),
                    None,
                )
            } else {
                let conv0 = SynthesisLayer::new(
                    ch(r / 2),
                    out,
                    config.w_dim,
                    r,
                    true,
                    config.conv_clamp,
                    rng,
                    device,
                );
                (None, Some(conv0))
            };
            let conv1 = SynthesisLayer::new(
                out,
                out,
                config.w_dim,
                r,
                false,
                config.conv_clamp,
                rng,
                device,
            );
            let torgb = ToRgbLayer::new(
                out,
                config.channels,
                config.w_dim,
                config.conv_clamp,
                rng,
                device,
            );
            blocks.push(SynthesisBlock {
                const_input,
                conv0,
                conv1,
                torgb,
                resolution: r,
            });
        }
        SynthesisNetwork {
            blocks,
            num_ws: config.num_ws(),
            w_dim: config.w_dim,
        }
    }

    /// `ws`: `[B, num_ws, w_dim]` → `[B, C, R, R]`.
    pub fn forward(&self, ws: Tensor<3>, noise: NoiseMode, rng: &mut StdRng) -> Tensor<4> {
        let (mut x, mut img) = (None, None);
        let mut w_idx = 0;
        for blk in &self.blocks {
            let n = blk.num_conv();
            let block_ws = ws.clone().narrow(1, w_idx, n + 1);
            w_idx += n;
            let (xn, imgn) = blk.forward(x, img, block_ws, noise, rng);
            x = Some(xn);
            img = Some(imgn);
        }
        // At least the 4×4 block exists, so `img` is set.
        img.unwrap_or_else(|| Tensor::zeros([1, 1, 1, 1], &ws.device()))
    }
}
