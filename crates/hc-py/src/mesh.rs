//! Mesh IO (`hc_geom::io`), the built-in meshes and surface sampling.
//!
//! Meshes cross the boundary as `(V, F)`: `(N, 3)` positions and `(F, 3)` int64 faces,
//! optionally `(F, 3, 2)` face-corner UVs. Positions are stored in `f32` on the Rust side.

use std::path::PathBuf;

use hc_geom::TriMesh;
use pyo3::prelude::*;

use crate::arrays::{self, Floats, Precision};
use crate::error::IntoPyResult;

/// A validated mesh from Python arrays; returns it with the positions' precision.
pub fn mesh_from_arrays(
    vertices: &Bound<'_, PyAny>,
    faces: &Bound<'_, PyAny>,
    corner_uvs: Option<&Bound<'_, PyAny>>,
    names: (&str, &str),
) -> PyResult<(TriMesh, Floats)> {
    let v = arrays::points(vertices, names.0)?;
    let f = arrays::faces(faces, names.1, v.rows())?;
    let uvs = match corner_uvs {
        None => None,
        Some(obj) => Some(corner_uvs_from(obj, "uvs", f.len())?),
    };
    let mesh = TriMesh::new(v.to_vec3(), f, uvs).py()?;
    Ok((mesh, v))
}

/// `(F, 3, 2)` face-corner UVs.
pub fn corner_uvs_from(
    obj: &Bound<'_, PyAny>,
    name: &str,
    num_faces: usize,
) -> PyResult<Vec<[glam::Vec2; 3]>> {
    let u = arrays::floats(obj, name)?;
    arrays::check_shape(
        name,
        &u.shape,
        &[Some(num_faces), Some(3), Some(2)],
        &format!("({num_faces}, 3, 2)"),
    )?;
    arrays::check_finite(&u, name)?;
    Ok(u.to_vec2()
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect())
}

/// Face-corner UVs as an `(F, 3, 2)` array.
pub fn corner_uvs_to_numpy<'py>(
    py: Python<'py>,
    uvs: &[[glam::Vec2; 3]],
    precision: Precision,
) -> PyResult<Bound<'py, PyAny>> {
    let flat: Vec<f64> = uvs
        .iter()
        .flat_map(|c| c.iter().flat_map(|uv| [f64::from(uv.x), f64::from(uv.y)]))
        .collect();
    arrays::to_numpy(py, flat, &[uvs.len(), 3, 2], precision)
}

/// Read a triangle mesh (`.obj`, `.ply`; by extension): `(V, F)` with `V` float32 `(N, 3)`
/// and `F` int64 `(F, 3)`, or `(V, F, UV)` with `uvs=True` (`UV` `(F, 3, 2)` float32, or
/// `None` when the file has none). `OSError` when the file cannot be read, `ValueError`
/// when it is malformed.
#[pyfunction]
#[pyo3(signature = (path, *, uvs = false))]
pub fn read_mesh<'py>(py: Python<'py>, path: PathBuf, uvs: bool) -> PyResult<Bound<'py, PyAny>> {
    let mesh = py.detach(|| hc_geom::io::read_mesh(&path)).py()?;
    let v = arrays::points_to_numpy(py, mesh.positions(), Precision::F32)?;
    let f = arrays::faces_to_numpy(py, mesh.faces())?;
    if uvs {
        let uv = match mesh.corner_uvs() {
            Some(c) => corner_uvs_to_numpy(py, c, Precision::F32)?,
            None => py.None().into_bound(py),
        };
        Ok((v, f, uv).into_pyobject(py)?.into_any())
    } else {
        Ok((v, f).into_pyobject(py)?.into_any())
    }
}

/// Write a triangle mesh (`.obj`, or binary `.ply`; by extension), atomically.
/// `uvs` `(F, 3, 2)` face-corner UVs are written to OBJ files.
#[pyfunction]
#[pyo3(signature = (path, vertices, faces, uvs = None))]
pub fn write_mesh(
    py: Python<'_>,
    path: PathBuf,
    vertices: &Bound<'_, PyAny>,
    faces: &Bound<'_, PyAny>,
    uvs: Option<&Bound<'_, PyAny>>,
) -> PyResult<()> {
    let (mesh, _) = mesh_from_arrays(vertices, faces, uvs, ("vertices", "faces"))?;
    py.detach(|| hc_geom::io::write_mesh(&path, &mesh)).py()
}

/// The unit icosphere after `levels` midpoint subdivisions (0 = the icosahedron):
/// `(V, F)`, float32 / int64.
#[pyfunction]
#[pyo3(signature = (levels = 2))]
pub fn icosphere<'py>(py: Python<'py>, levels: u32) -> PyResult<Bound<'py, PyAny>> {
    if levels > 7 {
        return Err(arrays::value_error(format!(
            "levels must be at most 7 (163842 vertices), got {levels}"
        )));
    }
    let mesh = hc_geom::mesh::primitives::icosphere(levels);
    let v = arrays::points_to_numpy(py, mesh.positions(), Precision::F32)?;
    let f = arrays::faces_to_numpy(py, mesh.faces())?;
    Ok((v, f).into_pyobject(py)?.into_any())
}

/// A two-island face-corner UV layout for a mesh around the origin (HeadCraft's
/// left/right-half layout; `hc_geom::mesh::primitives::hemisphere_uvs`): `(F, 3, 2)`.
#[pyfunction]
pub fn hemisphere_uvs<'py>(
    py: Python<'py>,
    vertices: &Bound<'py, PyAny>,
    faces: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let (mesh, v) = mesh_from_arrays(vertices, faces, None, ("vertices", "faces"))?;
    let uvs = hc_geom::mesh::primitives::hemisphere_uvs(&mesh);
    corner_uvs_to_numpy(py, &uvs, v.precision)
}

/// `n` area-weighted random points on the surface (seeded): `(points, normals)`, both
/// `(n, 3)` in the vertices' precision.
#[pyfunction]
#[pyo3(signature = (vertices, faces, n, seed = 0))]
pub fn sample_surface<'py>(
    py: Python<'py>,
    vertices: &Bound<'py, PyAny>,
    faces: &Bound<'py, PyAny>,
    n: usize,
    seed: u64,
) -> PyResult<Bound<'py, PyAny>> {
    let (mesh, v) = mesh_from_arrays(vertices, faces, None, ("vertices", "faces"))?;
    if n > 10_000_000 {
        return Err(arrays::value_error(format!(
            "n must be at most 10,000,000, got {n}"
        )));
    }
    let s = py
        .detach(|| hc_geom::sampling::sample_surface(&mesh, n, seed))
        .py()?;
    let p = arrays::points_to_numpy(py, &s.points, v.precision)?;
    let nr = arrays::points_to_numpy(py, &s.normals, v.precision)?;
    Ok((p, nr).into_pyobject(py)?.into_any())
}
