//! Runs that survive being killed: `train` stopped by SIGKILL at seeded random points (mid
//! checkpoint write included) and resumed ends bit for bit where an uninterrupted run
//! ends; a diverging step stops the run and leaves the last good checkpoint current;
//! `register` killed mid-dataset keeps its finished scans, redoes the interrupted one and
//! clears only the staging folders that are its own; `generate` in bounded batches.

mod common;
use common::{assert_clean_failure, headcraft, s, write_maps};

use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::Tensor;
use hc_gan::rng::to_f64_vec;
use hc_geom::TriMesh;
use hc_geom::io::{PlyEncoding, write_ply};
use hc_geom::mesh::primitives::icosphere;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Batch of the tiny runs below (`--kimg` = steps · BATCH / 1000).
const BATCH: u64 = 4;

/// `train` arguments of a tiny run of `steps` steps on `data` into `run`.
fn train_args(data: &Path, run: &Path, steps: u64, checkpoint_every: u64) -> Vec<String> {
    let kimg = format!("{}", steps as f64 * BATCH as f64 / 1000.0);
    [
        "train",
        "--data",
        s(data),
        "--out",
        s(run),
        "--kimg",
        &kimg,
        "--latent",
        "8",
        "--mapping-layers",
        "1",
        "--channel-base",
        "32",
        "--channel-max",
        "4",
        "--batch",
        &BATCH.to_string(),
        "--sample-every",
        "2",
        "--checkpoint-every",
        &checkpoint_every.to_string(),
        "--seed",
        "5",
    ]
    .iter()
    .map(|a| a.to_string())
    .collect()
}

