//! `clamp(gain · lrelu(x), ±c)` as one autodiff operation (the activation half of
//! stylegan2-ada's fused `bias_act`).
//!
//! `y = clamp(g · (x < 0 ? 0.2·x : x), −c, c)`, `∂y/∂x = g · (x < 0 ? 0.2 : 1) · [|g · lrelu(x)| < c]`.
//! At the kink `x = 0` the derivative is that of the identity branch, `g` (burn's `leaky_relu`
//! convention: its autodiff masks `x < 0`), as in every hand-written leaky-ReLU mask
//! ([`super::act::lrelu_slope_mask`]).
//!
//! Why an operation of our own: burn composes leaky ReLU from `lower_elem`, `mul_scalar` and
//! `mask_where`, and the gain and clamp are two more operations, each a pass over the tensor
//! forward and again backward (plus a boolean mask tensor). On flex this is one pass each way:
//! forward + backward on `[8, 64, 64, 64]` 39.4–40.0 → 10.5–12.2 ms, on `[8, 256, 16, 16]`
//! 9.7–9.8 → 3.2–3.6 ms (release, 2 threads, medians of 21, two rounds in one process).
//! The backward pass is first-order (the exact R1 and path-length terms differentiate
//! hand-written VJP graphs that use [`super::act::lrelu_slope_mask`] instead).
//!
//! Registered as a burn backend extension for flex, with and without autodiff; other backends
//! (and dtypes other than f32 / f64) take the composition of burn operations.

use burn::backend::tensor::FloatTensor;
use burn::backend::{Backend, Flex, TensorMetadata, backend_extension};
use burn::tensor::{DType, Tensor, TensorData};
use burn_autodiff::Autodiff;
use burn_autodiff::checkpoint::base::Checkpointer;
use burn_autodiff::checkpoint::strategy::CheckpointStrategy;
use burn_autodiff::grads::Gradients;
use burn_autodiff::ops::{Backward, Ops, OpsKind, unary};
use burn_flex::FlexTensor;
use rayon::prelude::*;

use super::act::LRELU_SLOPE;
use super::on_flex;
use super::shape::{self, or_panic};
#[cfg(doc)]
use crate::error::KernelShapeError;

/// The operation name in shape errors.
const OP: &str = "scaled_leaky_relu";

/// The activation and its input gradient as backend operations. `clamp = ∞` does not clamp.
#[backend_extension(Flex, Autodiff)]
pub trait ScaledLeakyReluOps: Backend {
    /// `clamp(gain · lrelu(x), ±clamp)`, any shape.
    fn scaled_leaky_relu(x: FloatTensor<Self>, gain: f64, clamp: f64) -> FloatTensor<Self> {
        composed_forward::<Self>(x, gain, clamp)
    }

    /// `grad · ∂y/∂x` for the input `x` of [`Self::scaled_leaky_relu`].
    fn scaled_leaky_relu_backward(
        x: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        gain: f64,
        clamp: f64,
    ) -> FloatTensor<Self> {
        composed_backward::<Self>(x, grad, gain, clamp)
    }
}

/// The forward pass as burn operations.
fn composed_forward<B: Backend>(x: FloatTensor<B>, gain: f64, clamp: f64) -> FloatTensor<B> {
    let y = B::float_mul_scalar(B::leaky_relu(x, LRELU_SLOPE.into()), gain.into());
    if clamp.is_finite() {
        B::float_clamp(y, (-clamp).into(), clamp.into())
    } else {
        y
    }
}

/// The backward pass as burn operations.
fn composed_backward<B: Backend>(
    x: FloatTensor<B>,
    grad: FloatTensor<B>,
    gain: f64,
    clamp: f64,
) -> FloatTensor<B> {
    let bool_dtype = burn::backend::get_or_init_device_settings::<B>(&x.device()).bool_dtype;
    let negative = B::float_lower_elem(x.clone(), 0f32.into(), bool_dtype);
    let ones = B::float_ones(x.shape(), &x.device(), x.dtype().into());
    let slope = B::float_mask_fill(ones, negative, LRELU_SLOPE.into());
    let mut d = B::float_mul_scalar(slope, gain.into());
    if clamp.is_finite() {
        let v = composed_forward::<B>(x, gain, f64::INFINITY);
        let clipped = B::float_greater_equal_elem(B::float_abs(v), clamp.into(), bool_dtype);
        d = B::float_mask_fill(d, clipped, 0f32.into());
    }
    B::float_mul(grad, d)
}

