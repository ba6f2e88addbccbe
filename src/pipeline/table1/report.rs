//! The Table-1 report: tables (Markdown, CSV, JSON), the metrics figure with intervals,
//! GAN-vs-PCA head grids and the memorisation check.

use std::path::Path;

use anyhow::Context;
use burn::tensor::Device;
use hc_gan::dataset::MapDataset;
use hc_gan::latent::nearest_by_l2;
use hc_geom::io::{write_atomic, write_png};
use hc_geom::metrics::Interval;
use serde::Serialize;

use super::score::Table;
use super::{Table1Summary, TableRow};
use crate::pipeline::eval::pair_figure;
use crate::pipeline::heads::{HeadTemplate, Heads};
use crate::report::grouped_bars_with_intervals_png;

/// Rows drawn in the head figures.
const FIGURE_ROWS: usize = 6;
/// Side of each rendered view.
const VIEW_SIZE: u32 = 160;

fn with_interval(v: f64, i: &Interval, exp: bool) -> String {
    if exp {
        format!("{v:.3e} [{:.3e}, {:.3e}]", i.lo, i.hi)
    } else {
        format!("{v:.2} [{:.2}, {:.2}]", i.lo, i.hi)
    }
}

/// One source's table in Markdown: values on the whole reference set, the bootstrap
/// interval in brackets, then the paired `ours − pca` line and the goal.
pub fn table_markdown(t: &Table) -> String {
    let mut s = format!(
        "**{} maps** — {} training maps, {} reference heads, {} heads per method × {} seed(s), \
         {} bootstrap resamples of the reference per seed, {:.0} % percentile intervals.\n\n",
        t.source,
        t.training_maps,
        t.reference_heads,
        t.heads_per_method,
        t.seeds,
        t.resamples,
        100.0 * t.level
    );
    s += "| Method | heads | MMD-CD ↓ | COV-CD % ↑ | 1-NNA-CD % (50 best) | JSD ↓ |\n";
    s += "| --- | ---: | ---: | ---: | ---: | ---: |\n";
    for r in &t.rows {
        let i = &r.intervals;
        s += &format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            r.method,
            r.heads,
            with_interval(r.mmd, &i.mmd, true),
            with_interval(r.cov, &i.cov, false),
            with_interval(r.nna, &i.nna, false),
            with_interval(r.jsd, &i.jsd, false),
        );
    }
    if let (Some(d), Some(g)) = (&t.ours_vs_pca, &t.goal) {
        s += &format!(
            "\nours − pca, paired over the same resamples: MMD [{:.3e}, {:.3e}], COV [{:.2}, \
             {:.2}] points. MMD ratio {:.3}, COV ratio {:.3} (the paper: 0.62, 2.33).\n\
             Goal (ours' MMD interval below PCA's and COV interval above): **{}**; paired \
             differences in ours' favour: MMD {}, COV {}; the paper's margins: {}.\n",
            d.mmd.lo,
            d.mmd.hi,
            d.cov.lo,
            d.cov.hi,
            g.mmd_ratio,
            g.cov_ratio,
            if g.met() { "met" } else { "not met" },
            yes_no(g.paired_mmd_lower),
            yes_no(g.paired_cov_higher),
            yes_no(g.stretch),
        );
    }
    s
}

fn yes_no(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}

/// `table1.csv`: one line per source and method, values and interval bounds.
fn table_csv(tables: &[Table]) -> String {
    let mut s = String::from("source,method,heads");
    for m in Table::metrics() {
        s += &format!(",{m},{m}_lo,{m}_hi");
    }
    s.push('\n');
    for t in tables {
        for r in &t.rows {
            let i = &r.intervals;
            s += &format!(
                "{},{},{},{:.6e},{:.6e},{:.6e},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.6},{:.6},{:.6}\n",
                t.source,
                r.method,
                r.heads,
                r.mmd,
                i.mmd.lo,
                i.mmd.hi,
                r.cov,
                i.cov.lo,
                i.cov.hi,
                r.nna,
                i.nna.lo,
                i.nna.hi,
                r.jsd,
                i.jsd.lo,
                i.jsd.hi
            );
        }
    }
    s
}

/// The figure's panels, lower is better in each: MMD, 100 − COV, |1-NNA − 50|, JSD; the
/// interval of a transformed value from the transformed bounds.
fn panels(rows: &[TableRow]) -> (Vec<Vec<f64>>, Vec<Vec<(f64, f64)>>) {
    let abs50 = |i: &Interval| {
        let (a, b) = ((i.lo - 50.0).abs(), (i.hi - 50.0).abs());
        if i.lo <= 50.0 && 50.0 <= i.hi {
            (0.0, a.max(b))
        } else {
            (a.min(b), a.max(b))
        }
    };
    let values = vec![
        rows.iter().map(|r| r.mmd).collect(),
        rows.iter().map(|r| 100.0 - r.cov).collect(),
        rows.iter().map(|r| (r.nna - 50.0).abs()).collect(),
        rows.iter().map(|r| r.jsd).collect(),
    ];
    let whiskers = vec![
        rows.iter()
            .map(|r| (r.intervals.mmd.lo, r.intervals.mmd.hi))
            .collect(),
        rows.iter()
            .map(|r| (100.0 - r.intervals.cov.hi, 100.0 - r.intervals.cov.lo))
            .collect(),
        rows.iter().map(|r| abs50(&r.intervals.nna)).collect(),
        rows.iter()
            .map(|r| (r.intervals.jsd.lo, r.intervals.jsd.hi))
            .collect(),
    ];
    (values, whiskers)
}

