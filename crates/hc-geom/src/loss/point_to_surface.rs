//! Point-to-surface distances through closest faces found outside the graph.
//!
//! - **Points to a fixed mesh**: for moving points `x_i` and the closest points `c_i` on a
//!   fixed surface, `d_i = ‖x_i − c_i‖²`. With `c_i` held constant, `∂d_i/∂x_i = 2(x_i − c_i)`
//!   is the exact gradient of the squared distance to the surface (envelope theorem: the
//!   closest point moves, but `d` is stationary in it).
//! - **Fixed samples to a moving mesh**: for samples `s_k` with closest face `f_k` and
//!   barycentrics `β_k` on the current mesh, `d_k = ‖s_k − Σ_c β_kc v_{f_k,c}‖²`. Holding
//!   `(f_k, β_k)` fixed gives the exact gradient in the vertices (the minimum over the
//!   triangle is stationary in `β`, and the triangle's parametrisation does not depend on
//!   the vertices). PyTorch3D's `point_mesh_face_distance` differentiates the same quantity.

use burn::tensor::{Int, Tensor};

use super::{Reduction, check_len, reduce};
use crate::diff::{FaceIndices, dtype_like, row_norm2};
use crate::error::{GeomError, Result};

/// Squared distances `‖x_i − c_i‖²` from moving points `x` (`[N, 3]`) to their closest
/// points `closest` (`[N, 3]`, on a fixed surface; treated as constants).
///
/// `weights` `[N]` optional. `reduction`: `None` → `[N]`; `Mean` / `Sum` → `[1]`.
pub fn point_to_fixed_surface_distance(
    x: &Tensor<2>,
    closest: &Tensor<2>,
    weights: Option<Tensor<1>>,
    reduction: Reduction,
) -> Result<Tensor<1>> {
    let [n, c] = x.dims();
    if closest.dims() != [n, 3] || c != 3 {
        return Err(GeomError::ShapeMismatch(format!(
            "points {:?} and closest points {:?} must both be [N, 3]",
            x.dims(),
            closest.dims()
        )));
    }
    if let Some(w) = &weights {
        check_len(w, n, "point-to-surface weights")?;
    }
    let c = dtype_like(closest.clone().detach(), x);
    Ok(reduce(
        row_norm2(x.clone() - c).reshape([n]),
        weights,
        reduction,
    ))
}

/// Squared distances from fixed `samples` (`[S, 3]`) to a moving mesh `vertices` (`[V, 3]`,
/// topology `faces`) through each sample's closest face `face_ids` (`[S]` int) and
/// barycentrics `bary` (`[S, 3]`, constants): `‖s − Σ_c β_c v_{f,c}‖²`.
///
/// `weights` `[S]` optional. `reduction`: `None` → `[S]`; `Mean` / `Sum` → `[1]`.
/// `face_ids` must be `< F` (not checked on the device; the spatial queries guarantee it).
pub fn samples_to_moving_surface_distance(
    samples: &Tensor<2>,
    vertices: &Tensor<2>,
    faces: &FaceIndices,
    face_ids: &Tensor<1, Int>,
    bary: &Tensor<2>,
    weights: Option<Tensor<1>>,
    reduction: Reduction,
) -> Result<Tensor<1>> {
    faces.check_vertices(vertices, "moving-surface vertices")?;
    let [s, c] = samples.dims();
    if c != 3 || bary.dims() != [s, 3] || face_ids.dims() != [s] {
        return Err(GeomError::ShapeMismatch(format!(
            "samples {:?}, barycentrics {:?} and face ids {:?} must be [S, 3], [S, 3], [S]",
            samples.dims(),
            bary.dims(),
            face_ids.dims()
        )));
    }
    if let Some(w) = &weights {
        check_len(w, s, "surface-sample weights")?;
    }
    let bary = dtype_like(bary.clone().detach(), vertices);
    let point = (0..3)
        .map(|k| {
            let vid = faces.corners[k].clone().select(0, face_ids.clone());
            vertices.clone().select(0, vid) * bary.clone().narrow(1, k, 1)
        })
        .reduce(|a, b| a + b)
        .ok_or_else(|| GeomError::InvalidArgument("no corners".into()))?;
    let target = dtype_like(samples.clone().detach(), vertices);
    Ok(reduce(
        row_norm2(target - point).reshape([s]),
        weights,
        reduction,
    ))
}

