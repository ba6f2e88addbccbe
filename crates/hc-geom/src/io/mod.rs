//! File IO: OBJ, PLY, NPY/NPZ, PNG. Every reader validates what it returns and names the
//! file in its errors (never panics on malformed input); every writer writes atomically
//! (temporary file, then rename).

mod atomic;
mod npy;
mod obj;
mod ply;
mod png;

use std::path::Path;

use glam::Vec3;

pub use atomic::{
    clear_stale_temporaries, process_may_run, temporary_target, write_atomic, write_atomic_with,
};
pub use npy::{
    MAX_NPZ_ARRAY_BYTES, Npz, NpzValue, read_npy_f32, read_npy_f64, write_npy, write_npz,
};
pub use obj::{read_obj, read_obj_points, write_obj, write_obj_points};
pub use ply::{PlyEncoding, read_ply, read_ply_points, read_ply_soup, write_ply, write_ply_points};
pub use png::{Image, MAX_PNG_BYTES, MAX_PNG_SIDE, read_png, write_png};

use crate::error::{GeomError, Result};
use crate::mesh::TriMesh;

/// A point set (e.g. a scan used without its faces): `[N]` points and optional `[N]`
/// normals.
#[derive(Clone, Debug, PartialEq)]
pub struct PointCloud {
    pub points: Vec<Vec3>,
    pub normals: Option<Vec<Vec3>>,
}

impl PointCloud {
    /// A point set, validated: finite coordinates, one normal per point when present.
    pub fn new(points: Vec<Vec3>, normals: Option<Vec<Vec3>>) -> Result<PointCloud> {
        if let Some(i) = points.iter().position(|p| !p.is_finite()) {
            return Err(GeomError::InvalidMesh(format!(
                "point {i} has a non-finite coordinate {:?}",
                points[i]
            )));
        }
        if let Some(n) = &normals {
            if n.len() != points.len() {
                return Err(GeomError::InvalidMesh(format!(
                    "{} points but {} normals",
                    points.len(),
                    n.len()
                )));
            }
            if let Some(i) = n.iter().position(|v| !v.is_finite()) {
                return Err(GeomError::InvalidMesh(format!(
                    "normal {i} has a non-finite coordinate {:?}",
                    n[i]
                )));
            }
        }
        Ok(PointCloud { points, normals })
    }
}

/// A triangle soup as a file holds it, before [`TriMesh`]'s invariants are checked: faces
/// may repeat a vertex or index past the vertices, coordinates may be non-finite.
/// `mesh::prepare_soup` cleans one into a mesh or says what is wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshSoup {
    pub positions: Vec<Vec3>,
    pub faces: Vec<[u32; 3]>,
    pub corner_uvs: Option<Vec<[glam::Vec2; 3]>>,
}

/// Mesh formats [`read_mesh`] and [`write_mesh`] know, from the file extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum MeshFormat {
    Obj,
    Ply,
}

fn mesh_format(path: &Path) -> Result<MeshFormat> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    match ext.as_deref() {
        Some("obj") => Ok(MeshFormat::Obj),
        Some("ply") => Ok(MeshFormat::Ply),
        other => Err(GeomError::format(
            path,
            format!(
                "unknown mesh extension {}; expected .obj or .ply",
                other.map_or("(none)".to_string(), |e| format!(".{e}"))
            ),
        )),
    }
}

/// Read a triangle mesh, choosing the format by extension (`.obj`, `.ply`, any case).
pub fn read_mesh(path: impl AsRef<Path>) -> Result<TriMesh> {
    let path = path.as_ref();
    match mesh_format(path)? {
        MeshFormat::Obj => read_obj(path),
        MeshFormat::Ply => read_ply(path),
    }
}

/// Read a triangle soup: [`read_ply_soup`] for `.ply`; an `.obj` is read as a validated
/// mesh (its reader checks the invariants as it parses).
pub fn read_mesh_soup(path: impl AsRef<Path>) -> Result<MeshSoup> {
    let path = path.as_ref();
    match mesh_format(path)? {
        MeshFormat::Obj => {
            let (positions, faces, corner_uvs) = read_obj(path)?.into_parts();
            Ok(MeshSoup {
                positions,
                faces,
                corner_uvs,
            })
        }
        MeshFormat::Ply => read_ply_soup(path),
    }
}

/// Write a triangle mesh, choosing the format by extension (`.obj`, or `.ply` as binary
/// little-endian). Atomic.
pub fn write_mesh(path: impl AsRef<Path>, mesh: &TriMesh) -> Result<()> {
    let path = path.as_ref();
    match mesh_format(path)? {
        MeshFormat::Obj => write_obj(path, mesh),
        MeshFormat::Ply => write_ply(path, mesh, PlyEncoding::BinaryLittleEndian),
    }
}

/// Read the vertices of a `.obj` or `.ply` as a point set; faces are optional and ignored.
pub fn read_point_cloud(path: impl AsRef<Path>) -> Result<PointCloud> {
    let path = path.as_ref();
    match mesh_format(path)? {
        MeshFormat::Obj => read_obj_points(path),
        MeshFormat::Ply => read_ply_points(path),
    }
}

/// Write a point set as `.obj` (`v`/`vn`) or `.ply` (binary little-endian), by extension.
/// Atomic.
pub fn write_point_cloud(path: impl AsRef<Path>, cloud: &PointCloud) -> Result<()> {
    let path = path.as_ref();
    match mesh_format(path)? {
        MeshFormat::Obj => write_obj_points(path, cloud),
        MeshFormat::Ply => write_ply_points(path, cloud),
    }
}
