//! Spatial queries (`hc_geom::spatial`): nearest neighbours in a point cloud (a k-d tree,
//! `PointIndex`) and closest points on a triangle mesh (a BVH, `MeshIndex`). Both indexes
//! are built once and queried any number of times; queries release the GIL.

use glam::Vec3;
use pyo3::prelude::*;

use crate::arrays::{self, Precision};
use crate::error::IntoPyResult;
use crate::mesh::mesh_from_arrays;

/// A nearest-neighbour index over a fixed `(N, 3)` cloud (stored in `f32`).
#[pyclass(module = "headcraft._native", name = "PointIndex", frozen)]
pub struct PyPointIndex {
    index: hc_geom::spatial::PointIndex,
    precision: Precision,
}

#[pymethods]
impl PyPointIndex {
    #[new]
    fn new(py: Python<'_>, points: &Bound<'_, PyAny>) -> PyResult<Self> {
        let p = arrays::points(points, "points")?;
        let pts = p.to_vec3();
        let index = py
            .detach(|| hc_geom::spatial::PointIndex::build(&pts))
            .py()?;
        Ok(PyPointIndex {
            index,
            precision: p.precision,
        })
    }

    /// Number of indexed points.
    fn __len__(&self) -> usize {
        self.index.len()
    }

    /// The `k` nearest indexed points of every query `(Q, 3)`: `(dist2, index)`, squared
    /// distances and int64 indices, shape `(Q,)` for `k = 1` and `(Q, k)` otherwise
    /// (sorted by distance; `k` may not exceed the number of points).
    #[pyo3(signature = (queries, k = 1))]
    fn query<'py>(
        &self,
        py: Python<'py>,
        queries: &Bound<'py, PyAny>,
        k: usize,
    ) -> PyResult<Bound<'py, PyAny>> {
        let q = arrays::points(queries, "queries")?;
        if k == 0 || k > self.index.len() {
            return Err(arrays::value_error(format!(
                "k must be in 1..={} (the number of points), got {k}",
                self.index.len()
            )));
        }
        let qs = q.to_vec3();
        let precision = self.precision.max(q.precision);
        let (d, i): (Vec<f64>, Vec<i64>) = py.detach(|| {
            if k == 1 {
                self.index
                    .nearest_batch(&qs)
                    .into_iter()
                    .map(|n| (f64::from(n.dist2), i64::from(n.index)))
                    .unzip()
            } else {
                self.index
                    .knn_batch(&qs, k)
                    .into_iter()
                    .flatten()
                    .map(|n| (f64::from(n.dist2), i64::from(n.index)))
                    .unzip()
            }
        });
        let shape: Vec<usize> = if k == 1 {
            vec![qs.len()]
        } else {
            vec![qs.len(), k]
        };
        let d = arrays::to_numpy(py, d, &shape, precision)?;
        let i = arrays::ints_to_numpy(py, i, &shape)?;
        Ok((d, i).into_pyobject(py)?.into_any())
    }
}

/// A closest-point index over a fixed triangle mesh (stored in `f32`).
#[pyclass(module = "headcraft._native", name = "MeshIndex", frozen)]
pub struct PyMeshIndex {
    index: hc_geom::spatial::MeshIndex,
    precision: Precision,
}

#[pymethods]
impl PyMeshIndex {
    #[new]
    fn new(
        py: Python<'_>,
        vertices: &Bound<'_, PyAny>,
        faces: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let (mesh, v) = mesh_from_arrays(vertices, faces, None, ("vertices", "faces"))?;
        let index = py
            .detach(|| hc_geom::spatial::MeshIndex::build(&mesh))
            .py()?;
        Ok(PyMeshIndex {
            index,
            precision: v.precision,
        })
    }

    /// Number of indexed faces.
    fn __len__(&self) -> usize {
        self.index.num_faces()
    }

    /// The closest surface point of every query `(Q, 3)`: `(points (Q, 3), dist2 (Q,),
    /// face (Q,) int64, bary (Q, 3))`, barycentrics on the face's corners in face order.
    fn closest_points<'py>(
        &self,
        py: Python<'py>,
        queries: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let q = arrays::points(queries, "queries")?;
        let qs = q.to_vec3();
        let hits = py.detach(|| self.index.closest_points(&qs));
        let precision = self.precision.max(q.precision);
        closest_to_numpy(py, &hits, precision)
    }
}

fn closest_to_numpy<'py>(
    py: Python<'py>,
    hits: &[hc_geom::spatial::ClosestPoint],
    precision: Precision,
) -> PyResult<Bound<'py, PyAny>> {
    let n = hits.len();
    let pts: Vec<Vec3> = hits.iter().map(|h| h.point).collect();
    let p = arrays::points_to_numpy(py, &pts, precision)?;
    let d = arrays::to_numpy(
        py,
        hits.iter().map(|h| f64::from(h.dist2)).collect(),
        &[n],
        precision,
    )?;
    let f = arrays::ints_to_numpy(py, hits.iter().map(|h| i64::from(h.face)).collect(), &[n])?;
    let b = arrays::to_numpy(
        py,
        hits.iter().flat_map(|h| h.bary.map(f64::from)).collect(),
        &[n, 3],
        precision,
    )?;
    Ok((p, d, f, b).into_pyobject(py)?.into_any())
}

/// One-shot [`PyPointIndex::query`]: the `k` nearest of `points` for every query.
#[pyfunction]
#[pyo3(signature = (points, queries, k = 1))]
pub fn nearest_neighbors<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    queries: &Bound<'py, PyAny>,
    k: usize,
) -> PyResult<Bound<'py, PyAny>> {
    PyPointIndex::new(py, points)?.query(py, queries, k)
}

/// One-shot [`PyMeshIndex::closest_points`] on the mesh `(vertices, faces)`.
#[pyfunction]
pub fn closest_points<'py>(
    py: Python<'py>,
    vertices: &Bound<'py, PyAny>,
    faces: &Bound<'py, PyAny>,
    queries: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    PyMeshIndex::new(py, vertices, faces)?.closest_points(py, queries)
}
