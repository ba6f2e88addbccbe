//! The pinhole camera of a depth frame: intrinsics, depth units and the camera-to-world
//! pose, read from and written to a small JSON file (`docs/formats.md`, "Depth frames").
//!
//! Convention (OpenCV's): camera axes x right, y down, z forward (the viewing direction);
//! the pixel in column `u`, row `v` has its centre at `(u, v)` in the coordinates of the
//! intrinsics, so a centred principal point is `cx = (width − 1)/2`. A stored sample `s`
//! is the depth `z = s · depth_scale` along the optical axis (not along the ray); `s = 0`
//! means no measurement. Back-projection: `p_cam = z · ((u − cx)/fx, (v − cy)/fy, 1)`, and
//! `p_world = R · p_cam + t` with the pose `[R | t]` (camera to world).

use std::path::Path;

use glam::{DMat3, DVec3, Vec3};
use serde::{Deserialize, Serialize};

use crate::error::{GeomError, Result};

/// Largest frame side a camera file may declare: bounds every allocation sized from it.
pub const MAX_DEPTH_SIDE: u32 = 8192;

/// The camera-to-world pose as the file holds it: a 4×4 row-major matrix `[[R | t], [0 0 0
/// 1]]`, or the rotation (3×3 row-major) and translation apart.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum PoseFile {
    Matrix([[f64; 4]; 4]),
    RotationTranslation {
        rotation: [[f64; 3]; 3],
        translation: [f64; 3],
    },
}

/// A depth frame's camera (see the module documentation for the convention).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DepthCamera {
    /// Frame size in pixels; a frame of another size is refused.
    pub width: u32,
    pub height: u32,
    /// Focal lengths and principal point, pixels.
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// Scene units (metres for FLAME-scale heads) per stored depth unit.
    pub depth_scale: f64,
    /// Camera to world.
    pub pose: PoseFile,
}

impl DepthCamera {
    /// A camera at `eye` looking at `target`, `up` roughly up in the image (image y points
    /// down, so the camera's y axis is `−up` made orthogonal to the view), with a centred
    /// principal point and a horizontal field of view of `fov_x_degrees`.
    pub fn looking_at(
        eye: Vec3,
        target: Vec3,
        up: Vec3,
        width: u32,
        height: u32,
        fov_x_degrees: f64,
        depth_scale: f64,
    ) -> Result<DepthCamera> {
        let z = (target - eye).as_dvec3().normalize_or_zero();
        let x = (-up.as_dvec3()).cross(z).normalize_or_zero();
        if z == DVec3::ZERO || x == DVec3::ZERO {
            return Err(GeomError::InvalidArgument(format!(
                "a camera at {eye} looking at {target} with up {up} has no orientation"
            )));
        }
        let y = z.cross(x);
        let f = 0.5 * width as f64 / (0.5 * fov_x_degrees.to_radians()).tan();
        let t = eye.as_dvec3();
        let camera = DepthCamera {
            width,
            height,
            fx: f,
            fy: f,
            cx: 0.5 * (width as f64 - 1.0),
            cy: 0.5 * (height as f64 - 1.0),
            depth_scale,
            pose: PoseFile::RotationTranslation {
                rotation: [[x.x, y.x, z.x], [x.y, y.y, z.y], [x.z, y.z, z.z]],
                translation: [t.x, t.y, t.z],
            },
        };
        camera.validate()?;
        Ok(camera)
    }

    /// The pose as `(R, t)`, validated: finite, `R` a rotation (orthonormal to 1e-4,
    /// determinant +1), a 4×4 matrix's last row `0 0 0 1`.
    pub fn rotation_translation(&self) -> Result<(DMat3, DVec3)> {
        let (r, t) = match &self.pose {
            PoseFile::Matrix(m) => {
                if m.iter().flatten().any(|v| !v.is_finite()) {
                    return bad("the pose has a non-finite entry");
                }
                if m[3] != [0.0, 0.0, 0.0, 1.0] {
                    return bad(format!(
                        "the pose's last row is {:?}, expected [0, 0, 0, 1]",
                        m[3]
                    ));
                }
                let r = [
                    [m[0][0], m[0][1], m[0][2]],
                    [m[1][0], m[1][1], m[1][2]],
                    [m[2][0], m[2][1], m[2][2]],
                ];
                (r, [m[0][3], m[1][3], m[2][3]])
            }
            PoseFile::RotationTranslation {
                rotation,
                translation,
            } => (*rotation, *translation),
        };
        if r.iter().flatten().chain(&t).any(|v| !v.is_finite()) {
            return bad("the pose has a non-finite entry");
        }
        // glam's matrices are column-major: column j holds R[·][j].
        let rot = DMat3::from_cols(
            DVec3::new(r[0][0], r[1][0], r[2][0]),
            DVec3::new(r[0][1], r[1][1], r[2][1]),
            DVec3::new(r[0][2], r[1][2], r[2][2]),
        );
        let err = (rot.transpose() * rot - DMat3::IDENTITY)
            .to_cols_array()
            .iter()
            .fold(0.0f64, |a, v| a.max(v.abs()));
        if err > 1e-4 || rot.determinant() <= 0.0 {
            return bad(format!(
                "the pose's rotation is not a rotation (‖RᵀR − I‖∞ = {err:.2e}, det = {:.4})",
                rot.determinant()
            ));
        }
        Ok((rot, DVec3::from_array(t)))
    }

    /// Finite positive focal lengths and depth scale, finite principal point, a size of
    /// 1..=[`MAX_DEPTH_SIDE`] pixels a side, a valid pose.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("fx", self.fx),
            ("fy", self.fy),
            ("depth_scale", self.depth_scale),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{name} must be finite and positive, got {v}"));
            }
        }
        for (name, v) in [("cx", self.cx), ("cy", self.cy)] {
            if !v.is_finite() {
                return bad(format!("{name} must be finite, got {v}"));
            }
        }
        for (name, v) in [("width", self.width), ("height", self.height)] {
            if v == 0 || v > MAX_DEPTH_SIDE {
                return bad(format!("{name} must be 1 to {MAX_DEPTH_SIDE}, got {v}"));
            }
        }
        self.rotation_translation().map(|_| ())
    }

    /// The ray through the centre of pixel `(u, v)` in camera coordinates, scaled to
    /// `z = 1`: the point at depth `z` is `z` times it.
    pub fn pixel_ray(&self, u: f64, v: f64) -> DVec3 {
        DVec3::new((u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0)
    }
}

fn bad<T>(reason: impl Into<String>) -> Result<T> {
    Err(GeomError::InvalidArgument(reason.into()))
}

/// Read and validate a camera file; errors name it.
pub fn read_camera(path: impl AsRef<Path>) -> Result<DepthCamera> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|e| GeomError::io(path, e))?;
    let camera: DepthCamera = serde_json::from_str(&text)
        .map_err(|e| GeomError::format(path, format!("not a depth camera: {e}")))?;
    camera.validate().map_err(|e| match e {
        GeomError::InvalidArgument(r) => GeomError::format(path, r),
        other => other,
    })?;
    Ok(camera)
}

/// Write a camera file (pretty JSON). Atomic.
pub fn write_camera(path: impl AsRef<Path>, camera: &DepthCamera) -> Result<()> {
    camera.validate()?;
    let text = serde_json::to_string_pretty(camera)
        .map_err(|e| GeomError::InvalidArgument(format!("serialising a camera: {e}")))?;
    crate::io::write_atomic(path, text.as_bytes())
}
