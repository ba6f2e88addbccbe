//! Residual discriminator (Karras et al. 2020, Fig. 7c): fromRGB at full resolution, per
//! resolution a block `y = √½·skip(x) + √½·conv1↓(conv0(x))` with FIR downsampling, then at 4×4
//! minibatch stddev, a 3×3 conv, a fully connected layer and the logit.
//!
//! Besides the forward pass, [`Discriminator::input_gradient`] writes `∇ₓ Σ D(x)` as its own
//! graph of first-order operations (transposed convolutions, masks, transposes), so that an
//! ordinary backward pass through it gives the exact θ-gradient of the R1 penalty while D
//! stays a normal `Module`: burn has no double backward (see `ARCHITECTURE.md`).

use burn::module::Module;
use burn::tensor::{Device, Tensor};
use rand::SeedableRng;
use rand::rngs::StdRng;

use crate::config::{DiscriminatorConfig, channels_at};
use crate::error::{GanError, Result};
use crate::layers::mbstd::{group_size, minibatch_stddev, minibatch_stddev_input_vjp};
use crate::layers::{EqualizedConv2d, EqualizedLinear};

/// Gain of each branch of a residual block.
pub const RESIDUAL_GAIN: f64 = std::f64::consts::FRAC_1_SQRT_2;

#[derive(Module, Debug)]
pub struct DiscriminatorBlock {
    /// 1×1 fromRGB, only in the first (full-resolution) block.
    pub fromrgb: Option<EqualizedConv2d>,
    pub conv0: EqualizedConv2d,
    /// 3×3 with blur + stride-2 downsampling.
    pub conv1: EqualizedConv2d,
    /// 1×1 stride-2 skip without bias.
    pub skip: EqualizedConv2d,
}

#[derive(Module, Debug)]
pub struct Discriminator {
    pub blocks: Vec<DiscriminatorBlock>,
    /// fromRGB of the epilogue, only when the resolution is 4 (no blocks).
    pub fromrgb4: Option<EqualizedConv2d>,
    pub conv: EqualizedConv2d,
    pub fc: EqualizedLinear,
    pub out: EqualizedLinear,
    pub mbstd_group_size: usize,
    pub mbstd_channels: usize,
    pub resolution: usize,
    pub channels: usize,
}

/// What the forward pass saves for [`Discriminator::input_gradient`]: every layer's input and
/// pre-activation.
#[derive(Clone, Debug)]
pub struct DiscriminatorTape {
    fromrgb_pre: Option<Tensor<4>>,
    /// Per block: (conv0 pre, conv1 pre).
    blocks: Vec<(Tensor<4>, Tensor<4>)>,
    /// Input of minibatch stddev.
    mbstd_in: Tensor<4>,
    group: usize,
    conv_pre: Tensor<4>,
    fc_pre: Tensor<2>,
}

impl Discriminator {
    pub fn new(config: &DiscriminatorConfig, seed: u64, device: &Device) -> Result<Self> {
        config.validate()?;
        let mut rng = StdRng::seed_from_u64(seed);
        let rng = &mut rng;
        let ch = |r: usize| channels_at(r, config.channel_base, config.channel_max);
        let log2 = config.resolution.trailing_zeros();
        let mut blocks = Vec::new();
        for r in (3..=log2).rev().map(|i| 1usize << i) {
            let (tmp, out) = (ch(r), ch(r / 2));
            let fromrgb = (r == config.resolution).then(|| {
                EqualizedConv2d::new(config.channels, tmp, 1, true, true, false, rng, device)
            });
            blocks.push(DiscriminatorBlock {
                fromrgb,
                conv0: EqualizedConv2d::new(tmp, tmp, 3, true, true, false, rng, device),
                conv1: EqualizedConv2d::new(tmp, out, 3, true, true, true, rng, device),
                skip: EqualizedConv2d::new(tmp, out, 1, false, false, true, rng, device),
            });
        }
        let c4 = ch(4);
        let fromrgb4 = (config.resolution == 4)
            .then(|| EqualizedConv2d::new(config.channels, c4, 1, true, true, false, rng, device));
        let conv = EqualizedConv2d::new(
            c4 + config.mbstd_channels,
            c4,
            3,
            true,
            true,
            false,
            rng,
            device,
        );
        let fc = EqualizedLinear::new(c4 * 16, c4, true, 0.0, 1.0, true, rng, device);
        let out = EqualizedLinear::new(c4, 1, true, 0.0, 1.0, false, rng, device);
        Ok(Discriminator {
            blocks,
            fromrgb4,
            conv,
            fc,
            out,
            mbstd_group_size: config.mbstd_group_size,
            mbstd_channels: config.mbstd_channels,
            resolution: config.resolution,
            channels: config.channels,
        })
    }

