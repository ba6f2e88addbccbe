use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};

use crate::error::{GeomError, Result};

/// An indexed triangle mesh.
///
/// Invariants (checked by [`TriMesh::new`]): every coordinate is finite, every face index
/// is `< positions.len()`, no face repeats a vertex, and `corner_uvs`, when present, has
/// one `[uv; 3]` per face with finite entries.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TriMesh {
    positions: Vec<Vec3>,
    faces: Vec<[u32; 3]>,
    corner_uvs: Option<Vec<[Vec2; 3]>>,
}

/// An axis-aligned bounding box.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Aabb {
    pub min: Vec3,
    pub max: Vec3,
}

impl Aabb {
    /// The box's extent along each axis.
    pub fn size(&self) -> Vec3 {
        self.max - self.min
    }

    /// The box's centre.
    pub fn center(&self) -> Vec3 {
        0.5 * (self.min + self.max)
    }

    /// The smallest box around `points`, or `None` when there are none.
    pub fn from_points(points: &[Vec3]) -> Option<Aabb> {
        let first = *points.first()?;
        let (min, max) = points
            .iter()
            .fold((first, first), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
        Some(Aabb { min, max })
    }
}

impl TriMesh {
    /// Build a mesh, validating the invariants listed on the type.
    pub fn new(
        positions: Vec<Vec3>,
        faces: Vec<[u32; 3]>,
        corner_uvs: Option<Vec<[Vec2; 3]>>,
    ) -> Result<Self> {
        if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
            return Err(GeomError::InvalidMesh(format!(
                "vertex {i} has a non-finite coordinate {:?}",
                positions[i]
            )));
        }
        let n = positions.len();
        for (fi, f) in faces.iter().enumerate() {
            if let Some(&bad) = f.iter().find(|&&v| v as usize >= n) {
                return Err(GeomError::InvalidMesh(format!(
                    "face {fi} references vertex {bad}, but there are only {n} vertices"
                )));
            }
            if f[0] == f[1] || f[1] == f[2] || f[0] == f[2] {
                return Err(GeomError::InvalidMesh(format!(
                    "face {fi} repeats a vertex: {f:?}"
                )));
            }
        }
        if let Some(uvs) = &corner_uvs {
            if uvs.len() != faces.len() {
                return Err(GeomError::InvalidMesh(format!(
                    "{} faces but {} face-corner UV triples",
                    faces.len(),
                    uvs.len()
                )));
            }
            if let Some(fi) = uvs.iter().position(|c| c.iter().any(|uv| !uv.is_finite())) {
                return Err(GeomError::InvalidMesh(format!(
                    "face {fi} has a non-finite UV"
                )));
            }
        }
        Ok(TriMesh {
            positions,
            faces,
            corner_uvs,
        })
    }

    /// Vertex positions, `[V]`.
    pub fn positions(&self) -> &[Vec3] {
        &self.positions
    }

    /// Triangles as vertex indices, `[F]`, counter-clockwise seen from outside.
    pub fn faces(&self) -> &[[u32; 3]] {
        &self.faces
    }

    /// Face-corner UVs, `[F][3]`, if the mesh has them.
    pub fn corner_uvs(&self) -> Option<&[[Vec2; 3]]> {
        self.corner_uvs.as_deref()
    }

    /// Number of vertices.
    pub fn num_vertices(&self) -> usize {
        self.positions.len()
    }

    /// Number of faces.
    pub fn num_faces(&self) -> usize {
        self.faces.len()
    }

    /// The same topology and UVs with new positions (e.g. a deformed or registered mesh).
    pub fn with_positions(&self, positions: Vec<Vec3>) -> Result<Self> {
        if positions.len() != self.positions.len() {
            return Err(GeomError::ShapeMismatch(format!(
                "mesh has {} vertices, new positions have {}",
                self.positions.len(),
                positions.len()
            )));
        }
        TriMesh::new(positions, self.faces.clone(), self.corner_uvs.clone())
    }

    /// The mesh with every vertex moved by its offset, `p_i + d_i` (`offsets` `[V]`): a
    /// template plus its registration's offsets. Errors when the lengths differ.
    pub fn displaced(&self, offsets: &[Vec3]) -> Result<Self> {
        if offsets.len() != self.positions.len() {
            return Err(GeomError::ShapeMismatch(format!(
                "mesh has {} vertices, {} offsets",
                self.positions.len(),
                offsets.len()
            )));
        }
        let moved = self.positions.iter().zip(offsets).map(|(p, d)| *p + *d);
        self.with_positions(moved.collect())
    }

    /// The same mesh with face-corner UVs replaced (or removed with `None`).
    pub fn with_corner_uvs(&self, corner_uvs: Option<Vec<[Vec2; 3]>>) -> Result<Self> {
        TriMesh::new(self.positions.clone(), self.faces.clone(), corner_uvs)
    }

    /// The mesh with every position transformed by `f` (scaling, rigid motions, …).
    pub fn map_positions(&self, f: impl Fn(Vec3) -> Vec3) -> Result<Self> {
        self.with_positions(self.positions.iter().map(|&p| f(p)).collect())
    }

    /// The positions of a face's three corners.
    pub fn triangle(&self, face: usize) -> [Vec3; 3] {
        let [a, b, c] = self.faces[face];
        [
            self.positions[a as usize],
            self.positions[b as usize],
            self.positions[c as usize],
        ]
    }

    /// The bounding box of the vertices, `None` for a mesh without vertices.
    pub fn bounding_box(&self) -> Option<Aabb> {
        Aabb::from_points(&self.positions)
    }

    /// Decompose into `(positions, faces, corner_uvs)`.
    pub fn into_parts(self) -> (Vec<Vec3>, Vec<[u32; 3]>, Option<Vec<[Vec2; 3]>>) {
        (self.positions, self.faces, self.corner_uvs)
    }
}
