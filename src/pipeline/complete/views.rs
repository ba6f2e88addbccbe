//! An observation made visible: points become small octahedra, so the mesh renderer can
//! show a point cloud beside the meshes it completes.

use glam::Vec3;
use hc_geom::TriMesh;
use hc_geom::mesh::primitives::octahedron_faces;

/// Points drawn at most (every `⌈N / MAX⌉`-th beyond it).
pub const MAX_DRAWN_POINTS: usize = 20_000;

/// One octahedron of circumradius `radius` at each point (a subsample beyond
/// [`MAX_DRAWN_POINTS`]).
pub fn observation_mesh(points: &[Vec3], radius: f32) -> anyhow::Result<TriMesh> {
    if points.is_empty() {
        anyhow::bail!("no points to draw");
    }
    let step = points.len().div_ceil(MAX_DRAWN_POINTS);
    let corners = [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z];
    let (mut positions, mut faces) = (Vec::new(), Vec::new());
    for p in points.iter().step_by(step) {
        let base = positions.len() as u32;
        positions.extend(corners.iter().map(|c| *p + *c * radius));
        faces.extend(octahedron_faces().iter().map(|f| f.map(|v| v + base)));
    }
    Ok(TriMesh::new(positions, faces, None)?)
}
