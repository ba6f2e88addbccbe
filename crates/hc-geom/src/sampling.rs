//! Area-weighted surface sampling.

use glam::Vec3;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use crate::error::{GeomError, Result};
use crate::mesh::{TriMesh, face_areas, face_normals};

/// Points sampled on a mesh surface, with where each came from. All fields have length `n`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SurfaceSamples {
    /// `[n]` sample positions.
    pub points: Vec<Vec3>,
    /// `[n]` unit normal of the face each sample lies on.
    pub normals: Vec<Vec3>,
    /// `[n]` face index of each sample.
    pub face_ids: Vec<u32>,
    /// `[n]` barycentrics on that face's corners (face order): `point = Σ bᵢ·cornerᵢ`.
    pub bary: Vec<[f32; 3]>,
}

impl SurfaceSamples {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// `n` points uniformly distributed over the surface of `mesh`, reproducible from `seed`.
///
/// Each sample picks face `f` with probability `A_f / Σ A` (inverse CDF over the face
/// areas, cumulated in `f64`), then a uniform point in it by the square-root trick
/// (Osada et al. 2002, "Shape distributions", eq. 1): with `r₁, r₂ ~ U[0, 1)` and
/// `s = √r₁`, the barycentrics `(1 − s, s(1 − r₂), s·r₂)` are uniform on the triangle.
/// Randomness is `rand`'s `StdRng` seeded with `seed` (same seed, same samples, on every
/// platform for a given `rand` version); three draws per sample, in sample order.
///
/// Errors: a mesh without faces, or whose total area is zero or not finite.
pub fn sample_surface(mesh: &TriMesh, n: usize, seed: u64) -> Result<SurfaceSamples> {
    if mesh.num_faces() == 0 {
        return Err(GeomError::InvalidMesh(
            "cannot sample a mesh without faces".into(),
        ));
    }
    let areas = face_areas(mesh);
    let mut cdf = Vec::with_capacity(areas.len());
    let mut total = 0.0f64;
    for &a in &areas {
        total += a as f64;
        cdf.push(total);
    }
    if !(total > 0.0 && total.is_finite()) {
        return Err(GeomError::InvalidMesh(format!(
            "cannot sample a surface of total area {total} (every face is degenerate?)"
        )));
    }
    // The last face of positive area: where a draw rounding up to `total` lands.
    let last = areas
        .iter()
        .rposition(|&a| a > 0.0)
        .unwrap_or(areas.len() - 1);
    let normals = face_normals(mesh);

    let mut rng = StdRng::seed_from_u64(seed);
    let mut out = SurfaceSamples {
        points: Vec::with_capacity(n),
        normals: Vec::with_capacity(n),
        face_ids: Vec::with_capacity(n),
        bary: Vec::with_capacity(n),
    };
    for _ in 0..n {
        let u = rng.random::<f64>() * total;
        // First face whose cumulative area exceeds u: zero-area faces are never chosen.
        let f = cdf.partition_point(|&c| c <= u).min(last);
        let s = rng.random::<f32>().sqrt();
        let r2 = rng.random::<f32>();
        let bary = [1.0 - s, s * (1.0 - r2), s * r2];
        let [a, b, c] = mesh.triangle(f);
        out.points.push(bary[0] * a + bary[1] * b + bary[2] * c);
        out.normals.push(normals[f]);
        out.face_ids.push(f as u32);
        out.bary.push(bary);
    }
    Ok(out)
}
