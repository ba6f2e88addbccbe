//! Pipelines that chain the library crates over datasets (the CLI is a thin layer on them).

pub mod baseline;
pub mod dataset;
pub mod eval;
pub mod heads;
pub mod register;
pub mod sample;
