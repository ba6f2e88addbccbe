//! `--device` and `HEADCRAFT_DEVICE` on bad values: a one-line error naming the flag or the
//! variable and the fix, before the command reads or writes anything.

mod common;
use common::{assert_clean_failure, headcraft_command, s};

use std::process::Output;

fn headcraft_env(args: &[&str], device_env: Option<&str>) -> Output {
    let mut c = headcraft_command(args);
    c.env_remove("HEADCRAFT_DEVICE");
    if let Some(v) = device_env {
        c.env("HEADCRAFT_DEVICE", v);
    }
    c.output().expect("the headcraft binary runs")
}

/// `train` and `register` on folders that do not exist: the device is checked first.
fn commands(out: &std::path::Path) -> Vec<Vec<String>> {
    let missing = out.join("missing");
    let (m, o) = (s(&missing).to_string(), s(out).to_string());
    vec![
        ["train", "--data", &m, "--out", &o]
            .map(String::from)
            .to_vec(),
        ["register", "--data", &m, "--out", &o]
            .map(String::from)
            .to_vec(),
    ]
}

#[test]
fn unknown_devices_are_refused_naming_the_flag_or_the_variable() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    for cmd in commands(&out) {
        let mut args: Vec<&str> = cmd.iter().map(String::as_str).collect();
        let from_env = headcraft_env(&args, Some("tpu:0"));
        assert_clean_failure(&from_env, "HEADCRAFT_DEVICE: unknown device `tpu:0`");
        args.extend(["--device", "cuda"]);
        let from_flag = headcraft_env(&args, Some("cpu"));
        assert_clean_failure(&from_flag, "--device: unknown device `cuda`");
        assert!(
            !out.exists(),
            "{cmd:?} wrote its output before checking the device"
        );
    }
}

#[cfg(not(feature = "wgpu"))]
#[test]
fn a_gpu_in_a_cpu_only_build_names_the_rebuild() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    for cmd in commands(&out) {
        let mut args: Vec<&str> = cmd.iter().map(String::as_str).collect();
        args.extend(["--device", "wgpu"]);
        assert_clean_failure(&headcraft_env(&args, None), "--features wgpu");
        args.pop();
        args.pop();
        assert_clean_failure(&headcraft_env(&args, Some("wgpu:1")), "--features wgpu");
        assert!(!out.exists());
    }
}

/// An adapter index past the machine's adapters lists the ones there are (with no adapter at
/// all, the error says how to get one); either way one line, before any output.
#[cfg(feature = "wgpu")]
#[test]
fn an_adapter_index_past_the_machine_s_adapters_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    for cmd in commands(&out) {
        let mut args: Vec<&str> = cmd.iter().map(String::as_str).collect();
        args.extend(["--device", "wgpu:7"]);
        let r = headcraft_env(&args, None);
        let stderr = String::from_utf8_lossy(&r.stderr);
        let named = if stderr.contains("no GPU adapter found") {
            "mesa-vulkan-drivers"
        } else {
            "this machine has"
        };
        assert_clean_failure(&r, named);
        assert!(stderr.contains("--device wgpu:7"), "{stderr}");
        assert!(!out.exists());
    }
}
