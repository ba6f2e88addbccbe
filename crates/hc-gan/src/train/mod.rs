//! Training: configuration, the step-wise [`Trainer`], EMA, checkpoints and the run loop.

pub mod config;
pub mod ema;
pub(crate) mod optimizer;
pub mod trainer;

pub use config::TrainConfig;
pub use trainer::{StepStats, Trainer, sample, sample_batched};
pub mod run;

pub use run::{
    GENERATE_BATCH, MapWriter, PREVIEW_MAPS, Progress, generate, generate_each, losses_path, train,
    train_on, write_grid_png, write_grid_png_values, write_maps,
};
