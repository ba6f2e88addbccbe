//! Rigid initialisation of a fit without landmarks: the pose that puts a head model's rest
//! surface onto a scan whatever the scan's orientation and position.
//!
//! Trimmed ICP (Chetverikov et al., *The Trimmed Iterative Closest Point Algorithm*, ICPR
//! 2002) from several starting rotations, scan → model: each iteration moves the scan
//! samples by the current rigid motion, finds their closest points on the model surface,
//! keeps the fraction `trim` with the smallest residuals (hair, shoulders and clutter are
//! the rest) and solves the rigid motion of the kept pairs in closed form
//! ([`crate::align::umeyama`] without scale). ICP converges only near the answer, so it
//! starts from
//! - the 4 proper rotations that align the principal axes of scan and model (the axis
//!   signs are ambiguous), and
//! - the 24 rotations of the cube (every axis to every signed axis), about the centroids.
//!
//! It runs a few iterations from each, refines the best few and keeps the one with the
//! smallest two-way trimmed residual: scan → model as above plus model → scan (model
//! vertices to their nearest scan sample, trimmed the same way), so that a partial scan
//! cannot slide onto a region of the model it does not resemble.

use glam::{DMat3, DVec3, Mat3, Vec3};
use hc_geom::TriMesh;
use hc_geom::spatial::{MeshIndex, PointIndex};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};

use crate::align::{Similarity, svd3, umeyama};
use crate::error::{OptimError, Result};

/// Every knob of [`rigid_initialisation`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RigidInitConfig {
    /// Scan points and model vertices used (random subsets).
    pub samples: usize,
    /// Fraction of pairs kept in each direction (the rest count as outliers).
    pub trim: f64,
    /// ICP iterations from every start, then for each refined start.
    pub start_iterations: usize,
    pub refine_iterations: usize,
    /// Starts refined after the first round.
    pub refined_starts: usize,
    pub seed: u64,
}

impl Default for RigidInitConfig {
    fn default() -> Self {
        RigidInitConfig {
            samples: 1500,
            trim: 0.7,
            start_iterations: 8,
            refine_iterations: 40,
            refined_starts: 4,
            seed: 0,
        }
    }
}

/// The rigid motion model → scan and its two-way trimmed RMS residual (metres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidInit {
    pub motion: Similarity,
    pub residual: f64,
}

/// The rigid motion that best puts `model` (its rest surface) onto the scan points `scan`
/// (see the module docs).
pub fn rigid_initialisation(
    model: &TriMesh,
    scan: &[Vec3],
    config: &RigidInitConfig,
) -> Result<RigidInit> {
    if !(config.trim > 0.0 && config.trim <= 1.0) {
        return Err(OptimError::InvalidArgument(format!(
            "the ICP trim fraction must be in (0, 1], got {}",
            config.trim
        )));
    }
    if scan.len() < 3 || model.num_faces() == 0 {
        return Err(OptimError::InvalidArgument(
            "rigid initialisation needs a scan of ≥ 3 points and a model with faces".into(),
        ));
    }
    let mut rng = StdRng::seed_from_u64(config.seed);
    let scan = subsample(scan, config.samples, &mut rng);
    let model_points = subsample(model.positions(), config.samples, &mut rng);
    let index = MeshIndex::build(model)?;
    let (mu_s, axes_s) = principal_axes(&scan);
    let (mu_m, axes_m) = principal_axes(&model_points);
    let starts: Vec<DMat3> = axis_alignments(axes_s, axes_m)
        .into_iter()
        .chain(cube_rotations())
        .collect();
    let icp = |r: DMat3, iterations: usize| -> Result<(DMat3, DVec3)> {
        let mut motion = (r, mu_m - r * mu_s);
        for _ in 0..iterations {
            motion = icp_step(&scan, &index, motion, config.trim)?;
        }
        Ok(motion)
    };
    let mut scored = starts
        .iter()
        .map(|&r| {
            let m = icp(r, config.start_iterations)?;
            Ok((
                two_way_residual(&scan, &model_points, &index, m, config.trim)?,
                m,
            ))
        })
        .collect::<Result<Vec<_>>>()?;
    scored.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut best: Option<(f64, (DMat3, DVec3))> = None;
    for &(_, (r, t)) in scored.iter().take(config.refined_starts.max(1)) {
        let mut m = (r, t);
        for _ in 0..config.refine_iterations {
            m = icp_step(&scan, &index, m, config.trim)?;
        }
        let e = two_way_residual(&scan, &model_points, &index, m, config.trim)?;
        if best.is_none_or(|(b, _)| e < b) {
            best = Some((e, m));
        }
    }
    let (residual, (r, t)) =
        best.ok_or_else(|| OptimError::InvalidArgument("no ICP start".into()))?;
    // Scan → model is x ↦ R x + t; the model → scan motion is its inverse.
    let rt = r.transpose();
    Ok(RigidInit {
        motion: Similarity {
            rotation: rt.as_mat3(),
            scale: 1.0,
            translation: (-(rt * t)).as_vec3(),
        },
        residual,
    })
}

/// At most `n` of `points`, drawn without replacement.
fn subsample(points: &[Vec3], n: usize, rng: &mut StdRng) -> Vec<Vec3> {
    if points.len() <= n {
        return points.to_vec();
    }
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.shuffle(rng);
    order[..n.max(3)].iter().map(|&i| points[i]).collect()
}

