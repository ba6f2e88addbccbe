//! Losses with their gradients: the burn graphs of `hc_geom::loss` on the CPU (`flex`)
//! backend with autodiff, evaluated in the inputs' precision (float32, or float64 when any
//! input is float64). Every function returns the value and the gradient of that value
//! with respect to each moving input, as numpy arrays of the inputs' shapes.
//!
//! Discrete choices (nearest neighbours, closest faces) are found on the CPU in `f32`
//! (`hc_geom::spatial`) and enter the graph as fixed indices: the gradients are those of
//! the distances with the choices held fixed, which is the exact gradient away from ties
//! (see `hc_geom::loss`).

use burn::tensor::{Bool, Device, Tensor, TensorData};
use glam::Vec3;
use hc_geom::loss::{ChamferCloud, ChamferDirection, ChamferOptions, Reduction};
use hc_geom::tensor::{floats_to_tensor, indices_to_tensor, tensor_to_f64};
use hc_geom::{GeomError, Result};
use pyo3::prelude::*;

use crate::arrays::{self, Floats, Precision};
use crate::error::IntoPyResult;

fn reduction(name: &str) -> PyResult<Reduction> {
    match name {
        "mean" => Ok(Reduction::Mean),
        "sum" => Ok(Reduction::Sum),
        other => Err(arrays::value_error(format!(
            "reduction must be \"mean\" or \"sum\", got {other:?}"
        ))),
    }
}

fn direction(name: &str) -> PyResult<ChamferDirection> {
    match name {
        "both" => Ok(ChamferDirection::Both),
        "x_to_y" => Ok(ChamferDirection::XToY),
        "y_to_x" => Ok(ChamferDirection::YToX),
        other => Err(arrays::value_error(format!(
            "direction must be \"both\", \"x_to_y\" or \"y_to_x\", got {other:?}"
        ))),
    }
}

/// The one value of a reduced `[1]` loss.
fn scalar(t: Tensor<1>) -> Result<f64> {
    tensor_to_f64(t)?
        .first()
        .copied()
        .ok_or_else(|| GeomError::InvalidArgument("the loss has no value".into()))
}

/// The gradient of `loss` w.r.t. `x` (`[n, 3]`, a leaf of the graph), zeros where `x` has
/// no path to the loss.
fn gradient(grads: &burn::tensor::Gradients, x: &Tensor<2>, len: usize) -> Result<Vec<f64>> {
    match x.grad(grads) {
        Some(g) => tensor_to_f64(g),
        None => Ok(vec![0.0; len]),
    }
}

fn leaf(f: &Floats, device: &Device, precision: Precision) -> Tensor<2> {
    floats_to_tensor(f.values.clone(), [f.rows(), 3], device, precision.dtype()).require_grad()
}

/// `(value, grad)` of a loss of one `(N, 3)` input, evaluated on the autodiff CPU device.
fn value_and_grad(
    py: Python<'_>,
    x: &Floats,
    f: impl FnOnce(&Tensor<2>, &Device) -> Result<Tensor<1>> + Send,
) -> PyResult<(f64, Vec<f64>)> {
    py.detach(move || -> Result<(f64, Vec<f64>)> {
        let device = Device::flex().autodiff();
        let xt = leaf(x, &device, x.precision);
        let loss = f(&xt, &device)?;
        let grads = loss.backward();
        let g = gradient(&grads, &xt, x.values.len())?;
        Ok((scalar(loss)?, g))
    })
    .py()
}

/// Per-point options of one Chamfer side.
struct SideOptions {
    normals: Option<Floats>,
    mask: Option<Vec<bool>>,
    weights: Option<Vec<f64>>,
}

impl SideOptions {
    fn read(
        normals: Option<&Bound<'_, PyAny>>,
        mask: Option<&Bound<'_, PyAny>>,
        weights: Option<&Bound<'_, PyAny>>,
        side: &str,
        n: usize,
    ) -> PyResult<Self> {
        let normals = match normals {
            None => None,
            Some(obj) => {
                let name = format!("{side}_normals");
                let nr = arrays::points(obj, &name)?;
                arrays::check_shape(&name, &nr.shape, &[Some(n), Some(3)], &format!("({n}, 3)"))?;
                Some(nr)
            }
        };
        let mask = match mask {
            None => None,
            Some(obj) => Some(arrays::mask(obj, &format!("{side}_mask"), n)?),
        };
        let weights = match weights {
            None => None,
            Some(obj) => {
                let name = format!("{side}_weights");
                let w = arrays::floats(obj, &name)?;
                arrays::check_shape(&name, &w.shape, &[Some(n)], &format!("({n},)"))?;
                arrays::check_finite(&w, &name)?;
                Some(w.values)
            }
        };
        Ok(SideOptions {
            normals,
            mask,
            weights,
        })
    }