    fn check_input(&self, img: &Tensor<4>) -> Result<usize> {
        let [n, c, h, w] = img.dims();
        if c != self.channels || h != self.resolution || w != self.resolution {
            return Err(GanError::Shape(format!(
                "discriminator expects [N, {}, {r}, {r}], got {:?}",
                self.channels,
                img.dims(),
                r = self.resolution
            )));
        }
        group_size(self.mbstd_group_size, n).map_err(GanError::Shape)
    }

    /// Logits. `img`: `[N, C, R, R]` → `[N, 1]`.
    pub fn forward(&self, img: Tensor<4>) -> Result<Tensor<2>> {
        Ok(self.forward_with_tape(img)?.0)
    }

    /// Logits and the tape for [`Self::input_gradient`].
    pub fn forward_with_tape(&self, img: Tensor<4>) -> Result<(Tensor<2>, DiscriminatorTape)> {
        let group = self.check_input(&img)?;
        let mut x = img;
        let mut fromrgb_pre = None;
        let mut tape_blocks = Vec::new();
        if let Some(f) = &self.fromrgb4 {
            let a = f.pre_activation(x);
            x = f.activate(a.clone(), 1.0);
            fromrgb_pre = Some(a);
        }
        for blk in &self.blocks {
            if let Some(f) = &blk.fromrgb {
                let a = f.pre_activation(x);
                x = f.activate(a.clone(), 1.0);
                fromrgb_pre = Some(a);
            }
            let y = blk.skip.forward(x.clone(), RESIDUAL_GAIN);
            let a0 = blk.conv0.pre_activation(x);
            let h = blk.conv0.activate(a0.clone(), 1.0);
            let a1 = blk.conv1.pre_activation(h);
            x = y + blk.conv1.activate(a1.clone(), RESIDUAL_GAIN);
            tape_blocks.push((a0, a1));
        }
        let mbstd_in = x.clone();
        let x = minibatch_stddev(x, group, self.mbstd_channels);
        let conv_pre = self.conv.pre_activation(x);
        let x = self.conv.activate(conv_pre.clone(), 1.0);
        let [n, c, h, w] = x.dims();
        let fc_pre = self.fc.pre_activation(x.reshape([n, c * h * w]));
        let f = EqualizedLinear::forward_from_pre(&self.fc, fc_pre.clone());
        let logits = self.out.forward(f);
        let tape = DiscriminatorTape {
            fromrgb_pre,
            blocks: tape_blocks,
            mbstd_in,
            group,
            conv_pre,
            fc_pre,
        };
        Ok((logits, tape))
    }

    /// `∇ₓ Σₙ D(x)ₙ` for the input of the forward pass that produced `tape`, built from
    /// first-order operations on tracked tensors (differentiable w.r.t. θ).
    /// Returns `[N, C, R, R]`.
    pub fn input_gradient(&self, tape: &DiscriminatorTape) -> Tensor<4> {
        let [n, _] = tape.fc_pre.dims();
        let device = tape.fc_pre.device();
        let dlogit = Tensor::<2>::ones([n, 1], (&device, tape.fc_pre.dtype()));
        let df = self.out.input_vjp(dlogit, &tape.fc_pre); // out is linear: pre unused
        let dflat = self.fc.input_vjp(df, &tape.fc_pre);
        let [_, c, h, w] = tape.conv_pre.dims();
        let dx = self
            .conv
            .input_vjp(dflat.reshape([n, c, h, w]), &tape.conv_pre, 1.0);
        let mut dx =
            minibatch_stddev_input_vjp(&tape.mbstd_in, dx, tape.group, self.mbstd_channels);
        for (blk, (a0, a1)) in self.blocks.iter().zip(&tape.blocks).rev() {
            let dskip = blk.skip.input_vjp(dx.clone(), &dx, RESIDUAL_GAIN);
            let dh = blk.conv1.input_vjp(dx, a1, RESIDUAL_GAIN);
            dx = blk.conv0.input_vjp(dh, a0, 1.0) + dskip;
        }
        let fromrgb = match self.blocks.first() {
            Some(blk) => blk.fromrgb.as_ref(),
            None => self.fromrgb4.as_ref(),
        };
        if let (Some(f), Some(a)) = (fromrgb, &tape.fromrgb_pre) {
            dx = f.input_vjp(dx, a, 1.0);
        }
        dx
    }
}

impl EqualizedLinear {
    /// The activation applied to a saved pre-activation.
    pub fn forward_from_pre(&self, pre: Tensor<2>) -> Tensor<2> {
        if self.lrelu {
            crate::layers::act::bias_act(pre, None, true, crate::layers::act::LRELU_GAIN, None)
        } else {
            pre
        }
    }
}
