//! Point clouds sampled from meshes for the metrics, and their normalisation.

use glam::Vec3;
use rayon::prelude::*;

use crate::error::{GeomError, Result};
use crate::mesh::TriMesh;
use crate::sampling::sample_surface;

/// How clouds are placed before they are compared.
///
/// Chamfer distances are squared lengths, so the numbers depend on the frame: say which one
/// a table uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CloudNormalization {
    /// The clouds as given: every set in the one shared frame (for heads, FLAME metres), so
    /// Chamfer distances are in m² and pose and scale differences count.
    Metres,
    /// One similarity for every cloud of every set, taken from the reference set: its
    /// points' bounding-box centre goes to the origin and the farthest of its points from
    /// that centre to radius 1. Unit-free, the same transform for all methods, and relative
    /// scale and placement still count. The default.
    #[default]
    Reference,
    /// Each cloud on its own: its bounding-box centre to the origin, its farthest point to
    /// radius 1 (PointFlow's per-shape normalisation). Compares shape only.
    PerCloud,
}

/// The similarity `p ↦ (p − center) / radius`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SphereFrame {
    pub center: Vec3,
    pub radius: f32,
}

impl SphereFrame {
    /// The frame that puts `points`' bounding-box centre at the origin and their farthest
    /// point from it at radius 1 (`radius = 1` for a single point). `None` without points.
    pub fn enclosing<'a>(points: impl IntoIterator<Item = &'a Vec3> + Clone) -> Option<Self> {
        let mut it = points.clone().into_iter();
        let first = *it.next()?;
        let (lo, hi) = it.fold((first, first), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
        let center = 0.5 * (lo + hi);
        let r2 = points
            .into_iter()
            .map(|p| (*p - center).length_squared())
            .fold(0.0f32, f32::max);
        let radius = if r2 > 0.0 { r2.sqrt() } else { 1.0 };
        Some(SphereFrame { center, radius })
    }

    /// `(p − center) / radius`.
    pub fn apply(&self, p: Vec3) -> Vec3 {
        (p - self.center) / self.radius
    }
}

/// One cloud of `points` samples per mesh, `[M]` meshes → `[M][points]`, area-uniform
/// ([`sample_surface`]); mesh `i` uses seed `seed + i` so a set's clouds are reproducible
/// and independent of how many threads sample them (in parallel, rayon).
///
/// Errors: `points = 0`, or a mesh that cannot be sampled (no faces, zero area; the error
/// names its index).
pub fn sample_clouds(meshes: &[TriMesh], points: usize, seed: u64) -> Result<Vec<Vec<Vec3>>> {
    if points == 0 {
        return Err(GeomError::InvalidArgument(
            "clouds need at least one point each".into(),
        ));
    }
    meshes
        .par_iter()
        .enumerate()
        .map(|(i, m)| {
            sample_surface(m, points, seed.wrapping_add(i as u64))
                .map(|s| s.points)
                .map_err(|e| GeomError::InvalidArgument(format!("mesh {i}: {e}")))
        })
        .collect()
}

/// The shared frame [`CloudNormalization::Reference`] applies to every set: the one enclosing all
/// points of the reference `clouds` ([`SphereFrame::enclosing`]). `None` for the other modes.
///
/// Errors: a reference without points under [`CloudNormalization::Reference`].
pub fn reference_frame(
    clouds: &[Vec<Vec3>],
    mode: CloudNormalization,
) -> Result<Option<SphereFrame>> {
    match mode {
        CloudNormalization::Reference => SphereFrame::enclosing(clouds.iter().flatten())
            .map(Some)
            .ok_or_else(|| GeomError::InvalidArgument("the reference set has no points".into())),
        CloudNormalization::Metres | CloudNormalization::PerCloud => Ok(None),
    }
}

/// Normalise a set of clouds (`[M][n]`) in place as `mode` says: nothing for
/// [`CloudNormalization::Metres`], `frame` (from [`reference_frame`]) for
/// [`CloudNormalization::Reference`], each cloud's own [`SphereFrame`] for
/// [`CloudNormalization::PerCloud`].
///
/// Errors: [`CloudNormalization::Reference`] without a frame.
pub fn normalize_clouds(
    clouds: &mut [Vec<Vec3>],
    mode: CloudNormalization,
    frame: Option<SphereFrame>,
) -> Result<()> {
    match (mode, frame) {
        (CloudNormalization::Metres, _) => {}
        (CloudNormalization::Reference, Some(frame)) => clouds
            .par_iter_mut()
            .for_each(|c| c.iter_mut().for_each(|p| *p = frame.apply(*p))),
        (CloudNormalization::Reference, None) => {
            return Err(GeomError::InvalidArgument(
                "reference normalisation needs the reference frame".into(),
            ));
        }
        (CloudNormalization::PerCloud, _) => clouds.par_iter_mut().for_each(|c| {
            if let Some(frame) = SphereFrame::enclosing(c.iter()) {
                c.iter_mut().for_each(|p| *p = frame.apply(*p));
            }
        }),
    }
    Ok(())
}