fn run_ok(args: &[String]) -> std::process::Output {
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let out = headcraft(&refs);
    assert!(
        out.status.success(),
        "{refs:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn spawn(args: &[String]) -> Child {
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    common::headcraft_command(&args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("the headcraft binary starts")
}

/// Steps in `RUN/losses.csv` (complete rows only).
fn rows(run: &Path) -> u64 {
    let text = std::fs::read_to_string(run.join("losses.csv")).unwrap_or_default();
    text.lines()
        .skip(1)
        .filter(|l| l.split(',').count() == 5 && text.contains(&format!("{l}\n")))
        .count() as u64
}

fn latest_step(run: &Path) -> Option<u64> {
    let text = std::fs::read_to_string(run.join("latest.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).expect("latest.json is whole");
    v["step"].as_u64()
}

/// Whether a checkpoint save is under way: its temporary folder exists.
fn saving(run: &Path) -> bool {
    std::fs::read_dir(run.join("checkpoints")).is_ok_and(|d| {
        d.flatten()
            .any(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
    })
}

#[derive(Default)]
struct Values(Vec<f64>);
impl ModuleVisitor for Values {
    fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
        self.0.extend(to_f64_vec(p.val()).unwrap());
    }
}
fn values<M: Module>(m: &M) -> Vec<f64> {
    let mut v = Values::default();
    m.visit(&mut v);
    v.0
}

/// The whole state of a run's current checkpoint, as values (the record files hold random
/// parameter ids, so their bytes differ between any two runs): the step, `state.json`, the
/// weights of G, D and the EMA, and then the weights after one more D and G step from it
/// on fixed reals, which tells the optimiser states apart.
fn checkpoint_state(run: &Path) -> (u64, String, [Vec<f64>; 5]) {
    let device = hc_geom::backend::cpu_autodiff();
    let mut t = hc_gan::checkpoint::resume(run, &device).unwrap();
    let l = hc_gan::checkpoint::latest(run).unwrap().unwrap();
    let state = std::fs::read_to_string(run.join(&l.dir).join("state.json")).unwrap();
    let (g, d, ema) = (values(&t.g), values(&t.d), values(&t.g_ema));
    let c = &t.config.generator;
    let reals = Tensor::<4>::ones(
        [t.config.batch, c.channels, c.resolution, c.resolution],
        &device,
    );
    t.d_step(reals, true).unwrap();
    t.g_step(true).unwrap();
    (t.step, state, [g, d, ema, values(&t.g), values(&t.d)])
}

/// Every file under `dir` (relative path, bytes), sorted.
fn tree(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            if e.path().is_dir() {
                stack.push(e.path());
            } else {
                let rel = e.path().strip_prefix(dir).unwrap().to_path_buf();
                out.push((rel, std::fs::read(e.path()).unwrap()));
            }
        }
    }
    out.sort();
    out
}

/// Kill `child` with SIGKILL once `ready` holds (polled every half millisecond), or leave
/// it be if it exits first. Returns whether it was killed.
fn kill_when(child: &mut Child, mut ready: impl FnMut() -> bool) -> bool {
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        if child.try_wait().unwrap().is_some() {
            return false;
        }
        if ready() {
            child.kill().unwrap();
            let status = child.wait().unwrap();
            return status.signal() == Some(9);
        }
        assert!(
            Instant::now() < deadline,
            "the run neither ended nor got ready"
        );
        std::thread::sleep(Duration::from_micros(500));
    }
}

#[test]
fn train_killed_at_random_points_resumes_bit_exactly() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("maps");
    write_maps(&data, 8, 8);
    let (steps, every) = (12u64, 3u64);
    let reference = tmp.path().join("reference");
    run_ok(&train_args(&data, &reference, steps, every));
    assert_eq!(rows(&reference), steps);

    let device = hc_geom::backend::cpu_autodiff();
    let mut rng = StdRng::seed_from_u64(2024);
    let (mut kills, mut mid_save) = (0, 0);
    for trial in 0..3 {
        let run = tmp.path().join(format!("trial-{trial}"));
        let mut args = train_args(&data, &run, steps, every);
        // A restart script's command: --resume also starts a run that has no checkpoint.
        args.push("--resume".into());
        // Two kills a trial: one a random number of steps in plus up to 40 ms, one as soon
        // as a checkpoint's temporary folder appears (a kill inside the write).
        for kill in 0..2 {
            let target = rng.random_range(1..steps - 1);
            let extra = Duration::from_micros(rng.random_range(0..40_000));
            let mut child = spawn(&args);
            let mut reached: Option<Instant> = None;
            let killed = kill_when(&mut child, || {
                if kill == 1 {
                    return saving(&run);
                }
                if reached.is_none() && rows(&run) >= target {
                    reached = Some(Instant::now());
                }
                reached.is_some_and(|t| t.elapsed() >= extra)
            });
            if !killed {
                continue;
            }
            kills += 1;
            if saving(&run) {
                mid_save += 1;
            }
            // The current checkpoint is whole and loads, and at most one checkpoint
            // interval of finished steps is lost.
            if let Some(step) = latest_step(&run) {
                hc_gan::checkpoint::resume(&run, &device)
                    .unwrap_or_else(|e| panic!("trial {trial}: the latest checkpoint: {e}"));
                let done = rows(&run);
                assert!(
                    done >= step && done - step <= every,
                    "trial {trial}: {done} steps done, checkpoint at {step}"
                );
            } else {
                assert!(rows(&run) <= every, "trial {trial}: no checkpoint yet");
            }
        }
        run_ok(&args);
        assert_eq!(
            std::fs::read(run.join("losses.csv")).unwrap(),
            std::fs::read(reference.join("losses.csv")).unwrap(),
            "trial {trial}: the losses of every step"
        );
        assert_eq!(latest_step(&run), Some(steps));
        let (got, want) = (checkpoint_state(&run), checkpoint_state(&reference));
        assert_eq!((got.0, &got.1), (want.0, &want.1), "trial {trial}");
        let parts = ["G", "D", "EMA", "G after a step", "D after a step"];
        for ((a, b), part) in got.2.iter().zip(&want.2).zip(parts) {
            assert!(a == b, "trial {trial}: {part} differs");
        }
        // The sample grids a resumed run writes again are the same too.
        assert_eq!(tree(&run.join("samples")), tree(&reference.join("samples")));
        // Nothing of the killed processes is left in the checkpoints folder.
        let left: Vec<String> = std::fs::read_dir(run.join("checkpoints"))
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(left, [format!("step-{steps:08}")], "trial {trial}");
    }
    assert!(
        kills >= 4,
        "only {kills} of 6 kills landed before the run ended"
    );
    assert!(mid_save >= 1, "no kill landed inside a checkpoint write");
}

