//! Training: configuration, the step-wise [`Trainer`], EMA, checkpoints and the run loop.

pub mod config;
pub mod ema;
pub mod trainer;

pub use config::TrainConfig;
pub use trainer::{StepStats, Trainer, sample};
pub mod run;

pub use run::{
    Progress, generate, train, train_on, write_grid_png, write_grid_png_values, write_maps,
};
