//! The one conversion module between CPU-side meshes (`glam`) and graph-side tensors.
//!
//! Positions are `[N, 3]` float tensors, faces `[F, 3]` int tensors, face-corner UVs
//! `[F, 3, 2]` float tensors. Float tensors are created in the dtype the caller asks for
//! (`f32` by default, `f64` for gradient checks) so no silent cast happens.

use burn::tensor::{DType, Device, Int, Tensor, TensorData};
use glam::{Vec2, Vec3};

use crate::error::{GeomError, Result};
use crate::mesh::TriMesh;

/// Points `[N]` → `[N, 3]` float tensor of dtype `dtype`.
pub fn points_to_tensor(points: &[Vec3], device: &Device, dtype: DType) -> Tensor<2> {
    if dtype == DType::F32 {
        // Straight from f32 (the f64 route below rounds back to the same values).
        let flat: Vec<f32> = points.iter().flat_map(|p| p.to_array()).collect();
        return Tensor::from_data(TensorData::new(flat, [points.len(), 3]), (device, dtype));
    }
    let flat: Vec<f64> = points
        .iter()
        .flat_map(|p| [p.x as f64, p.y as f64, p.z as f64])
        .collect();
    floats_to_tensor(flat, [points.len(), 3], device, dtype)
}

/// Row-major `values` of `shape` → float tensor of dtype `dtype`.
pub fn floats_to_tensor<const D: usize>(
    values: Vec<f64>,
    shape: [usize; D],
    device: &Device,
    dtype: DType,
) -> Tensor<D> {
    let data = match dtype {
        DType::F64 => TensorData::new(values, shape),
        _ => TensorData::new(
            values.into_iter().map(|v| v as f32).collect::<Vec<f32>>(),
            shape,
        ),
    };
    Tensor::from_data(data, (device, dtype))
}

/// Faces `[F]` → `[F, 3]` int tensor.
pub fn faces_to_tensor(faces: &[[u32; 3]], device: &Device) -> Tensor<2, Int> {
    let flat: Vec<i64> = faces.iter().flat_map(|f| f.map(i64::from)).collect();
    Tensor::from_data(TensorData::new(flat, [faces.len(), 3]), device)
}

/// Indices `[N]` → `[N]` int tensor (for `select` / `gather`).
pub fn indices_to_tensor(indices: &[u32], device: &Device) -> Tensor<1, Int> {
    let flat: Vec<i64> = indices.iter().map(|&i| i64::from(i)).collect();
    Tensor::from_data(TensorData::new(flat, [indices.len()]), device)
}

/// Face-corner UVs `[F][3]` → `[F, 3, 2]` float tensor.
pub fn corner_uvs_to_tensor(uvs: &[[Vec2; 3]], device: &Device, dtype: DType) -> Tensor<3> {
    let flat: Vec<f64> = uvs
        .iter()
        .flat_map(|c| {
            c.iter()
                .flat_map(|uv| [uv.x as f64, uv.y as f64])
                .collect::<Vec<_>>()
        })
        .collect();
    floats_to_tensor(flat, [uvs.len(), 3, 2], device, dtype)
}

/// The values of a float tensor as `f64`, row-major.
pub fn tensor_to_f64<const D: usize>(tensor: Tensor<D>) -> Result<Vec<f64>> {
    tensor
        .into_data()
        .try_into_vec_as::<f64>()
        .map_err(|e| GeomError::InvalidArgument(format!("tensor readback failed: {e:?}")))
}

/// The values of a float tensor as `f32`, row-major.
pub fn tensor_to_f32<const D: usize>(tensor: Tensor<D>) -> Result<Vec<f32>> {
    tensor
        .into_data()
        .try_into_vec_as::<f32>()
        .map_err(|e| GeomError::InvalidArgument(format!("tensor readback failed: {e:?}")))
}

/// `[N, 3]` float tensor → points.
pub fn tensor_to_points(tensor: Tensor<2>) -> Result<Vec<Vec3>> {
    let [n, c] = tensor.dims();
    if c != 3 {
        return Err(GeomError::ShapeMismatch(format!(
            "expected [N, 3] points, got [{n}, {c}]"
        )));
    }
    let flat = tensor_to_f32(tensor)?;
    Ok(flat
        .chunks_exact(3)
        .map(|p| Vec3::new(p[0], p[1], p[2]))
        .collect())
}

/// `[F, 3]` int tensor → faces (every index must fit in `u32`).
pub fn tensor_to_faces(tensor: Tensor<2, Int>) -> Result<Vec<[u32; 3]>> {
    let [f, c] = tensor.dims();
    if c != 3 {
        return Err(GeomError::ShapeMismatch(format!(
            "expected [F, 3] faces, got [{f}, {c}]"
        )));
    }
    let flat = tensor
        .into_data()
        .try_into_vec_as::<i64>()
        .map_err(|e| GeomError::InvalidArgument(format!("tensor readback failed: {e:?}")))?;
    flat.chunks_exact(3)
        .map(|t| {
            let mut out = [0u32; 3];
            for (o, &v) in out.iter_mut().zip(t) {
                *o = u32::try_from(v)
                    .map_err(|_| GeomError::InvalidMesh(format!("face index {v} out of range")))?;
            }
            Ok(out)
        })
        .collect()
}

/// A mesh's positions and faces as tensors: `([V, 3] float, [F, 3] int)`.
pub fn mesh_to_tensors(
    mesh: &TriMesh,
    device: &Device,
    dtype: DType,
) -> (Tensor<2>, Tensor<2, Int>) {
    (
        points_to_tensor(mesh.positions(), device, dtype),
        faces_to_tensor(mesh.faces(), device),
    )
}

/// A mesh with `template`'s faces and UVs and the positions in `positions` (`[V, 3]`).
pub fn mesh_from_tensor(template: &TriMesh, positions: Tensor<2>) -> Result<TriMesh> {
    template.with_positions(tensor_to_points(positions)?)
}