    fn cloud(&self, points: Tensor<2>, device: &Device, precision: Precision) -> ChamferCloud {
        let n = points.dims()[0];
        let mut c = ChamferCloud::single(points);
        if let Some(nr) = &self.normals {
            c = c.with_normals(floats_to_tensor(
                nr.values.clone(),
                [n, 3],
                device,
                precision.dtype(),
            ));
        }
        if let Some(m) = &self.mask {
            c = c.with_mask(Tensor::<1, Bool>::from_data(
                TensorData::new(m.clone(), [n]),
                device,
            ));
        }
        if let Some(w) = &self.weights {
            c = c.with_weights(floats_to_tensor(w.clone(), [n], device, precision.dtype()));
        }
        c
    }
}

/// Chamfer distance between clouds `x` `(N, 3)` and `y` `(M, 3)` and its gradients:
/// `(value, grad_x, grad_y)`.
///
/// Per direction, `d_i = ‖x_i − y_ν(i)‖²` (or `‖·‖` with `squared=False`) for the nearest
/// `y_ν(i)`, reduced over the kept points (`"mean"`: weighted mean, `"sum"`), summed over
/// the directions (`"both"`, `"x_to_y"`, `"y_to_x"`). HeadCraft's pruning drops pairs with
/// `d² ≥ max_dist2` or `1 − |cos(n_x, n_y)| ≥ max_normal_deviation` (the latter needs
/// both normals). `x_mask` / `y_mask` (bool) exclude points as sources of their side's
/// direction; `x_weights` / `y_weights` weight them.
#[pyfunction]
#[pyo3(signature = (
    x, y, *, direction = "both", squared = true, reduction = "mean", max_dist2 = None,
    max_normal_deviation = None, x_normals = None, y_normals = None, x_mask = None,
    y_mask = None, x_weights = None, y_weights = None
))]
#[allow(clippy::too_many_arguments)]
pub fn chamfer<'py>(
    py: Python<'py>,
    x: &Bound<'py, PyAny>,
    y: &Bound<'py, PyAny>,
    direction: &str,
    squared: bool,
    reduction: &str,
    max_dist2: Option<f64>,
    max_normal_deviation: Option<f64>,
    x_normals: Option<&Bound<'py, PyAny>>,
    y_normals: Option<&Bound<'py, PyAny>>,
    x_mask: Option<&Bound<'py, PyAny>>,
    y_mask: Option<&Bound<'py, PyAny>>,
    x_weights: Option<&Bound<'py, PyAny>>,
    y_weights: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let xf = arrays::points(x, "x")?;
    let yf = arrays::points(y, "y")?;
    for (f, name) in [(&xf, "x"), (&yf, "y")] {
        if f.rows() == 0 {
            return Err(arrays::value_error(format!("{name} has no points")));
        }
    }
    for (v, name) in [
        (max_dist2, "max_dist2"),
        (max_normal_deviation, "max_normal_deviation"),
    ] {
        if let Some(v) = v
            && !(v.is_finite() && v >= 0.0)
        {
            return Err(arrays::value_error(format!(
                "{name} must be finite and non-negative, got {v}"
            )));
        }
    }
    let options = ChamferOptions {
        direction: self::direction(direction)?,
        squared,
        reduction: self::reduction(reduction)?,
        max_dist2,
        max_normal_deviation,
        ..Default::default()
    };
    let xs = SideOptions::read(x_normals, x_mask, x_weights, "x", xf.rows())?;
    let ys = SideOptions::read(y_normals, y_mask, y_weights, "y", yf.rows())?;
    if max_normal_deviation.is_some() && (xs.normals.is_none() || ys.normals.is_none()) {
        return Err(arrays::value_error(
            "max_normal_deviation needs both x_normals and y_normals",
        ));
    }
    let precision = xf.precision.max(yf.precision);
    let (value, gx, gy) = py
        .detach(|| chamfer_impl(&xf, &yf, &xs, &ys, &options, precision))
        .py()?;
    let value = value.into_pyobject(py)?.into_any();
    let gx = arrays::to_numpy(py, gx, &[xf.rows(), 3], precision)?;
    let gy = arrays::to_numpy(py, gy, &[yf.rows(), 3], precision)?;
    Ok((value, gx, gy).into_pyobject(py)?.into_any())
}

