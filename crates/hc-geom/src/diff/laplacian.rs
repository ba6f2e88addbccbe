//! Discrete Laplacians as gathers + scatter-adds over index tensors fixed per topology.
//!
//! - Uniform (umbrella) operator: `(L x)_i = (1/dᵢ) Σ_{j ∈ N(i)} x_j − x_i`, i.e. `L = D⁻¹A − I`
//!   (Taubin, "A signal processing approach to fair surface design", SIGGRAPH 1995;
//!   PyTorch3D `laplacian`; HeadCraft's Laplacian term).
//! - Cotangent operator: `(C f)_i = Σ_j ½(cot α_ij + cot β_ij)(f_j − f_i)` with the angles
//!   opposite edge `ij`, and the barycentric mass matrix `M_ii = Σ_{f ∋ i} A_f / 3`;
//!   `Δf = M⁻¹ C f` is the Laplace–Beltrami operator, `Δx = −2H n` on positions (Meyer et
//!   al., "Discrete differential-geometry operators for triangulated 2-manifolds", 2003;
//!   libigl `cotmatrix`, `massmatrix`). Weights are functions of the positions, so the
//!   operator is differentiable in them as well as in the field.

use burn::tensor::{Device, IndexingUpdateOp, Int, Tensor, TensorData};

use super::faces::validate_faces;
use super::normals::safe_norm;
use super::{FaceIndices, dtype_like, face_area_vectors};
use crate::error::{GeomError, Result};
use crate::mesh::unique_edges;

/// The uniform Laplacian `L = D⁻¹A − I` of a fixed topology.
///
/// Holds the directed edge list (`src`, `dst`, both `[2E]`) and `1/dᵢ` (`[V, 1]`); build once
/// per topology, apply to any `[V, C]` field. Isolated vertices (`dᵢ = 0`) get `(L x)_i = 0`.
#[derive(Clone, Debug)]
pub struct UniformLaplacian {
    src: Tensor<1, Int>,
    dst: Tensor<1, Int>,
    inv_degree: Tensor<2>,
    has_neighbours: Tensor<2>,
    degree: Vec<u32>,
    num_vertices: usize,
}

impl UniformLaplacian {
    /// Build from `faces` (`[F][3]`, indices `< num_vertices`) on `device`.
    pub fn new(num_vertices: usize, faces: &[[u32; 3]], device: &Device) -> Result<Self> {
        validate_faces(num_vertices, faces)?;
        let edges = unique_edges(faces);
        Ok(Self::from_edges(num_vertices, &edges, device))
    }

    /// Build from undirected edges `[E][2]` (each listed once).
    fn from_edges(num_vertices: usize, edges: &[[u32; 2]], device: &Device) -> Self {
        let mut src = Vec::with_capacity(edges.len() * 2);
        let mut dst = Vec::with_capacity(edges.len() * 2);
        let mut degree = vec![0u32; num_vertices];
        for &[a, b] in edges {
            src.extend([i64::from(a), i64::from(b)]);
            dst.extend([i64::from(b), i64::from(a)]);
            degree[a as usize] += 1;
            degree[b as usize] += 1;
        }
        let n = src.len();
        let inv: Vec<f64> = degree
            .iter()
            .map(|&d| if d == 0 { 0.0 } else { 1.0 / f64::from(d) })
            .collect();
        let has: Vec<f64> = degree.iter().map(|&d| f64::from(u8::from(d > 0))).collect();
        let dtype = crate::backend::default_float_dtype(device);
        UniformLaplacian {
            src: Tensor::from_data(TensorData::new(src, [n]), device),
            dst: Tensor::from_data(TensorData::new(dst, [n]), device),
            inv_degree: crate::tensor::floats_to_tensor(inv, [num_vertices, 1], device, dtype),
            has_neighbours: crate::tensor::floats_to_tensor(has, [num_vertices, 1], device, dtype),
            degree,
            num_vertices,
        }
    }

    /// `V`.
    pub fn num_vertices(&self) -> usize {
        self.num_vertices
    }

    /// The degree `dᵢ` (number of neighbours) of every vertex, `[V]`.
    pub fn degrees(&self) -> &[u32] {
        &self.degree
    }

    /// `A x` (sum over neighbours): `[V, C]` → `[V, C]`.
    pub fn adjacency_sum(&self, x: &Tensor<2>) -> Tensor<2> {
        let [v, c] = x.dims();
        let gathered = x.clone().select(0, self.dst.clone());
        Tensor::zeros([v, c], (&x.device(), x.dtype())).select_assign(
            0,
            self.src.clone(),
            gathered,
            IndexingUpdateOp::Add,
        )
    }

    /// `L x = D⁻¹A x − x`: `x` `[V, C]` → `[V, C]`. Errors if `x` has the wrong row count.
    pub fn apply(&self, x: &Tensor<2>) -> Result<Tensor<2>> {
        check_rows(x, self.num_vertices, "uniform Laplacian input")?;
        let inv = dtype_like(self.inv_degree.clone(), x);
        let has = dtype_like(self.has_neighbours.clone(), x);
        Ok(self.adjacency_sum(x) * inv - x.clone() * has)
    }
}

/// The cotangent Laplacian and barycentric mass matrix of a fixed topology; the weights are
/// recomputed from the positions on every call (differentiably).
#[derive(Clone, Debug)]
pub struct CotanLaplacian {
    faces: FaceIndices,
    eps: f64,
}

