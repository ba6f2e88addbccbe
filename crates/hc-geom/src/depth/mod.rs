//! Depth frames as observations: a pinhole camera file ([`camera`]), frames on disk
//! ([`frame`]: 16-bit PNG or `.npy`), back-projection to an oriented point cloud
//! ([`backproject`]) and its inverse, ray-casting a mesh into a frame ([`cast`]).
//! Conventions in [`camera`] and `docs/formats.md` ("Depth frames").

pub mod backproject;
pub mod camera;
pub mod cast;
pub mod frame;

use std::path::Path;

pub use backproject::{SILHOUETTE_SLOPE, back_project, camera_centre};
pub use camera::{DepthCamera, MAX_DEPTH_SIDE, PoseFile, read_camera, write_camera};
pub use cast::cast_depth;
pub use frame::{DepthFrame, read_depth_frame, write_depth_png};

use crate::error::Result;
use crate::io::PointCloud;

/// Read a depth frame and its camera file and back-project it: the observed points with
/// normals facing the camera (world coordinates, the scene units of `depth_scale`).
pub fn read_depth_points(depth: impl AsRef<Path>, camera: impl AsRef<Path>) -> Result<PointCloud> {
    let cam = read_camera(camera)?;
    let frame = read_depth_frame(depth, &cam)?;
    back_project(&frame, &cam)
}
