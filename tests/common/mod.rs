//! Helpers shared by the end-to-end CLI tests (each `tests/cli*.rs` binary includes this
//! module and uses what it needs).
#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};

/// Run the `headcraft` binary built for these tests.
pub fn headcraft(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_headcraft"))
        .args(args)
        .output()
        .expect("the headcraft binary runs")
}

/// The command failed cleanly: non-zero exit, no panic (101), one line on stderr that
/// contains `must_name` (the file or flag at fault).
pub fn assert_clean_failure(out: &Output, must_name: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "must fail: {stderr}");
    assert_ne!(out.status.code(), Some(101), "panicked: {stderr}");
    assert_eq!(
        stderr.trim().lines().count(),
        1,
        "one-line reason expected: {stderr}"
    );
    assert!(
        stderr.contains(must_name),
        "message must name {must_name}: {stderr}"
    );
}

/// A path as `&str` for argument lists.
pub fn s(p: &Path) -> &str {
    p.to_str().expect("test paths are UTF-8")
}
