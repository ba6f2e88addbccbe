//! Seed corpora for the fuzz targets in `fuzz/`: small valid files of every format, written
//! by the project's own writers into `OUT/<target>/` (default `fuzz/seeds`).
//!
//! `cargo run --example fuzz_seeds [-- OUT]`

use std::path::{Path, PathBuf};

use glam::Vec3;
use hc_gan::GeneratorConfig;
use hc_gan::checkpoint::{self, save_config};
use hc_gan::dataset::Normalization;
use hc_gan::train::{TrainConfig, Trainer};
use hc_geom::io::{
    Image, NpzValue, PlyEncoding, PointCloud, write_atomic, write_npy, write_npz, write_obj,
    write_obj_points, write_ply, write_ply_points, write_png,
};
use hc_geom::mesh::VertexRegions;
use hc_geom::mesh::primitives::{hemisphere_uvs, icosahedron};
use hc_geom::uv::{UvMap, WORKING_UNITS, write_map};
use headcraft::pipeline::register::{RegisterOptions, StageMasks};
use ndarray::{ArrayD, IxDyn};

fn folder(out: &Path, target: &str) -> anyhow::Result<PathBuf> {
    let dir = out.join(target);
    std::fs::create_dir_all(&dir)?;
    Ok(dir)
}

/// `uv_map` (and `layout`) inputs are one byte picking the format (even: `.npy`, odd:
/// `.png` / `.obj`), then the file.
fn uv_map_seed(dir: &Path, name: &str, pick: u8, file: &Path) -> anyhow::Result<()> {
    let mut bytes = vec![pick];
    bytes.extend(std::fs::read(file)?);
    write_atomic(dir.join(name), &bytes)?;
    std::fs::remove_file(file)?;
    Ok(())
}

