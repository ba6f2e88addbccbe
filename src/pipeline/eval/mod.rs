//! Evaluation of generated heads against a reference set (HeadCraft Table 1): MMD-CD,
//! COV-CD, 1-NNA-CD and occupancy JSD per method, tables, figures and the nearest
//! training sample of each generated head.
//!
//! The library entry point takes meshes (`Vec<TriMesh>` per method), so a caller that
//! samples heads from a trained run passes them directly; [`load_mesh_folder`] is what the
//! CLI uses to read them from folders of OBJ/PLY files.

mod run;

pub use run::{EvalOptions, EvalSummary, RunMethods, evaluate};

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use glam::Vec3;
use hc_geom::TriMesh;
use hc_geom::io::{read_mesh, write_atomic};
use hc_geom::metrics::{
    IndexedCloud, MetricOptions, ReferenceSet, SetMetrics, pairwise_chamfer, sample_clouds,
};
use hc_geom::render::{OrthoView, render_shaded_views};
use serde::Serialize;

use crate::report::{grouped_bars_png, image_grid};

/// Named meshes: file stems (or `subject/expression`) and the meshes.
#[derive(Clone, Debug, Default)]
pub struct MeshSet {
    pub names: Vec<String>,
    pub meshes: Vec<TriMesh>,
}

impl MeshSet {
    /// The first `count` meshes (all with `None`). Errors: fewer than `count`.
    pub fn take(mut self, count: Option<usize>, what: &str) -> anyhow::Result<MeshSet> {
        if let Some(n) = count {
            if self.meshes.len() < n {
                bail!(
                    "{what}: {} meshes, fewer than the {n} asked for",
                    self.meshes.len()
                );
            }
            self.meshes.truncate(n);
            self.names.truncate(n);
        }
        Ok(self)
    }
}

fn is_mesh_file(p: &Path) -> bool {
    p.is_file()
        && matches!(
            p.extension()
                .and_then(|e| e.to_str())
                .map(|e| e.to_ascii_lowercase())
                .as_deref(),
            Some("obj" | "ply")
        )
}

fn sorted_entries(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("{}: cannot read the folder", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            !p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with('.'))
        })
        .collect();
    out.sort();
    Ok(out)
}

/// The meshes of `dir`, sorted by name: an NPHM-layout dataset's
/// `<subject>/<expression>/<layout_file>`, one per scan folder (e.g. `scan.ply`, or a
/// synthetic dataset's hole-free `gt_dense.ply`), when it has any; otherwise the folder's
/// own `.obj`/`.ply` files. Hidden entries (staging folders) are skipped.
///
/// Errors: a missing folder, no meshes, a mesh that does not parse (naming the file).
pub fn load_mesh_folder(dir: &Path, layout_file: &str) -> anyhow::Result<MeshSet> {
    if !dir.is_dir() {
        bail!("{}: the mesh folder does not exist", dir.display());
    }
    let entries = sorted_entries(dir)?;
    // A layout first: a dataset root also holds loose meshes (`synth` writes template.obj).
    let mut files: Vec<(String, PathBuf)> = Vec::new();
    for subject in entries.iter().filter(|p| p.is_dir()) {
        for expression in sorted_entries(subject)?.iter().filter(|p| p.is_dir()) {
            let f = expression.join(layout_file);
            if f.is_file() {
                let name = |p: &Path| {
                    p.file_name()
                        .unwrap_or_default()
                        .to_string_lossy()
                        .into_owned()
                };
                files.push((format!("{}/{}", name(subject), name(expression)), f));
            }
        }
    }
    if files.is_empty() {
        files = entries
            .iter()
            .filter(|p| is_mesh_file(p))
            .map(|p| {
                let stem = p
                    .file_stem()
                    .unwrap_or_default()
                    .to_string_lossy()
                    .into_owned();
                (stem, p.clone())
            })
            .collect();
    }
    if files.is_empty() {
        bail!(
            "{}: no .obj/.ply meshes, and no <subject>/<expression>/{layout_file}",
            dir.display()
        );
    }
    let mut set = MeshSet::default();
    for (name, path) in files {
        set.meshes.push(read_mesh(&path)?);
        set.names.push(name);
    }
    Ok(set)
}