impl CotanLaplacian {
    /// Build from `faces` on `device`. `eps` (a squared length, e.g. `1e-12` in metres²)
    /// regularises `cot θ = (u·v) / sqrt(‖u×v‖² + eps²)` so a degenerate triangle gives a
    /// large but finite weight instead of NaN.
    pub fn new(num_vertices: usize, faces: &[[u32; 3]], eps: f64, device: &Device) -> Result<Self> {
        if !(eps >= 0.0 && eps.is_finite()) {
            return Err(GeomError::InvalidArgument(format!(
                "cotangent eps must be finite and ≥ 0, got {eps}"
            )));
        }
        Ok(CotanLaplacian {
            faces: FaceIndices::new(num_vertices, faces, device)?,
            eps,
        })
    }

    /// The face index tensors.
    pub fn faces(&self) -> &FaceIndices {
        &self.faces
    }

    /// `cot θ_k` of the angle at corner `k` of every face: `x` `[V, 3]` → `[F, 3]`.
    pub fn cotangents(&self, x: &Tensor<2>) -> Result<Tensor<2>> {
        self.faces.check_vertices(x, "cotangent positions")?;
        let p = self.faces.gather_corners(x);
        let cots: Vec<Tensor<2>> = (0..3)
            .map(|k| {
                let u = p[(k + 1) % 3].clone() - p[k].clone();
                let v = p[(k + 2) % 3].clone() - p[k].clone();
                let dot = (u.clone() * v.clone()).sum_dim(1);
                dot / safe_norm(u.cross(v, 1), self.eps)
            })
            .collect();
        Ok(Tensor::cat(cots, 1))
    }

    /// `C f`, `(C f)_i = Σ_j ½(cot α_ij + cot β_ij)(f_j − f_i)`, with weights from `x`
    /// (`[V, 3]`) applied to `field` (`[V, C]`; `field = x` for positions, or offsets).
    /// Negative semi-definite; zero on constant fields.
    pub fn apply_stiffness(&self, x: &Tensor<2>, field: &Tensor<2>) -> Result<Tensor<2>> {
        check_rows(
            field,
            self.faces.num_vertices(),
            "cotangent Laplacian field",
        )?;
        let cot = self.cotangents(x)?;
        let [v, c] = field.dims();
        let f = self.faces.gather_corners(field);
        let mut out = Tensor::zeros([v, c], (&field.device(), field.dtype()));
        for k in 0..3 {
            let (a, b) = ((k + 1) % 3, (k + 2) % 3);
            let w = dtype_like(cot.clone().narrow(1, k, 1), field).mul_scalar(0.5);
            let d = (f[b].clone() - f[a].clone()) * w;
            out = out
                .select_assign(
                    0,
                    self.faces.corners[a].clone(),
                    d.clone(),
                    IndexingUpdateOp::Add,
                )
                .select_assign(
                    0,
                    self.faces.corners[b].clone(),
                    d.neg(),
                    IndexingUpdateOp::Add,
                );
        }
        Ok(out)
    }

    /// Barycentric mass `M_ii = Σ_{f ∋ i} A_f / 3` from `x` `[V, 3]` → `[V, 1]`.
    pub fn mass(&self, x: &Tensor<2>) -> Result<Tensor<2>> {
        self.faces.check_vertices(x, "mass-matrix positions")?;
        Ok(mass_matrix_barycentric(x, &self.faces, self.eps)
            .reshape([self.faces.num_vertices(), 1]))
    }

    /// `Δf = M⁻¹ C f` (Laplace–Beltrami; `Δx = −2H n` for `field = x`): `[V, C]`.
    /// Isolated vertices (zero mass, zero stiffness) get 0.
    pub fn laplace_beltrami(&self, x: &Tensor<2>, field: &Tensor<2>) -> Result<Tensor<2>> {
        let cf = self.apply_stiffness(x, field)?;
        let m = dtype_like(self.mass(x)?, field).clamp_min(1e-30);
        Ok(cf / m)
    }
}

/// Barycentric vertex areas `M_ii = Σ_{f ∋ i} A_f / 3` (libigl `massmatrix`,
/// `MASSMATRIX_TYPE_BARYCENTRIC`): `x` `[V, 3]` → `[V]`. Face areas use
/// `½ sqrt(‖a_f‖² + eps²)` (see [`super::face_areas`]).
pub fn mass_matrix_barycentric(x: &Tensor<2>, faces: &FaceIndices, eps: f64) -> Tensor<1> {
    let area = safe_norm(face_area_vectors(x, faces), eps).mul_scalar(1.0 / 6.0);
    let [v, _] = x.dims();
    let mut m = Tensor::<2>::zeros([v, 1], (&x.device(), x.dtype()));
    for c in faces.corners.clone() {
        m = m.select_assign(0, c, area.clone(), IndexingUpdateOp::Add);
    }
    m.reshape([v])
}

fn check_rows(x: &Tensor<2>, v: usize, what: &str) -> Result<()> {
    let [n, _] = x.dims();
    if n != v {
        return Err(GeomError::ShapeMismatch(format!(
            "{what} has {n} rows but the topology has {v} vertices"
        )));
    }
    Ok(())
}
