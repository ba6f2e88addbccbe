//! A virtual multi-view depth scanner: ray-cast range images from many viewpoints, fused
//! into one triangle mesh whose topology has nothing to do with the scanned surface's.
//!
//! Each view is an orthographic range camera (pixel pitch `pixel`). A hit is kept by the
//! views that see its surface (nearly) most frontally among all views — so the fused
//! views cover the surface once, with narrow overlaps instead of cracks at their borders,
//! rather than stacking sheets — and only if the view is not grazing. Neighbouring kept pixels of one view are joined into two triangles per grid
//! cell unless their depths jump (a silhouette). Then, as a scanner does: depth noise
//! along each view ray (Gaussian, `noise_std`), holes (the neck's underside is never
//! seen; `holes` extra random patches removed), and flying-pixel outliers (small
//! triangles floating 5–30 mm in front of the surface, towards the camera that saw it).

use glam::Vec3;
use hc_geom::spatial::MeshIndex;
use hc_geom::{GeomError, TriMesh};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::error::{OptimError, Result};

/// Scanner settings. Lengths in metres.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScannerConfig {
    /// Pixel pitch of every range camera.
    pub pixel: f32,
    /// Camera elevations (degrees) and how many azimuths each ring has; plus one camera
    /// straight above when `top` is set.
    pub rings: Vec<(f32, usize)>,
    pub top: bool,
    /// A hit is dropped when its cosine to the view is below this (grazing).
    pub min_cos: f32,
    /// A view keeps a hit when its cosine is within this of the best view's: views
    /// overlap in narrow bands instead of leaving cracks between them.
    pub overlap: f32,
    /// Standard deviation of the depth noise along each view ray.
    pub noise_std: f32,
    /// Random holes cut into the scan, and their radius.
    pub holes: usize,
    pub hole_radius: f32,
    /// Outlier triangles as a fraction of the scan's vertex count.
    pub outlier_fraction: f32,
    pub seed: u64,
}

impl Default for ScannerConfig {
    fn default() -> Self {
        ScannerConfig {
            pixel: 0.0015,
            rings: vec![(-10.0, 8), (20.0, 12), (55.0, 6)],
            top: true,
            min_cos: 0.2,
            overlap: 0.08,
            noise_std: 0.0002,
            holes: 3,
            hole_radius: 0.012,
            outlier_fraction: 0.002,
            seed: 0,
        }
    }
}

impl ScannerConfig {
    /// The viewing directions (unit vectors from the camera towards the head).
    pub fn view_directions(&self) -> Vec<Vec3> {
        let mut dirs = Vec::new();
        for &(elev, n) in &self.rings {
            let e = elev.to_radians();
            for k in 0..n {
                let az =
                    std::f32::consts::TAU * (k as f32 + 0.5 * (elev > 0.0) as u8 as f32) / n as f32;
                let cam = Vec3::new(e.cos() * az.sin(), e.sin(), e.cos() * az.cos());
                dirs.push(-cam);
            }
        }
        if self.top {
            dirs.push(-Vec3::Y);
        }
        dirs
    }

    fn validate(&self) -> Result<()> {
        let ok = self.pixel.is_finite()
            && self.pixel > 0.0
            && self.noise_std.is_finite()
            && self.noise_std >= 0.0
            && self.hole_radius.is_finite()
            && self.hole_radius >= 0.0
            && (0.0..=0.1).contains(&self.outlier_fraction)
            && (0.0..1.0).contains(&self.min_cos);
        if !ok || self.view_directions().is_empty() {
            return Err(OptimError::InvalidArgument(format!(
                "scanner settings out of range: {self:?}"
            )));
        }
        Ok(())
    }
}

/// A scan and its ground truth per vertex.
#[derive(Clone, Debug)]
pub struct Scan {
    /// The fused scan mesh (noise, holes and outliers included).
    pub mesh: TriMesh,
    /// `[V]` where each scan vertex would be without noise: its hit on the scanned
    /// surface (outliers: their own position).
    pub clean: Vec<Vec3>,
    /// `[V]` true for outlier vertices.
    pub outlier: Vec<bool>,
    /// Views that contributed, and cells (triangle pairs) of range images kept.
    pub views: usize,
}

fn gauss(rng: &mut StdRng) -> f32 {
    let u1: f32 = rng.random_range(1e-7..1.0);
    let u2: f32 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}