/// Centroid and principal axes (columns, by decreasing variance) of a point set.
fn principal_axes(points: &[Vec3]) -> (DVec3, DMat3) {
    let n = points.len().max(1) as f64;
    let mu = points.iter().map(|p| p.as_dvec3()).sum::<DVec3>() / n;
    let mut cov = DMat3::ZERO;
    for p in points {
        let d = p.as_dvec3() - mu;
        cov += DMat3::from_cols(d * d.x, d * d.y, d * d.z);
    }
    // The covariance is symmetric PSD: its left singular vectors are its eigenvectors,
    // already ordered by decreasing singular value.
    (mu, svd3(cov * (1.0 / n)).u)
}

/// The 4 rotations R with R · scan axis k = ± model axis k (sign choices with det +1).
fn axis_alignments(scan: DMat3, model: DMat3) -> Vec<DMat3> {
    let mut out = Vec::with_capacity(4);
    for sx in [1.0, -1.0] {
        for sy in [1.0, -1.0] {
            for sz in [1.0, -1.0] {
                let r = model * DMat3::from_diagonal(DVec3::new(sx, sy, sz)) * scan.transpose();
                if r.determinant() > 0.0 {
                    out.push(r);
                }
            }
        }
    }
    out
}

/// The 24 rotations of the cube: signed permutation matrices with determinant +1.
fn cube_rotations() -> Vec<DMat3> {
    let axes = [DVec3::X, DVec3::Y, DVec3::Z];
    let mut out = Vec::with_capacity(24);
    for (i, j, k) in [
        (0, 1, 2),
        (0, 2, 1),
        (1, 0, 2),
        (1, 2, 0),
        (2, 0, 1),
        (2, 1, 0),
    ] {
        for signs in 0..8 {
            let s = |b: usize| if signs & (1 << b) == 0 { 1.0 } else { -1.0 };
            let m = DMat3::from_cols(axes[i] * s(0), axes[j] * s(1), axes[k] * s(2));
            if m.determinant() > 0.0 {
                out.push(m);
            }
        }
    }
    out
}

/// One trimmed ICP step of the scan → model motion `(R, t)`.
fn icp_step(
    scan: &[Vec3],
    index: &MeshIndex,
    (r, t): (DMat3, DVec3),
    trim: f64,
) -> Result<(DMat3, DVec3)> {
    let moved: Vec<Vec3> = scan
        .iter()
        .map(|p| (r * p.as_dvec3() + t).as_vec3())
        .collect();
    let closest = index.closest_points(&moved);
    let mut order: Vec<usize> = (0..scan.len()).collect();
    order.sort_by(|&a, &b| closest[a].dist2.total_cmp(&closest[b].dist2));
    order.truncate(kept(scan.len(), trim));
    let src: Vec<Vec3> = order.iter().map(|&i| scan[i]).collect();
    let dst: Vec<Vec3> = order.iter().map(|&i| closest[i].point).collect();
    let s = umeyama(&src, &dst, false)?;
    Ok((s.rotation.as_dmat3(), s.translation.as_dvec3()))
}

/// Pairs a trimmed sum keeps of `n`.
fn kept(n: usize, trim: f64) -> usize {
    ((n as f64 * trim).ceil() as usize).clamp(3.min(n), n)
}

/// Trimmed RMS of a set of squared distances.
fn trimmed_rms(mut d2: Vec<f32>, trim: f64) -> f64 {
    d2.sort_by(f32::total_cmp);
    let k = kept(d2.len(), trim);
    (d2[..k].iter().map(|&d| f64::from(d)).sum::<f64>() / k.max(1) as f64).sqrt()
}

/// Scan → model plus model → scan trimmed RMS residual of the scan → model motion.
fn two_way_residual(
    scan: &[Vec3],
    model_points: &[Vec3],
    index: &MeshIndex,
    (r, t): (DMat3, DVec3),
    trim: f64,
) -> Result<f64> {
    let moved: Vec<Vec3> = scan
        .iter()
        .map(|p| (r * p.as_dvec3() + t).as_vec3())
        .collect();
    let s2m = index
        .closest_points(&moved)
        .iter()
        .map(|c| c.dist2)
        .collect();
    let scan_index = PointIndex::build(&moved)?;
    let m2s = scan_index
        .nearest_batch(model_points)
        .iter()
        .map(|n| n.dist2)
        .collect();
    Ok(trimmed_rms(s2m, trim) + trimmed_rms(m2s, trim))
}

/// Angle (radians) between two rotations.
pub fn rotation_angle_between(a: Mat3, b: Mat3) -> f32 {
    let m = a.transpose() * b;
    (((m.x_axis.x + m.y_axis.y + m.z_axis.z) - 1.0) * 0.5)
        .clamp(-1.0, 1.0)
        .acos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cube_group_has_24_distinct_rotations() {
        let r = cube_rotations();
        assert_eq!(r.len(), 24);
        for (i, a) in r.iter().enumerate() {
            assert!((a.determinant() - 1.0).abs() < 1e-12);
            for b in &r[i + 1..] {
                assert!(rotation_angle_between(a.as_mat3(), b.as_mat3()) > 1.0);
            }
        }
    }

    #[test]
    fn axis_alignments_map_scan_axes_onto_model_axes() {
        let scan = DMat3::from_quat(glam::DQuat::from_axis_angle(
            DVec3::new(1.0, 2.0, 3.0).normalize(),
            0.7,
        ));
        let model = DMat3::from_quat(glam::DQuat::from_rotation_y(2.0));
        let r = axis_alignments(scan, model);
        assert_eq!(r.len(), 4);
        for m in r {
            for k in 0..3 {
                let got = m * scan.col(k);
                assert!((got.dot(model.col(k)).abs() - 1.0).abs() < 1e-9);
            }
        }
    }
}
