//! Optimisers whose restored states live on the training device.
//!
//! burn 0.22's `ModuleOptimizer::load` (through `load_record`) rebuilds every parameter's state
//! on burn's `Device::default()` and counts on the next step to move it to the parameter's
//! device. Which device that default is depends on the cargo features of the build, not on
//! the run: in a build with the GPU backend it is the GPU. Resuming a CPU run there started the
//! GPU runtime (its driver's warnings on stderr), and the step's move of the states from the
//! GPU back to the CPU is a cross-backend transfer, which burn's dispatch answers with a panic.
//!
//! [`module_optimizer`] wraps an optimiser so that restored states are built on the device the
//! trainer was given. Stepping, moving and flattening states stay the wrapped optimiser's
//! own, so the updates and the checkpoint files are exactly those of the bare optimiser.

use burn::module::ParamGroup;
use burn::optim::{DynOptimizer, DynState, ModuleOptimizer, Optimizer, StateSink, StateSource};
use burn::tensor::Device;
use burn::tensor::kind::BridgeTensor;

/// `optim` for every parameter of a module, restoring saved states on `device` (an autodiff
/// device is fine: states, like gradients, live on its inner device).
pub fn module_optimizer<O: Optimizer>(optim: O, device: &Device) -> ModuleOptimizer {
    let bound = RestoreOn {
        device: device.clone().without_autodiff(),
        inner: optim.clone(),
    };
    // `with_group` needs a fallback group first; the group of all parameters added after it
    // takes precedence for every parameter, so the fallback never steps anything.
    ModuleOptimizer::from(optim).with_group(ParamGroup::all(), bound, None)
}

/// `inner`, with states rebuilt on `device` whatever device the caller names.
struct RestoreOn<O> {
    device: Device,
    inner: O,
}

impl<O: Optimizer> DynOptimizer for RestoreOn<O> {
    fn step_dyn(
        &self,
        rank: usize,
        lr: burn::optim::LearningRate,
        tensor: BridgeTensor,
        grad: BridgeTensor,
        state: Option<DynState>,
    ) -> (BridgeTensor, Option<DynState>) {
        self.inner.step_dyn(rank, lr, tensor, grad, state)
    }

    fn to_device_dyn(&self, state: DynState, device: &Device) -> DynState {
        self.inner.to_device_dyn(state, device)
    }

    fn state_flatten(&self, prefix: &str, state: &DynState, out: &mut StateSink) {
        self.inner.state_flatten(prefix, state, out)
    }

    fn state_unflatten(
        &self,
        rank: usize,
        prefix: &str,
        src: &mut StateSource,
        _requested: &Device,
    ) -> Option<DynState> {
        self.inner.state_unflatten(rank, prefix, src, &self.device)
    }
}
