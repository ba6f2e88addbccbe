//! Single-view depth frames of a synthetic head (the partial observations HeadCraft §4.3
//! completes, Fig. 7): a frontal and a side pinhole camera, each a 16-bit depth PNG and a
//! camera file (`hc_geom::depth`), noise-free renders of the ground-truth surface, so a
//! frame back-projects onto it up to the depth quantisation.

use std::path::Path;

use glam::Vec3;
use hc_geom::GeomError;
use hc_geom::TriMesh;
use hc_geom::depth::{DepthCamera, DepthFrame, cast_depth, write_camera, write_depth_png};

use crate::error::Result;

/// Pixels a side of each frame.
pub const DEPTH_FRAME_SIDE: u32 = 192;
/// Horizontal field of view of each camera, degrees.
pub const DEPTH_FOV_DEGREES: f64 = 40.0;

/// The views and their file stems: `depth_front` looks at the face (from `+z`), `depth_side`
/// at the left side of the head (from `+x`).
pub const DEPTH_VIEWS: [(&str, Vec3); 2] = [("front", Vec3::Z), ("side", Vec3::X)];

/// One view: its camera (centred on the surface's bounding box, far enough for the whole
/// bounding sphere to fit the field of view) and what it records.
pub fn depth_view(surface: &TriMesh, from: Vec3) -> Result<(DepthCamera, DepthFrame)> {
    let bb = surface.bounding_box().ok_or_else(|| {
        GeomError::InvalidMesh("cannot take a depth frame of an empty mesh".into())
    })?;
    let (centre, radius) = (bb.center(), 0.5 * bb.size().length());
    let half = (0.5 * DEPTH_FOV_DEGREES).to_radians();
    let distance = radius / half.sin() as f32;
    // Depths lie within distance ± radius: the scale fits the farthest into 16 bits,
    // rounded up to a whole micrometre (per scene unit).
    let depth_scale = (f64::from(distance + radius) / 65_000.0 * 1e6).ceil() * 1e-6;
    let camera = DepthCamera::looking_at(
        centre + from.normalize() * distance,
        centre,
        Vec3::Y,
        DEPTH_FRAME_SIDE,
        DEPTH_FRAME_SIDE,
        DEPTH_FOV_DEGREES,
        depth_scale,
    )?;
    let frame = cast_depth(surface, &camera, 2.0 * (distance + radius))?;
    if frame.measured() == 0 {
        return Err(GeomError::InvalidArgument(format!(
            "the depth camera from {from} sees nothing of the surface"
        ))
        .into());
    }
    Ok((camera, frame))
}

/// Write `depth_<view>.png` and `camera_<view>.json` for every view of [`DEPTH_VIEWS`] into
/// `dir`; returns the file names written.
pub fn write_depth_frames(dir: &Path, surface: &TriMesh) -> Result<Vec<String>> {
    let mut files = Vec::new();
    for (name, from) in DEPTH_VIEWS {
        let (camera, frame) = depth_view(surface, from)?;
        let (png, json) = (format!("depth_{name}.png"), format!("camera_{name}.json"));
        write_depth_png(dir.join(&png), &frame, &camera)?;
        write_camera(dir.join(&json), &camera)?;
        files.extend([png, json]);
    }
    Ok(files)
}