/// One row of the table.
#[derive(Clone, Debug, Serialize)]
pub struct MethodRow {
    pub method: String,
    pub count: usize,
    pub metrics: SetMetrics,
    /// For each generated mesh, the reference mesh nearest to it by Chamfer distance.
    pub nearest_reference: Vec<usize>,
}

/// Everything `evaluate_methods` computes.
#[derive(Clone, Debug, Serialize)]
pub struct EvalResult {
    pub options: MetricOptions,
    pub reference_count: usize,
    pub rows: Vec<MethodRow>,
}

/// Score every method's meshes against `reference` (≥ 2 meshes) with `options`: the
/// reference clouds, trees and self-distances are built once and shared by all methods.
/// Methods keep their order; names must be unique and non-empty sets.
pub fn evaluate_methods(
    reference: &[TriMesh],
    methods: &[(String, Vec<TriMesh>)],
    options: MetricOptions,
) -> anyhow::Result<EvalResult> {
    if methods.is_empty() {
        bail!("no method to evaluate");
    }
    for (i, (name, meshes)) in methods.iter().enumerate() {
        if methods[..i].iter().any(|(n, _)| n == name) {
            bail!("method {name} is given twice");
        }
        if meshes.is_empty() {
            bail!("method {name} has no meshes");
        }
    }
    if reference.len() < 2 {
        bail!(
            "the reference set has {} mesh(es); 1-NNA needs at least 2",
            reference.len()
        );
    }
    let reference_set =
        ReferenceSet::from_meshes(reference, options).context("the reference set")?;
    let mut rows = Vec::with_capacity(methods.len());
    for (name, meshes) in methods {
        let score = reference_set
            .score_meshes(meshes)
            .with_context(|| format!("method {name}"))?;
        rows.push(MethodRow {
            method: name.clone(),
            count: meshes.len(),
            nearest_reference: score.gen_ref.row_argmin().unwrap_or_default(),
            metrics: score.metrics,
        });
    }
    Ok(EvalResult {
        options,
        reference_count: reference.len(),
        rows,
    })
}

/// For each of `generated`, the index of the nearest of `training` by Chamfer distance and
/// that distance (m², in the meshes' shared frame: the argmin does not depend on a global
/// similarity), clouds of `points` samples. Errors: an empty set, an unsamplable mesh.
pub fn nearest_training_samples(
    generated: &[TriMesh],
    training: &[TriMesh],
    points: usize,
    seed: u64,
) -> anyhow::Result<Vec<(usize, f64)>> {
    let index = |clouds: Vec<Vec<Vec3>>| -> hc_geom::Result<Vec<IndexedCloud>> {
        clouds.iter().map(|c| IndexedCloud::new(c)).collect()
    };
    let g = index(sample_clouds(generated, points, seed).context("generated meshes")?)?;
    let t = index(sample_clouds(training, points, seed ^ 0x7EA1).context("training meshes")?)?;
    let d = pairwise_chamfer(&g, &t)?;
    let argmin = d.row_argmin().unwrap_or_default();
    Ok(argmin
        .iter()
        .enumerate()
        .map(|(i, &j)| (j, d.get(i, j)))
        .collect())
}

/// Front and side shaded views of `meshes` pairs, one row per pair: `[a | b]`.
pub fn pair_figure(
    pairs: &[(&TriMesh, &TriMesh)],
    size: u32,
) -> anyhow::Result<hc_geom::io::Image> {
    let views = [
        OrthoView::looking(Vec3::NEG_Z, size),
        OrthoView::looking(Vec3::X, size),
    ];
    let rows = pairs
        .iter()
        .map(|(a, b)| {
            Ok(vec![
                render_shaded_views(a, &views)?,
                render_shaded_views(b, &views)?,
            ])
        })
        .collect::<hc_geom::Result<Vec<_>>>()?;
    Ok(image_grid(&rows)?)
}

