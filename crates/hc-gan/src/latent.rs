//! Latent-space helpers for sampling: W interpolation, Z spherical interpolation, and
//! synthesis from given latents (HeadCraft Fig. 4: interpolations and nearest samples).

use burn::tensor::{Device, Tensor};

use crate::error::{GanError, Result};
use crate::generator::Generator;
use crate::layers::NoiseMode;
use crate::mapping::broadcast;
use crate::rng::{step_rng, tensor_from_f64, to_f64_vec};

/// `(1 − t)·a + t·b` elementwise (interpolation in W, where StyleGAN's latent space is
/// close to linear; Karras et al. 2019 §4).
pub fn lerp(a: &[f64], b: &[f64], t: f64) -> Vec<f64> {
    a.iter().zip(b).map(|(a, b)| a + t * (b - a)).collect()
}

/// Spherical interpolation `sin((1−t)Ω)/sin Ω · a + sin(tΩ)/sin Ω · b` with
/// `cos Ω = â·b̂` (Shoemake 1985), the path Gaussian latents of similar norm keep to;
/// falls back to [`lerp`] when the two are (anti)parallel within 1e-7.
pub fn slerp(a: &[f64], b: &[f64], t: f64) -> Vec<f64> {
    let na = a.iter().map(|x| x * x).sum::<f64>().sqrt();
    let nb = b.iter().map(|x| x * x).sum::<f64>().sqrt();
    if na == 0.0 || nb == 0.0 {
        return lerp(a, b, t);
    }
    let cos = (a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>() / (na * nb)).clamp(-1.0, 1.0);
    let omega = cos.acos();
    let s = omega.sin();
    if s.abs() < 1e-7 {
        return lerp(a, b, t);
    }
    let (wa, wb) = (((1.0 - t) * omega).sin() / s, (t * omega).sin() / s);
    a.iter().zip(b).map(|(x, y)| wa * x + wb * y).collect()
}

/// `count` latents `z ~ N(0, I)` `[count][z_dim]` drawn from `seed` exactly as
/// [`crate::train::generate`] draws them (so sample `i` here is map `i` there).
pub fn draw_latents(g: &Generator, count: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = step_rng(seed, u64::MAX, 0);
    let z = crate::rng::normal_vec(&mut rng, count * g.z_dim());
    z.chunks(g.z_dim()).map(<[f64]>::to_vec).collect()
}

/// `w` of each latent (mapping network, no truncation): `[N][z_dim]` → `[N][w_dim]`.
pub fn map_latents(g: &Generator, zs: &[Vec<f64>], device: &Device) -> Result<Vec<Vec<f64>>> {
    let z = stack(zs, g.z_dim(), device)?;
    let w = g.mapping.forward(z);
    let d = w.dims()[1];
    Ok(to_f64_vec(w)?.chunks(d).map(<[f64]>::to_vec).collect())
}

/// Maps from `w` latents, truncated toward `w_avg` with `psi`, constant noise:
/// `[N][w_dim]` → `[N][C·R·R]` (normalised units).
pub fn synthesize_w(
    g: &Generator,
    ws: &[Vec<f64>],
    psi: f64,
    device: &Device,
) -> Result<Vec<Vec<f64>>> {
    let w_dim = g.mapping.w_dim;
    let w = stack(ws, w_dim, device)?;
    let ws = g.mapping.truncate(broadcast(w, g.num_ws()), psi, None);
    let mut rng = step_rng(0, u64::MAX, 1);
    let maps = g.synthesis.forward(ws, NoiseMode::Const, &mut rng);
    let [_, c, h, w] = maps.dims();
    Ok(to_f64_vec(maps)?
        .chunks(c * h * w)
        .map(<[f64]>::to_vec)
        .collect())
}

fn stack(rows: &[Vec<f64>], width: usize, device: &Device) -> Result<Tensor<2>> {
    if rows.is_empty() {
        return Err(GanError::Shape("no latents given".into()));
    }
    if let Some(r) = rows.iter().find(|r| r.len() != width) {
        return Err(GanError::Shape(format!(
            "latent of width {} where the generator takes {width}",
            r.len()
        )));
    }
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    Ok(tensor_from_f64(flat, [rows.len(), width], device))
}

/// Index and distance of the map in `dataset` nearest to `query` by L2 over the
/// channels `channels` (HeadCraft Fig. 4 compares the scalp: channels 3..6 of the
/// 6-channel layout). Maps are `[C·H·W]` of one shape; `hw = H·W`.
pub fn nearest_by_l2(
    query: &[f64],
    dataset: &[Vec<f64>],
    hw: usize,
    channels: std::ops::Range<usize>,
) -> Result<(usize, f64)> {
    let span = channels.start * hw..channels.end * hw;
    if span.end > query.len() || dataset.iter().any(|m| m.len() != query.len()) {
        return Err(GanError::Shape(format!(
            "nearest: channels {channels:?} of {}-value maps, or maps of different sizes",
            query.len()
        )));
    }
    dataset
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let d = m[span.clone()]
                .iter()
                .zip(&query[span.clone()])
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                .sqrt();
            (i, d)
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .ok_or_else(|| GanError::Shape("nearest: empty dataset".into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slerp_keeps_unit_norm_and_hits_the_ends() {
        let a = [1.0, 0.0, 0.0];
        let b = [0.0, 1.0, 0.0];
        let m = slerp(&a, &b, 0.5);
        let n: f64 = m.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!((n - 1.0).abs() < 1e-12);
        assert!((m[0] - m[1]).abs() < 1e-12);
        assert_eq!(slerp(&a, &b, 0.0), a.to_vec());
        assert!(
            slerp(&a, &b, 1.0)
                .iter()
                .zip(b)
                .all(|(x, y)| (x - y).abs() < 1e-12)
        );
        assert_eq!(lerp(&a, &b, 0.25), vec![0.75, 0.25, 0.0]);
        assert_eq!(slerp(&a, &a, 0.3), a.to_vec());
    }

    #[test]
    fn nearest_compares_only_the_chosen_channels() {
        let q = vec![0.0, 0.0, 1.0, 1.0];
        let data = vec![vec![0.0, 0.0, 5.0, 5.0], vec![9.0, 9.0, 1.0, 1.5]];
        let (i, d) = nearest_by_l2(&q, &data, 2, 1..2).unwrap();
        assert_eq!(i, 1);
        assert!((d - 0.5).abs() < 1e-12);
        assert!(nearest_by_l2(&q, &data, 2, 1..3).is_err());
    }
}