/// f32 and f64, where flex runs the fused loops (in the tensor's own precision, so the
/// loops vectorise).
trait Scalar:
    burn::tensor::Element
    + bytemuck::Pod
    + PartialOrd
    + std::ops::Mul<Output = Self>
    + std::ops::Neg<Output = Self>
    + Send
    + Sync
{
    const ZERO: Self;
    fn from_f64(v: f64) -> Self;
    fn abs(self) -> Self;
}
impl Scalar for f32 {
    const ZERO: Self = 0.0;
    fn from_f64(v: f64) -> Self {
        v as f32
    }
    fn abs(self) -> Self {
        f32::abs(self)
    }
}
impl Scalar for f64 {
    const ZERO: Self = 0.0;
    fn from_f64(v: f64) -> Self {
        v
    }
    fn abs(self) -> Self {
        f64::abs(self)
    }
}

/// Elements per rayon task: below this a pass is not worth splitting.
const MIN_CHUNK: usize = 1 << 14;

/// The constants of one activation in the tensor's precision. Products are formed in the
/// order of burn's composition (leaky ReLU, then gain; backward `(g · gain) · 0.2`), so the
/// results are bitwise those of burn's operations.
#[derive(Clone, Copy)]
struct Constants<T> {
    slope: T,
    gain: T,
    clamp: T,
}

impl<T: Scalar> Constants<T> {
    fn new(gain: f64, clamp: f64) -> Self {
        Constants {
            slope: T::from_f64(LRELU_SLOPE),
            gain: T::from_f64(gain),
            clamp: T::from_f64(clamp),
        }
    }

    /// `gain · lrelu(v)`, unclamped.
    fn scaled(self, v: T) -> T {
        if v < T::ZERO {
            v * self.slope * self.gain
        } else {
            v * self.gain
        }
    }

    fn forward(self, v: T) -> T {
        let y = self.scaled(v);
        if y > self.clamp {
            self.clamp
        } else if y < -self.clamp {
            -self.clamp
        } else {
            y
        }
    }

    fn backward(self, v: T, g: T) -> T {
        if self.scaled(v).abs() >= self.clamp {
            T::ZERO
        } else if v < T::ZERO {
            g * self.gain * self.slope
        } else {
            g * self.gain
        }
    }
}

/// The forward pass over contiguous storage, in parallel.
fn forward_loop<T: Scalar>(x: &FlexTensor, c: Constants<T>) -> FlexTensor {
    let x = x.to_contiguous();
    let xs: &[T] = x.storage();
    let out: Vec<T> = xs
        .par_iter()
        .with_min_len(MIN_CHUNK)
        .map(|&v| c.forward(v))
        .collect();
    FlexTensor::from_data(TensorData::new(out, x.shape()))
}

/// The backward pass over contiguous storage, in parallel.
fn backward_loop<T: Scalar>(x: &FlexTensor, grad: &FlexTensor, c: Constants<T>) -> FlexTensor {
    let (x, grad) = (x.to_contiguous(), grad.to_contiguous());
    let (xs, gs): (&[T], &[T]) = (x.storage(), grad.storage());
    let out: Vec<T> = xs
        .par_iter()
        .zip(gs.par_iter())
        .with_min_len(MIN_CHUNK)
        .map(|(&v, &g)| c.backward(v, g))
        .collect();
    FlexTensor::from_data(TensorData::new(out, x.shape()))
}

impl ScaledLeakyReluOps for Flex {
    fn scaled_leaky_relu(x: FlexTensor, gain: f64, clamp: f64) -> FlexTensor {
        match x.dtype() {
            DType::F32 => forward_loop::<f32>(&x, Constants::new(gain, clamp)),
            DType::F64 => forward_loop::<f64>(&x, Constants::new(gain, clamp)),
            _ => composed_forward::<Flex>(x, gain, clamp),
        }
    }

