//! numpy ↔ Rust conversion: float arrays of either precision and any strides in, arrays of
//! the caller's precision out, with shape checks that name the argument.
//!
//! Inputs are read through `numpy`'s readonly views, so C-contiguous, Fortran-ordered and
//! strided arrays are all read in logical (row-major) order. Anything that is not a float32
//! or float64 array (a list, an int array) goes through `numpy.asarray(x, float64)` first.

use glam::{Vec2, Vec3};
use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{IntoPyArray, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// The float precision of an input, which outputs follow.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Precision {
    F32,
    F64,
}

impl Precision {
    /// The burn dtype of this precision.
    pub fn dtype(self) -> burn::tensor::DType {
        match self {
            Precision::F32 => burn::tensor::DType::F32,
            Precision::F64 => burn::tensor::DType::F64,
        }
    }

    /// The wider of two precisions (f64 when either input is f64).
    pub fn max(self, other: Precision) -> Precision {
        if self == Precision::F64 || other == Precision::F64 {
            Precision::F64
        } else {
            Precision::F32
        }
    }
}

/// A float array read from Python: row-major values widened to `f64`, its shape and the
/// precision it came in.
#[derive(Clone, Debug)]
pub struct Floats {
    pub values: Vec<f64>,
    pub shape: Vec<usize>,
    pub precision: Precision,
}

impl Floats {
    /// The rows of an `(N, 3)` array as `f32` points.
    pub fn to_vec3(&self) -> Vec<Vec3> {
        self.values
            .chunks_exact(3)
            .map(|p| Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32))
            .collect()
    }

    /// The rows of an `(N, 2)` array as `f32` UVs.
    pub fn to_vec2(&self) -> Vec<Vec2> {
        self.values
            .chunks_exact(2)
            .map(|p| Vec2::new(p[0] as f32, p[1] as f32))
            .collect()
    }

    /// The values as `f32`.
    pub fn to_f32(&self) -> Vec<f32> {
        self.values.iter().map(|&v| v as f32).collect()
    }

    /// Number of rows (the first dimension).
    pub fn rows(&self) -> usize {
        self.shape.first().copied().unwrap_or(0)
    }
}

/// A `ValueError` with `message`.
pub fn value_error(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

fn shape_text(shape: &[usize]) -> String {
    let parts: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    if parts.len() == 1 {
        format!("({},)", parts[0])
    } else {
        format!("({})", parts.join(", "))
    }
}

/// `Err(ValueError)` unless `shape` matches `expected` (`None` = any size); `pattern` is
/// the expected shape as the message shows it, e.g. `"(N, 3)"`.
pub fn check_shape(
    name: &str,
    shape: &[usize],
    expected: &[Option<usize>],
    pattern: &str,
) -> PyResult<()> {
    let ok = shape.len() == expected.len()
        && shape
            .iter()
            .zip(expected)
            .all(|(&d, e)| e.is_none_or(|e| e == d));
    if ok {
        Ok(())
    } else {
        Err(value_error(format!(
            "{name} must have shape {pattern}, got {}",
            shape_text(shape)
        )))
    }
}

fn from_view<T: Copy + Into<f64> + numpy::Element>(
    a: &PyReadonlyArrayDyn<'_, T>,
    precision: Precision,
) -> Floats {
    let view = a.as_array();
    Floats {
        values: view.iter().map(|&v| v.into()).collect(),
        shape: a.shape().to_vec(),
        precision,
    }
}

/// Any float array-like as [`Floats`]; `name` is the argument's name for error messages.
pub fn floats(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Floats> {
    if let Ok(a) = obj.extract::<PyReadonlyArrayDyn<'_, f32>>() {
        return Ok(from_view(&a, Precision::F32));
    }
    if let Ok(a) = obj.extract::<PyReadonlyArrayDyn<'_, f64>>() {
        return Ok(from_view(&a, Precision::F64));
    }
    let np = obj.py().import("numpy")?;
    let converted = np
        .call_method1("asarray", (obj, "float64"))
        .map_err(|e| value_error(format!("{name} cannot be read as a float array: {e}")))?;
    let a = converted
        .extract::<PyReadonlyArrayDyn<'_, f64>>()
        .map_err(|e| value_error(format!("{name} cannot be read as a float array: {e}")))?;
    Ok(from_view(&a, Precision::F64))
}

/// [`floats`] checked to be `(N, 3)` with finite values.
pub fn points(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Floats> {
    let f = floats(obj, name)?;
    check_shape(name, &f.shape, &[None, Some(3)], "(N, 3)")?;
    check_finite(&f, name)?;
    Ok(f)
}

/// `Err(ValueError)` naming the first non-finite entry.
pub fn check_finite(f: &Floats, name: &str) -> PyResult<()> {
    match f.values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(value_error(format!(
            "{name} has a non-finite value at flat index {i}"
        ))),
    }
}

