//! The demo's built-in data: a head-sized template and a synthetic scan of the same head
//! with known "hair" displacements, sensor noise and a hole. FLAME metres throughout.
//!
//! This stands in for the procedural head model until `hc-optim` provides it: the template
//! is a Butterfly-subdivided ellipsoid, the ground truth moves its upper half outward along
//! the normals by a ridged hair volume of up to ~12 mm, and the scan is an area-weighted
//! sample of a much finer ground-truth mesh (so it shares no topology with the template).

use glam::Vec3;
use hc_geom::mesh::per_vertex_normals;
use hc_geom::mesh::primitives::icosphere;
use hc_geom::sampling::sample_surface;
use hc_geom::subdiv::butterfly_uniform;
use hc_geom::{Result, TriMesh};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Half-axes of the head ellipsoid (metres): width, depth, height.
const HALF_AXES: Vec3 = Vec3::new(0.075, 0.095, 0.110);

/// The demo's inputs and their ground truth.
pub struct Scene {
    /// The template the fit starts from (Butterfly level 2 of a level-3 icosphere).
    pub template: TriMesh,
    /// The fine ground-truth surface the scan was taken of.
    pub ground_truth: TriMesh,
    /// Scan points and their normals (with noise, minus a hole under the chin).
    pub scan_points: Vec<Vec3>,
    pub scan_normals: Vec<Vec3>,
}

/// The hair height (metres) at a point of the unit sphere `u`: zero below the equator,
/// rising smoothly to 10 mm at the crown with ridges around the vertical axis.
pub fn hair_height(u: Vec3) -> f32 {
    let t = ((u.z - 0.05) / 0.45).clamp(0.0, 1.0);
    let smooth = t * t * (3.0 - 2.0 * t);
    let ridges = 1.0 + 0.25 * (8.0 * u.y.atan2(u.x)).sin();
    0.010 * smooth * ridges
}

fn ellipsoid(sphere: &TriMesh) -> Result<TriMesh> {
    sphere.map_positions(|p| p * HALF_AXES)
}

/// Move every vertex of `mesh` (an ellipsoid built from a unit sphere) along its normal by
/// the hair height of its direction.
fn with_hair(mesh: &TriMesh) -> Result<TriMesh> {
    let normals = per_vertex_normals(mesh);
    let moved = mesh
        .positions()
        .iter()
        .zip(&normals)
        .map(|(p, n)| *p + *n * hair_height((*p / HALF_AXES).normalize()))
        .collect();
    mesh.with_positions(moved)
}

/// Build the scene: `scan_points` samples, seeded.
pub fn build(scan_points: usize, seed: u64) -> Result<Scene> {
    let template = butterfly_uniform(&ellipsoid(&icosphere(3))?, 2)?.mesh;
    let ground_truth = with_hair(&ellipsoid(&icosphere(6))?)?;
    let samples = sample_surface(&ground_truth, scan_points, seed)?;
    let mut rng = StdRng::seed_from_u64(seed ^ 0x5CA7);
    let noise = 0.0003; // 0.3 mm sensor noise
    let (mut points, mut normals) = (Vec::new(), Vec::new());
    for (p, n) in samples.points.iter().zip(&samples.normals) {
        let u = (*p / HALF_AXES).normalize();
        if u.z < -0.8 && u.y < 0.0 {
            continue; // a hole: the scanner did not see under the chin
        }
        let jitter = Vec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ) * noise;
        points.push(*p + jitter);
        normals.push(*n);
    }
    Ok(Scene {
        template,
        ground_truth,
        scan_points: points,
        scan_normals: normals,
    })
}