fn chamfer_impl(
    xf: &Floats,
    yf: &Floats,
    xs: &SideOptions,
    ys: &SideOptions,
    options: &ChamferOptions,
    precision: Precision,
) -> Result<(f64, Vec<f64>, Vec<f64>)> {
    let (xp, yp) = (xf.to_vec3(), yf.to_vec3());
    let nearest = |points: &[Vec3], queries: &[Vec3], wanted: bool| -> Result<Option<Vec<u32>>> {
        if !wanted {
            return Ok(None);
        }
        let index = hc_geom::spatial::PointIndex::build(points)?;
        Ok(Some(
            index
                .nearest_batch(queries)
                .into_iter()
                .map(|n| n.index)
                .collect(),
        ))
    };
    let (fwd, bwd) = rayon::join(
        || nearest(&yp, &xp, options.direction.x_to_y()),
        || nearest(&xp, &yp, options.direction.y_to_x()),
    );
    let (fwd, bwd) = (fwd?, bwd?);
    let device = Device::flex().autodiff();
    let xt = leaf(xf, &device, precision);
    let yt = leaf(yf, &device, precision);
    let to_tensor = |v: &[u32]| indices_to_tensor(v, &device).reshape([1, v.len()]);
    let nn_x = fwd.as_deref().map(to_tensor);
    let nn_y = bwd.as_deref().map(to_tensor);
    let out = hc_geom::loss::chamfer_distance(
        &xs.cloud(xt.clone(), &device, precision),
        &ys.cloud(yt.clone(), &device, precision),
        nn_x.as_ref(),
        nn_y.as_ref(),
        options,
    )?;
    let loss = out
        .loss
        .ok_or_else(|| GeomError::InvalidArgument("chamfer returned no reduced loss".into()))?;
    let grads = loss.backward();
    let gx = gradient(&grads, &xt, xf.values.len())?;
    let gy = gradient(&grads, &yt, yf.values.len())?;
    Ok((scalar(loss)?, gx, gy))
}

fn value_grad_to_py<'py>(
    py: Python<'py>,
    (value, grad): (f64, Vec<f64>),
    x: &Floats,
) -> PyResult<Bound<'py, PyAny>> {
    let g = arrays::to_numpy(py, grad, &x.shape, x.precision)?;
    Ok((value.into_pyobject(py)?.into_any(), g)
        .into_pyobject(py)?
        .into_any())
}

fn optional_weights(weights: Option<&Bound<'_, PyAny>>, n: usize) -> PyResult<Option<Vec<f64>>> {
    match weights {
        None => Ok(None),
        Some(obj) => {
            let w = arrays::floats(obj, "weights")?;
            arrays::check_shape("weights", &w.shape, &[Some(n)], &format!("({n},)"))?;
            arrays::check_finite(&w, "weights")?;
            Ok(Some(w.values))
        }
    }
}

/// Squared distance from moving `points` `(N, 3)` to the fixed surface `(vertices, faces)`:
/// `Σ w_i ‖x_i − c_i‖²` reduced (`"mean"` / `"sum"`), `c_i` the closest surface point.
/// Returns `(value, grad_points)`.
#[pyfunction]
#[pyo3(signature = (points, vertices, faces, *, reduction = "mean", weights = None))]
pub fn point_to_surface<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    vertices: &Bound<'py, PyAny>,
    faces: &Bound<'py, PyAny>,
    reduction: &str,
    weights: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let x = arrays::points(points, "points")?;
    let (mesh, _) = crate::mesh::mesh_from_arrays(vertices, faces, None, ("vertices", "faces"))?;
    let red = self::reduction(reduction)?;
    let w = optional_weights(weights, x.rows())?;
    let index = py
        .detach(|| hc_geom::spatial::MeshIndex::build(&mesh))
        .py()?;
    let queries = x.to_vec3();
    let out = value_and_grad(py, &x, |xt, device| {
        let hits = index.closest_points(&queries);
        let closest: Vec<f64> = hits
            .iter()
            .flat_map(|h| h.point.to_array().map(f64::from))
            .collect();
        let c = floats_to_tensor(closest, [hits.len(), 3], device, xt.dtype());
        let w = w.map(|w| floats_to_tensor(w, [hits.len()], device, xt.dtype()));
        hc_geom::loss::point_to_fixed_surface_distance(xt, &c, w, red)
    })?;
    value_grad_to_py(py, out, &x)
}

