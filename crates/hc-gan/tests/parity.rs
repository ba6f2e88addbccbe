//! Architecture parity with the PyTorch reference network, whose per-block parameter counts
//! are in `tests/data/stylegan2_params.json`: every trainable
//! tensor of G and D has the reference's name and element count, and the totals agree.

use std::collections::BTreeMap;

use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::{Device, Tensor};
use hc_gan::{Discriminator, DiscriminatorConfig, Generator, GeneratorConfig};

/// Collects `dotted.path → numel` of every float parameter.
#[derive(Default)]
struct Table {
    path: Vec<String>,
    params: BTreeMap<String, usize>,
}

impl ModuleVisitor for Table {
    fn enter_module(&mut self, name: &str, _container_type: &str) {
        self.path.push(name.to_string());
    }
    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.pop();
    }
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let n = param.val().shape().num_elements();
        self.params.insert(self.path.join("."), n);
    }
}

fn table<M: Module>(m: &M) -> BTreeMap<String, usize> {
    let mut t = Table::default();
    m.visit(&mut t);
    t.params
}

fn reference(section: &str) -> BTreeMap<String, usize> {
    let text = include_str!("data/stylegan2_params.json");
    let json: serde_json::Value = serde_json::from_str(text).unwrap();
    json[section]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            (
                p["name"].as_str().unwrap().to_string(),
                p["numel"].as_u64().unwrap() as usize,
            )
        })
        .collect()
}

#[test]
fn generator_parameters_match_the_pytorch_reference() {
    let device = Device::flex();
    let g = Generator::new(&GeneratorConfig::benchmark(), 0, &device).unwrap();
    let ours: BTreeMap<String, usize> = table(&g)
        .into_iter()
        // Buffers (not trainable in the reference): the running w average and fixed noise.
        .filter(|(k, _)| !k.ends_with("w_avg") && !k.ends_with("noise_const"))
        .map(|(k, v)| (k.replace("const_input", "const"), v))
        .collect();
    let theirs = reference("G");
    assert_eq!(ours, theirs);
    assert_eq!(ours.values().sum::<usize>(), 4_758_862);
    let mapping: usize = ours
        .iter()
        .filter(|(k, _)| k.starts_with("mapping."))
        .map(|(_, v)| v)
        .sum();
    assert_eq!(mapping, 526_336);
    assert_eq!(g.num_ws(), 10);
}

#[test]
fn discriminator_parameters_match_the_pytorch_reference() {
    let device = Device::flex();
    let d = Discriminator::new(&DiscriminatorConfig::benchmark(), 0, &device).unwrap();
    let ours = table(&d);
    let theirs = reference("D");
    assert_eq!(ours, theirs);
    assert_eq!(ours.values().sum::<usize>(), 4_727_489);
}

#[test]
fn invalid_configs_are_refused() {
    let device = Device::flex();
    let bad = GeneratorConfig::benchmark().with_resolution(48);
    assert!(Generator::new(&bad, 0, &device).is_err());
    let bad = DiscriminatorConfig::benchmark().with_resolution(2048);
    assert!(Discriminator::new(&bad, 0, &device).is_err());
}