/// An integer array-like of any int dtype as non-negative `u32` values with its shape.
pub fn indices(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(Vec<u32>, Vec<usize>)> {
    fn convert<T: Copy + numpy::Element + TryInto<u32> + std::fmt::Display>(
        a: &PyReadonlyArrayDyn<'_, T>,
        name: &str,
    ) -> PyResult<(Vec<u32>, Vec<usize>)> {
        let view = a.as_array();
        let mut out = Vec::with_capacity(view.len());
        for &v in view.iter() {
            out.push(
                v.try_into().map_err(|_| {
                    value_error(format!("{name} has the index {v}, outside 0..2^32"))
                })?,
            );
        }
        Ok((out, a.shape().to_vec()))
    }
    if let Ok(a) = obj.extract::<PyReadonlyArrayDyn<'_, i64>>() {
        return convert(&a, name);
    }
    if let Ok(a) = obj.extract::<PyReadonlyArrayDyn<'_, i32>>() {
        return convert(&a, name);
    }
    if let Ok(a) = obj.extract::<PyReadonlyArrayDyn<'_, u32>>() {
        return convert(&a, name);
    }
    if let Ok(a) = obj.extract::<PyReadonlyArrayDyn<'_, u64>>() {
        return convert(&a, name);
    }
    if let Ok(a) = obj.extract::<PyReadonlyArrayDyn<'_, f32>>() {
        return Err(value_error(format!(
            "{name} must be an integer array, got float32 of shape {}",
            shape_text(a.shape())
        )));
    }
    if let Ok(a) = obj.extract::<PyReadonlyArrayDyn<'_, f64>>() {
        return Err(value_error(format!(
            "{name} must be an integer array, got float64 of shape {}",
            shape_text(a.shape())
        )));
    }
    let np = obj.py().import("numpy")?;
    let converted = np
        .call_method1("asarray", (obj, "int64"))
        .map_err(|e| value_error(format!("{name} cannot be read as an integer array: {e}")))?;
    let a = converted
        .extract::<PyReadonlyArrayDyn<'_, i64>>()
        .map_err(|e| value_error(format!("{name} cannot be read as an integer array: {e}")))?;
    convert(&a, name)
}

/// Triangle faces `(F, 3)` of any int dtype; every index must be `< num_vertices`.
pub fn faces(obj: &Bound<'_, PyAny>, name: &str, num_vertices: usize) -> PyResult<Vec<[u32; 3]>> {
    let (flat, shape) = indices(obj, name)?;
    check_shape(name, &shape, &[None, Some(3)], "(F, 3)")?;
    if let Some(&bad) = flat.iter().find(|&&i| i as usize >= num_vertices) {
        return Err(value_error(format!(
            "{name} references vertex {bad} but there are {num_vertices} vertices"
        )));
    }
    Ok(flat.chunks_exact(3).map(|f| [f[0], f[1], f[2]]).collect())
}

/// A boolean array `(n,)`.
pub fn mask(obj: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<Vec<bool>> {
    let a = obj.extract::<PyReadonlyArrayDyn<'_, bool>>().map_err(|_| {
        value_error(format!(
            "{name} must be a boolean numpy array of shape ({n},)"
        ))
    })?;
    check_shape(name, a.shape(), &[Some(n)], &format!("({n},)"))?;
    Ok(a.as_array().iter().copied().collect())
}

/// A new numpy array of `shape` holding `values`, in `precision`.
pub fn to_numpy<'py>(
    py: Python<'py>,
    values: Vec<f64>,
    shape: &[usize],
    precision: Precision,
) -> PyResult<Bound<'py, PyAny>> {
    let bad_shape = |e: numpy::ndarray::ShapeError| value_error(format!("internal shape: {e}"));
    Ok(match precision {
        Precision::F64 => ArrayD::from_shape_vec(IxDyn(shape), values)
            .map_err(bad_shape)?
            .into_pyarray(py)
            .into_any(),
        Precision::F32 => {
            let v: Vec<f32> = values.into_iter().map(|v| v as f32).collect();
            ArrayD::from_shape_vec(IxDyn(shape), v)
                .map_err(bad_shape)?
                .into_pyarray(py)
                .into_any()
        }
    })
}

/// `[N]` points as an `(N, 3)` array in `precision`.
pub fn points_to_numpy<'py>(
    py: Python<'py>,
    points: &[Vec3],
    precision: Precision,
) -> PyResult<Bound<'py, PyAny>> {
    let flat: Vec<f64> = points
        .iter()
        .flat_map(|p| [f64::from(p.x), f64::from(p.y), f64::from(p.z)])
        .collect();
    to_numpy(py, flat, &[points.len(), 3], precision)
}

/// Any `i64`-convertible values as an int64 array of `shape`.
pub fn ints_to_numpy<'py>(
    py: Python<'py>,
    values: Vec<i64>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    Ok(ArrayD::from_shape_vec(IxDyn(shape), values)
        .map_err(|e| value_error(format!("internal shape: {e}")))?
        .into_pyarray(py)
        .into_any())
}

/// Faces as an `(F, 3)` int64 array.
pub fn faces_to_numpy<'py>(py: Python<'py>, faces: &[[u32; 3]]) -> PyResult<Bound<'py, PyAny>> {
    let flat: Vec<i64> = faces.iter().flat_map(|f| f.map(i64::from)).collect();
    ints_to_numpy(py, flat, &[faces.len(), 3])
}

/// Booleans as a bool array of `shape`.
pub fn bools_to_numpy<'py>(
    py: Python<'py>,
    values: Vec<bool>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    Ok(ArrayD::from_shape_vec(IxDyn(shape), values)
        .map_err(|e| value_error(format!("internal shape: {e}")))?
        .into_pyarray(py)
        .into_any())
}
