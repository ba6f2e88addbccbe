//! Shared by the fuzz targets: a scratch folder per process, where each input is written
//! under the file name a reader expects (the readers take paths, as the CLI gives them).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// This process's scratch folder (created once, under the system temp dir).
pub fn scratch() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("headcraft-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("the scratch folder can be created");
        dir
    })
}

/// `data` written to `name` (a path relative to the scratch folder, parents created).
pub fn write_input(name: &str, data: &[u8]) -> PathBuf {
    let path = scratch().join(name);
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).expect("the scratch folder can be created");
    }
    std::fs::write(&path, data).expect("the fuzz input can be written");
    path
}

/// What every reader promises of its error: it names the file it read (the CLI prints it
/// on one line, folding a parser's multi-line message).
pub fn assert_names_file(err: &dyn std::fmt::Display, path: &Path) {
    let text = err.to_string();
    let name = path.file_name().unwrap().to_string_lossy();
    assert!(
        text.contains(&*name),
        "error does not name {name}: {text:?}"
    );
}