/// Per-point distances with the discrete choices behind them.
#[derive(Clone, Debug)]
pub struct SurfaceDistances {
    /// `[N]` per-point squared distances (`Reduction::None`) or the reduced `[1]`.
    pub distance: Tensor<1>,
    /// The closest face of every point, `[N]`.
    pub faces: Vec<u32>,
    /// Barycentrics of the closest point in its face, `[N]`.
    pub bary: Vec<[f32; 3]>,
}

/// A fixed mesh (e.g. the scan) with its BVH kept between calls, for distances from moving
/// points to it.
pub struct FixedSurface {
    index: crate::spatial::MeshIndex,
}

impl FixedSurface {
    /// Index `mesh` once.
    pub fn new(mesh: &crate::mesh::TriMesh) -> Result<Self> {
        Ok(FixedSurface {
            index: crate::spatial::MeshIndex::build(mesh)?,
        })
    }

    /// Squared distances from `x` (`[N, 3]`, moving) to the surface: reads `x` back, finds
    /// the closest points, and builds [`point_to_fixed_surface_distance`] on them.
    pub fn distances(
        &self,
        x: &Tensor<2>,
        weights: Option<Tensor<1>>,
        reduction: Reduction,
    ) -> Result<SurfaceDistances> {
        let pts = crate::tensor::tensor_to_points(x.clone())?;
        let hits = self.index.closest_points(&pts);
        let closest: Vec<glam::Vec3> = hits.iter().map(|h| h.point).collect();
        let c = crate::tensor::points_to_tensor(&closest, &x.device(), x.dtype());
        Ok(SurfaceDistances {
            distance: point_to_fixed_surface_distance(x, &c, weights, reduction)?,
            faces: hits.iter().map(|h| h.face).collect(),
            bary: hits.iter().map(|h| h.bary).collect(),
        })
    }
}

/// A moving mesh (a template being fitted) for distances from fixed samples to it: the
/// topology's index tensors are kept, the BVH is rebuilt from the current positions on
/// every call.
pub struct MovingSurface {
    template: crate::mesh::TriMesh,
    faces: FaceIndices,
}

impl MovingSurface {
    /// Keep `template`'s topology (its positions are replaced on every call).
    pub fn new(template: &crate::mesh::TriMesh, device: &burn::tensor::Device) -> Result<Self> {
        Ok(MovingSurface {
            faces: FaceIndices::new(template.num_vertices(), template.faces(), device)?,
            template: template.clone(),
        })
    }

    /// Squared distances from `samples` (`[S]`, fixed) to the mesh with vertices
    /// `vertices` (`[V, 3]`, moving): closest face + barycentrics on the current mesh, then
    /// [`samples_to_moving_surface_distance`] (differentiable in `vertices`).
    pub fn distances(
        &self,
        samples: &[glam::Vec3],
        vertices: &Tensor<2>,
        weights: Option<Tensor<1>>,
        reduction: Reduction,
    ) -> Result<SurfaceDistances> {
        let current = self
            .template
            .with_positions(crate::tensor::tensor_to_points(vertices.clone())?)?;
        let hits = crate::spatial::MeshIndex::build(&current)?.closest_points(samples);
        let device = vertices.device();
        let s = crate::tensor::points_to_tensor(samples, &device, vertices.dtype());
        let faces: Vec<u32> = hits.iter().map(|h| h.face).collect();
        let bary: Vec<[f32; 3]> = hits.iter().map(|h| h.bary).collect();
        let ids = crate::tensor::indices_to_tensor(&faces, &device);
        let b = crate::tensor::floats_to_tensor(
            bary.iter().flat_map(|w| w.map(f64::from)).collect(),
            [bary.len(), 3],
            &device,
            vertices.dtype(),
        );
        Ok(SurfaceDistances {
            distance: samples_to_moving_surface_distance(
                &s,
                vertices,
                &self.faces,
                &ids,
                &b,
                weights,
                reduction,
            )?,
            faces,
            bary,
        })
    }
}
