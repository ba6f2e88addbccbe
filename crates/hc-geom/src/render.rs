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

/// `n` views on a horizontal circle around the y axis, looking at the centre from
/// elevation `elevation` (radians, positive = from above). View 0 looks at the front
/// (the camera on +z, looking along −z); azimuth grows towards +x (the subject's left).
pub fn circle_views(n: usize, size: u32, elevation: f32) -> Vec<OrthoView> {
    (0..n)
        .map(|i| {
            let a = std::f32::consts::TAU * i as f32 / n.max(1) as f32;
            let (ce, se) = (elevation.cos(), elevation.sin());
            let eye = Vec3::new(a.sin() * ce, se, a.cos() * ce);
            OrthoView::looking(-eye, size)
        })
        .collect()
}

/// The camera basis and framing of `view` on a mesh, and one ray per pixel.
struct Camera {
    forward: Vec3,
    up: Vec3,
    right: Vec3,
    radius: f32,
}

fn camera(mesh: &TriMesh, view: &OrthoView) -> Result<(Camera, Vec<(Vec3, Vec3)>)> {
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
    if mesh.num_faces() == 0 {
        return Err(GeomError::InvalidMesh(
            "cannot render a mesh without faces".into(),
        ));
    }
    let up = right.cross(forward);
    let bb = mesh
        .bounding_box()
        .ok_or_else(|| GeomError::InvalidMesh("cannot render a mesh without vertices".into()))?;
    let centre = bb.center();
    let radius = (0.5 * bb.size().length()).max(f32::MIN_POSITIVE);
    let (w, h) = (view.width as f32, view.height as f32);
    let pixel = 2.0 * radius * (1.0 + 2.0 * view.margin) / w.min(h);
    let rays = (0..view.height)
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
    Ok((
        Camera {
            forward,
            up,
            right,
            radius,
        },
        rays,
    ))
}

/// RGB 8-bit image `[height][width][3]` of `mesh` as polished metal (the look of the
/// HeadCraft paper's renders): smooth normals (area-weighted vertex normals interpolated
/// at the hit), a dim diffuse term, a studio environment reflected along
/// `r = d − 2(d·n)n` (bright above, dark below, a soft horizon band), two Blinn–Phong
/// highlights (exponent 80) and Schlick's Fresnel `F = F₀ + (1 − F₀)(1 − cos θ)⁵` with a
/// steel `F₀`. Background white.
///
/// Errors: as [`render_shaded`].
pub fn render_metallic(mesh: &TriMesh, view: &OrthoView) -> Result<Image> {
    let (cam, rays) = camera(mesh, view)?;
    let index = MeshIndex::build(mesh)?;
    let vn = crate::mesh::per_vertex_normals(mesh);
    let fnormals = face_normals(mesh);
    let hits = index.raycast_batch(&rays, 4.0 * cam.radius);
    let base = Vec3::new(0.72, 0.74, 0.78);
    let keys = [
        (-cam.forward + 0.6 * cam.up + 0.5 * cam.right).normalize(),
        (-cam.forward + 0.2 * cam.up - 0.8 * cam.right).normalize(),
    ];
    let mut data = Vec::with_capacity(rays.len() * 3);
    for hit in &hits {
        let Some(hit) = hit else {
            data.extend([255u16; 3]);
            continue;
        };
        let f = mesh.faces()[hit.face as usize];
        let mut n = (vn[f[0] as usize] * hit.bary[0]
            + vn[f[1] as usize] * hit.bary[1]
            + vn[f[2] as usize] * hit.bary[2])
            .normalize_or_zero();
        if n == Vec3::ZERO {
            n = fnormals[hit.face as usize];
        }
        if n.dot(cam.forward) > 0.0 {
            n = -n;
        }
        let d = cam.forward;
        let r = d - 2.0 * d.dot(n) * n;
        let cos = (-d).dot(n).clamp(0.0, 1.0);
        let fresnel = 0.55 + 0.45 * (1.0 - cos).powi(5);
        let elev = r.dot(cam.up);
        let env = 0.12
            + 0.75 * smooth01(0.5 * (elev + 1.0)).powf(1.5)
            + 0.35 * (-(elev * 6.0).powi(2)).exp();
        let diffuse: f32 = keys.iter().map(|l| n.dot(*l).max(0.0)).sum::<f32>() * 0.25;
        let spec: f32 = keys
            .iter()
            .map(|l| n.dot((*l - d).normalize()).max(0.0).powf(80.0))
            .sum();
        let depth = ((hit.t - cam.radius) / (2.0 * cam.radius)).clamp(0.0, 1.0);
        let shade =
            (base * (fresnel * env + diffuse) + Vec3::splat(0.9 * spec)) * (1.0 - 0.25 * depth);
        data.extend(
            shade
                .to_array()
                .map(|c| (255.0 * c).round().clamp(0.0, 254.0) as u16),
        );
    }
    Image::new(view.width, view.height, 3, 8, data)
}

