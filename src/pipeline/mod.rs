//! Pipelines that chain the library crates over datasets (the CLI is a thin layer on them).

pub mod dataset;
pub mod register;
pub mod sample;
