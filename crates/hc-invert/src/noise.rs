//! The projector's noise regulariser and noise renormalisation (stylegan2-ada-pytorch
//! `projector.py`, Karras et al. 2020 §5 "Projection of images to latent space").

use burn::tensor::Tensor;

/// `x` rolled by one along `dim` (`torch.roll(x, 1, dim)`): `[…, n, …]` → same shape.
pub fn roll1<const D: usize>(x: Tensor<D>, dim: usize) -> Tensor<D> {
    let n = x.dims()[dim];
    if n < 2 {
        return x;
    }
    Tensor::cat(
        vec![x.clone().narrow(dim, n - 1, 1), x.narrow(dim, 0, n - 1)],
        dim,
    )
}

/// 2×2 average pooling, `[1, 1, H, W]` → `[1, 1, H/2, W/2]` (H, W even).
pub fn avg_pool2(x: Tensor<4>) -> Tensor<4> {
    let [b, c, h, w] = x.dims();
    x.reshape([b * c * h / 2, 2, w / 2, 2])
        .mean_dim(3)
        .mean_dim(1)
        .reshape([b, c, h / 2, w / 2])
}

/// Spatial autocorrelation penalty of one noise map over a pyramid:
/// `Σ_levels mean(n · roll_x(n))² + mean(n · roll_y(n))²`, halving (2×2 mean) until the
/// map is 8×8 or smaller, so noise cannot carry low-frequency signal.
/// `noise`: `[1, 1, R, R]` → `[1]`.
pub fn noise_autocorrelation(noise: Tensor<4>) -> Tensor<1> {
    let mut n = noise;
    let mut acc: Option<Tensor<1>> = None;
    loop {
        let sx = (n.clone() * roll1(n.clone(), 3)).mean().powi_scalar(2);
        let sy = (n.clone() * roll1(n.clone(), 2)).mean().powi_scalar(2);
        let t = sx + sy;
        acc = Some(match acc {
            Some(a) => a + t,
            None => t,
        });
        let [_, _, h, w] = n.dims();
        if h <= 8 || h % 2 != 0 || w % 2 != 0 {
            break;
        }
        n = avg_pool2(n);
    }
    acc.expect("the loop runs at least once")
}

/// The regulariser summed over all noise maps; `[1]`.
pub fn noise_regularizer(noises: &[Tensor<4>]) -> Option<Tensor<1>> {
    noises
        .iter()
        .map(|n| noise_autocorrelation(n.clone()))
        .reduce(|a, b| a + b)
}

/// `data + weight · Σ_k R(n_k)` and the unweighted `Σ_k R(n_k)` (`None` when `weight` is 0
/// or there are no maps): the noise term shared by the UV projector and the 3D route.
pub fn with_noise_penalty(
    data: Tensor<1>,
    noises: &[Tensor<4>],
    weight: f64,
) -> (Tensor<1>, Option<Tensor<1>>) {
    let noise = (weight > 0.0).then(|| noise_regularizer(noises)).flatten();
    let total = match &noise {
        Some(n) => data + n.clone() * weight,
        None => data,
    };
    (total, noise)
}

/// `(n − mean n) / √mean((n − mean n)²)`: the projector's renormalisation after each step
/// (outside the graph). `[1, 1, R, R]` → same.
pub fn renormalize(noise: Tensor<4>) -> Tensor<4> {
    let centred = noise.clone() - noise.mean().reshape([1, 1, 1, 1]);
    let rms = centred.clone().square().mean().sqrt().reshape([1, 1, 1, 1]);
    centred / rms
}
