//! Helpers shared by the end-to-end CLI tests (each `tests/cli*.rs` binary includes this
//! module and uses what it needs).
#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};

/// A value of cubecl's `CUBECL_WGPU_DEFAULT_DEVICE` that names no adapter. Under it, starting
/// the wgpu runtime on wgpu's default adapter fails at once: that runtime is what burn's
/// `Device::default()` means in a build with the GPU backend, and no command may fall back to
/// it (`--device wgpu` opens its adapter by kind, so it is unaffected). In a build without the
/// GPU backend the variable has no effect.
pub const NO_DEFAULT_GPU: (&str, &str) =
    ("CUBECL_WGPU_DEFAULT_DEVICE", "no-default-gpu-for-headcraft");

/// The `headcraft` binary built for these tests, with [`NO_DEFAULT_GPU`] set.
///
/// Where `XDG_RUNTIME_DIR` is unset (containers, CI), it is set to the temporary folder:
/// listing wgpu's adapters loads libwayland-client, which otherwise prints a line of its own
/// to stderr, and the tests count the lines of headcraft's errors.
pub fn headcraft_command(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_headcraft"));
    c.args(args).env(NO_DEFAULT_GPU.0, NO_DEFAULT_GPU.1);
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        c.env("XDG_RUNTIME_DIR", std::env::temp_dir());
    }
    c
}

/// Run the `headcraft` binary built for these tests (with [`NO_DEFAULT_GPU`] set).
pub fn headcraft(args: &[&str]) -> Output {
    headcraft_command(args)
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

/// `n` one-channel `res`² maps of a smooth bump, as `.npy` files in `dir`.
pub fn write_maps(dir: &Path, n: usize, res: usize) {
    std::fs::create_dir_all(dir).unwrap();
    for i in 0..n {
        let c = 0.3 * res as f32 + (i as f32 * 0.37) % (0.4 * res as f32);
        let a = ndarray::ArrayD::from_shape_fn(vec![1, res, res], |ix| {
            let (y, x) = (ix[1] as f32, ix[2] as f32);
            (-((x - c).powi(2) + (y - c).powi(2)) / 4.0).exp()
        });
        hc_geom::io::write_npy(dir.join(format!("m{i:03}.npy")), &a).unwrap();
    }
}
