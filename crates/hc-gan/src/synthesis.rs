//! Synthesis network (Karras et al. 2020, Fig. 2d and App. B): a learned 4×4 constant, then
//! per resolution a block of modulated 3×3 convolutions (the first upsampling 2×), each with
//! noise, bias, leaky ReLU × √2 and clamping; a skip architecture adds each block's toRGB
//! output to the FIR-upsampled image so far.

use burn::module::{Module, Param};
use burn::tensor::{Device, Tensor};
use rand::rngs::StdRng;

use crate::config::{GeneratorConfig, channels_at};
use crate::error::GanError;
use crate::layers::act::lrelu_slope_mask;
use crate::layers::act::{LRELU_GAIN, bias_act};
use crate::layers::fir::{upsample2d, upsample2d_adjoint};
use crate::layers::modconv::{ModconvForm, modulated_conv2d};
use crate::layers::modconv_vjp::modulated_conv2d_vjp;
use crate::layers::noise::random_noise;
use crate::layers::{EqualizedLinear, NoiseMode};
use crate::rng::{normal_tensor, tensor_from_f64};

/// The noise one synthesis layer adds: what a [`NoiseMode`] gives, or a given map
/// `[1 or B, 1, R, R]` (the projector's optimised noise).
#[derive(Clone, Debug)]
pub enum LayerNoise {
    Mode(NoiseMode),
    Map(Tensor<4>),
}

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
    /// How the modulated convolution is evaluated ([`SynthesisNetwork::with_modconv`]).
    #[module(skip)]
    pub modconv: ModconvForm,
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
            modconv: ModconvForm::default(),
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
        self.forward_with_tape(x, w, noise, rng).0
    }

    /// [`Self::forward`] and what [`Self::ws_vjp`] needs.
    pub fn forward_with_tape(
        &self,
        x: Tensor<4>,
        w: Tensor<2>,
        noise: NoiseMode,
        rng: &mut StdRng,
    ) -> (Tensor<4>, LayerTape) {
        self.forward_with_noise(x, w, LayerNoise::Mode(noise), rng)
    }

    /// [`Self::forward_with_tape`] with the noise given as a [`LayerNoise`].
    pub fn forward_with_noise(
        &self,
        x: Tensor<4>,
        w: Tensor<2>,
        noise: LayerNoise,
        rng: &mut StdRng,
    ) -> (Tensor<4>, LayerTape) {
        let styles = self.affine.forward(w);
        let mut y = modulated_conv2d(
            x.clone(),
            self.weight.val(),
            styles.clone(),
            true,
            self.up,
            self.modconv,
        );
        let [b, _, _, _] = y.dims();
        let r = self.resolution;
        let strength = self.noise_strength.val().reshape([1, 1, 1, 1]);
        match noise {
            LayerNoise::Mode(NoiseMode::Random) => {
                let device = y.device();
                y = y + random_noise(rng, b, r, &device) * strength;
            }
            LayerNoise::Mode(NoiseMode::Const) => {
                y = y + self.noise_const.val().reshape([1, 1, r, r]) * strength;
            }
            LayerNoise::Mode(NoiseMode::None) => {}
            LayerNoise::Map(map) => {
                y = y + map * strength;
            }
        }
        let c = self.bias.val().dims()[0];
        let pre = y + self.bias.val().reshape([1, c, 1, 1]);
        let out = bias_act(pre.clone(), None, true, LRELU_GAIN, Some(self.clamp));
        (out, LayerTape { x, styles, pre })
    }

    /// `(∂L/∂x, ∂L/∂w)` for the output gradient `dy` (`[B, out, R, R]`), as a graph of
    /// first-order operations (differentiable w.r.t. the weights): activation and clamp
    /// masks from the saved pre-activation, then [`modulated_conv2d_vjp`], then the affine
    /// layer's transpose. The noise and bias are additive and drop out.
    pub fn ws_vjp(&self, tape: &LayerTape, dy: Tensor<4>) -> (Tensor<4>, Tensor<2>) {
        let da = dy * lrelu_clamp_mask(&tape.pre, true, LRELU_GAIN, self.clamp) * LRELU_GAIN;
        let (dx, ds) =
            modulated_conv2d_vjp(&tape.x, &self.weight.val(), &tape.styles, true, self.up, da);
        (dx, ds.matmul(self.affine.effective_weight()))
    }
}

