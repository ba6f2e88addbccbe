//! Depth frames on disk: a 16-bit grey PNG or an `.npy` `[H, W]` of stored depth units,
//! decoded through the camera's `depth_scale` (0 = no measurement).

use std::path::Path;

use super::camera::DepthCamera;
use crate::error::{GeomError, Result};
use crate::io::{Image, read_npy_f64, read_png, write_png};

/// A decoded depth frame: `depth[v·width + u]` is the depth `z` (scene units) of pixel
/// `(u, v)` along the optical axis, 0 where nothing was measured.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthFrame {
    pub width: u32,
    pub height: u32,
    pub depth: Vec<f64>,
}

impl DepthFrame {
    /// Pixels with a measurement.
    pub fn measured(&self) -> usize {
        self.depth.iter().filter(|&&z| z > 0.0).count()
    }
}

/// Read a depth frame for `camera`: `.png` (16-bit grey; one channel) or `.npy` (`[H, W]`
/// float; NaN and 0 = no measurement). Refused, naming the file: another size than the
/// camera's, negative or infinite samples, a frame with no measurement at all.
pub fn read_depth_frame(path: impl AsRef<Path>, camera: &DepthCamera) -> Result<DepthFrame> {
    let path = path.as_ref();
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    let (width, height, stored): (u32, u32, Vec<f64>) = match ext.as_deref() {
        Some("png") => {
            let image = read_png(path)?;
            if image.channels != 1 || image.bit_depth != 16 {
                return Err(GeomError::format(
                    path,
                    format!(
                        "a depth PNG must be 16-bit grey, got {} channel(s) at {} bits",
                        image.channels, image.bit_depth
                    ),
                ));
            }
            let data = image.data.iter().map(|&s| f64::from(s)).collect();
            (image.width, image.height, data)
        }
        Some("npy") => {
            let a = read_npy_f64(path)?;
            let shape = a.shape().to_vec();
            if shape.len() != 2 {
                return Err(GeomError::format(
                    path,
                    format!("a depth array must be [H, W], got {shape:?}"),
                ));
            }
            let side = |n: usize| u32::try_from(n).unwrap_or(u32::MAX);
            let data = a
                .iter()
                .map(|&z| if z.is_nan() { 0.0 } else { z })
                .collect();
            (side(shape[1]), side(shape[0]), data)
        }
        other => {
            return Err(GeomError::format(
                path,
                format!(
                    "unknown depth extension {}; expected .png or .npy",
                    other.map_or("(none)".to_string(), |e| format!(".{e}"))
                ),
            ));
        }
    };
    if (width, height) != (camera.width, camera.height) {
        return Err(GeomError::format(
            path,
            format!(
                "the frame is {width}×{height} pixels, the camera's is {}×{}",
                camera.width, camera.height
            ),
        ));
    }
    if let Some(i) = stored.iter().position(|z| !z.is_finite() || *z < 0.0) {
        return Err(GeomError::format(
            path,
            format!(
                "depth sample {i} (row {}, column {}) is {}; samples must be finite and ≥ 0",
                i / width as usize,
                i % width as usize,
                stored[i]
            ),
        ));
    }
    let frame = DepthFrame {
        width,
        height,
        depth: stored.iter().map(|s| s * camera.depth_scale).collect(),
    };
    if frame.measured() == 0 {
        return Err(GeomError::format(
            path,
            "the frame has no measurement (every sample is 0)",
        ));
    }
    Ok(frame)
}

/// Write `frame` as a 16-bit grey PNG in `camera`'s units (`round(z / depth_scale)`).
/// Refused when a depth does not fit in 16 bits at that scale, or the frame is not the
/// camera's size. Atomic.
pub fn write_depth_png(
    path: impl AsRef<Path>,
    frame: &DepthFrame,
    camera: &DepthCamera,
) -> Result<()> {
    camera.validate()?;
    if (frame.width, frame.height) != (camera.width, camera.height)
        || frame.depth.len() != frame.width as usize * frame.height as usize
    {
        return Err(GeomError::ShapeMismatch(format!(
            "a {}×{} frame of {} samples for a {}×{} camera",
            frame.width,
            frame.height,
            frame.depth.len(),
            camera.width,
            camera.height
        )));
    }
    let data = frame
        .depth
        .iter()
        .map(|&z| {
            let s = (z / camera.depth_scale).round();
            if !(0.0..=65535.0).contains(&s) {
                Err(GeomError::InvalidArgument(format!(
                    "depth {z} is {s} units at depth_scale {}: outside 16 bits",
                    camera.depth_scale
                )))
            } else {
                Ok(s as u16)
            }
        })
        .collect::<Result<Vec<u16>>>()?;
    write_png(path, &Image::new(frame.width, frame.height, 1, 16, data)?)
}
