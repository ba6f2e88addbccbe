//! UV maps (`hc_geom::uv`): baking per-vertex values into a `(C, H, W)` map through a
//! face-corner layout, and sampling maps back (bilinear, texel centres at
//! `u = (col + ½)/W`, `v = 1 − (row + ½)/H`). Maps are `f32` on the Rust side.

use hc_geom::uv::{BakeOptions, UvLayout, UvMap};
use pyo3::prelude::*;

use crate::arrays::{self, Precision};
use crate::error::IntoPyResult;
use crate::mesh::corner_uvs_from;

fn map_from(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(UvMap, Precision)> {
    let m = arrays::floats(obj, name)?;
    arrays::check_shape(name, &m.shape, &[None, None, None], "(C, H, W)")?;
    arrays::check_finite(&m, name)?;
    let [c, h, w] = [m.shape[0], m.shape[1], m.shape[2]];
    if c == 0 || h == 0 || w == 0 {
        return Err(arrays::value_error(format!(
            "{name} must have at least one channel, row and column, got ({c}, {h}, {w})"
        )));
    }
    let map = UvMap::new(c, h, w, m.to_f32()).py()?;
    Ok((map, m.precision))
}

/// Bake per-vertex `values` `(V, C)` of a mesh with `faces` `(F, 3)` and face-corner `uvs`
/// `(F, 3, 2)` into a `(C, height, width)` map: barycentric interpolation over the face
/// covering each texel centre, islands then grown by `padding` texels. Returns
/// `(map, covered)`: `covered` `(height, width)` bool, the texels faces covered before
/// padding.
#[pyfunction]
#[pyo3(signature = (values, faces, uvs, height, width, padding = 2))]
pub fn uv_bake<'py>(
    py: Python<'py>,
    values: &Bound<'py, PyAny>,
    faces: &Bound<'py, PyAny>,
    uvs: &Bound<'py, PyAny>,
    height: usize,
    width: usize,
    padding: u32,
) -> PyResult<Bound<'py, PyAny>> {
    let v = arrays::floats(values, "values")?;
    arrays::check_shape("values", &v.shape, &[None, None], "(V, C)")?;
    arrays::check_finite(&v, "values")?;
    let (n, c) = (v.shape[0], v.shape[1]);
    if c == 0 {
        return Err(arrays::value_error("values must have at least one channel"));
    }
    const MAX_SIDE: usize = 16_384;
    if height == 0 || width == 0 || height > MAX_SIDE || width > MAX_SIDE {
        return Err(arrays::value_error(format!(
            "height and width must be in 1..={MAX_SIDE}, got {height} × {width}"
        )));
    }
    // The map is allocated up front: bound it (2^30 values, 4 GiB of f32).
    if c.saturating_mul(height).saturating_mul(width) > 1 << 30 {
        return Err(arrays::value_error(format!(
            "a {c} × {height} × {width} map is over 2^30 values"
        )));
    }
    let f = arrays::faces(faces, "faces", n)?;
    let layout = UvLayout::new(corner_uvs_from(uvs, "uvs", f.len())?).py()?;
    let options = BakeOptions {
        width,
        height,
        padding,
    };
    let flat = v.to_f32();
    let baked = py
        .detach(|| hc_geom::uv::bake_vertex_values(n, &f, &layout, &flat, c, &options))
        .py()?;
    let map = arrays::to_numpy(
        py,
        baked.map.data().iter().map(|&x| f64::from(x)).collect(),
        &[c, height, width],
        v.precision,
    )?;
    let covered = arrays::bools_to_numpy(py, baked.covered, &[height, width])?;
    Ok((map, covered).into_pyobject(py)?.into_any())
}

/// Bilinear samples of `map` `(C, H, W)` at `uvs` `(N, 2)`: `(N, C)` (coordinates outside
/// the map clamp to its border texels).
#[pyfunction]
pub fn uv_sample<'py>(
    py: Python<'py>,
    map: &Bound<'py, PyAny>,
    uvs: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let (m, precision) = map_from(map, "map")?;
    let u = arrays::floats(uvs, "uvs")?;
    arrays::check_shape("uvs", &u.shape, &[None, Some(2)], "(N, 2)")?;
    arrays::check_finite(&u, "uvs")?;
    let pts = u.to_vec2();
    let out = py.detach(|| hc_geom::uv::sample_bilinear_cpu(&m, &pts));
    arrays::to_numpy(
        py,
        out.into_iter().map(f64::from).collect(),
        &[pts.len(), m.channels()],
        precision,
    )
}

/// Per-vertex values `(V, C)` read back from `map` `(C, H, W)` through the layout `uvs`
/// `(F, 3, 2)` of a mesh with `num_vertices` vertices and `faces`: the mean of the bilinear
/// samples at each vertex's distinct corner UVs (seam vertices have several). Vertices in
/// no face read 0.
#[pyfunction]
pub fn uv_sample_vertices<'py>(
    py: Python<'py>,
    map: &Bound<'py, PyAny>,
    faces: &Bound<'py, PyAny>,
    uvs: &Bound<'py, PyAny>,
    num_vertices: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let (m, precision) = map_from(map, "map")?;
    let f = arrays::faces(faces, "faces", num_vertices)?;
    let layout = UvLayout::new(corner_uvs_from(uvs, "uvs", f.len())?).py()?;
    let out = py
        .detach(|| hc_geom::uv::sample_vertex_values(&m, num_vertices, &f, &layout))
        .py()?;
    arrays::to_numpy(
        py,
        out.into_iter().map(f64::from).collect(),
        &[num_vertices, m.channels()],
        precision,
    )
}
