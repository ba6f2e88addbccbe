//! Exponential moving average of the generator's weights (Karras et al. 2018, §4.2
//! "G_ema"): `θ_ema ← β θ_ema + (1 − β) θ` per step; buffers (`w_avg`, fixed noise) are copied.

use std::collections::HashMap;

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::tensor::Tensor;

/// Flattened, detached parameter values by dotted module path.
#[derive(Default)]
struct Collect {
    path: Vec<String>,
    values: HashMap<String, Tensor<1>>,
}

impl ModuleVisitor for Collect {
    fn enter_module(&mut self, name: &str, _: &str) {
        self.path.push(name.to_string());
    }
    fn exit_module(&mut self, _: &str, _: &str) {
        self.path.pop();
    }
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let t = param.val().detach();
        let n = t.shape().num_elements();
        self.values.insert(self.path.join("."), t.reshape([n]));
    }
}

struct Lerp {
    path: Vec<String>,
    source: HashMap<String, Tensor<1>>,
    decay: f64,
}

impl ModuleMapper for Lerp {
    fn enter_module(&mut self, name: &str, _: &str) {
        self.path.push(name.to_string());
    }
    fn exit_module(&mut self, _: &str, _: &str) {
        self.path.pop();
    }
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let key = self.path.join(".");
        let Some(src) = self.source.remove(&key) else {
            return param;
        };
        let is_buffer = key.ends_with("w_avg") || key.ends_with("noise_const");
        let decay = self.decay;
        param.map(|t| {
            let src = src.reshape(t.dims());
            if is_buffer {
                src
            } else {
                (t.detach() * decay + src * (1.0 - decay)).detach()
            }
        })
    }
}

/// `ema ← decay · ema + (1 − decay) · model`, matching parameters by module path.
pub fn update_ema<M: Module>(ema: M, model: &M, decay: f64) -> M {
    let mut c = Collect::default();
    model.visit(&mut c);
    let mut lerp = Lerp {
        path: Vec::new(),
        source: c.values,
        decay,
    };
    ema.map(&mut lerp)
}