/// What a layer's forward pass saves for its VJP: input, styles, pre-activation.
#[derive(Clone, Debug)]
pub struct LayerTape {
    pub x: Tensor<4>,
    pub styles: Tensor<2>,
    pub pre: Tensor<4>,
}

/// `∂ clamp(gain · act(a), ±c) / ∂(gain · act(a))`-style mask times `act'(a)`: the leaky-ReLU
/// slope (or 1) where the clamp is inactive, 0 where it clips. Detached (locally constant).
fn lrelu_clamp_mask(pre: &Tensor<4>, lrelu: bool, gain: f64, clamp: f64) -> Tensor<4> {
    let mut m = if lrelu {
        lrelu_slope_mask(pre)
    } else {
        pre.clone().detach().ones_like()
    };
    if clamp.is_finite() {
        let v = bias_act(pre.clone().detach(), None, lrelu, gain, None);
        m = m * v.abs().lower_elem(clamp).float();
    }
    m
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
    /// How the modulated convolution is evaluated ([`SynthesisNetwork::with_modconv`]).
    #[module(skip)]
    pub modconv: ModconvForm,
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
            modconv: ModconvForm::default(),
        }
    }

    /// `x`: `[B, in, R, R]`, `w`: `[B, w_dim]` → `[B, C, R, R]`.
    pub fn forward(&self, x: Tensor<4>, w: Tensor<2>) -> Tensor<4> {
        self.forward_with_tape(x, w).0
    }

    /// [`Self::forward`] and what [`Self::ws_vjp`] needs.
    pub fn forward_with_tape(&self, x: Tensor<4>, w: Tensor<2>) -> (Tensor<4>, LayerTape) {
        let styles = self.affine.forward(w) * self.weight_gain;
        let y = modulated_conv2d(
            x.clone(),
            self.weight.val(),
            styles.clone(),
            false,
            false,
            self.modconv,
        );
        let c = self.bias.val().dims()[0];
        let pre = y + self.bias.val().reshape([1, c, 1, 1]);
        let out = bias_act(pre.clone(), None, false, 1.0, Some(self.clamp));
        (out, LayerTape { x, styles, pre })
    }

    /// `(∂L/∂x, ∂L/∂w)` for the output gradient `dy` `[B, C, R, R]` (see
    /// [`SynthesisLayer::ws_vjp`]).
    pub fn ws_vjp(&self, tape: &LayerTape, dy: Tensor<4>) -> (Tensor<4>, Tensor<2>) {
        let da = dy * lrelu_clamp_mask(&tape.pre, false, 1.0, self.clamp);
        let (dx, ds) =
            modulated_conv2d_vjp(&tape.x, &self.weight.val(), &tape.styles, false, false, da);
        let ds = ds * self.weight_gain;
        (dx, ds.matmul(self.affine.effective_weight()))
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
        let (x, img, _) = self.forward_with_tape(x, img, ws, noise, rng);
        (x, img)
    }

    /// [`Self::forward`] and the tapes of its layers.
    pub fn forward_with_tape(
        &self,
        x: Option<Tensor<4>>,
        img: Option<Tensor<4>>,
        ws: Tensor<3>,
        noise: NoiseMode,
        rng: &mut StdRng,
    ) -> (Tensor<4>, Tensor<4>, BlockTape) {
        let mode = LayerNoise::Mode(noise);
        self.forward_with_noise(x, img, ws, [mode.clone(), mode], rng)
    }

    /// [`Self::forward_with_tape`] with each layer's noise given: `noise[0]` for the
    /// upsampling convolution (unused in the 4×4 block), `noise[1]` for the second.
    pub fn forward_with_noise(
        &self,
        x: Option<Tensor<4>>,
        img: Option<Tensor<4>>,
        ws: Tensor<3>,
        noise: [LayerNoise; 2],
        rng: &mut StdRng,
    ) -> (Tensor<4>, Tensor<4>, BlockTape) {
        let [noise0, noise1] = noise;
        let [b, n, d] = ws.dims();
        let w_at = |i: usize| ws.clone().narrow(1, i, 1).reshape([b, d]);
        let x = match (&self.const_input, x) {
            (Some(c), _) => {
                let [ch, r, _] = c.val().dims();
                c.val().unsqueeze_dim::<4>(0).expand([b, ch, r, r])
            }
            (None, Some(x)) => x,
            // Not reached: `SynthesisNetwork::forward` feeds every block after the first.
            (None, None) => {
                let [_, i, _, _] = self.conv1.weight.val().dims();
                let r = self.resolution / 2;
                Tensor::zeros([b, i, r, r], (&ws.device(), ws.dtype()))
            }
        };
        let (x, conv0_tape) = match &self.conv0 {
            Some(conv0) => {
                let (x, t0) = conv0.forward_with_noise(x, w_at(0), noise0, rng);
                (x, Some(t0))
            }
            None => (x, None),
        };
        let (x, conv1_tape) = self.conv1.forward_with_noise(x, w_at(n - 2), noise1, rng);
        let (y, torgb_tape) = self.torgb.forward_with_tape(x.clone(), w_at(n - 1));
        let img = match img {
            Some(img) => upsample2d(img) + y,
            None => y,
        };
        let tape = BlockTape {
            conv0: conv0_tape,
            conv1: conv1_tape,
            torgb: torgb_tape,
        };
        (x, img, tape)
    }
}

