//! Bilinear sampling of UV maps at UV points: a differentiable burn graph and a CPU twin.
//!
//! Convention (the one [`crate::uv::raster`] bakes with): texel `(row, col)` has its centre
//! at pixel `(col + ½, row + ½)` with `x = u·W`, `y = (1 − v)·H`; the sample at `(u, v)` is
//! the bilinear blend of the four texel centres around the continuous texel position
//! `(x − ½, y − ½)`. Border: indices are clamped to the map, so beyond the outermost texel
//! centres the map is held constant (PyTorch `grid_sample` with `align_corners = False`,
//! `padding_mode = "border"`); there the UV gradient is zero. Bake with padding so lookups
//! near island borders read island values. The sample is piecewise bilinear in the UV: its
//! UV gradient jumps where `x − ½` or `y − ½` crosses an integer (autodiff takes the cell
//! on the upper side there).

use burn::tensor::{Device, Int, Tensor};
use glam::Vec2;

use super::map::UvMap;
use crate::error::{GeomError, Result};
use crate::tensor::floats_to_tensor;

/// Continuous texel coordinates `(x − ½, y − ½)` of a UV in a `width × height` map.
pub fn uv_to_pixel(uv: Vec2, width: usize, height: usize) -> Vec2 {
    Vec2::new(
        uv.x * width as f32 - 0.5,
        (1.0 - uv.y) * height as f32 - 0.5,
    )
}

/// A map `[C, H, W]` as a `[1, C, H, W]` float tensor of the device's default dtype.
pub fn map_to_tensor(map: &UvMap, device: &Device) -> Tensor<4> {
    let dtype = crate::backend::default_float_dtype(device);
    floats_to_tensor(
        map.data().iter().map(|&v| v as f64).collect(),
        [1, map.channels(), map.height(), map.width()],
        device,
        dtype,
    )
}

/// Bilinear samples of a batch of maps at shared UV points.
///
/// `map`: `[B, C, H, W]` float; `uv`: `[N, 2]` float (u, v), finite; returns `[B, N, C]`.
/// Differentiable w.r.t. `map` (each sample is `Σ w_k map[texel_k]`, a gather whose
/// gradient scatters back) and w.r.t. `uv` (the weights `w_k` are products of
/// `t = x − ½ − ⌊x − ½⌋` and `1 − t`, built in the graph; the four texel indices are
/// computed from a detached floor and enter as Int tensors). Any backend, any device.
pub fn sample_bilinear(map: Tensor<4>, uv: Tensor<2>) -> Result<Tensor<3>> {
    let [b, c, h, w] = map.dims();
    let [n, k] = uv.dims();
    if k != 2 {
        return Err(GeomError::ShapeMismatch(format!(
            "UV points must be [N, 2], got [{n}, {k}]"
        )));
    }
    if b == 0 || c == 0 || h == 0 || w == 0 || n == 0 {
        return Err(GeomError::InvalidArgument(format!(
            "empty sampler input: map [{b}, {c}, {h}, {w}], {n} points"
        )));
    }
    let u = uv.clone().narrow(1, 0, 1).reshape([n]);
    let v = uv.narrow(1, 1, 1).reshape([n]);
    let px = u.mul_scalar(w as f64).sub_scalar(0.5);
    let py = v.neg().add_scalar(1.0).mul_scalar(h as f64).sub_scalar(0.5);
    let x0f = px.clone().detach().floor();
    let y0f = py.clone().detach().floor();
    let tx = (px - x0f.clone()).reshape([1, 1, n]);
    let ty = (py - y0f.clone()).reshape([1, 1, n]);
    let x0: Tensor<1, Int> = x0f.int();
    let y0: Tensor<1, Int> = y0f.int();
    let clamp_x = |t: Tensor<1, Int>| t.clamp(0i64, w as i64 - 1);
    let clamp_y = |t: Tensor<1, Int>| t.clamp(0i64, h as i64 - 1);
    let xs = [clamp_x(x0.clone()), clamp_x(x0.add_scalar(1i64))];
    let ys = [clamp_y(y0.clone()), clamp_y(y0.add_scalar(1i64))];
    let flat = map.reshape([b, c, h * w]);
    let gather = |yi: usize, xi: usize| {
        let idx = ys[yi].clone().mul_scalar(w as i64) + xs[xi].clone();
        flat.clone().select(2, idx)
    };
    let one_x = tx.clone().neg().add_scalar(1.0);
    let one_y = ty.clone().neg().add_scalar(1.0);
    let top = gather(0, 0) * one_x.clone() + gather(0, 1) * tx.clone();
    let bottom = gather(1, 0) * one_x + gather(1, 1) * tx;
    let out = top * one_y + bottom * ty;
    Ok(out.swap_dims(1, 2))
}

/// CPU twin of [`sample_bilinear`] for one map: `[N]` UVs → `[N·C]` samples (row-major
/// `[N, C]`), same convention and border rule.
pub fn sample_bilinear_cpu(map: &UvMap, uvs: &[Vec2]) -> Vec<f32> {
    let (c, h, w) = (map.channels(), map.height(), map.width());
    let mut out = Vec::with_capacity(uvs.len() * c);
    for &uv in uvs {
        let p = uv_to_pixel(uv, w, h);
        let (x0, y0) = (p.x.floor(), p.y.floor());
        let (tx, ty) = (p.x - x0, p.y - y0);
        let cl = |i: f32, n: usize| (i.max(0.0) as usize).min(n - 1);
        let (xa, xb) = (cl(x0, w), cl(x0 + 1.0, w));
        let (ya, yb) = (cl(y0, h), cl(y0 + 1.0, h));
        for ch in 0..c {
            let q = map.plane(ch);
            let top = q[ya * w + xa] * (1.0 - tx) + q[ya * w + xb] * tx;
            let bot = q[yb * w + xa] * (1.0 - tx) + q[yb * w + xb] * tx;
            out.push(top * (1.0 - ty) + bot * ty);
        }
    }
    out
}
