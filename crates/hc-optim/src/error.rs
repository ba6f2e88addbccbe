//! Typed errors of the optimisation crate.
//!
//! Errors about model files name the origin (the file, or "FLAME arrays" for in-memory
//! input) and the array key, so the CLI can print them on one line.

use hc_geom::GeomError;

/// Errors from head-model loading, evaluation and alignment.
#[derive(Debug, thiserror::Error)]
pub enum OptimError {
    /// An error from the geometry crate (file IO, mesh validation, tensor readback).
    #[error(transparent)]
    Geom(#[from] GeomError),
    /// A required array is absent.
    #[error("{origin}: missing array `{key}`")]
    MissingKey { origin: String, key: String },
    /// An array has the wrong shape.
    #[error("{origin}: array `{key}` has shape {found:?}, expected {expected}")]
    BadShape {
        origin: String,
        key: String,
        found: Vec<usize>,
        expected: String,
    },
    /// An array has the right shape but invalid values (out-of-range index, NaN, …).
    #[error("{origin}: array `{key}`: {reason}")]
    BadValue {
        origin: String,
        key: String,
        reason: String,
    },
    /// The kinematic tree is not a rooted tree listed parents-first.
    #[error("{origin}: invalid kinematic tree: {reason}")]
    BadKinematicTree { origin: String, reason: String },
    /// Parameters whose batch size or width do not match the model.
    #[error("invalid head-model parameters: {0}")]
    BadParams(String),
    /// An argument is out of range or inconsistent with another.
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
}

/// Result alias of the optimisation crate.
pub type Result<T, E = OptimError> = std::result::Result<T, E>;