/// Scan `surface` (outward-oriented) with `config`. Deterministic for a given seed.
pub fn scan_surface(surface: &TriMesh, config: &ScannerConfig) -> Result<Scan> {
    config.validate()?;
    let bb = surface
        .bounding_box()
        .ok_or_else(|| GeomError::InvalidMesh("cannot scan an empty mesh".into()))?;
    let index = MeshIndex::build(surface)?;
    let normals = hc_geom::mesh::face_normals(surface);
    let views = config.view_directions();
    let centre = bb.center();
    let radius = 0.5 * bb.size().length();
    let n = ((2.0 * radius / config.pixel).ceil() as usize).max(2);
    let mut rng = StdRng::seed_from_u64(config.seed);
    let (mut positions, mut clean, mut faces) = (Vec::new(), Vec::new(), Vec::new());
    let mut view_of: Vec<u16> = Vec::new();
    let jump = 4.0 * config.pixel;
    for (vi, &fwd) in views.iter().enumerate() {
        let up0 = if fwd.y.abs() > 0.99 { Vec3::Z } else { Vec3::Y };
        let right = fwd.cross(up0).normalize();
        let up = right.cross(fwd);
        let rays: Vec<(Vec3, Vec3)> = (0..n * n)
            .map(|k| {
                let (r, c) = ((k / n) as f32, (k % n) as f32);
                let x = (c - 0.5 * n as f32) * config.pixel;
                let y = (r - 0.5 * n as f32) * config.pixel;
                (centre - 2.0 * radius * fwd + x * right + y * up, fwd)
            })
            .collect();
        let hits = index.raycast_batch(&rays, 4.0 * radius);
        // Keep a hit when this view sees it most frontally of all views, and not grazing.
        let kept: Vec<Option<(Vec3, f32)>> = hits
            .iter()
            .map(|h| {
                let h = h.as_ref()?;
                let nf = normals[h.face as usize];
                let cos = -nf.dot(fwd);
                let best = views.iter().map(|v| -nf.dot(*v)).fold(f32::MIN, f32::max);
                (cos >= config.min_cos && cos >= best - config.overlap).then_some((h.point, h.t))
            })
            .collect();
        let mut id = vec![u32::MAX; n * n];
        let mut vertex =
            |k: usize, positions: &mut Vec<Vec3>, clean: &mut Vec<Vec3>, rng: &mut StdRng| -> u32 {
                if id[k] == u32::MAX {
                    let (p, _) = kept[k].expect("kept pixel");
                    id[k] = positions.len() as u32;
                    clean.push(p);
                    view_of.push(vi as u16);
                    positions.push(p + fwd * (config.noise_std * gauss(rng)));
                }
                id[k]
            };
        for r in 0..n - 1 {
            for c in 0..n - 1 {
                let ks = [
                    r * n + c,
                    r * n + c + 1,
                    (r + 1) * n + c + 1,
                    (r + 1) * n + c,
                ];
                let Some(ts) = ks
                    .iter()
                    .map(|&k| kept[k].map(|x| x.1))
                    .collect::<Option<Vec<f32>>>()
                else {
                    continue;
                };
                let (lo, hi) = ts
                    .iter()
                    .fold((f32::MAX, f32::MIN), |(a, b), &t| (a.min(t), b.max(t)));
                if hi - lo > jump {
                    continue;
                }
                let v = ks.map(|k| vertex(k, &mut positions, &mut clean, &mut rng));
                // Counter-clockwise in (right, up): facing the camera, i.e. outward.
                faces.push([v[0], v[1], v[2]]);
                faces.push([v[0], v[2], v[3]]);
            }
        }
    }
    if faces.is_empty() {
        return Err(OptimError::InvalidArgument(
            "the scanner saw nothing (pixel pitch too coarse for the surface?)".into(),
        ));
    }
    // Holes: patches around random scan vertices.
    let centres: Vec<Vec3> = (0..config.holes)
        .map(|_| clean[rng.random_range(0..clean.len())])
        .collect();
    let r2 = config.hole_radius * config.hole_radius;
    faces.retain(|f| {
        !f.iter().any(|&v| {
            centres
                .iter()
                .any(|c| clean[v as usize].distance_squared(*c) < r2)
        })
    });
    // Drop vertices no face uses, renumbering.
    let mut remap = vec![u32::MAX; positions.len()];
    let (mut p2, mut c2, mut v2) = (Vec::new(), Vec::new(), Vec::new());
    for f in &mut faces {
        for v in f.iter_mut() {
            if remap[*v as usize] == u32::MAX {
                remap[*v as usize] = p2.len() as u32;
                p2.push(positions[*v as usize]);
                c2.push(clean[*v as usize]);
                v2.push(view_of[*v as usize]);
            }
            *v = remap[*v as usize];
        }
    }
    let mut outlier = vec![false; p2.len()];
    // Flying pixels: tiny triangles off the surface along a view ray.
    let count = (config.outlier_fraction * p2.len() as f32).round() as usize;
    for _ in 0..count {
        let k = rng.random_range(0..v2.len());
        let fwd = views[v2[k] as usize];
        // Between the surface and the camera that saw it, as mixed pixels are.
        let p = c2[k] - fwd * rng.random_range(0.005..0.03);
        let (a, b) = (
            fwd.any_orthonormal_vector(),
            fwd.any_orthonormal_vector().cross(fwd),
        );
        let o = p2.len() as u32;
        for q in [p, p + a * config.pixel, p + b * config.pixel] {
            p2.push(q);
            c2.push(q);
            outlier.push(true);
        }
        faces.push([o, o + 1, o + 2]);
    }
    Ok(Scan {
        mesh: TriMesh::new(p2, faces, None)?,
        clean: c2,
        outlier,
        views: views.len(),
    })
}
