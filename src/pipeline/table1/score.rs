//! Table 1 with intervals: every method scored on the whole reference set and on shared
//! bootstrap resamples of it, per training seed.

use anyhow::Context;
use hc_geom::metrics::{GeneratedSet, Interval, ReferenceSet, SetMetrics, resample_indices};
use rand::SeedableRng;
use rand::rngs::StdRng;
use serde::Serialize;

/// `count` resamples of a reference set of `n`, seeded: the same for every method and seed,
/// so differences between methods are paired.
pub fn resamples(n: usize, count: usize, seed: u64) -> Vec<Vec<usize>> {
    let mut rng = StdRng::seed_from_u64(seed ^ 0xB007_57A9);
    (0..count).map(|_| resample_indices(n, &mut rng)).collect()
}

/// One metric of a [`SetMetrics`], in the table's units (COV and 1-NNA in %).
fn metric(m: &SetMetrics, name: &str) -> f64 {
    match name {
        "mmd" => m.mmd,
        "cov" => 100.0 * m.cov,
        "nna" => 100.0 * m.nna,
        _ => m.jsd,
    }
}

const METRICS: [&str; 4] = ["mmd", "cov", "nna", "jsd"];

/// A method's scores: on the whole reference per seed, and on every resample per seed
/// (seed-major).
#[derive(Default)]
struct MethodScores {
    full: Vec<SetMetrics>,
    resampled: Vec<SetMetrics>,
}

/// The scores of every method, in the order they were first pushed.
#[derive(Default)]
pub struct Scores {
    methods: Vec<(String, MethodScores)>,
}

impl Scores {
    /// Score `generated` (one seed of method `name`) on the whole reference and on each of
    /// `resamples`.
    pub fn push(
        &mut self,
        name: &str,
        reference: &ReferenceSet,
        generated: &GeneratedSet,
        resamples: &[Vec<usize>],
    ) -> anyhow::Result<()> {
        let full = reference.metrics(generated)?;
        let resampled = resamples
            .iter()
            .map(|r| reference.resampled_metrics(generated, r))
            .collect::<hc_geom::Result<Vec<_>>>()?;
        let entry = match self.methods.iter().position(|(n, _)| n == name) {
            Some(i) => &mut self.methods[i].1,
            None => {
                self.methods
                    .push((name.to_string(), MethodScores::default()));
                &mut self.methods.last_mut().expect("just pushed").1
            }
        };
        entry.full.push(full);
        entry.resampled.extend(resampled);
        Ok(())
    }

    fn get(&self, name: &str) -> Option<&MethodScores> {
        self.methods.iter().find(|(n, _)| n == name).map(|(_, s)| s)
    }

    /// The table of one map source: rows in push order, `ours − pca` when both exist.
    pub fn table(
        &self,
        source: &str,
        training_maps: usize,
        reference_heads: usize,
        heads_per_method: usize,
        seeds: usize,
        level: f64,
    ) -> anyhow::Result<Table> {
        let mut rows = Vec::with_capacity(self.methods.len());
        for (name, s) in &self.methods {
            let mean = |f: &dyn Fn(&SetMetrics) -> f64| {
                s.full.iter().map(f).sum::<f64>() / s.full.len().max(1) as f64
            };
            let interval = |m: &str| {
                let values: Vec<f64> = s.resampled.iter().map(|r| metric(r, m)).collect();
                Interval::percentile(&values, level)
                    .with_context(|| format!("the {m} interval of {name}"))
            };
            rows.push(TableRow {
                method: name.clone(),
                heads: heads_per_method * seeds,
                mmd: mean(&|m| metric(m, "mmd")),
                cov: mean(&|m| metric(m, "cov")),
                nna: mean(&|m| metric(m, "nna")),
                jsd: mean(&|m| metric(m, "jsd")),
                intervals: MethodInterval {
                    mmd: interval("mmd")?,
                    cov: interval("cov")?,
                    nna: interval("nna")?,
                    jsd: interval("jsd")?,
                },
            });
        }
        let ours_vs_pca = match (self.get("ours"), self.get("pca")) {
            (Some(a), Some(b)) => Some(PairedDifference::new(a, b, level)?),
            _ => None,
        };
        let goal = ours_vs_pca.as_ref().and_then(|d| {
            let row = |n: &str| rows.iter().find(|r| r.method == n);
            Some(Goal::new(row("ours")?, row("pca")?, d))
        });
        Ok(Table {
            source: source.to_string(),
            training_maps,
            reference_heads,
            heads_per_method,
            seeds,
            resamples: self
                .methods
                .first()
                .map_or(0, |(_, s)| s.resampled.len() / s.full.len().max(1)),
            level,
            rows,
            ours_vs_pca,
            goal,
        })
    }
}

