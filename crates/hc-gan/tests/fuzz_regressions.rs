//! Run configs that made the readers of a run abort on allocation (found with the fuzz
//! target `run_config`, `docs/fuzzing.md`), under `tests/fuzz-regressions/run_config/`:
//! each is refused by `load_config` with an error naming `config.json`, before a network
//! is sized from it.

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
