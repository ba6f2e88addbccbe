//! Locating the optional real-topology data (`../shared/data/flame`) for tests and benches.
//!
//! The FLAME files are not part of the repository. A checkout that sits beside a `shared/`
//! folder (the developers' machines and CI) finds them; a newcomer's clone does not, and
//! tests that need them print that they were skipped and why. Set `HEADCRAFT_FLAME_DIR` to
//! point elsewhere.

use std::path::{Path, PathBuf};

/// The folder holding `flame_uv_mod.obj` and friends, if it can be found.
///
/// Looks at `$HEADCRAFT_FLAME_DIR`, then at `shared/data/flame` beside every ancestor of
/// `start` (pass `env!("CARGO_MANIFEST_DIR")`).
pub fn flame_dir(start: impl AsRef<Path>) -> Option<PathBuf> {
    if let Some(dir) = std::env::var_os("HEADCRAFT_FLAME_DIR") {
        let dir = PathBuf::from(dir);
        return dir.join("flame_uv_mod.obj").is_file().then_some(dir);
    }
    start.as_ref().ancestors().find_map(|a| {
        let dir = a.join("shared").join("data").join("flame");
        dir.join("flame_uv_mod.obj").is_file().then_some(dir)
    })
}

/// [`flame_dir`], or `None` after printing why the calling test is skipped.
pub fn flame_dir_or_skip(start: impl AsRef<Path>, test: &str) -> Option<PathBuf> {
    let dir = flame_dir(start);
    if dir.is_none() {
        eprintln!(
            "skipped {test}: FLAME reference data not found (no ../shared/data/flame beside \
             the checkout and HEADCRAFT_FLAME_DIR unset); built-in data covers the same code"
        );
    }
    dir
}

/// The full ICT Face Model folder (`shared/data/ict-facekit`, holding `ict_facekit.npz`)
/// beside an ancestor of `start`, or `$HEADCRAFT_ICT_DIR`; `None` after printing why the
/// calling test is skipped. The built-in subset covers the same code without it.
pub fn ict_dir_or_skip(start: impl AsRef<Path>, test: &str) -> Option<PathBuf> {
    let found = match std::env::var_os("HEADCRAFT_ICT_DIR") {
        Some(dir) => Some(PathBuf::from(dir)),
        None => start
            .as_ref()
            .ancestors()
            .map(|a| a.join("shared").join("data").join("ict-facekit"))
            .find(|d| d.join("ict_facekit.npz").is_file()),
    };
    if found.is_none() {
        eprintln!(
            "skipped {test}: the full ICT Face Model was not found (no \
             ../shared/data/ict-facekit and HEADCRAFT_ICT_DIR unset); the built-in subset \
             covers the same code"
        );
    }
    found
}
