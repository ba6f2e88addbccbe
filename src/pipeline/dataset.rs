//! The NPHM dataset layout `<root>/<subject>/<expression>/{scan.ply, flame.ply, …}` and
//! sharding of its scans over cluster jobs.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

/// One scan folder of the layout.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct ScanEntry {
    pub subject: String,
    pub expression: String,
    pub dir: PathBuf,
}

impl ScanEntry {
    /// `subject/expression`.
    pub fn id(&self) -> String {
        format!("{}/{}", self.subject, self.expression)
    }
}

/// Every `<subject>/<expression>/` folder under `root` that holds a `scan.ply`, sorted by
/// subject then expression (the order sharding relies on). Hidden folders (staging
/// folders start with `.`) are skipped.
pub fn discover_scans(root: &Path) -> anyhow::Result<Vec<ScanEntry>> {
    if !root.is_dir() {
        bail!("{}: the dataset folder does not exist", root.display());
    }
    let mut entries = Vec::new();
    for subject in sorted_dirs(root)? {
        for expression in sorted_dirs(&subject)? {
            if expression.join("scan.ply").is_file() {
                entries.push(ScanEntry {
                    subject: file_name(&subject),
                    expression: file_name(&expression),
                    dir: expression,
                });
            }
        }
    }
    if entries.is_empty() {
        bail!(
            "{}: no <subject>/<expression>/scan.ply found (the NPHM layout)",
            root.display()
        );
    }
    Ok(entries)
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

fn sorted_dirs(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
        let e = e.with_context(|| format!("reading {}", dir.display()))?;
        let hidden = e.file_name().to_string_lossy().starts_with('.');
        if !hidden && e.path().is_dir() {
            out.push(e.path());
        }
    }
    out.sort();
    Ok(out)
}

/// Shard `index` of `count` (0-based, `index < count`): a Slurm array job `k` of `n` takes
/// the scans whose position in [`discover_scans`] order is `≡ k (mod n)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// The whole dataset.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Keep this shard's entries.
    pub fn select<T: Clone>(&self, items: &[T]) -> Vec<T> {
        items
            .iter()
            .enumerate()
            .filter(|(i, _)| i % self.count == self.index)
            .map(|(_, t)| t.clone())
            .collect()
    }
}

impl std::str::FromStr for Shard {
    type Err = String;

    /// `k/n`, e.g. `0/8`.
    fn from_str(s: &str) -> Result<Self, String> {
        let (k, n) = s
            .split_once('/')
            .ok_or_else(|| format!("expected k/n (e.g. 0/8), got {s:?}"))?;
        let index: usize = k
            .trim()
            .parse()
            .map_err(|_| format!("bad shard index {k:?}"))?;
        let count: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("bad shard count {n:?}"))?;
        if count == 0 || index >= count {
            return Err(format!("shard k/n needs 0 ≤ k < n, got {index}/{count}"));
        }
        Ok(Shard { index, count })
    }
}
