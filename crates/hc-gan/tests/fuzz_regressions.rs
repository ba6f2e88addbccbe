//! Inputs that got past the readers of a run (`docs/fuzzing.md`), under
//! `tests/fuzz-regressions/<target>/`:
//! - `run_config/`: configs that made them abort on allocation, each refused by
//!   `load_config` with an error naming `config.json` before a network is sized from it;
//! - `resume/`: optimiser states that made burn's loader panic or that belong to another
//!   network (first byte: which record of the tiny fixture run they replace), each refused
//!   by `checkpoint::resume` naming the record.

use std::path::{Path, PathBuf};

use hc_gan::checkpoint::{load_config, load_generator};

fn regressions(target: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fuzz-regressions")
        .join(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(!files.is_empty(), "{} holds no inputs", dir.display());
    files
}

#[test]
fn oversized_run_configs_are_refused_naming_the_file() {
    let device = hc_geom::backend::device(hc_geom::backend::BackendKind::Cpu).unwrap();
    for file in regressions("run_config") {
        let run = tempfile::tempdir().unwrap();
        std::fs::copy(&file, run.path().join("config.json")).unwrap();
        let latest = r#"{"step": 1, "dir": "checkpoints/step-00000001", "pl_mean": 0.0}"#;
        std::fs::write(run.path().join("latest.json"), latest).unwrap();
        let e = load_config(run.path()).expect_err(&file.display().to_string());
        assert!(
            e.to_string().contains("config.json"),
            "{}: {e}",
            file.display()
        );
        let e = load_generator(run.path(), &device)
            .err()
            .unwrap_or_else(|| panic!("{} loads a generator", file.display()));
        assert!(
            e.to_string().contains("config.json"),
            "{}: {e}",
            file.display()
        );
    }
}

#[test]
fn the_fixture_config_still_loads() {
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("../hc-invert/tests/data/blobs16");
    let config = load_config(&fixture).unwrap();
    assert_eq!((config.generator.z_dim, config.batch), (16, 8));
}

/// The records of the tiny fuzz fixture run, in the order an input's first byte picks them
/// (`fuzz/fuzz_targets/resume.rs`).
const RECORDS: [&str; 5] = ["g.bpk", "d.bpk", "opt_g.bpk", "opt_d.bpk", "g_ema.bpk"];

/// A copy of `fuzz/fixtures/tiny-run` in a temporary folder.
fn tiny_run() -> tempfile::TempDir {
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/fixtures/tiny-run");
    let run = tempfile::tempdir().unwrap();
    for name in ["config.json", "latest.json"] {
        std::fs::copy(fixture.join(name), run.path().join(name)).unwrap();
    }
    let step = "checkpoints/step-00000001";
    std::fs::create_dir_all(run.path().join(step)).unwrap();
    for name in RECORDS.iter().chain(&["state.json"]) {
        let from = fixture.join(step).join(name);
        std::fs::copy(&from, run.path().join(step).join(name)).unwrap();
    }
    run
}

#[test]
fn malformed_optimiser_states_are_refused_naming_the_file() {
    let device = hc_geom::backend::device(hc_geom::backend::BackendKind::Cpu)
        .unwrap()
        .autodiff();
    // The fixture itself resumes: the checks accept what `checkpoint::save` writes.
    let run = tiny_run();
    let t = hc_gan::checkpoint::resume(run.path(), &device).unwrap();
    assert_eq!(t.step, 1);
    for file in regressions("resume") {
        let bytes = std::fs::read(&file).unwrap();
        let (pick, record) = bytes.split_first().unwrap();
        let name = RECORDS[*pick as usize % RECORDS.len()];
        let run = tiny_run();
        std::fs::write(
            run.path().join("checkpoints/step-00000001").join(name),
            record,
        )
        .unwrap();
        let e = hc_gan::checkpoint::resume(run.path(), &device)
            .err()
            .unwrap_or_else(|| panic!("{} resumes", file.display()));
        assert!(e.to_string().contains(name), "{}: {e}", file.display());
        assert_eq!(e.to_string().lines().count(), 1, "{e}");
    }
}