/// Tapes of one block's layers.
#[derive(Clone, Debug)]
pub struct BlockTape {
    pub conv0: Option<LayerTape>,
    pub conv1: LayerTape,
    pub torgb: LayerTape,
}

/// Tapes of a synthesis forward pass, for [`SynthesisNetwork::ws_vjp`].
#[derive(Clone, Debug)]
pub struct SynthesisTape {
    pub blocks: Vec<BlockTape>,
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

    /// The same network with every modulated convolution evaluated in `form` (the function
    /// is unchanged; stylegan2-ada-pytorch's `fused_modconv`). New networks use
    /// [`ModconvForm::default`].
    pub fn with_modconv(mut self, form: ModconvForm) -> Self {
        for blk in &mut self.blocks {
            if let Some(c0) = &mut blk.conv0 {
                c0.modconv = form;
            }
            blk.conv1.modconv = form;
            blk.torgb.modconv = form;
        }
        self
    }

    /// `ws`: `[B, num_ws, w_dim]` → `[B, C, R, R]`.
    pub fn forward(&self, ws: Tensor<3>, noise: NoiseMode, rng: &mut StdRng) -> Tensor<4> {
        self.forward_with_tape(ws, noise, rng).0
    }

    /// [`Self::forward`] and the tape for [`Self::ws_vjp`].
    pub fn forward_with_tape(
        &self,
        ws: Tensor<3>,
        noise: NoiseMode,
        rng: &mut StdRng,
    ) -> (Tensor<4>, SynthesisTape) {
        self.run(ws, |_| LayerNoise::Mode(noise), rng)
    }

    /// The noise-carrying layers in evaluation order (per block: the upsampling
    /// convolution, then the second convolution): the order of [`Self::forward_with_noise`]'s
    /// maps.
    pub fn noise_layers(&self) -> Vec<&SynthesisLayer> {
        let mut out = Vec::new();
        for blk in &self.blocks {
            if let Some(c0) = &blk.conv0 {
                out.push(c0);
            }
            out.push(&blk.conv1);
        }
        out
    }

    /// Each noise layer's stored buffer as `[1, 1, R, R]` (detached):
    /// [`Self::forward_with_noise`] with these equals [`NoiseMode::Const`].
    pub fn const_noise_maps(&self) -> Vec<Tensor<4>> {
        self.noise_layers()
            .into_iter()
            .map(|l| {
                let r = l.resolution;
                l.noise_const.val().detach().reshape([1, 1, r, r])
            })
            .collect()
    }

    /// `G_synth(ws; noises)`: the synthesis with layer `k`'s noise `noises[k]` instead of a
    /// mode's (stylegan2-ada-pytorch's projector optimises the `noise_const` buffers this way).
    ///
    /// `ws`: `[B, num_ws, w_dim]`; `noises`: one `[1 or B, 1, R_k, R_k]` map per noise layer
    /// in [`Self::noise_layers`] order → `[B, C, R, R]`.
    pub fn forward_with_noise(
        &self,
        ws: Tensor<3>,
        noises: &[Tensor<4>],
    ) -> Result<Tensor<4>, GanError> {
        let layers = self.noise_layers();
        if noises.len() != layers.len() {
            return Err(GanError::Shape(format!(
                "{} noise maps given, the generator has {} noise layers",
                noises.len(),
                layers.len()
            )));
        }
        let [b, n, d] = ws.dims();
        for (k, (map, l)) in noises.iter().zip(&layers).enumerate() {
            let [nb, c, h, w] = map.dims();
            if (nb != 1 && nb != b) || c != 1 || h != l.resolution || w != l.resolution {
                return Err(GanError::Shape(format!(
                    "noise map {k} is [{nb}, {c}, {h}, {w}], expected [1 or {b}, 1, {r}, {r}]",
                    r = l.resolution
                )));
            }
        }
        if n != self.num_ws || d != self.w_dim {
            return Err(GanError::Shape(format!(
                "ws is [{b}, {n}, {d}], the generator takes [B, {}, {}]",
                self.num_ws, self.w_dim
            )));
        }
        // Given maps draw nothing: the generator is never asked for random noise.
        let mut unused = <StdRng as rand::SeedableRng>::seed_from_u64(0);
        Ok(self
            .run(ws, |k| LayerNoise::Map(noises[k].clone()), &mut unused)
            .0)
    }

