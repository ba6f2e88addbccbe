//! The two-stage registration (`hc_optim::register`): a template mesh fitted to a scan by
//! per-vertex offsets, stage 1 free vectors under strong regularisation, stage 2 offsets
//! along the stage-1 normals (Sevastopolsky et al. 2025, `docs/method.md` §2–3).
//!
//! `RegistrationConfig` and `StageConfig` mirror the Rust configs field for field with the
//! paper's defaults; `config.stage1` returns the very object the config holds, so
//! `config.stage1.iterations = 50` changes the config.

use glam::Vec3;
use hc_optim::register::{
    Convergence, DataTerm, LossRecord, NearestSearch, NormalOffsets, Registration,
    RegistrationConfig, Scan, StageConfig, Stages,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{self, Precision};
use crate::error::IntoPyResult;
use crate::mesh::mesh_from_arrays;

/// One Adam stage of the registration (all values in working units).
#[pyclass(module = "headcraft._native", name = "StageConfig")]
#[derive(Clone)]
pub struct PyStageConfig {
    /// Adam iterations (paper: 1000).
    #[pyo3(get, set)]
    iterations: usize,
    /// Adam learning rate (paper: 3e-2 / 3e-4).
    #[pyo3(get, set)]
    learning_rate: f64,
    /// Weight of the data term (paper: 2000 / 20000).
    #[pyo3(get, set)]
    chamfer_weight: f64,
    /// Weight of the edge term on the offsets (paper: 200000 / 20000).
    #[pyo3(get, set)]
    edge_weight: f64,
    /// Weight of the uniform Laplacian term (paper: 10000 / 10000).
    #[pyo3(get, set)]
    laplacian_weight: f64,
    /// Pairs at squared distance ≥ this are pruned (paper: 3.0 / 1.0).
    #[pyo3(get, set)]
    max_dist2: f64,
    /// Pairs with `1 − |cos|` ≥ this are pruned (paper: 1.0).
    #[pyo3(get, set)]
    max_normal_deviation: f64,
    /// Standard deviation of the initial parameters (official code: 1e-4).
    #[pyo3(get, set)]
    init_std: f64,
    /// Seed of the initial parameters.
    #[pyo3(get, set)]
    seed: u64,
    /// The Rust config's convergence rule, carried unchanged (not exposed to Python).
    convergence: Option<Convergence>,
    /// How the searches carry over between iterations: `"cold"`, `"warm"` or `"tracked"`
    /// (the same pairs every way; only the time differs; paper settings: cold / tracked).
    #[pyo3(get, set)]
    search: String,
}

impl From<StageConfig> for PyStageConfig {
    fn from(s: StageConfig) -> Self {
        PyStageConfig {
            iterations: s.iterations,
            learning_rate: s.learning_rate,
            chamfer_weight: s.chamfer_weight,
            edge_weight: s.edge_weight,
            laplacian_weight: s.laplacian_weight,
            max_dist2: s.max_dist2,
            max_normal_deviation: s.max_normal_deviation,
            init_std: s.init_std,
            seed: s.seed,
            convergence: s.convergence,
            search: name_of(s.search, &SEARCHES),
        }
    }
}

impl PyStageConfig {
    fn to_rust(&self) -> PyResult<StageConfig> {
        Ok(StageConfig {
            iterations: self.iterations,
            learning_rate: self.learning_rate,
            chamfer_weight: self.chamfer_weight,
            edge_weight: self.edge_weight,
            laplacian_weight: self.laplacian_weight,
            max_dist2: self.max_dist2,
            max_normal_deviation: self.max_normal_deviation,
            init_std: self.init_std,
            seed: self.seed,
            convergence: self.convergence.clone(),
            search: parse("stage*.search", &self.search, &SEARCHES)?,
        })
    }
}

#[pymethods]
impl PyStageConfig {
    /// The paper's settings of stage `stage` (1 or 2).
    #[new]
    #[pyo3(signature = (stage = 1))]
    fn new(stage: u32) -> PyResult<Self> {
        match stage {
            1 => Ok(StageConfig::paper_stage1().into()),
            2 => Ok(StageConfig::paper_stage2().into()),
            other => Err(arrays::value_error(format!(
                "stage must be 1 or 2, got {other}"
            ))),
        }
    }

    fn __repr__(&self) -> String {
        match self.to_rust() {
            Ok(c) => format!("StageConfig({c:?})"),
            Err(_) => format!("StageConfig(search={:?}, invalid)", self.search),
        }
    }
}

/// Every knob of the two-stage registration, defaulting to the paper's (and the fold-over
/// repair, which the paper has not: `unfold_rounds = 0` turns it off).
#[pyclass(module = "headcraft._native", name = "RegistrationConfig")]
pub struct PyRegistrationConfig {
    /// Working units per input unit (120 for FLAME metres).
    #[pyo3(get, set)]
    working_scale: f32,
    /// `"both"`, `"stage1-only"`, `"stage2-only"` or `"weak-stage1"` (Fig. 5 ablations).
    #[pyo3(get, set)]
    stages: String,
    /// Factor on stage 1's edge and Laplacian weights for `"weak-stage1"` (0.01).
    #[pyo3(get, set)]
    weak_regularisation: f64,
    /// `"chamfer"` (pruned Chamfer, the paper) or `"point-to-surface"` (needs scan faces).
    #[pyo3(get, set)]
    data_term: String,
    /// Stage 2's offsets along the normals: `"scalar"` (the paper) or `"per-axis"`.
    #[pyo3(get, set)]
    normal_offsets: String,
    /// Stage 1's settings (a `StageConfig`).
    #[pyo3(get, set)]
    stage1: Py<PyStageConfig>,
    /// Stage 2's settings (a `StageConfig`).
    #[pyo3(get, set)]
    stage2: Py<PyStageConfig>,
    /// Halving rounds of the fold-over repair after each stage (8; 0: none, the paper).
    #[pyo3(get, set)]
    unfold_rounds: usize,
}

fn parse<T>(attr: &str, value: &str, choices: &[(&str, T)]) -> PyResult<T>
where
    T: Copy,
{
    choices
        .iter()
        .find(|(name, _)| *name == value)
        .map(|(_, v)| *v)
        .ok_or_else(|| {
            let names: Vec<String> = choices.iter().map(|(n, _)| format!("{n:?}")).collect();
            arrays::value_error(format!(
                "RegistrationConfig.{attr} must be one of {}, got {value:?}",
                names.join(", ")
            ))
        })
}

const STAGES: [(&str, Stages); 4] = [
    ("both", Stages::Both),
    ("stage1-only", Stages::Stage1Only),
    ("stage2-only", Stages::Stage2Only),
    ("weak-stage1", Stages::WeakStage1),
];
const DATA_TERMS: [(&str, DataTerm); 2] = [
    ("chamfer", DataTerm::Chamfer),
    ("point-to-surface", DataTerm::PointToSurface),
];
const SEARCHES: [(&str, NearestSearch); 3] = [
    ("cold", NearestSearch::Cold),
    ("warm", NearestSearch::Warm),
    ("tracked", NearestSearch::Tracked),
];
const NORMAL_OFFSETS: [(&str, NormalOffsets); 2] = [
    ("scalar", NormalOffsets::Scalar),
    ("per-axis", NormalOffsets::PerAxis),
];

fn name_of<T: PartialEq>(value: T, choices: &[(&str, T)]) -> String {
    choices
        .iter()
        .find(|(_, v)| *v == value)
        .map(|(n, _)| n.to_string())
        .unwrap_or_default()
}

impl PyRegistrationConfig {
    fn to_rust(&self, py: Python<'_>) -> PyResult<RegistrationConfig> {
        let config = RegistrationConfig {
            working_scale: self.working_scale,
            stages: parse("stages", &self.stages, &STAGES)?,
            weak_regularisation: self.weak_regularisation,
            data_term: parse("data_term", &self.data_term, &DATA_TERMS)?,
            normal_offsets: parse("normal_offsets", &self.normal_offsets, &NORMAL_OFFSETS)?,
            stage1: self.stage1.borrow(py).to_rust()?,
            stage2: self.stage2.borrow(py).to_rust()?,
            unfold_rounds: self.unfold_rounds,
        };
        config.validate().py()?;
        Ok(config)
    }
}

#[pymethods]
impl PyRegistrationConfig {
    /// The paper's configuration.
    #[new]
    fn new(py: Python<'_>) -> PyResult<Self> {
        let d = RegistrationConfig::default();
        Ok(PyRegistrationConfig {
            working_scale: d.working_scale,
            stages: name_of(d.stages, &STAGES),
            weak_regularisation: d.weak_regularisation,
            data_term: name_of(d.data_term, &DATA_TERMS),
            normal_offsets: name_of(d.normal_offsets, &NORMAL_OFFSETS),
            stage1: Py::new(py, PyStageConfig::from(d.stage1))?,
            stage2: Py::new(py, PyStageConfig::from(d.stage2))?,
            unfold_rounds: d.unfold_rounds,
        })
    }

    /// `ValueError` when a field is out of range or names no choice.
    fn validate(&self, py: Python<'_>) -> PyResult<()> {
        self.to_rust(py).map(|_| ())
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "RegistrationConfig(working_scale={}, stages={:?}, weak_regularisation={}, \
             data_term={:?}, normal_offsets={:?}, stage1={}, stage2={})",
            self.working_scale,
            self.stages,
            self.weak_regularisation,
            self.data_term,
            self.normal_offsets,
            self.stage1.borrow(py).__repr__(),
            self.stage2.borrow(py).__repr__()
        )
    }
}