#[test]
fn a_diverging_step_stops_the_run_and_keeps_the_last_good_checkpoint() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("maps");
    write_maps(&data, 8, 8);
    let run = tmp.path().join("run");
    run_ok(&train_args(&data, &run, 2, 1));
    let good = tree(&run.join("checkpoints"));
    let latest = std::fs::read(run.join("latest.json")).unwrap();

    // Starting over in a folder that holds a run would replace its checkpoints.
    let refs: Vec<String> = train_args(&data, &run, 4, 1);
    let r: Vec<&str> = refs.iter().map(String::as_str).collect();
    assert_clean_failure(&headcraft(&r), "--resume");

    // An infinite generator step leaves finite losses but non-finite weights: the weight
    // check must refuse the checkpoint of that step. An infinite discriminator step makes
    // the next loss NaN: the loss check stops the run.
    for (flag, what) in [("--lr-g", "generator weight"), ("--lr-d", "G loss")] {
        let mut args = train_args(&data, &run, 4, 1);
        args.extend(["--resume".into(), flag.into(), "1e39".into()]);
        let r: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = headcraft(&r);
        assert_clean_failure(&out, "diverged at step 2");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(what), "{flag}: {stderr}");
        assert!(stderr.contains("checkpoint (step 2) is kept"), "{stderr}");
        assert_eq!(
            tree(&run.join("checkpoints")),
            good,
            "{flag}: checkpoints changed"
        );
        assert_eq!(std::fs::read(run.join("latest.json")).unwrap(), latest);
    }

    // Back at the default rates, the run continues from the kept checkpoint exactly as a
    // run that never diverged.
    let mut args = train_args(&data, &run, 4, 1);
    args.extend(
        ["--resume", "--lr-g", "0.002", "--lr-d", "0.001"]
            .iter()
            .map(|a| a.to_string()),
    );
    run_ok(&args);
    let reference = tmp.path().join("reference");
    run_ok(&train_args(&data, &reference, 4, 1));
    assert!(checkpoint_state(&run) == checkpoint_state(&reference));
    assert_eq!(
        std::fs::read(run.join("losses.csv")).unwrap(),
        std::fs::read(reference.join("losses.csv")).unwrap()
    );

    for lr in ["--lr-d=-1", "--lr-g=inf"] {
        let mut bad = train_args(&data, &tmp.path().join("other"), 2, 1);
        bad.push(lr.into());
        let r: Vec<&str> = bad.iter().map(String::as_str).collect();
        assert_clean_failure(&headcraft(&r), &lr[..6]);
        assert!(
            !tmp.path().join("other").exists(),
            "nothing written on bad input"
        );
    }
}

#[test]
fn generate_in_batches_writes_the_same_maps_as_one_batch() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("maps");
    write_maps(&data, 8, 8);
    let run = tmp.path().join("run");
    run_ok(&train_args(&data, &run, 2, 1));
    let generate = |batch: Option<&str>, out: &Path| {
        let mut a = vec![
            "generate",
            "--run",
            s(&run),
            "--count",
            "5",
            "--truncation",
            "0.7",
            "--seed",
            "3",
            "--out",
            s(out),
        ];
        if let Some(b) = batch {
            a.extend(["--batch", b]);
        }
        headcraft(&a)
    };
    let mut outputs = Vec::new();
    for batch in [Some("5"), Some("2"), Some("1"), None] {
        let out = tmp
            .path()
            .join(format!("gen-{}", batch.unwrap_or("default")));
        let r = generate(batch, &out);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        outputs.push(tree(&out));
    }
    assert_eq!(outputs[0].len(), 11, "5 maps, 5 previews, 1 grid");
    for (i, o) in outputs.iter().enumerate().skip(1) {
        assert!(*o == outputs[0], "batching {i} changed the maps");
    }
    assert_clean_failure(&generate(Some("0"), &tmp.path().join("zero")), "--batch");
    assert!(!tmp.path().join("zero").exists());
}

/// A 0.1 m sphere with a 15 mm cap bulge, on a rotated icosphere.
fn bumpy(levels: u32) -> TriMesh {
    let q = glam::Quat::from_euler(glam::EulerRot::XYZ, 0.3, 0.5, 0.7);
    icosphere(levels)
        .map_positions(|p| {
            let n = (q * p).normalize();
            n * (0.1 + 0.015 * n.z.max(0.0).powi(2))
        })
        .unwrap()
}

fn scan_dataset(root: &Path, scans: &[(&str, &str)]) {
    let coarse = icosphere(2).map_positions(|p| p.normalize() * 0.1).unwrap();
    for (subject, expression) in scans {
        let dir = root.join(subject).join(expression);
        std::fs::create_dir_all(&dir).unwrap();
        let enc = PlyEncoding::BinaryLittleEndian;
        write_ply(dir.join("flame.ply"), &coarse, enc).unwrap();
        write_ply(dir.join("scan.ply"), &bumpy(5), enc).unwrap();
    }
}

fn register_args(data: &Path, out: &Path) -> Vec<String> {
    [
        "register",
        "--data",
        s(data),
        "--out",
        s(out),
        "--stage1-iterations",
        "30",
        "--stage2-iterations",
        "20",
        "--json",
    ]
    .iter()
    .map(|a| a.to_string())
    .collect()
}

/// Hidden staging folders under `out`, relative.
fn partials(out: &Path) -> Vec<PathBuf> {
    tree(out)
        .into_iter()
        .filter_map(|(p, _)| {
            let first = p.components().take(2).collect::<PathBuf>();
            first
                .to_string_lossy()
                .contains(".partial-")
                .then_some(first)
        })
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect()
}

