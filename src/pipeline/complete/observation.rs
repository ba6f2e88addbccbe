//! The observation a completion starts from, as points with normals: a back-projected
//! depth frame, or a point file (normals estimated when it has none), optionally a seeded
//! random subset of it (sparse observations).

use std::path::PathBuf;

use anyhow::{Context, bail};
use hc_geom::io::{PointCloud, read_point_cloud};
use hc_geom::mesh::estimate_point_normals;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Where the observed points come from.
#[derive(Clone, Debug)]
pub enum Observation {
    /// A depth frame (16-bit grey PNG or `.npy` `[H, W]`) and its camera (`.json`).
    Depth { frame: PathBuf, camera: PathBuf },
    /// Points (PLY/OBJ, FLAME metres).
    Points(PathBuf),
}

/// Neighbours of the k-NN PCA normals of a point file without normals.
const NORMAL_NEIGHBOURS: usize = 12;

/// The points of `observation` (≥ 3) with normals; each kept with probability
/// `fraction` (in (0, 1]; 1 keeps all), drawn from `seed`.
pub fn read_observation(
    observation: &Observation,
    fraction: f64,
    seed: u64,
) -> anyhow::Result<PointCloud> {
    let cloud = match observation {
        Observation::Depth { frame, camera } => hc_geom::depth::read_depth_points(frame, camera)?,
        Observation::Points(p) => {
            let cloud = read_point_cloud(p)?;
            if cloud.points.len() < 3 {
                bail!(
                    "{}: {} points; an observation needs at least 3",
                    p.display(),
                    cloud.points.len()
                );
            }
            match cloud.normals {
                Some(_) => cloud,
                None => {
                    let normals = estimate_point_normals(&cloud.points, NORMAL_NEIGHBOURS)
                        .with_context(|| format!("normals of {}", p.display()))?;
                    PointCloud::new(cloud.points, Some(normals))?
                }
            }
        }
    };
    if fraction >= 1.0 {
        return Ok(cloud);
    }
    // A seeded subsample (each point kept with the given probability; at least 3).
    let mut rng = StdRng::seed_from_u64(seed ^ 0x0b5e_17ed);
    let keep: Vec<usize> = (0..cloud.points.len())
        .filter(|_| rng.random::<f64>() < fraction)
        .collect();
    if keep.len() < 3 {
        bail!(
            "an observed fraction of {fraction} keeps {} of {} points; an observation needs at \
             least 3",
            keep.len(),
            cloud.points.len()
        );
    }
    let pick = |v: &[glam::Vec3]| keep.iter().map(|&i| v[i]).collect::<Vec<_>>();
    Ok(PointCloud::new(
        pick(&cloud.points),
        cloud.normals.as_deref().map(pick),
    )?)
}
