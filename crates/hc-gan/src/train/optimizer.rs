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

use std::collections::HashMap;
use std::path::Path;

use burn::module::{Module, ModuleVisitor, Param, ParamGroup};
use burn::optim::{DynOptimizer, DynState, ModuleOptimizer, Optimizer, StateSink, StateSource};
use burn::tensor::kind::BridgeTensor;
use burn::tensor::{DType, Device, Shape, Tensor};

use crate::error::{GanError, Result};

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

/// `optim` with the states of the optimiser record at `path` (burnpack, as
/// `ModuleOptimizer::save` writes it) for the parameters of `module`, after checking the
/// record against them: burn's loader takes the record on trust and panics on a state
/// tensor without a parameter id, and a state of another rank or shape than its parameter
/// would fail only inside a later step. Every state tensor must name a parameter of
/// `module` (by its id and by its name's `ID.` prefix, which is what burn files it under)
/// and have its shape and dtype and a byte length that fits them; every
/// per-parameter scalar must name a parameter of `module` and a rank scalar must be its
/// rank. Errors name the file.
pub fn load_module_optimizer<M: Module>(
    optim: ModuleOptimizer,
    module: &M,
    path: &Path,
) -> Result<ModuleOptimizer> {
    let bad = |reason: String| GanError::format(path, format!("optimiser state: {reason}"));
    let params = parameter_shapes(module);
    let reader = burn_pack::Reader::from_file(path).map_err(|e| bad(e.to_string()))?;
    for (key, value) in reader.scalars() {
        let Some((id, leaf)) = key.split_once('.') else {
            continue;
        };
        let Ok(id) = id.parse::<u64>() else {
            continue;
        };
        let (shape, _) = params
            .get(&id)
            .ok_or_else(|| bad(format!("`{key}` names no parameter of the network")))?;
        if leaf == "__rank" && usize::try_from(*value).ok() != Some(shape.num_dims()) {
            return Err(bad(format!(
                "`{key}` is {value:?}, the parameter has rank {}",
                shape.num_dims()
            )));
        }
    }
    for tensor in reader.into_tensors().map_err(|e| bad(e.to_string()))? {
        let (name, dtype, shape, id, bytes) =
            tensor.into_parts().map_err(|e| bad(e.to_string()))?;
        let id = id.ok_or_else(|| bad(format!("tensor `{name}` names no parameter")))?;
        // burn files a state tensor under the parameter its name starts with, not under its
        // id: both must be the same parameter.
        if name.split_once('.').map(|(prefix, _)| prefix) != Some(id.to_string().as_str()) {
            return Err(bad(format!(
                "tensor `{name}` is filed under parameter {id}"
            )));
        }
        let (want, want_dtype) = params.get(&id).ok_or_else(|| {
            bad(format!(
                "tensor `{name}` is for no parameter of the network"
            ))
        })?;
        if &shape != want || dtype != *want_dtype {
            return Err(bad(format!(
                "tensor `{name}` is {dtype:?} {:?}, its parameter {want_dtype:?} {:?}",
                shape.to_vec(),
                want.to_vec()
            )));
        }
        if Some(bytes.len()) != shape.num_elements().checked_mul(dtype.size()) {
            return Err(bad(format!(
                "tensor `{name}` holds {} bytes for {:?} {dtype:?}",
                bytes.len(),
                shape.to_vec()
            )));
        }
    }
    optim.load(path).map_err(|e| bad(e.to_string()))
}

/// Every float parameter of `module`: its id → (shape, dtype).
fn parameter_shapes<M: Module>(module: &M) -> HashMap<u64, (Shape, DType)> {
    struct Shapes(HashMap<u64, (Shape, DType)>);
    impl ModuleVisitor for Shapes {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            let t = param.val();
            self.0.insert(param.id.val(), (t.shape(), t.dtype()));
        }
    }
    let mut v = Shapes(HashMap::new());
    module.visit(&mut v);
    v.0
}