/// The percentile intervals of one method's four metrics (over seeds × resamples).
#[derive(Clone, Debug, Serialize)]
pub struct MethodInterval {
    pub mmd: Interval,
    pub cov: Interval,
    pub nna: Interval,
    pub jsd: Interval,
}

/// One row: the metrics on the whole reference (mean over seeds; COV and 1-NNA in %) and
/// their intervals.
#[derive(Clone, Debug, Serialize)]
pub struct TableRow {
    pub method: String,
    /// Heads scored, over all seeds.
    pub heads: usize,
    pub mmd: f64,
    pub cov: f64,
    pub nna: f64,
    pub jsd: f64,
    pub intervals: MethodInterval,
}

/// `ours − pca` on the same resamples and seeds, per metric.
#[derive(Clone, Debug, Serialize)]
pub struct PairedDifference {
    pub mmd: Interval,
    pub cov: Interval,
    pub nna: Interval,
    pub jsd: Interval,
}

impl PairedDifference {
    fn new(ours: &MethodScores, pca: &MethodScores, level: f64) -> anyhow::Result<Self> {
        anyhow::ensure!(
            ours.resampled.len() == pca.resampled.len(),
            "ours and pca were scored on different resamples"
        );
        let diff = |m: &str| {
            let d: Vec<f64> = ours
                .resampled
                .iter()
                .zip(&pca.resampled)
                .map(|(a, b)| metric(a, m) - metric(b, m))
                .collect();
            Interval::percentile(&d, level).with_context(|| format!("ours − pca, {m}"))
        };
        Ok(PairedDifference {
            mmd: diff("mmd")?,
            cov: diff("cov")?,
            nna: diff("nna")?,
            jsd: diff("jsd")?,
        })
    }
}

/// The claim of HeadCraft's Table 1 checked on this table.
#[derive(Clone, Debug, Serialize)]
pub struct Goal {
    /// ours' MMD interval lies wholly below PCA's (no overlap).
    pub mmd_below: bool,
    /// ours' COV interval lies wholly above PCA's.
    pub cov_above: bool,
    /// The paired differences exclude 0 in ours' favour (MMD lower, COV higher).
    pub paired_mmd_lower: bool,
    pub paired_cov_higher: bool,
    /// ours' MMD / PCA's, and ours' COV / PCA's (the paper: 0.62 and 2.33).
    pub mmd_ratio: f64,
    pub cov_ratio: f64,
    /// The paper's margins: MMD ≤ 0.65× PCA's and COV ≥ 2× PCA's.
    pub stretch: bool,
}

impl Goal {
    fn new(ours: &TableRow, pca: &TableRow, d: &PairedDifference) -> Self {
        let mmd_ratio = ours.mmd / pca.mmd;
        let cov_ratio = ours.cov / pca.cov;
        Goal {
            mmd_below: ours.intervals.mmd.hi < pca.intervals.mmd.lo,
            cov_above: ours.intervals.cov.lo > pca.intervals.cov.hi,
            paired_mmd_lower: d.mmd.hi < 0.0,
            paired_cov_higher: d.cov.lo > 0.0,
            mmd_ratio,
            cov_ratio,
            stretch: mmd_ratio <= 0.65 && cov_ratio >= 2.0,
        }
    }

    /// The goal: both metrics in ours' favour with non-overlapping intervals.
    pub fn met(&self) -> bool {
        self.mmd_below && self.cov_above
    }
}

/// Table 1 of one map source.
#[derive(Clone, Debug, Serialize)]
pub struct Table {
    /// `registered` (the registrations' maps) or `truth` (the ground-truth maps).
    pub source: String,
    pub training_maps: usize,
    pub reference_heads: usize,
    pub heads_per_method: usize,
    pub seeds: usize,
    /// Bootstrap resamples per seed.
    pub resamples: usize,
    pub level: f64,
    pub rows: Vec<TableRow>,
    pub ours_vs_pca: Option<PairedDifference>,
    pub goal: Option<Goal>,
}

impl Table {
    /// The four metric names in table order.
    pub fn metrics() -> [&'static str; 4] {
        METRICS
    }
}
