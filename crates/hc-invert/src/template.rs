//! A dense template with a UV layout, ready to receive a generated map: the graph
//! `offsets(map)` samples the map at every vertex's UV copies (the differentiable bilinear
//! sampler) and averages the copies of seam vertices, as `headcraft uv sample` does.

use burn::tensor::{Device, IndexingUpdateOp, Int, Tensor};
use glam::Vec3;
use hc_geom::TriMesh;
use hc_geom::backend::default_float_dtype;
use hc_geom::tensor::{floats_to_tensor, indices_to_tensor, points_to_tensor};
use hc_geom::uv::{UvLayout, sample_bilinear, vertex_corner_uvs};

use crate::error::{Result, invalid};

/// UVs closer than this are one copy of a vertex (the CLI's seam tolerance).
pub const SEAM_TOLERANCE: f32 = 1e-4;

/// A dense template mesh and its vertex UV copies on a device.
pub struct UvTemplate {
    pub mesh: TriMesh,
    /// `[V, 3]` rest positions.
    pub positions: Tensor<2>,
    /// `[K, 2]` every distinct (vertex, UV) copy.
    uvs: Tensor<2>,
    /// `[K]` the vertex of each copy.
    vertex: Tensor<1, Int>,
    /// `[K, 1]` `1 / copies(vertex)`.
    weight: Tensor<2>,
}

impl UvTemplate {
    /// `mesh` (`[V]` vertices) with `layout` (one UV triple per face). Errors if the layout
    /// does not fit or a vertex has no UV.
    pub fn new(mesh: &TriMesh, layout: &UvLayout, device: &Device) -> Result<Self> {
        let nv = mesh.num_vertices();
        let copies = vertex_corner_uvs(nv, mesh.faces(), layout, SEAM_TOLERANCE)?;
        if let Some(v) = copies.iter().position(|c| c.is_empty()) {
            return invalid(format!(
                "template vertex {v} lies in no face (it has no UV)"
            ));
        }
        let dtype = default_float_dtype(device);
        let (mut uv, mut vid, mut w) = (Vec::new(), Vec::new(), Vec::new());
        for (v, list) in copies.iter().enumerate() {
            for c in list {
                uv.extend([c.x as f64, c.y as f64]);
                vid.push(v as u32);
                w.push(1.0 / list.len() as f64);
            }
        }
        let k = vid.len();
        Ok(UvTemplate {
            mesh: mesh.clone(),
            positions: points_to_tensor(mesh.positions(), device, dtype),
            uvs: floats_to_tensor(uv, [k, 2], device, dtype),
            vertex: indices_to_tensor(&vid, device),
            weight: floats_to_tensor(w, [k, 1], device, dtype),
        })
    }

    /// From a mesh that carries its own face-corner UVs.
    pub fn from_mesh(mesh: &TriMesh, device: &Device) -> Result<Self> {
        let layout = UvLayout::from_mesh(mesh)?;
        Self::new(mesh, &layout, device)
    }

    pub fn num_vertices(&self) -> usize {
        self.mesh.num_vertices()
    }

    /// Per-vertex offsets read from `map` (`[1, 3, H, W]`, mesh units) → `[V, 3]`:
    /// `o_v = (1/|C_v|) Σ_{c ∈ C_v} bilinear(map, uv_c)`. Differentiable in `map`.
    pub fn offsets(&self, map: Tensor<4>) -> Result<Tensor<2>> {
        let [b, c, _, _] = map.dims();
        if b != 1 || c != 3 {
            return invalid(format!(
                "a template takes one 3-channel offset map, got [{b}, {c}, …]"
            ));
        }
        let s = sample_bilinear(map, self.uvs.clone())?; // [1, K, 3]
        let k = s.dims()[1];
        let s = s.reshape([k, 3]) * self.weight.clone().cast(self.positions.dtype());
        let zeros = Tensor::zeros([self.num_vertices(), 3], (&s.device(), s.dtype()));
        Ok(zeros.select_assign(0, self.vertex.clone(), s, IndexingUpdateOp::Add))
    }

    /// Template + offsets: `[V, 3]`.
    pub fn displaced(&self, map: Tensor<4>) -> Result<Tensor<2>> {
        Ok(self.positions.clone() + self.offsets(map)?)
    }

    /// The mesh with `positions` (`[V]`).
    pub fn with_positions(&self, positions: Vec<Vec3>) -> Result<TriMesh> {
        Ok(self.mesh.with_positions(positions)?)
    }
}
