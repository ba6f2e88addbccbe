//! The registration target: a scan's points and normals, and its surface when it has one.

use glam::Vec3;
use hc_geom::mesh::per_vertex_normals;
use hc_geom::{GeomError, TriMesh};

/// A scan in input units (FLAME metres): points with unit normals, and the triangle mesh
/// they came from when there is one (needed by [`super::DataTerm::PointToSurface`]).
#[derive(Clone, Debug)]
pub struct Scan {
    pub points: Vec<Vec3>,
    pub normals: Vec<Vec3>,
    pub mesh: Option<TriMesh>,
}

impl Scan {
    /// A scan mesh: its vertices, their area-weighted normals, and the mesh itself.
    pub fn from_mesh(mesh: TriMesh) -> Result<Self, GeomError> {
        if mesh.num_vertices() == 0 || mesh.num_faces() == 0 {
            return Err(GeomError::InvalidMesh("the scan mesh is empty".into()));
        }
        Ok(Scan {
            points: mesh.positions().to_vec(),
            normals: per_vertex_normals(&mesh),
            mesh: Some(mesh),
        })
    }

    /// A point cloud with normals (no surface).
    pub fn from_points(points: Vec<Vec3>, normals: Vec<Vec3>) -> Result<Self, GeomError> {
        if points.is_empty() {
            return Err(GeomError::InvalidArgument("the scan has no points".into()));
        }
        if normals.len() != points.len() {
            return Err(GeomError::ShapeMismatch(format!(
                "the scan has {} points but {} normals",
                points.len(),
                normals.len()
            )));
        }
        if let Some(i) = points.iter().position(|p| !p.is_finite()) {
            return Err(GeomError::InvalidArgument(format!(
                "scan point {i} is not finite ({})",
                points[i]
            )));
        }
        Ok(Scan {
            points,
            normals,
            mesh: None,
        })
    }

    /// The scan scaled by `s` (normals unchanged).
    pub fn scaled(&self, s: f32) -> Result<Scan, GeomError> {
        Ok(Scan {
            points: self.points.iter().map(|p| *p * s).collect(),
            normals: self.normals.clone(),
            mesh: match &self.mesh {
                Some(m) => Some(m.with_positions(m.positions().iter().map(|p| *p * s).collect())?),
                None => None,
            },
        })
    }
}
