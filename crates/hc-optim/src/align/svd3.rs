//! SVD of a 3×3 matrix by one-sided (Hestenes) Jacobi rotations, in f64.
//!
//! glam has no SVD and the workspace has no linear-algebra crate; a 3×3 SVD is ~60 lines.
//! One-sided Jacobi orthogonalises the columns of A·V by plane rotations of V until every
//! pair of columns is orthogonal to machine precision (Demmel & Veselić, *Jacobi's method
//! is more accurate than QR*, SIAM J. Matrix Anal. Appl. 13(4), 1992). Then A·V = U·Σ
//! with Σ the column norms. It works on A directly (not AᵀA), so small singular values
//! keep their relative accuracy. Rank-deficient inputs get an orthonormal U completed by
//! cross products. U and V are orthogonal but may be reflections (det −1); callers that
//! need rotations fix the sign (see [`super::umeyama`]).

use glam::{DMat3, DVec3};

/// `A = U · diag(σ) · Vᵀ` with σ₀ ≥ σ₁ ≥ σ₂ ≥ 0 and U, V orthogonal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Svd3 {
    pub u: DMat3,
    pub sigma: DVec3,
    pub v: DMat3,
}

/// Most Jacobi sweeps; 3×3 converges in 4–6.
const MAX_SWEEPS: usize = 30;

/// The SVD of `a` (see the module docs).
pub fn svd3(a: DMat3) -> Svd3 {
    let mut u = [a.x_axis, a.y_axis, a.z_axis];
    let mut v = [DVec3::X, DVec3::Y, DVec3::Z];
    for _ in 0..MAX_SWEEPS {
        let mut rotated = false;
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            let alpha = u[p].length_squared();
            let beta = u[q].length_squared();
            let gamma = u[p].dot(u[q]);
            if gamma.abs() <= f64::EPSILON * (alpha * beta).sqrt() || gamma == 0.0 {
                continue;
            }
            rotated = true;
            // Rotation angle that zeroes the (p, q) entry of (AV)ᵀ(AV) (Golub & Van Loan §8.5).
            let zeta = (beta - alpha) / (2.0 * gamma);
            let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
            let c = 1.0 / (1.0 + t * t).sqrt();
            let s = c * t;
            let (up, uq) = (u[p], u[q]);
            u[p] = c * up - s * uq;
            u[q] = s * up + c * uq;
            let (vp, vq) = (v[p], v[q]);
            v[p] = c * vp - s * vq;
            v[q] = s * vp + c * vq;
        }
        if !rotated {
            break;
        }
    }
    let mut order = [0usize, 1, 2];
    let norms = [u[0].length(), u[1].length(), u[2].length()];
    order.sort_by(|&i, &j| norms[j].total_cmp(&norms[i]));
    let sigma = DVec3::new(norms[order[0]], norms[order[1]], norms[order[2]]);
    let vs = [v[order[0]], v[order[1]], v[order[2]]];
    let scale = sigma.x.max(f64::MIN_POSITIVE);
    let tiny = 1e-13 * scale;
    let mut us = [DVec3::ZERO; 3];
    for k in 0..3 {
        us[k] = if sigma[k] > tiny {
            u[order[k]] / sigma[k]
        } else {
            DVec3::ZERO
        };
    }
    // Complete U to an orthonormal basis where singular values vanish.
    if sigma.x <= tiny {
        us[0] = DVec3::X;
    }
    if sigma.y <= tiny {
        us[1] = us[0].any_orthonormal_vector();
    }
    if sigma.z <= tiny {
        us[2] = us[0].cross(us[1]);
    }
    Svd3 {
        u: DMat3::from_cols(us[0], us[1], us[2]),
        sigma,
        v: DMat3::from_cols(vs[0], vs[1], vs[2]),
    }
}
