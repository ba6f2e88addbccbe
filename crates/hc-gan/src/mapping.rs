//! Mapping network `z → w` (Karras et al. 2019, §2; 2020, App. B).
//!
//! `z` is normalised by its second moment, `z / √(mean z² + 1e-8)`, then passes `N` fully
//! connected layers (leaky ReLU × √2) with equalised learning rate and lr multiplier 0.01.
//! A running average `w_avg ← lerp(mean_batch w, w_avg, β)` supports truncation
//! `w' = w_avg + ψ (w − w_avg)` on the first `cutoff` of the `num_ws` copies.

use burn::module::{Module, Param};
use burn::tensor::{Device, Tensor};
use rand::rngs::StdRng;

use crate::config::GeneratorConfig;
use crate::layers::EqualizedLinear;
use crate::rng::tensor_from_f64;

/// Second-moment normalisation of the latent.
pub const Z_NORM_EPS: f64 = 1e-8;

#[derive(Module, Debug)]
pub struct MappingNetwork {
    pub layers: Vec<EqualizedLinear>,
    /// Running average of `w`, `[w_dim]` (a buffer: never receives gradients).
    pub w_avg: Param<Tensor<1>>,
    pub z_dim: usize,
    pub w_dim: usize,
    pub num_ws: usize,
    pub w_avg_beta: f64,
}

/// `z / √(mean_j z_j² + ε)` per row. `z`: `[B, Z]` → `[B, Z]`.
pub fn normalize_2nd_moment(z: Tensor<2>) -> Tensor<2> {
    let m = (z.clone().square().mean_dim(1) + Z_NORM_EPS).sqrt();
    z / m
}

impl MappingNetwork {
    pub fn new(config: &GeneratorConfig, rng: &mut StdRng, device: &Device) -> Self {
        let layers = (0..config.mapping_layers)
            .map(|i| {
                let fan_in = if i == 0 { config.z_dim } else { config.w_dim };
                EqualizedLinear::new(
                    fan_in,
                    config.w_dim,
                    true,
                    0.0,
                    config.mapping_lr_mul,
                    true,
                    rng,
                    device,
                )
            })
            .collect();
        let w_avg = Param::from_tensor(tensor_from_f64(
            vec![0.0; config.w_dim],
            [config.w_dim],
            device,
        ))
        .set_require_grad(false);
        MappingNetwork {
            layers,
            w_avg,
            z_dim: config.z_dim,
            w_dim: config.w_dim,
            num_ws: config.num_ws(),
            w_avg_beta: config.w_avg_beta,
        }
    }

    /// `w` for each latent. `z`: `[B, z_dim]` → `[B, w_dim]`.
    pub fn forward(&self, z: Tensor<2>) -> Tensor<2> {
        let mut x = normalize_2nd_moment(z);
        for layer in &self.layers {
            x = layer.forward(x);
        }
        x
    }

    /// `w` broadcast to the synthesis network's `num_ws` inputs, truncated toward `w_avg`
    /// with `psi` on the first `cutoff` copies (all when `None`).
    ///
    /// `z`: `[B, z_dim]` → `[B, num_ws, w_dim]`.
    pub fn forward_ws(&self, z: Tensor<2>, psi: f64, cutoff: Option<usize>) -> Tensor<3> {
        let w = self.forward(z);
        let ws = broadcast(w, self.num_ws);
        self.truncate(ws, psi, cutoff)
    }

    /// `w_avg + ψ (ws − w_avg)` on the first `cutoff` of the `num_ws` copies.
    /// `ws`: `[B, num_ws, w_dim]`.
    pub fn truncate(&self, ws: Tensor<3>, psi: f64, cutoff: Option<usize>) -> Tensor<3> {
        if psi == 1.0 {
            return ws;
        }
        let [b, n, d] = ws.dims();
        let cut = cutoff.unwrap_or(n).min(n);
        let avg = self.w_avg.val().reshape([1, 1, d]);
        let t = avg.clone() + (ws.clone().narrow(1, 0, cut) - avg) * psi;
        if cut == n {
            t
        } else {
            Tensor::cat(vec![t, ws.narrow(1, cut, n - cut)], 1)
        }
        .reshape([b, n, d])
    }

    /// Track the running average: `w_avg ← β w_avg + (1 − β) mean_batch(w)`.
    /// `w`: `[B, w_dim]` (detached inside).
    pub fn update_w_avg(mut self, w: &Tensor<2>) -> Self {
        let mean = w.clone().detach().mean_dim(0).reshape([self.w_dim]);
        let beta = self.w_avg_beta;
        let old = self.w_avg.val().detach();
        let new = (old * beta + mean * (1.0 - beta)).detach();
        self.w_avg = self.w_avg.map(|_| new);
        self
    }
}

/// `[B, D]` → `[B, n, D]` (the same `w` for every synthesis input).
pub fn broadcast(w: Tensor<2>, n: usize) -> Tensor<3> {
    let [b, d] = w.dims();
    w.unsqueeze_dim::<3>(1).expand([b, n, d])
}
