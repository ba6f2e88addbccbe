//! Depth frame → oriented point cloud: every measured pixel back-projected through the
//! pinhole camera, its normal from the frame's own grid neighbours.
//!
//! Normal of pixel `(u, v)`: `n ∝ t_u × t_v`, with `t_u` the difference of the points of the
//! pixel's left and right neighbours (central, or one-sided when one is missing) and `t_v`
//! the same vertically (Holzer et al. 2012 use this finite-difference form on organised
//! clouds). A neighbour whose depth differs from the pixel's by more than
//! `SILHOUETTE_SLOPE × z / f` (the pixel footprint at that depth) lies across a silhouette
//! and is not used. A pixel with no usable neighbour on one axis gets the direction back to
//! the camera. Normals are flipped to face the camera, as a range sensor sees only
//! surfaces that face it.

use glam::{DVec3, Vec3};

use super::camera::DepthCamera;
use super::frame::DepthFrame;
use crate::error::{GeomError, Result};
use crate::io::PointCloud;

/// Depth jumps steeper than this many pixel footprints per pixel (about 83°) are
/// silhouettes, not surface.
pub const SILHOUETTE_SLOPE: f64 = 8.0;

/// The measured pixels of `frame` as world points with unit normals facing the camera.
pub fn back_project(frame: &DepthFrame, camera: &DepthCamera) -> Result<PointCloud> {
    camera.validate()?;
    let (w, h) = (frame.width as usize, frame.height as usize);
    if (frame.width, frame.height) != (camera.width, camera.height) || frame.depth.len() != w * h {
        return Err(GeomError::ShapeMismatch(format!(
            "a {w}×{h} frame of {} samples for a {}×{} camera",
            frame.depth.len(),
            camera.width,
            camera.height
        )));
    }
    let (rot, t) = camera.rotation_translation()?;
    let cam_point = |u: usize, v: usize| -> Option<DVec3> {
        let z = frame.depth[v * w + u];
        (z > 0.0).then(|| camera.pixel_ray(u as f64, v as f64) * z)
    };
    let (mut points, mut normals) = (Vec::new(), Vec::new());
    for v in 0..h {
        for u in 0..w {
            let Some(p) = cam_point(u, v) else { continue };
            let z = p.z;
            let usable = |q: Option<DVec3>, f: f64| {
                q.filter(|q| (q.z - z).abs() <= SILHOUETTE_SLOPE * z / f)
            };
            let tangent = |a: Option<DVec3>, b: Option<DVec3>| match (a, b) {
                (Some(a), Some(b)) => Some(b - a),
                (Some(a), None) => Some(p - a),
                (None, Some(b)) => Some(b - p),
                (None, None) => None,
            };
            let left = (u > 0).then(|| cam_point(u - 1, v)).flatten();
            let right = (u + 1 < w).then(|| cam_point(u + 1, v)).flatten();
            let up = (v > 0).then(|| cam_point(u, v - 1)).flatten();
            let down = (v + 1 < h).then(|| cam_point(u, v + 1)).flatten();
            let tu = tangent(usable(left, camera.fx), usable(right, camera.fx));
            let tv = tangent(usable(up, camera.fy), usable(down, camera.fy));
            let to_camera = -p.normalize();
            let n = match (tu, tv) {
                (Some(a), Some(b)) => a.cross(b).normalize_or_zero(),
                _ => DVec3::ZERO,
            };
            let n = if n == DVec3::ZERO {
                to_camera
            } else if n.dot(to_camera) < 0.0 {
                -n
            } else {
                n
            };
            points.push((rot * p + t).as_vec3());
            normals.push((rot * n).normalize().as_vec3());
        }
    }
    if points.is_empty() {
        return Err(GeomError::InvalidArgument(
            "the depth frame has no measurement".into(),
        ));
    }
    PointCloud::new(points, Some(normals))
}

/// The camera centre in world coordinates (the pose's translation).
pub fn camera_centre(camera: &DepthCamera) -> Result<Vec3> {
    Ok(camera.rotation_translation()?.1.as_vec3())
}
