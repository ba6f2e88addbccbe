//! Typed errors of the GAN crate: every error from user input names the file or the field.

use std::path::{Path, PathBuf};

/// Errors from configuration, data loading, training and checkpoints.
#[derive(Debug, thiserror::Error)]
pub enum GanError {
    /// A configuration value is out of range or inconsistent with another.
    #[error("invalid configuration: {0}")]
    Config(String),
    /// A tensor argument has the wrong shape.
    #[error("shape mismatch: {0}")]
    Shape(String),
    /// Values handed in (maps, statistics) are unusable: non-finite, wrong length, zero scale.
    #[error("invalid data: {0}")]
    Data(String),
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A file was read but its contents are malformed.
    #[error("{}: {reason}", path.display())]
    Format { path: PathBuf, reason: String },
    /// Training produced a non-finite or exploding loss; the last good checkpoint is kept.
    #[error("training diverged at step {step}: {reason}")]
    Diverged { step: u64, reason: String },
    /// An error from the geometry crate (atomic writes, gradient checks).
    #[error(transparent)]
    Geom(#[from] hc_geom::GeomError),
}

/// Result alias of the GAN crate.
pub type Result<T, E = GanError> = std::result::Result<T, E>;

impl GanError {
    /// An IO error on `path`.
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        GanError::Io {
            path: path.as_ref().to_path_buf(),
            source,
        }
    }

    /// A format error on `path`.
    pub fn format(path: impl AsRef<Path>, reason: impl Into<String>) -> Self {
        GanError::Format {
            path: path.as_ref().to_path_buf(),
            reason: reason.into(),
        }
    }
}
