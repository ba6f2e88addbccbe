//! A mesh seen by a depth camera: one ray per pixel centre through the pinhole model (the
//! inverse of [`super::back_project`]), the nearest hit's depth along the optical axis.

use super::camera::DepthCamera;
use super::frame::DepthFrame;
use crate::error::Result;
use crate::mesh::TriMesh;
use crate::spatial::MeshIndex;

/// The depth frame `camera` records of `mesh` (scene units, 0 where the ray misses). The
/// ray of pixel `(u, v)` is `R · ((u − cx)/fx, (v − cy)/fy, 1)` from the camera centre, so
/// its parameter at a hit is the depth `z` itself. Hits behind `max_depth` are misses.
pub fn cast_depth(mesh: &TriMesh, camera: &DepthCamera, max_depth: f32) -> Result<DepthFrame> {
    camera.validate()?;
    let (rot, t) = camera.rotation_translation()?;
    let index = MeshIndex::build(mesh)?;
    let (w, h) = (camera.width as usize, camera.height as usize);
    let origin = t.as_vec3();
    let rays: Vec<_> = (0..h)
        .flat_map(|v| (0..w).map(move |u| (u, v)))
        .map(|(u, v)| {
            let d = rot * camera.pixel_ray(u as f64, v as f64);
            (origin, d.as_vec3())
        })
        .collect();
    let depth = index
        .raycast_batch(&rays, max_depth)
        .into_iter()
        .map(|hit| hit.map_or(0.0, |h| f64::from(h.t)))
        .collect();
    Ok(DepthFrame {
        width: camera.width,
        height: camera.height,
        depth,
    })
}
