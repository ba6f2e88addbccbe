//! Minibatch standard deviation (Karras et al. 2018, §3): appends the average per-feature
//! standard deviation over groups of samples as extra channels.
//!
//! With `x` viewed as `[G, M, F, c, H, W]` (sample `n = g·M + m`, `C = F·c`):
//! `σ = √(mean_g (x − μ_g)² + 1e-8)`, `s[m, f] = mean_{c,H,W} σ`, broadcast to `[N, F, H, W]`.

use burn::tensor::Tensor;

/// Epsilon inside the square root.
pub const MBSTD_EPS: f64 = 1e-8;

/// The effective group size `min(group_size, N)`, or an error when it does not divide `N`.
pub fn group_size(group_size: usize, n: usize) -> Result<usize, String> {
    let g = group_size.min(n).max(1);
    if !n.is_multiple_of(g) {
        return Err(format!(
            "minibatch stddev: batch {n} is not a multiple of the group size {g}"
        ));
    }
    Ok(g)
}

fn grouped(x: &Tensor<4>, g: usize, f: usize) -> Tensor<6> {
    let [n, c, h, w] = x.dims();
    x.clone().reshape([g, n / g, f, c / f, h, w])
}

/// `x`: `[N, C, H, W]` → `[N, C + F, H, W]`. `g` must divide `N` and `f` must divide `C`
/// (see [`group_size`]).
pub fn minibatch_stddev(x: Tensor<4>, g: usize, f: usize) -> Tensor<4> {
    let [n, _, h, w] = x.dims();
    let y = grouped(&x, g, f);
    let d = y.clone() - y.mean_dim(0);
    let sigma = (d.square().mean_dim(0) + MBSTD_EPS).sqrt(); // [1, M, F, c, H, W]
    let s = sigma.mean_dims(&[3, 4, 5]); // [1, M, F, 1, 1, 1]
    let m = n / g;
    let s = s
        .reshape([1, m, f, 1, 1])
        .repeat_dim(0, g)
        .reshape([n, f, 1, 1])
        .expand([n, f, h, w]);
    Tensor::cat(vec![x, s], 1)
}

/// Vector–Jacobian product of [`minibatch_stddev`] w.r.t. `x`, as a graph of first-order
/// operations (so it can itself be differentiated, e.g. for R1):
/// `∂s[m,f]/∂x_{g,m,f,c,h,w} = (x − μ) / (G σ · c H W)` (the mean's own term vanishes
/// because `Σ_g (x − μ) = 0`).
///
/// `x`: `[N, C, H, W]`, `dy`: `[N, C + F, H, W]` → `[N, C, H, W]`.
pub fn minibatch_stddev_input_vjp(x: &Tensor<4>, dy: Tensor<4>, g: usize, f: usize) -> Tensor<4> {
    let [n, c, h, w] = x.dims();
    let m = n / g;
    let dx_pass = dy.clone().narrow(1, 0, c);
    let ds = dy
        .narrow(1, c, f)
        .reshape([g, m, f, h * w])
        .sum_dims(&[0, 3])
        .reshape([1, m, f, 1, 1, 1]);
    let y = grouped(x, g, f);
    let d = y.clone() - y.mean_dim(0);
    let sigma = (d.clone().square().mean_dim(0) + MBSTD_EPS).sqrt();
    let scale = ds / ((g * (c / f) * h * w) as f64);
    let dx = d * (scale / sigma);
    dx_pass + dx.reshape([n, c, h, w])
}
