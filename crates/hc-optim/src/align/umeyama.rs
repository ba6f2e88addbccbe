//! Least-squares similarity between corresponding point sets (Umeyama, *Least-squares
//! estimation of transformation parameters between two point patterns*, IEEE TPAMI 13(4),
//! 1991).
//!
//! Minimises Σᵢ |yᵢ − (s·R·xᵢ + t)|² over rotations R (det +1), scales s > 0 and t:
//! with centroids μₓ, μᵧ, covariance Σ = (1/n) Σᵢ (yᵢ − μᵧ)(xᵢ − μₓ)ᵀ = U·D·Vᵀ and
//! S = diag(1, 1, det(U)·det(V)), R = U·S·Vᵀ, s = tr(D·S) / σₓ², t = μᵧ − s·R·μₓ.
//! S is what keeps R a rotation when the best orthogonal fit is a reflection.

use glam::{DMat3, DVec3, Mat3, Vec3};

use super::svd3::svd3;
use crate::error::{OptimError, Result};

/// `x ↦ scale · rotation · x + translation`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Similarity {
    pub rotation: Mat3,
    pub scale: f32,
    pub translation: Vec3,
}

impl Similarity {
    /// Apply to a point.
    pub fn apply(&self, p: Vec3) -> Vec3 {
        self.scale * (self.rotation * p) + self.translation
    }
}

/// The similarity (rigid motion when `with_scale` is false) that best maps `src[i]` onto
/// `dst[i]` in least squares. Needs ≥ 3 pairs, not all on one line when scaling.
pub fn umeyama(src: &[Vec3], dst: &[Vec3], with_scale: bool) -> Result<Similarity> {
    if src.len() != dst.len() || src.len() < 3 {
        return Err(OptimError::InvalidArgument(format!(
            "umeyama needs ≥ 3 corresponding points, got {} and {}",
            src.len(),
            dst.len()
        )));
    }
    let n = src.len() as f64;
    let mu_x = src.iter().map(|p| p.as_dvec3()).sum::<DVec3>() / n;
    let mu_y = dst.iter().map(|p| p.as_dvec3()).sum::<DVec3>() / n;
    let mut cov = DMat3::ZERO;
    let mut var_x = 0.0;
    for (x, y) in src.iter().zip(dst) {
        let (dx, dy) = (x.as_dvec3() - mu_x, y.as_dvec3() - mu_y);
        cov += DMat3::from_cols(dy * dx.x, dy * dx.y, dy * dx.z);
        var_x += dx.length_squared();
    }
    cov *= 1.0 / n;
    var_x /= n;
    if !var_x.is_finite() || var_x <= f64::MIN_POSITIVE {
        return Err(OptimError::InvalidArgument(
            "umeyama: source points are all equal (or not finite)".into(),
        ));
    }
    let svd = svd3(cov);
    let d = if svd.u.determinant() * svd.v.determinant() < 0.0 {
        -1.0
    } else {
        1.0
    };
    let s_diag = DVec3::new(1.0, 1.0, d);
    let rotation = svd.u * DMat3::from_diagonal(s_diag) * svd.v.transpose();
    let scale = if with_scale {
        svd.sigma.dot(s_diag) / var_x
    } else {
        1.0
    };
    let translation = mu_y - scale * (rotation * mu_x);
    Ok(Similarity {
        rotation: rotation.as_mat3(),
        scale: scale as f32,
        translation: translation.as_vec3(),
    })
}