#[test]
fn register_killed_mid_dataset_keeps_finished_scans_and_redoes_the_interrupted_one() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let out = tmp.path().join("out");
    scan_dataset(&data, &[("s0", "e0"), ("s0", "e1"), ("s2", "e0")]);
    let mut args = register_args(&data, &out);
    args.push("--resume".into());

    // Kill inside the second scan's write: its staging folder exists, its folder does not.
    let mut child = spawn(&args);
    let killed_pid = child.id();
    let staging = out.join("s0").join(format!(".e1.partial-{killed_pid}"));
    let killed = kill_when(&mut child, || {
        out.join("s0/e0/result.json").is_file() && staging.is_dir()
    });
    assert!(killed, "the run ended before the second scan was staged");
    assert!(staging.is_dir() && !out.join("s0/e1").exists());
    assert!(!out.join("s2/e0").exists());
    let finished = out.join("s0/e0");
    let before = tree(&finished);
    let mtime = |p: &Path| std::fs::metadata(p).unwrap().modified().unwrap();
    let finished_mtime = mtime(&finished.join("result.json"));

    // Staging folders that are not this run's to clear: one of a running process (this
    // test's), one holding a file no registration writes.
    let dead = Command::new("true").spawn().unwrap();
    let dead_pid = dead.id();
    let mut dead = dead;
    dead.wait().unwrap();
    let live = out
        .join("s2")
        .join(format!(".e0.partial-{}", std::process::id()));
    let foreign = out.join("s2").join(format!(".e0.partial-{dead_pid}"));
    let other_name = out.join("s0").join(".e1.partial-notapid");
    for (dir, file) in [
        (&live, "registered.ply"),
        (&foreign, "notes.txt"),
        (&other_name, "loss.csv"),
    ] {
        std::fs::create_dir_all(dir).unwrap();
        std::fs::write(dir.join(file), b"keep me").unwrap();
    }

    let resumed = headcraft(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let stderr = String::from_utf8_lossy(&resumed.stderr);
    assert!(resumed.status.success(), "{stderr}");
    let summary: serde_json::Value = serde_json::from_slice(&resumed.stdout).unwrap();
    let statuses: Vec<&str> = summary["scans"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x["status"].as_str().unwrap())
        .collect();
    assert_eq!(statuses, ["skipped", "ok", "ok"], "{stderr}");
    // The finished scan was not touched; the interrupted one was redone, whole.
    assert_eq!(tree(&finished), before);
    assert_eq!(mtime(&finished.join("result.json")), finished_mtime);
    for id in ["s0/e1", "s2/e0"] {
        for file in headcraft::pipeline::register::SCAN_OUTPUTS {
            assert!(out.join(id).join(file).is_file(), "{id}: missing {file}");
        }
    }
    // The killed run's staging folder is gone; the others are as they were.
    assert!(!staging.exists(), "{stderr}");
    assert!(
        stderr.contains(&format!(".e1.partial-{killed_pid}")),
        "{stderr}"
    );
    let mut left = partials(&out);
    left.sort();
    let mut want = vec![
        PathBuf::from("s0/.e1.partial-notapid"),
        PathBuf::from(format!("s2/.e0.partial-{}", std::process::id())),
        PathBuf::from(format!("s2/.e0.partial-{dead_pid}")),
    ];
    want.sort();
    assert_eq!(left, want);
    for (dir, file) in [
        (&live, "registered.ply"),
        (&foreign, "notes.txt"),
        (&other_name, "loss.csv"),
    ] {
        assert_eq!(std::fs::read(dir.join(file)).unwrap(), b"keep me");
    }
}

#[test]
fn register_leaves_an_output_folder_it_did_not_finish_alone() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let out = tmp.path().join("out");
    scan_dataset(&data, &[("s0", "e0")]);
    // A folder where the scan's output goes, without the result.json every finished
    // registration has: neither taken as finished nor replaced.
    let dest = out.join("s0/e0");
    std::fs::create_dir_all(&dest).unwrap();
    std::fs::write(dest.join("registered.ply"), b"mine").unwrap();
    for resume in [false, true] {
        let mut args = register_args(&data, &out);
        if resume {
            args.push("--resume".into());
        }
        let r = headcraft(&args.iter().map(String::as_str).collect::<Vec<_>>());
        assert!(!r.status.success());
        assert_ne!(r.status.code(), Some(101));
        let summary: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
        assert_eq!(summary["scans"][0]["status"], "failed");
        let message = summary["scans"][0]["message"].as_str().unwrap();
        assert!(message.contains("no result.json"), "{message}");
        assert_eq!(
            tree(&dest),
            [(PathBuf::from("registered.ply"), b"mine".to_vec())]
        );
    }
}
