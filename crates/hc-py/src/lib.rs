//! # hc-py
//!
//! The native half of the `headcraft` Python package (`headcraft._native`, built by
//! maturin; the Python half is `python/headcraft`). numpy arrays in, numpy arrays out:
//! float32 or float64 of any strides, outputs in the inputs' precision, shape errors as
//! `ValueError` naming the argument, file errors as `OSError`; every long call releases the
//! GIL. See `docs/python.md` for the API and how to build it.

mod arrays;
mod error;
mod losses;
mod mesh;
mod metrics;
mod register;
mod spatial;
mod subdiv;
mod uv;

use pyo3::prelude::*;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(mesh::read_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(mesh::write_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(mesh::icosphere, m)?)?;
    m.add_function(wrap_pyfunction!(mesh::hemisphere_uvs, m)?)?;
    m.add_function(wrap_pyfunction!(mesh::sample_surface, m)?)?;
    m.add_function(wrap_pyfunction!(subdiv::subdivide_uniform, m)?)?;
    m.add_function(wrap_pyfunction!(subdiv::subdivide_adaptive, m)?)?;
    m.add_class::<spatial::PyPointIndex>()?;
    m.add_class::<spatial::PyMeshIndex>()?;
    m.add_function(wrap_pyfunction!(spatial::nearest_neighbors, m)?)?;
    m.add_function(wrap_pyfunction!(spatial::closest_points, m)?)?;
    m.add_function(wrap_pyfunction!(losses::chamfer, m)?)?;
    m.add_function(wrap_pyfunction!(losses::point_to_surface, m)?)?;
    m.add_function(wrap_pyfunction!(losses::surface_to_points, m)?)?;
    m.add_function(wrap_pyfunction!(losses::edge_loss, m)?)?;
    m.add_function(wrap_pyfunction!(losses::laplacian_loss, m)?)?;
    m.add_function(wrap_pyfunction!(uv::uv_bake, m)?)?;
    m.add_function(wrap_pyfunction!(uv::uv_sample, m)?)?;
    m.add_function(wrap_pyfunction!(uv::uv_sample_vertices, m)?)?;
    m.add_class::<register::PyStageConfig>()?;
    m.add_class::<register::PyRegistrationConfig>()?;
    m.add_function(wrap_pyfunction!(register::register, m)?)?;
    m.add_function(wrap_pyfunction!(metrics::distribution_metrics, m)?)?;
    m.add_function(wrap_pyfunction!(metrics::chamfer_matrix, m)?)?;
    Ok(())
}
