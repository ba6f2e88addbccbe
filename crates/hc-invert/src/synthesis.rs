//! The synthesis network evaluated with explicit noise maps, so the projector can optimise
//! them (stylegan2-ada-pytorch `projector.py` optimises the `noise_const` buffers).
//!
//! Same maths as [`hc_gan::synthesis::SynthesisNetwork::forward`] with
//! [`hc_gan::NoiseMode::Const`], except that layer `k`'s noise is `noises[k]` instead of its
//! stored buffer; with [`const_noise_maps`] the two agree exactly.

use burn::tensor::Tensor;
use hc_gan::layers::act::{LRELU_GAIN, bias_act};
use hc_gan::layers::fir::upsample2d;
use hc_gan::layers::modconv::modulated_conv2d;
use hc_gan::synthesis::{SynthesisLayer, SynthesisNetwork};

use crate::error::{Result, invalid};

/// The noise-carrying layers in evaluation order (per block: the upsampling convolution,
/// then the second convolution).
pub fn noise_layers(net: &SynthesisNetwork) -> Vec<&SynthesisLayer> {
    let mut out = Vec::new();
    for blk in &net.blocks {
        if let Some(c0) = &blk.conv0 {
            out.push(c0);
        }
        out.push(&blk.conv1);
    }
    out
}

/// Each layer's stored noise buffer as `[1, 1, R, R]` (detached).
pub fn const_noise_maps(net: &SynthesisNetwork) -> Vec<Tensor<4>> {
    noise_layers(net)
        .into_iter()
        .map(|l| {
            let r = l.resolution;
            l.noise_const.val().detach().reshape([1, 1, r, r])
        })
        .collect()
}

fn layer_forward(l: &SynthesisLayer, x: Tensor<4>, w: Tensor<2>, noise: Tensor<4>) -> Tensor<4> {
    let styles = l.affine.forward(w);
    let y = modulated_conv2d(x, l.weight.val(), styles, true, l.up, l.modconv);
    let y = y + noise * l.noise_strength.val().reshape([1, 1, 1, 1]);
    let c = l.bias.val().dims()[0];
    let pre = y + l.bias.val().reshape([1, c, 1, 1]);
    bias_act(pre, None, true, LRELU_GAIN, Some(l.clamp))
}

/// `G_synth(ws; noises)`.
///
/// `ws`: `[B, num_ws, w_dim]`; `noises`: one `[1 or B, 1, R_k, R_k]` map per noise layer (in
/// [`noise_layers`] order) → `[B, C, R, R]`.
pub fn synthesize(
    net: &SynthesisNetwork,
    ws: Tensor<3>,
    noises: &[Tensor<4>],
) -> Result<Tensor<4>> {
    let layers = noise_layers(net);
    if noises.len() != layers.len() {
        return invalid(format!(
            "{} noise maps given, the generator has {} noise layers",
            noises.len(),
            layers.len()
        ));
    }
    for (k, (n, l)) in noises.iter().zip(&layers).enumerate() {
        let [_, c, h, w] = n.dims();
        if c != 1 || h != l.resolution || w != l.resolution {
            return invalid(format!(
                "noise map {k} is [{c}, {h}, {w}], expected [1, {r}, {r}]",
                r = l.resolution
            ));
        }
    }
    let [b, n, d] = ws.dims();
    if n != net.num_ws || d != net.w_dim {
        return invalid(format!(
            "ws is [{b}, {n}, {d}], the generator takes [B, {}, {}]",
            net.num_ws, net.w_dim
        ));
    }
    let w_at = |i: usize| ws.clone().narrow(1, i, 1).reshape([b, d]);
    let (mut x, mut img): (Option<Tensor<4>>, Option<Tensor<4>>) = (None, None);
    let (mut w_idx, mut k) = (0, 0);
    for blk in &net.blocks {
        let mut h = match (&blk.const_input, x.take()) {
            (Some(c), _) => {
                let [ch, r, _] = c.val().dims();
                c.val().unsqueeze_dim::<4>(0).expand([b, ch, r, r])
            }
            (None, Some(x)) => x,
            (None, None) => return invalid("a synthesis block after the first has no input"),
        };
        let mut wi = w_idx;
        if let Some(c0) = &blk.conv0 {
            h = layer_forward(c0, h, w_at(wi), noises[k].clone());
            k += 1;
            wi += 1;
        }
        h = layer_forward(&blk.conv1, h, w_at(wi), noises[k].clone());
        k += 1;
        let y = blk.torgb.forward(h.clone(), w_at(wi + 1));
        img = Some(match img.take() {
            Some(i) => upsample2d(i) + y,
            None => y,
        });
        x = Some(h);
        w_idx += blk.num_conv();
    }
    img.ok_or_else(|| crate::InvertError::InvalidArgument("the generator has no blocks".into()))
}
