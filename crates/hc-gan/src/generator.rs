//! The StyleGAN2 generator: mapping network + synthesis network, with style mixing.

use burn::module::Module;
use burn::tensor::{Device, Tensor};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use crate::config::GeneratorConfig;
use crate::error::Result;
use crate::layers::NoiseMode;
use crate::mapping::{MappingNetwork, broadcast};
use crate::synthesis::SynthesisNetwork;

#[derive(Module, Debug)]
pub struct Generator {
    pub mapping: MappingNetwork,
    pub synthesis: SynthesisNetwork,
}

impl Generator {
    /// A freshly initialised generator; all weights are drawn from `seed` on the host, so the
    /// same seed gives the same network on every device.
    pub fn new(config: &GeneratorConfig, seed: u64, device: &Device) -> Result<Self> {
        config.validate()?;
        let mut rng = StdRng::seed_from_u64(seed);
        let synthesis = SynthesisNetwork::new(config, &mut rng, device);
        let mapping = MappingNetwork::new(config, &mut rng, device);
        Ok(Generator { mapping, synthesis })
    }

    pub fn num_ws(&self) -> usize {
        self.synthesis.num_ws
    }

    pub fn z_dim(&self) -> usize {
        self.mapping.z_dim
    }

    /// Images from latents with truncation `psi` (1 = none) on all `ws`.
    /// `z`: `[B, z_dim]` → `[B, C, R, R]`.
    pub fn forward(&self, z: Tensor<2>, psi: f64, noise: NoiseMode, rng: &mut StdRng) -> Tensor<4> {
        let ws = self.mapping.forward_ws(z, psi, None);
        self.synthesis.forward(ws, noise, rng)
    }

    /// Training-time `ws` with style-mixing regularisation (Karras et al. 2019, §3.1): with
    /// probability `mixing_prob`, the `ws` from a cut-off `c ∈ [1, num_ws)` on come from a
    /// second latent `z2`. Returns `ws` `[B, num_ws, w_dim]` and the un-broadcast `w` of `z`
    /// (for the `w_avg` update).
    pub fn mixed_ws(
        &self,
        z: Tensor<2>,
        z2: Tensor<2>,
        mixing_prob: f64,
        rng: &mut StdRng,
    ) -> (Tensor<3>, Tensor<2>) {
        let n = self.num_ws();
        let w = self.mapping.forward(z);
        let ws = broadcast(w.clone(), n);
        let cutoff = rng.random_range(1..n.max(2));
        let mix = rng.random::<f64>() < mixing_prob;
        if !mix || n < 2 {
            return (ws, w);
        }
        let w2 = broadcast(self.mapping.forward(z2), n);
        let ws = Tensor::cat(
            vec![ws.narrow(1, 0, cutoff), w2.narrow(1, cutoff, n - cutoff)],
            1,
        );
        (ws, w)
    }
}
