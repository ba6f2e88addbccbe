//! Host-side random numbers uploaded as tensors.
//!
//! Every random draw of the GAN (initialisation, latents, noise inputs, style-mixing cut-offs)
//! comes from a seeded [`StdRng`] on the host, not from the device's global generator: the
//! streams are then a function of (seed, step) alone, independent of other threads and of the
//! backend, which is what makes a resumed run repeat the uninterrupted one.

use burn::tensor::{Device, Tensor, TensorData};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;

/// A generator for draw `stream` of step `step` of a run seeded with `seed` (SplitMix-style
/// mixing so that neighbouring steps get unrelated streams).
pub fn step_rng(seed: u64, step: u64, stream: u64) -> StdRng {
    let mut x = seed
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(step.wrapping_mul(0xBF58_476D_1CE4_E5B9))
        .wrapping_add(stream.wrapping_mul(0x94D0_49BB_1331_11EB));
    x ^= x >> 31;
    StdRng::seed_from_u64(x)
}

/// One standard normal sample (`rand_distr`'s ziggurat).
pub fn standard_normal(rng: &mut StdRng) -> f64 {
    rng.sample(StandardNormal)
}

/// `n` standard normal samples.
pub fn normal_vec(rng: &mut StdRng, n: usize) -> Vec<f64> {
    rng.sample_iter(StandardNormal).take(n).collect()
}

/// A float tensor of `shape` from row-major `values`, in the device's default float dtype
/// (f64 values are converted, never silently truncated to f32 on an f64 device).
pub fn tensor_from_f64<const D: usize>(
    values: Vec<f64>,
    shape: [usize; D],
    device: &Device,
) -> Tensor<D> {
    let dtype = hc_geom::backend::default_float_dtype(device);
    Tensor::from_data(TensorData::new(values, shape), (device, dtype))
}

/// A `[shape]` tensor of standard normal samples.
pub fn normal_tensor<const D: usize>(
    rng: &mut StdRng,
    shape: [usize; D],
    device: &Device,
) -> Tensor<D> {
    let n = shape.iter().product();
    tensor_from_f64(normal_vec(rng, n), shape, device)
}

/// Flat f64 values of a float tensor (any float dtype).
pub fn to_f64_vec<const D: usize>(t: Tensor<D>) -> crate::Result<Vec<f64>> {
    t.into_data()
        .try_into_vec_as::<f64>()
        .map_err(|e| crate::GanError::Shape(format!("tensor readback failed: {e:?}")))
}
