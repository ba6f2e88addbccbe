//! File IO: OBJ, PLY, NPY/NPZ, PNG. Every reader validates what it returns and names the
//! file in its errors; every writer writes atomically (temporary file, then rename).

mod atomic;

pub use atomic::{write_atomic, write_atomic_with};
