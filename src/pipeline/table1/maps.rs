//! The two map datasets of a Table-1 run, and the check that keeps the reference apart.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use hc_gan::dataset::MapDataset;
use hc_geom::TriMesh;
use hc_geom::uv::{UvMap, WORKING_UNITS, read_map, write_map};

use crate::pipeline::dataset::discover_scans;
use crate::pipeline::register::{DatasetSummary, RegisterOptions, truth_training_sample};

/// Every registered scan's `training_sample.npy` (this run's and a resumed run's earlier
/// ones) copied into `dir` as `SUBJECT_EXPRESSION.npy`, and the dataset `train` reads
/// from that folder.
pub fn registered_maps(
    registration: &DatasetSummary,
    dir: &Path,
) -> anyhow::Result<(PathBuf, MapDataset)> {
    let mut maps = Vec::new();
    for s in &registration.scans {
        if !matches!(s.status.as_str(), "ok" | "skipped") {
            continue;
        }
        let path = registration
            .out
            .join(&s.subject)
            .join(&s.expression)
            .join("training_sample.npy");
        let map = read_map(&path, WORKING_UNITS)
            .with_context(|| format!("{}: the registration's training sample", path.display()))?;
        maps.push((format!("{}_{}", s.subject, s.expression), map));
    }
    write_dataset(maps, dir)
}

/// The ground-truth training sample of every scan of the synthetic dataset `data`
/// ([`truth_training_sample`]) written into `dir`, and its dataset.
pub fn truth_maps(
    data: &Path,
    options: &RegisterOptions,
    dir: &Path,
) -> anyhow::Result<(PathBuf, MapDataset)> {
    let mut maps = Vec::new();
    for entry in discover_scans(data)? {
        let map = truth_training_sample(&entry.dir, options)
            .with_context(|| format!("the ground-truth map of {}", entry.id()))?;
        maps.push((format!("{}_{}", entry.subject, entry.expression), map));
    }
    write_dataset(maps, dir)
}

fn write_dataset(maps: Vec<(String, UvMap)>, dir: &Path) -> anyhow::Result<(PathBuf, MapDataset)> {
    if maps.len() < 2 {
        bail!(
            "{}: {} training maps, fewer than 2",
            dir.display(),
            maps.len()
        );
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for (name, map) in &maps {
        write_map(dir.join(format!("{name}.npy")), map, WORKING_UNITS)?;
    }
    let dataset = MapDataset::load(dir)
        .with_context(|| format!("reading the training maps in {}", dir.display()))?;
    Ok((dir.to_path_buf(), dataset))
}

/// Refuse a reference head that is also a training head (the same vertex positions, bit
/// for bit): the held-out set must be held out.
pub fn check_disjoint(training: &[TriMesh], reference: &[TriMesh]) -> anyhow::Result<()> {
    let key = |m: &TriMesh| -> Vec<u32> {
        m.positions()
            .iter()
            .flat_map(|p| p.to_array().map(f32::to_bits))
            .collect()
    };
    let seen: HashSet<Vec<u32>> = training.iter().map(key).collect();
    if let Some(i) = reference.iter().position(|m| seen.contains(&key(m))) {
        bail!("reference head {i} is also a training head: the held-out set is not disjoint");
    }
    Ok(())
}