fn smooth01(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// Per-pixel depth `[height·width]` of `mesh` through `view`, row-major: distance along
/// the view direction from the plane through the bounding-sphere centre (negative =
/// nearer the camera, mesh units), `None` where the ray misses.
pub fn render_depth(mesh: &TriMesh, view: &OrthoView) -> Result<Vec<Option<f32>>> {
    let (cam, rays) = camera(mesh, view)?;
    let index = MeshIndex::build(mesh)?;
    Ok(index
        .raycast_batch(&rays, 4.0 * cam.radius)
        .into_iter()
        .map(|h| h.map(|h| h.t - 2.0 * cam.radius))
        .collect())
}

/// A 16-bit grey image of a depth map (`width × height`, [`render_depth`]): the nearest
/// hit 65535, the farthest 1, misses 0 (so "no surface" stays distinguishable).
pub fn depth_image(depth: &[Option<f32>], width: u32, height: u32) -> Result<Image> {
    let finite = depth.iter().flatten();
    let lo = finite.clone().copied().fold(f32::INFINITY, f32::min);
    let hi = finite.copied().fold(f32::NEG_INFINITY, f32::max);
    let span = (hi - lo).max(f32::MIN_POSITIVE);
    let data = depth
        .iter()
        .map(|d| match d {
            None => 0,
            Some(d) => (1.0 + 65534.0 * (1.0 - (d - lo) / span)).round() as u16,
        })
        .collect();
    Image::new(width, height, 1, 16, data)
}

/// Images side by side (left to right, tops aligned, white fill): all must share the
/// channel count and bit depth.
pub fn hstack(images: &[Image]) -> Result<Image> {
    let first = images
        .first()
        .ok_or_else(|| GeomError::InvalidArgument("hstack needs at least one image".into()))?;
    let (c, depth) = (first.channels, first.bit_depth);
    if images
        .iter()
        .any(|i| i.channels != c || i.bit_depth != depth)
    {
        return Err(GeomError::InvalidArgument(
            "hstack: images differ in channels or bit depth".into(),
        ));
    }
    let height = images.iter().map(|i| i.height).max().unwrap_or(1);
    let width: u32 = images.iter().map(|i| i.width).sum();
    let white = if depth == 8 { 255 } else { 65535 };
    let c = c as usize;
    let mut data = vec![white; width as usize * height as usize * c];
    let mut x0 = 0usize;
    for im in images {
        let iw = im.width as usize;
        for row in 0..im.height as usize {
            let src = &im.data[row * iw * c..(row + 1) * iw * c];
            let at = (row * width as usize + x0) * c;
            data[at..at + iw * c].copy_from_slice(src);
        }
        x0 += iw;
    }
    Image::new(width, height, c as u8, depth, data)
}

/// `mesh` as metal from `n` viewpoints on a circle (elevation 10°), side by side.
pub fn render_turntable(mesh: &TriMesh, n: usize, size: u32) -> Result<Image> {
    let views = circle_views(n, size, 10f32.to_radians());
    let images = views
        .iter()
        .map(|v| render_metallic(mesh, v))
        .collect::<Result<Vec<_>>>()?;
    hstack(&images)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::primitives::icosphere;

    #[test]
    fn circle_views_start_at_the_front_and_go_round() {
        let v = circle_views(4, 8, 0.0);
        assert!((v[0].forward - Vec3::NEG_Z).length() < 1e-6);
        assert!((v[1].forward - Vec3::NEG_X).length() < 1e-6);
        assert!((v[2].forward - Vec3::Z).length() < 1e-6);
    }

    #[test]
    fn sphere_depth_is_nearest_at_the_centre_and_metal_is_bright_on_top() {
        let s = icosphere(3);
        let view = OrthoView::looking(Vec3::NEG_Z, 33);
        let d = render_depth(&s, &view).unwrap();
        let centre = d[16 * 33 + 16].unwrap();
        // The centre hit is the sphere's pole facing the camera: depth −radius.
        assert!((centre + 1.0).abs() < 0.02, "{centre}");
        assert!(d[0].is_none());
        let ring = d[16 * 33 + 22].unwrap();
        assert!(ring > centre);
        let im = depth_image(&d, 33, 33).unwrap();
        assert_eq!(im.data[16 * 33 + 16], 65535);
        assert_eq!(im.data[0], 0);
        let m = render_metallic(&s, &view).unwrap();
        assert_eq!(m.channels, 3);
        // Background is white; the sphere reflects the bright sky near its top.
        assert_eq!(m.data[0], 255);
        let px = |r: usize, c: usize| m.data[(r * 33 + c) * 3] as i32;
        assert!(px(10, 16) > px(22, 16), "{} vs {}", px(10, 16), px(22, 16));
        assert!(px(22, 16) < 255);
        let strip = render_turntable(&s, 3, 16).unwrap();
        assert_eq!((strip.width, strip.height, strip.channels), (48, 16, 3));
    }
}
