//! # headcraft
//!
//! The pipeline that chains the library crates, and the command line on top of it:
//!
//! * [`hc_geom`] — meshes, IO, subdivision, spatial queries, differentiable losses;
//! * [`hc_optim`] — head models and registration;
//! * [`hc_gan`] — StyleGAN2 on UV displacement maps;
//! * [`hc_invert`] — latent inversion and completion.
//!
//! See `README.md` for the commands and `ARCHITECTURE.md` for the map of the code.

pub mod cli;
pub mod demo;
pub mod pipeline;
pub mod report;

/// The README's Rust examples, compiled and run as doctests by `cargo test --workspace`.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;

pub use hc_gan;
pub use hc_geom;
pub use hc_invert;
pub use hc_optim;