/// Write `table1.md`, `table1.csv`, `table1.json` and `figures/<source>/metrics.png` (one
/// per table); returns every file of the run's report relative to `out`.
pub fn write_tables(out: &Path, summary: &Table1Summary) -> anyhow::Result<Vec<String>> {
    let mut md = String::from("# Table 1\n\n");
    for t in &summary.tables {
        md += &table_markdown(t);
        md.push('\n');
    }
    md += &format!(
        "Device: {}. Wall time {:.0} s.\n",
        summary.device, summary.seconds
    );
    write_atomic(out.join("table1.md"), md.as_bytes())?;
    write_atomic(
        out.join("table1.csv"),
        table_csv(&summary.tables).as_bytes(),
    )?;
    write_atomic(
        out.join("table1.json"),
        serde_json::to_string_pretty(&summary.tables)?.as_bytes(),
    )?;
    let mut files = vec![
        "table1.md".to_string(),
        "table1.csv".into(),
        "table1.json".into(),
        "summary.json".into(),
    ];
    for t in &summary.tables {
        let dir = out.join("figures").join(&t.source);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let (values, whiskers) = panels(&t.rows);
        grouped_bars_with_intervals_png(dir.join("metrics.png"), &values, &whiskers, 200)?;
        for f in [
            "metrics.png",
            "samples.png",
            "nearest_training.png",
            "nearest_training.json",
        ] {
            if dir.join(f).is_file() {
                files.push(format!("figures/{}/{f}", t.source));
            }
        }
    }
    Ok(files)
}

/// What the head figures of one source are drawn from.
pub struct FigureInputs<'a> {
    pub ours: &'a Heads,
    pub pca: &'a Heads,
    /// The GAN's maps (`[N][C·R·R]`, working units), in the order of `ours`.
    pub ours_maps: &'a [Vec<f64>],
    pub training: &'a MapDataset,
    pub channels: usize,
    pub resolution: usize,
    /// The identities' seed (`ours` and `pca` share it).
    pub seed: u64,
    pub template: &'a HeadTemplate,
    /// Where the nearest training maps' heads are built.
    pub scratch: &'a Path,
    pub device: &'a Device,
}

/// The memorisation check of one GAN sample.
#[derive(Debug, Serialize)]
struct NearestTraining {
    sample: usize,
    /// Index of the nearest training map (file-name order).
    training: usize,
    /// Its L2 distance over the scalp half (channels 3..6, working units), HeadCraft
    /// Fig. 4's comparison.
    distance: f64,
}

/// The samples' nearest training maps, and for scale the training maps' own spacing.
#[derive(Debug, Serialize)]
struct Memorisation {
    samples: Vec<NearestTraining>,
    /// Median over training maps of the distance to the nearest *other* training map.
    training_median_distance: f64,
}

/// Channels compared: the scalp half of the 6-channel layout.
const SCALP: std::ops::Range<usize> = 3..6;

/// `samples.png` (rows: GAN head | PCA head on the same identity, front and side) and
/// `nearest_training.png` (rows: GAN head | the nearest training map on the same identity)
/// with `nearest_training.json`, into `dir`.
pub fn write_figures(dir: &Path, f: &FigureInputs) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let n = f
        .ours
        .detailed
        .len()
        .min(f.pca.detailed.len())
        .min(FIGURE_ROWS);
    let pairs: Vec<_> = (0..n)
        .map(|i| (&f.ours.detailed[i], &f.pca.detailed[i]))
        .collect();
    write_png(dir.join("samples.png"), &pair_figure(&pairs, VIEW_SIZE)?)?;

    let hw = f.resolution * f.resolution;
    let training = f
        .training
        .maps
        .iter()
        .map(|m| {
            let mut m = m.clone();
            f.training.normalization.denormalize(&mut m, hw).map(|()| m)
        })
        .collect::<hc_gan::Result<Vec<_>>>()?;
    let samples = f
        .ours_maps
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let (j, d) = nearest_by_l2(m, &training, hw, SCALP)?;
            Ok(NearestTraining {
                sample: i,
                training: j,
                distance: d,
            })
        })
        .collect::<hc_gan::Result<Vec<_>>>()?;
    let mut own = (0..training.len())
        .map(|j| {
            let others: Vec<Vec<f64>> = (0..training.len())
                .filter(|&k| k != j)
                .map(|k| training[k].clone())
                .collect();
            nearest_by_l2(&training[j], &others, hw, SCALP).map(|(_, d)| d)
        })
        .collect::<hc_gan::Result<Vec<_>>>()?;
    own.sort_by(f64::total_cmp);
    let memorisation = Memorisation {
        training_median_distance: own.get(own.len() / 2).copied().unwrap_or(f64::NAN),
        samples,
    };
    write_atomic(
        dir.join("nearest_training.json"),
        serde_json::to_string_pretty(&memorisation)?.as_bytes(),
    )?;
    let nearest_maps: Vec<Vec<f64>> = memorisation.samples[..n.min(memorisation.samples.len())]
        .iter()
        .map(|s| training[s.training].clone())
        .collect();
    let nearest = f.template.apply(
        &nearest_maps,
        f.channels,
        f.resolution,
        f.seed,
        f.scratch,
        f.device,
    )?;
    let pairs: Vec<_> = (0..nearest.detailed.len())
        .map(|i| (&f.ours.detailed[i], &nearest.detailed[i]))
        .collect();
    write_png(
        dir.join("nearest_training.png"),
        &pair_figure(&pairs, VIEW_SIZE)?,
    )?;
    Ok(())
}
