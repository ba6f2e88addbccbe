//! # hc-gan
//!
//! StyleGAN2 (Karras et al. 2020, "Analyzing and Improving the Image Quality of StyleGAN") on
//! burn, configured as the generator HeadCraft trained on UV displacement maps
//! (Sevastopolsky et al. 2025, §3.2), and the PCA baseline every comparison reports.
//!
//! - [`generator::Generator`] = [`mapping::MappingNetwork`] + [`synthesis::SynthesisNetwork`]
//! - [`discriminator::Discriminator`] with a hand-written, differentiable input gradient
//!   for the exact R1 penalty ([`r1`]); path-length regularisation of G ([`pl`])
//! - losses ([`loss`]), training ([`train`]), data ([`dataset`]), baseline ([`pca`])
//!
//! Library code takes a `&Device`; nothing names a backend.
//!
//! What `headcraft train` / `headcraft generate` call:
//! - [`train::train`]`(config, data_dir, run_dir, resume, &device, |p: &Progress| …)` trains
//!   (or continues, with `resume`) a run until `config.kimg`, writing `config.json`,
//!   `normalization.json`, checkpoints and sample grids into `run_dir`;
//! - [`train::generate`]`(run_dir, count, psi, seed, &device)` samples the EMA generator and
//!   denormalises; [`train::write_maps`] writes the `.npy` maps and a preview PNG;
//! - [`pca::Pca`] fits / samples / saves the baseline on the same [`dataset::MapDataset`].

pub mod checkpoint;
pub mod config;
pub mod dataset;
pub mod discriminator;
pub mod error;
pub mod generator;
pub mod latent;
pub mod layers;
pub mod loss;
pub mod mapping;
pub mod metrics;
pub mod pca;
pub mod pl;
pub mod r1;
pub mod rng;
pub mod synthesis;
pub mod train;

pub use config::{DiscriminatorConfig, GeneratorConfig};
pub use discriminator::Discriminator;
pub use error::{GanError, Result};
pub use generator::Generator;
pub use layers::NoiseMode;
