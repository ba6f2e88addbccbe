//! Table 1 on the demo's heads.

use std::path::Path;

use hc_geom::TriMesh;
use hc_geom::metrics::MetricOptions;

use crate::pipeline::eval::{EvalResult, evaluate_methods, write_tables};
use crate::pipeline::heads::Heads;

/// Table 1 on the demo: `ours`, `pca` and `template` against the held-out scans' ground
/// truth (`reference`: the displaced dense heads, `heldout/<subject>/<expression>/
/// gt_dense.ply`), written to `out`.
pub fn evaluate(
    reference: &[TriMesh],
    ours: &Heads,
    pca: &Heads,
    points: usize,
    out: &Path,
) -> anyhow::Result<EvalResult> {
    let methods = vec![
        ("ours".to_string(), ours.detailed.clone()),
        ("pca".to_string(), pca.detailed.clone()),
        ("template".to_string(), ours.templates.clone()),
    ];
    // 64³ rather than the paper's 512³: with a few heads of 10K points almost every
    // occupied 512³ voxel holds one point and JSD saturates near 1 for every method.
    let options = MetricOptions {
        points,
        jsd_resolution: 64,
        ..MetricOptions::default()
    };
    let result = evaluate_methods(reference, &methods, options)?;
    write_tables(out, &result)?;
    Ok(result)
}