/// Squared distance from fixed `samples` `(S, 3)` to the moving surface `(vertices,
/// faces)`: `‖s_k − Σ_c β_kc v_{f_k,c}‖²` through each sample's closest face and
/// barycentrics on the current mesh, reduced. Returns `(value, grad_vertices)`.
#[pyfunction]
#[pyo3(signature = (samples, vertices, faces, *, reduction = "mean", weights = None))]
pub fn surface_to_points<'py>(
    py: Python<'py>,
    samples: &Bound<'py, PyAny>,
    vertices: &Bound<'py, PyAny>,
    faces: &Bound<'py, PyAny>,
    reduction: &str,
    weights: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let s = arrays::points(samples, "samples")?;
    let (mesh, v) = crate::mesh::mesh_from_arrays(vertices, faces, None, ("vertices", "faces"))?;
    let red = self::reduction(reduction)?;
    let w = optional_weights(weights, s.rows())?;
    let samples = s.to_vec3();
    let out = value_and_grad(py, &v, |vt, device| {
        let surface = hc_geom::loss::MovingSurface::new(&mesh, device)?;
        let w = w.map(|w| floats_to_tensor(w, [samples.len()], device, vt.dtype()));
        Ok(surface.distances(&samples, vt, w, red)?.distance)
    })?;
    value_grad_to_py(py, out, &v)
}

/// HeadCraft's edge term on per-vertex `offsets` `(V, 3)` of a mesh with `faces`: for each
/// of the three corner pairs of every face the mean over faces of `‖D_j − D_i‖²`, summed
/// over the pairs (`"mean"`; `"sum"` sums over faces). Returns `(value, grad_offsets)`.
#[pyfunction]
#[pyo3(signature = (offsets, faces, *, reduction = "mean"))]
pub fn edge_loss<'py>(
    py: Python<'py>,
    offsets: &Bound<'py, PyAny>,
    faces: &Bound<'py, PyAny>,
    reduction: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let d = arrays::points(offsets, "offsets")?;
    let f = arrays::faces(faces, "faces", d.rows())?;
    let red = self::reduction(reduction)?;
    let out = value_and_grad(py, &d, |dt, device| {
        let fi = hc_geom::diff::FaceIndices::new(d.rows(), &f, device)?;
        hc_geom::loss::edge_loss_headcraft(dt, &fi, red)
    })?;
    value_grad_to_py(py, out, &d)
}

/// HeadCraft's Laplacian term on per-vertex `offsets` `(V, 3)`: `‖L D‖_F / V` with the
/// uniform Laplacian `L = D⁻¹A − I` of `faces`, computed as `sqrt(‖L D‖² + eps²) / V`.
/// Returns `(value, grad_offsets)`.
#[pyfunction]
#[pyo3(signature = (offsets, faces, *, eps = 1e-12))]
pub fn laplacian_loss<'py>(
    py: Python<'py>,
    offsets: &Bound<'py, PyAny>,
    faces: &Bound<'py, PyAny>,
    eps: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let d = arrays::points(offsets, "offsets")?;
    let f = arrays::faces(faces, "faces", d.rows())?;
    if !(eps.is_finite() && eps >= 0.0) {
        return Err(arrays::value_error(format!(
            "eps must be finite and non-negative, got {eps}"
        )));
    }
    let out = value_and_grad(py, &d, |dt, device| {
        let lap = hc_geom::diff::UniformLaplacian::new(d.rows(), &f, device)?;
        hc_geom::loss::laplacian_loss_headcraft(dt, &lap, eps)
    })?;
    value_grad_to_py(py, out, &d)
}