    /// Panics with the [`KernelShapeError`] message where `grad`'s shape or dtype is not
    /// `x`'s (the loop pairs their elements).
    fn scaled_leaky_relu_backward(
        x: FlexTensor,
        grad: FlexTensor,
        gain: f64,
        clamp: f64,
    ) -> FlexTensor {
        or_panic(shape::same_shape(OP, "gradient", &grad.shape(), &x.shape()));
        or_panic(shape::same_dtype(OP, "gradient", grad.dtype(), x.dtype()));
        match x.dtype() {
            DType::F32 => backward_loop::<f32>(&x, &grad, Constants::new(gain, clamp)),
            DType::F64 => backward_loop::<f64>(&x, &grad, Constants::new(gain, clamp)),
            _ => composed_backward::<Flex>(x, grad, gain, clamp),
        }
    }
}

impl<B: Backend + ScaledLeakyReluOps, C: CheckpointStrategy> ScaledLeakyReluOps for Autodiff<B, C> {
    fn scaled_leaky_relu(x: FloatTensor<Self>, gain: f64, clamp: f64) -> FloatTensor<Self> {
        #[derive(Debug)]
        struct ScaledLeakyReluBackward;

        impl<B: Backend + ScaledLeakyReluOps> Backward<B, 1> for ScaledLeakyReluBackward {
            /// The input, gain and clamp.
            type State = (FloatTensor<B>, f64, f64);

            fn backward(
                self,
                ops: Ops<Self::State, 1>,
                grads: &mut Gradients,
                _checkpointer: &mut Checkpointer,
            ) {
                let (x, gain, clamp) = ops.state;
                unary::<B, _>(ops.parents, ops.node, grads, |g| {
                    B::scaled_leaky_relu_backward(x, g, gain, clamp)
                });
            }
        }

        let node = x.node();
        let x = x.into_primitive();
        let y = B::scaled_leaky_relu(x.clone(), gain, clamp);
        match ScaledLeakyReluBackward
            .prepare::<C>([node])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => prep.finish((x, gain, clamp), y),
            OpsKind::UnTracked(prep) => prep.finish(y),
        }
    }
}

