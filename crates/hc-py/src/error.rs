//! Rust errors as Python exceptions: file-system failures are `OSError` (with the errno, so
//! a missing file is a `FileNotFoundError`, and the file name), everything else a
//! `ValueError` carrying the crate's one-line message.

use hc_geom::GeomError;
use hc_optim::error::OptimError;
use pyo3::PyErr;
use pyo3::exceptions::{PyOSError, PyValueError};

/// The Python exception of a geometry error.
pub fn geom(e: GeomError) -> PyErr {
    match &e {
        GeomError::Io { path, source } => match source.raw_os_error() {
            Some(errno) => {
                PyOSError::new_err((errno, source.to_string(), path.display().to_string()))
            }
            None => PyOSError::new_err(e.to_string()),
        },
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// The Python exception of an optimisation error.
pub fn optim(e: OptimError) -> PyErr {
    match e {
        OptimError::Geom(g) => geom(g),
        other => PyValueError::new_err(other.to_string()),
    }
}

/// `.map_err` shorthands.
pub trait IntoPyResult<T> {
    fn py(self) -> pyo3::PyResult<T>;
}

impl<T> IntoPyResult<T> for Result<T, GeomError> {
    fn py(self) -> pyo3::PyResult<T> {
        self.map_err(geom)
    }
}

impl<T> IntoPyResult<T> for Result<T, OptimError> {
    fn py(self) -> pyo3::PyResult<T> {
        self.map_err(optim)
    }
}
