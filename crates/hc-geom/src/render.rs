//! A small orthographic renderer for previews: one ray per pixel (BVH ray casting),
//! Lambert shading with a head light, darkened with depth.
//!
//! Not a rasteriser and not differentiable: it draws what a person looks at to check a
//! mesh (a synthetic scan, a fit), and nothing downstream reads its pixels.

use glam::Vec3;

use crate::error::{GeomError, Result};
use crate::io::Image;
use crate::mesh::{TriMesh, face_normals};
use crate::spatial::MeshIndex;

/// An orthographic view: looking along `forward`, with `up` towards the top of the image,
/// framing the mesh's bounding sphere with a relative `margin`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrthoView {
    pub forward: Vec3,
    pub up: Vec3,
    pub width: u32,
    pub height: u32,
    /// Empty border as a fraction of the framed extent (0.05: 5 %).
    pub margin: f32,
}

impl OrthoView {
    /// A `size × size` view along `forward` with y up.
    pub fn looking(forward: Vec3, size: u32) -> OrthoView {
        OrthoView {
            forward,
            up: Vec3::Y,
            width: size,
            height: size,
            margin: 0.05,
        }
    }
}

/// Grey levels `[height][width]` (8-bit, one channel) of `mesh` seen through `view`:
/// background 255; a hit pixel is `255 · (0.15 + 0.85 · max(0, n·l)) · (1 − 0.35 · depth)`
/// with `n` the hit face's normal turned towards the camera, `l` a light from the camera
/// and slightly above, and `depth` in [0, 1] across the bounding sphere.
///
/// Errors: a mesh without faces, a zero or non-finite `forward`, `up` parallel to it, or
/// an empty image size.
pub fn render_shaded(mesh: &TriMesh, view: &OrthoView) -> Result<Image> {
    let forward = view.forward.normalize_or_zero();
    let right = forward.cross(view.up).normalize_or_zero();
    if forward == Vec3::ZERO || right == Vec3::ZERO || !right.is_finite() {
        return Err(GeomError::InvalidArgument(format!(
            "view direction {:?} with up {:?} does not define a camera",
            view.forward, view.up
        )));
    }
    if view.width == 0 || view.height == 0 {
        return Err(GeomError::InvalidArgument(
            "image size must be positive".into(),
        ));
    }
    let up = right.cross(forward);
    let bb = mesh
        .bounding_box()
        .ok_or_else(|| GeomError::InvalidMesh("cannot render a mesh without vertices".into()))?;
    let index = MeshIndex::build(mesh)?;
    let normals = face_normals(mesh);
    let centre = bb.center();
    let radius = (0.5 * bb.size().length()).max(f32::MIN_POSITIVE);
    let (w, h) = (view.width as f32, view.height as f32);
    let pixel = 2.0 * radius * (1.0 + 2.0 * view.margin) / w.min(h);
    let light = (-forward + 0.4 * up).normalize();
    let rays: Vec<(Vec3, Vec3)> = (0..view.height)
        .flat_map(|row| (0..view.width).map(move |col| (row, col)))
        .map(|(row, col)| {
            let x = (col as f32 + 0.5 - 0.5 * w) * pixel;
            let y = (0.5 * h - row as f32 - 0.5) * pixel;
            (
                centre - 2.0 * radius * forward + x * right + y * up,
                forward,
            )
        })
        .collect();
    let hits = index.raycast_batch(&rays, 4.0 * radius);
    let data = hits
        .iter()
        .map(|hit| match hit {
            None => 255u16,
            Some(hit) => {
                let mut n = normals[hit.face as usize];
                if n.dot(forward) > 0.0 {
                    n = -n;
                }
                let depth = ((hit.t - radius) / (2.0 * radius)).clamp(0.0, 1.0);
                let shade = (0.15 + 0.85 * n.dot(light).max(0.0)) * (1.0 - 0.35 * depth);
                (255.0 * shade).round().clamp(0.0, 254.0) as u16
            }
        })
        .collect();
    Image::new(view.width, view.height, 1, 8, data)
}

/// Several views of `mesh` side by side (left to right), one 8-bit grey image.
pub fn render_shaded_views(mesh: &TriMesh, views: &[OrthoView]) -> Result<Image> {
    let images = views
        .iter()
        .map(|v| render_shaded(mesh, v))
        .collect::<Result<Vec<_>>>()?;
    let height = images.iter().map(|i| i.height).max().ok_or_else(|| {
        GeomError::InvalidArgument("render_shaded_views needs at least one view".into())
    })?;
    let width: u32 = images.iter().map(|i| i.width).sum();
    let mut data = vec![255u16; (width * height) as usize];
    let mut x0 = 0u32;
    for im in &images {
        for row in 0..im.height {
            for col in 0..im.width {
                data[(row * width + x0 + col) as usize] = im.data[(row * im.width + col) as usize];
            }
        }
        x0 += im.width;
    }
    Image::new(width, height, 1, 8, data)
}