/// `table.csv`: `method,count,mmd,cov,nna,jsd` (COV and 1-NNA in %).
pub fn table_csv(result: &EvalResult) -> String {
    let mut s = String::from("method,count,mmd,cov,nna,jsd\n");
    for r in &result.rows {
        let m = &r.metrics;
        s += &format!(
            "{},{},{:.6e},{:.2},{:.2},{:.6}\n",
            r.method,
            r.count,
            m.mmd,
            100.0 * m.cov,
            100.0 * m.nna,
            m.jsd
        );
    }
    s
}

/// `table.md`: the Table-1 layout, best value of each column in bold.
pub fn table_markdown(result: &EvalResult) -> String {
    let o = &result.options;
    let mut s = format!(
        "Reference: {} meshes; {} points per cloud (seed {}); normalisation {:?}; JSD grid {}³.\n\n",
        result.reference_count, o.points, o.seed, o.normalization, o.jsd_resolution
    );
    s += "| Method | N | MMD-CD ↓ | COV-CD % ↑ | 1-NNA-CD % (50 best) | JSD ↓ |\n";
    s += "| --- | ---: | ---: | ---: | ---: | ---: |\n";
    let best = |f: &dyn Fn(&SetMetrics) -> f64| {
        result
            .rows
            .iter()
            .map(|r| f(&r.metrics))
            .fold(f64::INFINITY, f64::min)
    };
    let (b_mmd, b_cov, b_nna, b_jsd) = (
        best(&|m| m.mmd),
        best(&|m| -m.cov),
        best(&|m| (m.nna - 0.5).abs()),
        best(&|m| m.jsd),
    );
    let bold = |text: String, is_best: bool| if is_best { format!("**{text}**") } else { text };
    for r in &result.rows {
        let m = &r.metrics;
        s += &format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            r.method,
            r.count,
            bold(format!("{:.4e}", m.mmd), m.mmd == b_mmd),
            bold(format!("{:.1}", 100.0 * m.cov), -m.cov == b_cov),
            bold(
                format!("{:.1}", 100.0 * m.nna),
                (m.nna - 0.5).abs() == b_nna
            ),
            bold(format!("{:.4}", m.jsd), m.jsd == b_jsd),
        );
    }
    s
}

/// `metrics.json`: `{method: {mmd, cov, nna, jsd}}` (COV and 1-NNA in %).
pub fn metrics_json(result: &EvalResult) -> serde_json::Value {
    let mut map = serde_json::Map::new();
    for r in &result.rows {
        let m = &r.metrics;
        map.insert(
            r.method.clone(),
            serde_json::json!({
                "mmd": m.mmd,
                "cov": 100.0 * m.cov,
                "nna": 100.0 * m.nna,
                "jsd": m.jsd,
            }),
        );
    }
    serde_json::Value::Object(map)
}

/// Write `table.csv`, `table.md`, `metrics.json`, `result.json` (everything, nearest
/// references included) and `metrics.png` (panels MMD, 100 − COV, |1-NNA − 50|, JSD: lower
/// is better in each; one bar per method) into `out` (created), each atomically.
pub fn write_tables(out: &Path, result: &EvalResult) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    write_atomic(out.join("table.csv"), table_csv(result).as_bytes())?;
    write_atomic(out.join("table.md"), table_markdown(result).as_bytes())?;
    write_atomic(
        out.join("metrics.json"),
        serde_json::to_string_pretty(&metrics_json(result))?.as_bytes(),
    )?;
    write_atomic(
        out.join("result.json"),
        serde_json::to_string_pretty(result)?.as_bytes(),
    )?;
    let panel = |f: &dyn Fn(&SetMetrics) -> f64| -> Vec<f64> {
        result.rows.iter().map(|r| f(&r.metrics)).collect()
    };
    let panels = vec![
        panel(&|m| m.mmd),
        panel(&|m| 100.0 * (1.0 - m.cov)),
        panel(&|m| 100.0 * (m.nna - 0.5).abs()),
        panel(&|m| m.jsd),
    ];
    grouped_bars_png(out.join("metrics.png"), &panels, 160)?;
    Ok(())
}
