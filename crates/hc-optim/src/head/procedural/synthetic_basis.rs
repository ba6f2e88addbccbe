//! A synthetic identity/expression basis on any template (e.g. the real FLAME mesh), for
//! tests on real topology without FLAME's licensed blendshapes.
//!
//! Identity: three anisotropic scalings about the centroid (±3 % per unit along x, y, z),
//! then smooth random fields — each a sum of six Gaussian radial basis functions,
//! `Σ_m a_m exp(−‖p − c_m‖² / 2σ²)`, with centres at random vertices, σ = L/8 (wider
//! fields are nearly rigid motions, indistinguishable from the pose) and vector
//! amplitudes of about 1.2 % of the bounding-box diagonal L. Expression: localised fields
//! (three RBFs with σ = L/16, amplitude ≈ 1.5 % of L). One joint: global rotation about
//! the centroid; landmarks on random faces. Seeded and deterministic.

use glam::DVec3;
use hc_geom::TriMesh;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::error::{OptimError, Result};
use crate::head::kintree::KinematicTree;
use crate::head::landmarks::LandmarkEmbedding;
use crate::head::lbs::LbsData;

/// Sizes and seed of a synthetic basis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SyntheticBasisConfig {
    pub num_shape: usize,
    pub num_expression: usize,
    pub num_landmarks: usize,
    pub seed: u64,
}

impl Default for SyntheticBasisConfig {
    fn default() -> Self {
        SyntheticBasisConfig {
            num_shape: 10,
            num_expression: 6,
            num_landmarks: 68,
            seed: 0,
        }
    }
}

fn gauss(rng: &mut StdRng) -> f64 {
    let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

fn rbf_field(
    rest: &[DVec3],
    rng: &mut StdRng,
    count: usize,
    sigma: f64,
    amplitude: f64,
) -> Vec<f64> {
    let centres: Vec<(DVec3, DVec3)> = (0..count)
        .map(|_| {
            let c = rest[rng.random_range(0..rest.len())];
            let a = DVec3::new(gauss(rng), gauss(rng), gauss(rng)) * amplitude;
            (c, a)
        })
        .collect();
    rest.iter()
        .flat_map(|p| {
            centres
                .iter()
                .map(|(c, a)| *a * (-(*p - *c).length_squared() / (2.0 * sigma * sigma)).exp())
                .sum::<DVec3>()
                .to_array()
        })
        .collect()
}

/// The LBS arrays and landmarks of a synthetic basis on `mesh`.
pub fn build(
    mesh: &TriMesh,
    config: &SyntheticBasisConfig,
) -> Result<(LbsData, LandmarkEmbedding)> {
    let bb = mesh.bounding_box().ok_or_else(|| {
        OptimError::InvalidArgument("synthetic basis needs a template with vertices".into())
    })?;
    if mesh.num_faces() == 0 && config.num_landmarks > 0 {
        return Err(OptimError::InvalidArgument(
            "synthetic landmarks need a template with faces".into(),
        ));
    }
    let rest: Vec<DVec3> = mesh.positions().iter().map(|p| p.as_dvec3()).collect();
    let nv = rest.len();
    let centroid = rest.iter().sum::<DVec3>() / nv as f64;
    let diag = bb.size().as_dvec3().length().max(f64::MIN_POSITIVE);
    let mut rng = StdRng::seed_from_u64(config.seed);
    let mut shape_basis = Vec::with_capacity(config.num_shape * 3 * nv);
    for k in 0..config.num_shape {
        if k < 3 {
            shape_basis.extend(rest.iter().flat_map(|p| {
                let mut d = [0.0; 3];
                d[k] = 0.03 * (p[k] - centroid[k]);
                d
            }));
        } else {
            shape_basis.extend(rbf_field(&rest, &mut rng, 6, diag / 8.0, 0.012 * diag));
        }
    }
    let mut expression_basis = Vec::with_capacity(config.num_expression * 3 * nv);
    for _ in 0..config.num_expression {
        expression_basis.extend(rbf_field(&rest, &mut rng, 3, diag / 16.0, 0.015 * diag));
    }
    let mut faces = Vec::with_capacity(config.num_landmarks);
    let mut bary = Vec::with_capacity(config.num_landmarks);
    for _ in 0..config.num_landmarks {
        faces.push(rng.random_range(0..mesh.num_faces()) as u32);
        let (a, b): (f64, f64) = (rng.random(), rng.random());
        let (a, b) = if a + b > 1.0 {
            (1.0 - a, 1.0 - b)
        } else {
            (a, b)
        };
        bary.push([a, b, 1.0 - a - b]);
    }
    let landmarks = LandmarkEmbedding::new(faces, bary, mesh.faces())?;
    let lbs = LbsData {
        template: rest.iter().flat_map(|p| p.to_array()).collect(),
        shape_basis,
        expression_basis,
        pose_basis: Vec::new(),
        joint_regressor: vec![1.0 / nv as f64; nv],
        weights: vec![1.0; nv],
        tree: KinematicTree::new(vec![None], "synthetic basis")?,
    };
    Ok((lbs, landmarks))
}
