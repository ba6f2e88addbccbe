//! Typed errors of the geometry crate.
//!
//! Every error that comes from user input names the file (when there is one) and what is
//! wrong with it, so the CLI can print it on one line.

use std::path::{Path, PathBuf};

/// Errors from mesh construction, file IO and geometric queries.
#[derive(Debug, thiserror::Error)]
pub enum GeomError {
    /// The file could not be opened, read or written.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The file was read but its contents are malformed (truncated, wrong counts, …).
    #[error("{}: {reason}", path.display())]
    Format { path: PathBuf, reason: String },
    /// The data is well-formed but does not describe a valid mesh.
    #[error("invalid mesh: {0}")]
    InvalidMesh(String),
    /// A mesh loaded from a file does not describe a valid mesh.
    #[error("{}: invalid mesh: {reason}", path.display())]
    InvalidMeshFile { path: PathBuf, reason: String },
    /// An argument is out of its valid range or inconsistent with another.
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// Two inputs that must share a shape or topology do not.
    #[error("shape mismatch: {0}")]
    ShapeMismatch(String),
}

/// Result alias of the geometry crate.
pub type Result<T, E = GeomError> = std::result::Result<T, E>;

impl GeomError {
    /// An IO error on `path`.
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        GeomError::Io { path: path.as_ref().to_path_buf(), source }
    }

    /// A format error on `path`.
    pub fn format(path: impl AsRef<Path>, reason: impl Into<String>) -> Self {
        GeomError::Format { path: path.as_ref().to_path_buf(), reason: reason.into() }
    }

    /// Attach a file name to an [`GeomError::InvalidMesh`] raised while loading it.
    pub fn in_file(self, path: impl AsRef<Path>) -> Self {
        match self {
            GeomError::InvalidMesh(reason) => {
                GeomError::InvalidMeshFile { path: path.as_ref().to_path_buf(), reason }
            }
            GeomError::ShapeMismatch(reason) | GeomError::InvalidArgument(reason) => {
                GeomError::Format { path: path.as_ref().to_path_buf(), reason }
            }
            other => other,
        }
    }
}