fn free_mask(obj: Option<&Bound<'_, PyAny>>, name: &str, n: usize) -> PyResult<Vec<bool>> {
    match obj {
        None => Ok(vec![true; n]),
        Some(o) => arrays::mask(o, name, n),
    }
}

/// Register the template `(template_vertices, template_faces)` to a scan (both in input
/// units, FLAME metres by default): the scan is `scan_points` with `scan_normals`, or the
/// mesh `(scan_points, scan_faces)` (normals from its faces; needed by the
/// point-to-surface data term). `stage1_free` / `stage2_free` (bool `(V,)`) say which
/// vertices each stage may move (default all). `progress(stage, iteration, losses)` is
/// called after every iteration (`losses`: dict of `total`, `data`, `edge`, `laplacian`);
/// an exception it raises stops the fit and propagates.
///
/// Returns a dict: `vertices` and `offsets` `(V, 3)`, `stage1_losses` / `stage2_losses`
/// `(iterations, 4)` (columns total, data, edge, laplacian; `None` for a stage not run).
#[pyfunction]
#[pyo3(signature = (
    template_vertices, template_faces, scan_points, *, scan_normals = None, scan_faces = None,
    config = None, stage1_free = None, stage2_free = None, progress = None
))]
#[allow(clippy::too_many_arguments)]
pub fn register<'py>(
    py: Python<'py>,
    template_vertices: &Bound<'py, PyAny>,
    template_faces: &Bound<'py, PyAny>,
    scan_points: &Bound<'py, PyAny>,
    scan_normals: Option<&Bound<'py, PyAny>>,
    scan_faces: Option<&Bound<'py, PyAny>>,
    config: Option<PyRef<'py, PyRegistrationConfig>>,
    stage1_free: Option<&Bound<'py, PyAny>>,
    stage2_free: Option<&Bound<'py, PyAny>>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let (template, tv) = mesh_from_arrays(
        template_vertices,
        template_faces,
        None,
        ("template_vertices", "template_faces"),
    )?;
    let scan = match (scan_faces, scan_normals) {
        (Some(f), _) => {
            let (mesh, _) = mesh_from_arrays(scan_points, f, None, ("scan_points", "scan_faces"))?;
            Scan::from_mesh(mesh).py()?
        }
        (None, Some(n)) => {
            let p = arrays::points(scan_points, "scan_points")?;
            let nr = arrays::points(n, "scan_normals")?;
            arrays::check_shape(
                "scan_normals",
                &nr.shape,
                &[Some(p.rows()), Some(3)],
                &format!("({}, 3)", p.rows()),
            )?;
            Scan::from_points(p.to_vec3(), nr.to_vec3()).py()?
        }
        (None, None) => {
            return Err(arrays::value_error(
                "register needs scan_normals or scan_faces (a scan mesh)",
            ));
        }
    };
    let config = match config {
        Some(c) => c.to_rust(py)?,
        None => RegistrationConfig::default(),
    };
    let v = template.num_vertices();
    let m1 = free_mask(stage1_free, "stage1_free", v)?;
    let m2 = free_mask(stage2_free, "stage2_free", v)?;

    type Histories = (Vec<Vec3>, Option<Vec<LossRecord>>, Option<Vec<LossRecord>>);
    let fit = || -> PyResult<Histories> {
        let device = burn::tensor::Device::flex();
        let registration = Registration::new(&template, &scan, &m1, &m2, &config, &device).py()?;
        let report = |stage: u8, r: &LossRecord| -> PyResult<()> {
            Python::attach(|py| -> PyResult<()> {
                py.check_signals()?;
                if let Some(cb) = &progress {
                    let losses = PyDict::new(py);
                    losses.set_item("total", r.total)?;
                    losses.set_item("data", r.chamfer)?;
                    losses.set_item("edge", r.edge)?;
                    losses.set_item("laplacian", r.laplacian)?;
                    cb.call1(py, (stage, r.iteration, losses))?;
                }
                Ok(())
            })
        };
        let run = |mut fitter: hc_optim::register::StageFitter<'_>,
                   stage: u8|
         -> PyResult<(Vec<Vec3>, Vec<LossRecord>)> {
            let mut history = Vec::with_capacity(fitter.iterations());
            while fitter.iteration() < fitter.iterations() {
                let record = fitter.step().py()?;
                report(stage, &record)?;
                history.push(record);
            }
            Ok((fitter.offsets().py()?, history))
        };
        let (one, two) = config.runs();
        let mut offsets = vec![Vec3::ZERO; v];
        let mut h1 = None;
        let mut h2 = None;
        if one {
            let (o, h) = run(registration.stage1().py()?, 1)?;
            offsets = o;
            h1 = Some(h);
        }
        if two {
            let (o, h) = run(registration.stage2(&offsets).py()?, 2)?;
            offsets = o;
            h2 = Some(h);
        }
        Ok((offsets, h1, h2))
    };
    let (offsets, h1, h2) = py.detach(fit)?;

    let out = PyDict::new(py);
    let registered: Vec<Vec3> = template
        .positions()
        .iter()
        .zip(&offsets)
        .map(|(p, d)| *p + *d)
        .collect();
    out.set_item(
        "vertices",
        arrays::points_to_numpy(py, &registered, tv.precision)?,
    )?;
    out.set_item(
        "offsets",
        arrays::points_to_numpy(py, &offsets, tv.precision)?,
    )?;
    for (key, h) in [("stage1_losses", h1), ("stage2_losses", h2)] {
        match h {
            None => out.set_item(key, py.None())?,
            Some(h) => {
                let flat: Vec<f64> = h
                    .iter()
                    .flat_map(|r| [r.total, r.chamfer, r.edge, r.laplacian])
                    .collect();
                out.set_item(
                    key,
                    arrays::to_numpy(py, flat, &[h.len(), 4], Precision::F64)?,
                )?;
            }
        }
    }
    Ok(out)
}
