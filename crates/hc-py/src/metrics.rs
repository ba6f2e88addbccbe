//! Distribution metrics between sets of point clouds (`hc_geom::metrics`, PointFlow's
//! definitions, HeadCraft Table 1): MMD-CD, COV-CD, 1-NNA-CD and the occupancy JSD.

use glam::Vec3;
use hc_geom::metrics::{
    CloudNormalization, IndexedCloud, MetricOptions, ReferenceSet, pairwise_chamfer,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{self, Precision};
use crate::error::IntoPyResult;

fn clouds(list: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<Vec<Vec3>>> {
    let mut out = Vec::new();
    for (i, item) in list
        .try_iter()
        .map_err(|_| arrays::value_error(format!("{name} must be a list of (N, 3) arrays")))?
        .enumerate()
    {
        let p = arrays::points(&item?, &format!("{name}[{i}]"))?;
        if p.rows() == 0 {
            return Err(arrays::value_error(format!("{name}[{i}] has no points")));
        }
        out.push(p.to_vec3());
    }
    Ok(out)
}

fn normalization(name: &str) -> PyResult<CloudNormalization> {
    match name {
        "reference" => Ok(CloudNormalization::Reference),
        "per-cloud" => Ok(CloudNormalization::PerCloud),
        "metres" => Ok(CloudNormalization::Metres),
        other => Err(arrays::value_error(format!(
            "normalization must be \"reference\", \"per-cloud\" or \"metres\", got {other:?}"
        ))),
    }
}

/// Table-1 metrics of the `generated` clouds against the `reference` clouds (lists of
/// `(N, 3)` arrays; at least 2 references): a dict with `mmd` (MMD-CD, lower is better),
/// `cov` (COV-CD in [0, 1], higher is better), `nna` (1-NNA-CD, 0.5 is best) and `jsd`
/// (bits, lower is better), plus `gen_ref`, the `(G, R)` Chamfer matrix behind them.
///
/// `normalization`: `"reference"` (default; one similarity from the reference set to its
/// unit sphere), `"per-cloud"` (each cloud to its own unit sphere) or `"metres"` (as given).
/// `jsd_resolution`: voxels per side of the occupancy grid (HeadCraft: 512).
#[pyfunction]
#[pyo3(signature = (generated, reference, *, normalization = "reference", jsd_resolution = 512))]
pub fn distribution_metrics<'py>(
    py: Python<'py>,
    generated: &Bound<'py, PyAny>,
    reference: &Bound<'py, PyAny>,
    normalization: &str,
    jsd_resolution: u32,
) -> PyResult<Bound<'py, PyDict>> {
    let gen_clouds = clouds(generated, "generated")?;
    let ref_clouds = clouds(reference, "reference")?;
    if gen_clouds.is_empty() {
        return Err(arrays::value_error("generated has no clouds"));
    }
    let options = MetricOptions {
        normalization: self::normalization(normalization)?,
        jsd_resolution,
        ..MetricOptions::default()
    };
    let score = py
        .detach(|| ReferenceSet::from_clouds(ref_clouds, options)?.score_clouds(gen_clouds))
        .py()?;
    let out = PyDict::new(py);
    out.set_item("mmd", score.metrics.mmd)?;
    out.set_item("cov", score.metrics.cov)?;
    out.set_item("nna", score.metrics.nna)?;
    out.set_item("jsd", score.metrics.jsd)?;
    let m = &score.gen_ref;
    out.set_item(
        "gen_ref",
        arrays::to_numpy(py, m.data.clone(), &[m.rows, m.cols], Precision::F64)?,
    )?;
    Ok(out)
}

/// The `(A, B)` matrix of PointFlow Chamfer distances `CD(a, b) = mean_a min_b ‖a − b‖² +
/// mean_b min_a ‖a − b‖²` between two lists of `(N, 3)` clouds, as given (no normalisation).
#[pyfunction]
pub fn chamfer_matrix<'py>(
    py: Python<'py>,
    a: &Bound<'py, PyAny>,
    b: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let a = clouds(a, "a")?;
    let b = clouds(b, "b")?;
    let m = py
        .detach(|| -> hc_geom::Result<_> {
            let ia = a
                .iter()
                .map(|c| IndexedCloud::new(c))
                .collect::<Result<Vec<_>, _>>()?;
            let ib = b
                .iter()
                .map(|c| IndexedCloud::new(c))
                .collect::<Result<Vec<_>, _>>()?;
            pairwise_chamfer(&ia, &ib)
        })
        .py()?;
    arrays::to_numpy(py, m.data, &[m.rows, m.cols], Precision::F64)
}