    /// The forward pass with noise layer `k`'s noise `noise(k)`.
    fn run(
        &self,
        ws: Tensor<3>,
        noise: impl Fn(usize) -> LayerNoise,
        rng: &mut StdRng,
    ) -> (Tensor<4>, SynthesisTape) {
        let (mut x, mut img) = (None, None);
        let mut w_idx = 0;
        let mut layer = 0;
        let mut tapes = Vec::with_capacity(self.blocks.len());
        for blk in &self.blocks {
            let n = blk.num_conv();
            let block_ws = ws.clone().narrow(1, w_idx, n + 1);
            w_idx += n;
            let block_noise = if blk.conv0.is_some() {
                layer += 2;
                [noise(layer - 2), noise(layer - 1)]
            } else {
                layer += 1;
                [LayerNoise::Mode(NoiseMode::None), noise(layer - 1)]
            };
            let (xn, imgn, tape) = blk.forward_with_noise(x, img, block_ws, block_noise, rng);
            x = Some(xn);
            img = Some(imgn);
            tapes.push(tape);
        }
        // At least the 4×4 block exists, so `img` is set.
        let img = img.unwrap_or_else(|| Tensor::zeros([1, 1, 1, 1], &ws.device()));
        (img, SynthesisTape { blocks: tapes })
    }

    /// `J_wsᵀ dimg = ∂⟨G(ws), dimg⟩/∂ws` for the forward pass that produced `tape`, as a
    /// graph of first-order operations on tracked tensors, so it is differentiable w.r.t.
    /// the weights (and, through the tape, w.r.t. `ws`): the path-length regulariser's
    /// input gradient, built like the discriminator's for R1.
    ///
    /// `dimg`: `[B, C, R, R]` → `[B, num_ws, w_dim]`.
    pub fn ws_vjp(&self, tape: &SynthesisTape, dimg: Tensor<4>) -> Tensor<3> {
        let mut dws: Vec<Option<Tensor<2>>> = vec![None; self.num_ws];
        let mut add = |k: usize, g: Tensor<2>| {
            dws[k] = Some(match dws[k].take() {
                Some(a) => a + g,
                None => g,
            });
        };
        // `w` index of each block's first input, as in `forward`.
        let mut starts = Vec::with_capacity(self.blocks.len());
        let mut w_idx = 0;
        for blk in &self.blocks {
            starts.push(w_idx);
            w_idx += blk.num_conv();
        }
        let mut dimg = dimg;
        let mut dx_next: Option<Tensor<4>> = None;
        for ((blk, t), &start) in self.blocks.iter().zip(&tape.blocks).zip(&starts).rev() {
            let n = blk.num_conv();
            let (dx_rgb, dw_rgb) = blk.torgb.ws_vjp(&t.torgb, dimg.clone());
            add(start + n, dw_rgb);
            let dx = match dx_next.take() {
                Some(d) => d + dx_rgb,
                None => dx_rgb,
            };
            let (dx1, dw1) = blk.conv1.ws_vjp(&t.conv1, dx);
            add(start + n - 1, dw1);
            if let (Some(conv0), Some(t0)) = (&blk.conv0, &t.conv0) {
                let (dx0, dw0) = conv0.ws_vjp(t0, dx1);
                add(start, dw0);
                dx_next = Some(dx0);
                dimg = upsample2d_adjoint(dimg);
            }
        }
        let [b, _, _, _] = dimg.dims();
        let device = dimg.device();
        let dtype = dimg.dtype();
        let w_dim = self.w_dim;
        let parts: Vec<Tensor<3>> = dws
            .into_iter()
            .map(|g| {
                g.unwrap_or_else(|| Tensor::zeros([b, w_dim], (&device, dtype)))
                    .unsqueeze_dim::<3>(1)
            })
            .collect();
        Tensor::cat(parts, 1)
    }
}