/// `clamp(gain · lrelu(x), ±clamp)` with slope [`LRELU_SLOPE`]; `clamp = None` (or non-finite)
/// does not clamp, `gain > 0`. One operation each way on flex (module doc), burn's
/// composition elsewhere.
pub fn scaled_leaky_relu<const D: usize>(x: Tensor<D>, gain: f64, clamp: Option<f64>) -> Tensor<D> {
    let clamp = clamp.filter(|c| c.is_finite()).unwrap_or(f64::INFINITY);
    if !on_flex(&x) {
        let y = burn::tensor::activation::leaky_relu(x, LRELU_SLOPE) * gain;
        return if clamp.is_finite() {
            y.clamp(-clamp, clamp)
        } else {
            y
        };
    }
    let y = <burn::backend::Dispatch as ScaledLeakyReluOps>::scaled_leaky_relu(
        x.into_dispatch(),
        gain,
        clamp,
    );
    Tensor::from_dispatch(y)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::KernelShapeError;
    use proptest::prelude::*;

    fn flex<T: Scalar>(v: Vec<T>) -> FlexTensor {
        let n = v.len();
        FlexTensor::from_data(TensorData::new(v, [n]))
    }

    fn values(t: &FlexTensor) -> Vec<f64> {
        let t = t.to_contiguous();
        match t.dtype() {
            DType::F32 => t.storage::<f32>().iter().map(|&v| v.into()).collect(),
            _ => t.storage::<f64>().to_vec(),
        }
    }

    /// At exactly `x = ±0` both fused loops and burn's composition take the identity branch:
    /// `y = g·x`, `∂y/∂x = g` (burn's `leaky_relu` masks `x < 0`); just below 0 the slope is
    /// 0.2, and with a clamp the gradient is 0 where the output clips.
    #[test]
    fn the_subgradient_at_zero_is_the_identity_branch() {
        let x = vec![-1.0, -1e-300, -0.0, 0.0, 1e-300, 3.0];
        let gain = 1.5;
        let expected_grad = [0.2 * gain, 0.2 * gain, gain, gain, gain, 0.0];
        let clamp = 2.0;
        let grad = || flex(vec![1.0f64; 6]);
        let fused = Flex::scaled_leaky_relu_backward(flex(x.clone()), grad(), gain, clamp);
        let composed = composed_backward::<Flex>(flex(x.clone()), grad(), gain, clamp);
        for (g, e) in values(&fused).iter().zip(&expected_grad) {
            assert_eq!(g, e, "fused");
        }
        for (g, e) in values(&composed).iter().zip(&expected_grad) {
            assert_eq!(g, e, "burn's composition");
        }
        let x32: Vec<f32> = vec![-0.0, 0.0];
        let fused32 =
            Flex::scaled_leaky_relu_backward(flex(x32), flex(vec![1.0f32; 2]), 1.0, clamp);
        assert_eq!(values(&fused32), [1.0, 1.0]);
        let y = Flex::scaled_leaky_relu(flex(x.clone()), gain, f64::INFINITY);
        let y_burn = composed_forward::<Flex>(flex(x), gain, f64::INFINITY);
        assert_eq!(values(&y), values(&y_burn));
    }

    /// A gradient of another shape or dtype than the input is refused before the loop pairs
    /// their elements.
    #[test]
    fn mismatched_gradients_panic() {
        let message = |f: fn() -> FlexTensor| {
            let panic = std::panic::catch_unwind(f).expect_err("a panic");
            panic.downcast_ref::<String>().cloned().unwrap_or_default()
        };
        let shorter = message(|| {
            Flex::scaled_leaky_relu_backward(flex(vec![1.0f64; 6]), flex(vec![1.0; 5]), 1.0, 2.0)
        });
        let expected = KernelShapeError::Shape {
            op: OP,
            argument: "gradient",
            got: vec![5],
            expected: vec![6],
        };
        assert_eq!(shorter, expected.to_string());
        let other_dtype = message(|| {
            Flex::scaled_leaky_relu_backward(flex(vec![1.0f64; 2]), flex(vec![1.0f32; 2]), 1.0, 2.0)
        });
        assert!(other_dtype.contains("dtype"), "{other_dtype}");
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 32,
            rng_seed: proptest::test_runner::RngSeed::Fixed(0x4c52_4c55),
            failure_persistence: None,
            ..ProptestConfig::default()
        })]

        /// In f32 (the training path) both passes are within 4 roundings of the f64 definition
        /// `clamp(g·lrelu(x), ±c)` on the same (f32) inputs: the slope, the gain and the clamp
        /// are rounded to f32 and each output takes at most two products (`γ₄` relative).
        /// Inputs whose scaled value lies within that bound of the clamp are skipped: the two
        /// precisions may disagree on which side of it they lie.
        #[test]
        fn f32_passes_are_within_their_rounding_bound(
            seed in 0u64..1000, n in 1usize..2000, gain in 0.5f64..2.0,
            clamp in proptest::option::of(0.5f64..2.0),
        ) {
            use rand::{Rng, SeedableRng};
            let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
            let x: Vec<f32> = (0..n).map(|_| rng.random_range(-3.0f32..3.0)).collect();
            let g: Vec<f32> = (0..n).map(|_| rng.random_range(-1.0f32..1.0)).collect();
            let c = clamp.unwrap_or(f64::INFINITY);
            let y = values(&Flex::scaled_leaky_relu(flex(x.clone()), gain, c));
            let dx = values(&Flex::scaled_leaky_relu_backward(flex(x.clone()), flex(g.clone()), gain, c));
            let u = f64::from(f32::EPSILON) / 2.0;
            let gamma4 = 4.0 * u / (1.0 - 4.0 * u);
            for (idx, (&xi, &gi)) in x.iter().zip(&g).enumerate() {
                let (xi, gi) = (f64::from(xi), f64::from(gi));
                let slope = if xi < 0.0 { LRELU_SLOPE } else { 1.0 };
                let scaled = gain * slope * xi;
                if c.is_finite() && (scaled.abs() - c).abs() <= 2.0 * gamma4 * c {
                    continue;
                }
                let (y_exact, d_exact) = if scaled.abs() >= c {
                    (c.copysign(scaled), 0.0)
                } else {
                    (scaled, gi * gain * slope)
                };
                prop_assert!((y[idx] - y_exact).abs() <= gamma4 * y_exact.abs(), "{} vs {y_exact}", y[idx]);
                prop_assert!((dx[idx] - d_exact).abs() <= gamma4 * d_exact.abs(), "{} vs {d_exact}", dx[idx]);
            }
        }
    }
}
