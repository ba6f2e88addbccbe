//! Modified Butterfly subdivision (`hc_geom::subdiv`), uniform and adaptive, with the
//! coarse → fine operator as a scipy.sparse-compatible triple.
//!
//! The operator `S` (`V' × V`, rows sum to one) maps coarse vertex values to fine ones:
//! `V_fine = S @ V`. It is returned as `((data, (rows, cols)), (V', V))`, which
//! `scipy.sparse.coo_array(*op)` (or `csr_matrix`) accepts as is. The fine positions are
//! `S` applied to the input in the input's precision.

use hc_geom::subdiv::Subdivision;
use pyo3::prelude::*;

use crate::arrays;
use crate::error::IntoPyResult;
use crate::mesh::mesh_from_arrays;

fn result<'py>(
    py: Python<'py>,
    sub: Subdivision,
    coarse: &arrays::Floats,
) -> PyResult<Bound<'py, PyAny>> {
    let op = &sub.operator;
    let (n_fine, n_coarse) = (op.num_fine(), op.num_coarse());
    let mut rows = Vec::with_capacity(op.nnz());
    let mut cols = Vec::with_capacity(op.nnz());
    let mut data = Vec::with_capacity(op.nnz());
    let mut fine = vec![0.0f64; n_fine * 3];
    for i in 0..n_fine {
        let (c, w) = op.row(i);
        for (&j, &wj) in c.iter().zip(w) {
            rows.push(i as i64);
            cols.push(i64::from(j));
            data.push(f64::from(wj));
            for k in 0..3 {
                fine[i * 3 + k] += f64::from(wj) * coarse.values[j as usize * 3 + k];
            }
        }
    }
    let nnz = data.len();
    let v = arrays::to_numpy(py, fine, &[n_fine, 3], coarse.precision)?;
    let f = arrays::faces_to_numpy(py, sub.mesh.faces())?;
    let data = arrays::to_numpy(py, data, &[nnz], coarse.precision)?;
    let rows = arrays::ints_to_numpy(py, rows, &[nnz])?;
    let cols = arrays::ints_to_numpy(py, cols, &[nnz])?;
    let operator = ((data, (rows, cols)), (n_fine, n_coarse));
    Ok((v, f, operator).into_pyobject(py)?.into_any())
}

/// Uniform Modified Butterfly, `levels` times (1 ≤ levels ≤ 3; every edge split each
/// level): `(V', F', operator)`.
#[pyfunction]
#[pyo3(signature = (vertices, faces, levels = 1))]
pub fn subdivide_uniform<'py>(
    py: Python<'py>,
    vertices: &Bound<'py, PyAny>,
    faces: &Bound<'py, PyAny>,
    levels: u32,
) -> PyResult<Bound<'py, PyAny>> {
    let (mesh, coarse) = mesh_from_arrays(vertices, faces, None, ("vertices", "faces"))?;
    let sub = py
        .detach(|| hc_geom::subdiv::butterfly_uniform(&mesh, levels))
        .py()?;
    result(py, sub, &coarse)
}

/// Adaptive (MeshLab-style) Modified Butterfly: up to `iterations` passes, each splitting
/// the edges longer than `max_edge` (HeadCraft: 0.2 working units, 3 iterations):
/// `(V', F', operator)`.
#[pyfunction]
#[pyo3(signature = (vertices, faces, max_edge, iterations = 3))]
pub fn subdivide_adaptive<'py>(
    py: Python<'py>,
    vertices: &Bound<'py, PyAny>,
    faces: &Bound<'py, PyAny>,
    max_edge: f32,
    iterations: u32,
) -> PyResult<Bound<'py, PyAny>> {
    let (mesh, coarse) = mesh_from_arrays(vertices, faces, None, ("vertices", "faces"))?;
    let sub = py
        .detach(|| hc_geom::subdiv::butterfly_adaptive(&mesh, max_edge, iterations))
        .py()?;
    result(py, sub, &coarse)
}