/// A run folder with `config.json`, `latest.json` and the checkpoint of a trainer for
/// `generator` after one step (so both Adam states hold moments): every record `train`
/// saves.
fn write_tiny_run(run: &Path, generator: GeneratorConfig) -> anyhow::Result<()> {
    let device = hc_geom::backend::device(hc_geom::backend::BackendKind::Cpu)?.autodiff();
    let (c, r) = (generator.channels, generator.resolution);
    let config = TrainConfig::for_generator(generator).with_batch(2);
    save_config(run, &config)?;
    let mut trainer = Trainer::new(config, &device)?;
    let n = 2 * c * r * r;
    let reals: Vec<f64> = (0..n)
        .map(|i| ((i * 7919) % 97) as f64 / 48.0 - 1.0)
        .collect();
    let dtype = hc_geom::backend::default_float_dtype(&device);
    trainer.step(hc_geom::tensor::floats_to_tensor(
        reals,
        [2, c, r, r],
        &device,
        dtype,
    ))?;
    checkpoint::save(run, &trainer)?;
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let out = std::env::args()
        .nth(1)
        .map_or_else(|| PathBuf::from("fuzz/seeds"), PathBuf::from);
    let mesh = icosahedron();
    let uv_mesh = mesh.with_corner_uvs(Some(hemisphere_uvs(&mesh)))?;
    let points: Vec<Vec3> = mesh.positions()[..5].to_vec();
    let cloud = PointCloud::new(
        points.clone(),
        Some(points.iter().map(|p| p.normalize()).collect()),
    )?;

    let dir = folder(&out, "obj")?;
    write_obj(dir.join("icosahedron.obj"), &mesh)?;
    write_obj(dir.join("icosahedron-uv.obj"), &uv_mesh)?;
    write_obj_points(dir.join("points-normals.obj"), &cloud)?;

    let dir = folder(&out, "ply")?;
    for (name, enc) in [
        ("ascii", PlyEncoding::Ascii),
        ("le", PlyEncoding::BinaryLittleEndian),
        ("be", PlyEncoding::BinaryBigEndian),
    ] {
        write_ply(dir.join(format!("icosahedron-{name}.ply")), &mesh, enc)?;
        write_ply(
            dir.join(format!("icosahedron-uv-{name}.ply")),
            &uv_mesh,
            enc,
        )?;
    }
    write_ply_points(dir.join("points-normals.ply"), &cloud)?;

    let dir = folder(&out, "npy")?;
    let ramp = |n: usize| (0..n).map(|i| i as f32 * 0.25 - 1.0).collect::<Vec<f32>>();
    let f32s = ArrayD::from_shape_vec(IxDyn(&[3, 4, 4]), ramp(48))?;
    let f64s = f32s.mapv(f64::from);
    write_npy(dir.join("f32-3x4x4.npy"), &f32s)?;
    write_npy(dir.join("f64-3x4x4.npy"), &f64s)?;
    write_npy(
        dir.join("i32-6.npy"),
        &ArrayD::from_shape_vec(IxDyn(&[6]), vec![0i32, 1, -2, 3, 4, 5])?,
    )?;
    write_npy(
        dir.join("f32-scalar.npy"),
        &ArrayD::from_shape_vec(IxDyn(&[]), vec![1.5f32])?,
    )?;

    let dir = folder(&out, "npz")?;
    write_npz(
        dir.join("mixed.npz"),
        &[
            ("f32", NpzValue::F32(f32s.clone())),
            ("f64", NpzValue::F64(f64s.clone())),
            (
                "faces",
                NpzValue::I32(ArrayD::from_shape_vec(
                    IxDyn(&[2, 3]),
                    vec![0, 1, 2, 0, 2, 3],
                )?),
            ),
            (
                "i64",
                NpzValue::I64(ArrayD::from_shape_vec(IxDyn(&[2]), vec![-7i64, 7])?),
            ),
            (
                "u32",
                NpzValue::U32(ArrayD::from_shape_vec(IxDyn(&[2]), vec![0u32, 9])?),
            ),
        ],
    )?;

    let dir = folder(&out, "png")?;
    let image = |w: u32, h: u32, c: u8, depth: u8| {
        let max = if depth == 8 { 255u32 } else { 65535 };
        let n = (w * h * c as u32) as usize;
        Image::new(
            w,
            h,
            c,
            depth,
            (0..n).map(|i| (i as u32 * 37 % (max + 1)) as u16).collect(),
        )
    };
    write_png(dir.join("gray8.png"), &image(5, 3, 1, 8)?)?;
    write_png(dir.join("rgba8.png"), &image(4, 4, 4, 8)?)?;
    write_png(dir.join("gray16.png"), &image(3, 5, 1, 16)?)?;
    write_png(dir.join("rgb16.png"), &image(4, 2, 3, 16)?)?;

    let dir = folder(&out, "uv_map")?;
    let map = UvMap::new(3, 4, 8, ramp(96))?;
    let tmp = dir.join("map.npy");
    write_map(&tmp, &map, WORKING_UNITS)?;
    uv_map_seed(&dir, "npy-3x4x8", 0, &tmp)?;
    let tmp = dir.join("map.png");
    write_map(&tmp, &map, WORKING_UNITS)?;
    uv_map_seed(&dir, "png16-3x4x8", 1, &tmp)?;
    let tmp = dir.join("map.png");
    write_png(&tmp, &image(4, 4, 1, 8)?)?;
    uv_map_seed(&dir, "png8-4x4", 1, &tmp)?;

    let dir = folder(&out, "regions")?;
    VertexRegions::new(
        [
            ("face".to_string(), vec![0, 1, 2, 5022]),
            ("scalp".to_string(), vec![3, 4]),
        ],
        5023,
    )?
    .save_json(dir.join("regions.json"))?;

    let dir = folder(&out, "register_toml")?;
    let mut options = RegisterOptions::default();
    write_atomic(
        dir.join("default.toml"),
        toml::to_string(&options)?.as_bytes(),
    )?;
    options.masks = StageMasks::Regions {
        file: "regions.json".into(),
        stage1: vec!["face".into()],
        stage2_frozen: vec!["eyes".into()],
        unseen: Some(vec!["eyes".into()]),
    };
    options.layout = Some("template.obj".into());
    write_atomic(
        dir.join("regions.toml"),
        toml::to_string(&options)?.as_bytes(),
    )?;

    let dir = folder(&out, "run_config")?;
    let small = GeneratorConfig::new()
        .with_z_dim(8)
        .with_w_dim(8)
        .with_mapping_layers(2)
        .with_resolution(8)
        .with_channels(6)
        .with_channel_base(64)
        .with_channel_max(8);
    let run = dir.join("run");
    std::fs::create_dir_all(&run)?;
    save_config(&run, &TrainConfig::for_generator(small.clone()))?;
    std::fs::rename(run.join("config.json"), dir.join("small-config.json"))?;
    std::fs::remove_dir(&run)?;
    let fixture = Path::new("crates/hc-invert/tests/data/blobs16");
    std::fs::copy(fixture.join("config.json"), dir.join("blobs16-config.json"))?;
    std::fs::copy(fixture.join("latest.json"), dir.join("blobs16-latest.json"))?;

    let dir = folder(&out, "normalization")?;
    let norm = Normalization::new(
        vec![0.0, 0.1, -0.2, 0.0, 0.3, 0.1],
        vec![1.0, 0.5, 2.0, 1.0, 0.25, 3.0],
    )?;
    norm.save(&dir.join("six.json"))?;
    Normalization::identity(3)?.save(&dir.join("identity3.json"))?;

    let dir = folder(&out, "checkpoint")?;
    std::fs::copy(
        fixture.join("checkpoints/step-00001500/g_ema.bpk"),
        dir.join("blobs16-g_ema.bpk"),
    )?;
    // `resume`: a tiny run's checkpoint (every record a trainer saves) as the target's
    // fixture, and each record behind the byte that picks it as a seed.
    let fixture_run = Path::new("fuzz/fixtures/tiny-run");
    if !fixture_run.join("config.json").is_file() {
        write_tiny_run(fixture_run, small)?;
    }
    let dir = folder(&out, "resume")?;
    let step = fixture_run.join("checkpoints/step-00000001");
    for (pick, name) in ["g", "d", "opt_g", "opt_d", "g_ema"].iter().enumerate() {
        let mut bytes = vec![pick as u8];
        bytes.extend(std::fs::read(step.join(format!("{name}.bpk")))?);
        write_atomic(dir.join(format!("{name}.bpk")), &bytes)?;
    }

    // `layout`: the icosahedron's corner UVs as `.npy` (byte 0 even) and as an `.obj`
    // (odd).
    let dir = folder(&out, "layout")?;
    let corners: Vec<f64> = uv_mesh
        .corner_uvs()
        .unwrap_or_default()
        .iter()
        .flatten()
        .flat_map(|uv| [f64::from(uv.x), f64::from(uv.y)])
        .collect();
    let tmp = dir.join("layout.npy");
    write_npy(
        &tmp,
        &ArrayD::from_shape_vec(IxDyn(&[mesh.num_faces(), 3, 2]), corners)?,
    )?;
    uv_map_seed(&dir, "icosahedron-npy", 0, &tmp)?;
    let tmp = dir.join("layout.obj");
    write_obj(&tmp, &uv_mesh)?;
    uv_map_seed(&dir, "icosahedron-obj", 1, &tmp)?;

    println!("seeds written under {}", out.display());
    Ok(())
}
