//! Distances and normal angles between a reconstructed surface and a reference one, both
//! ways: accuracy (result → reference) and completeness (reference → result), as in the
//! multi-view stereo benchmarks (Seitz et al. 2006, "A comparison and evaluation of
//! multi-view stereo reconstruction algorithms"; Jensen et al. 2014, DTU).

use std::collections::HashSet;

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::error::{GeomError, Result};
use crate::mesh::{TriMesh, boundary_loops, per_vertex_normals};
use crate::spatial::{ClosestPoint, MeshIndex};

/// Summary of a set of distances (in the units of the meshes, or scaled).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DistanceStats {
    pub mean: f64,
    pub median: f64,
    /// The 90th percentile (nearest rank: the `⌈0.9·n⌉`-th smallest).
    pub p90: f64,
    pub max: f64,
    pub count: usize,
}

impl DistanceStats {
    /// Mean, median (the mean of the two middle values for even `n`), p90 and max;
    /// `None` for no distances. Non-finite values are an error of the caller's: they
    /// sort last (total order) and poison the mean.
    pub fn of(distances: &[f64]) -> Option<DistanceStats> {
        let n = distances.len();
        if n == 0 {
            return None;
        }
        let mut d = distances.to_vec();
        d.sort_by(f64::total_cmp);
        let median = if n % 2 == 1 {
            d[n / 2]
        } else {
            0.5 * (d[n / 2 - 1] + d[n / 2])
        };
        let rank = ((0.9 * n as f64).ceil() as usize).clamp(1, n);
        Some(DistanceStats {
            mean: d.iter().sum::<f64>() / n as f64,
            median,
            p90: d[rank - 1],
            max: d[n - 1],
            count: n,
        })
    }

    /// Every distance multiplied by `s` (e.g. 1000: metres → millimetres).
    pub fn scaled(self, s: f64) -> DistanceStats {
        DistanceStats {
            mean: self.mean * s,
            median: self.median * s,
            p90: self.p90 * s,
            max: self.max * s,
            count: self.count,
        }
    }
}

/// Accuracy and completeness between a result and a reference surface.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TwoWayError {
    /// Result vertices → closest point of the reference surface.
    pub accuracy: DistanceStats,
    /// Reference vertices → closest point of the result surface.
    pub completeness: DistanceStats,
    /// Mean angle (degrees, 0..180) between each result vertex normal and the reference
    /// normal at its closest point (the barycentric blend of the reference's vertex
    /// normals); oriented, so a flipped surface reads 180.
    pub normal_angle_deg: f64,
}

impl TwoWayError {
    /// Distances multiplied by `s`; the angle unchanged.
    pub fn scaled(self, s: f64) -> TwoWayError {
        TwoWayError {
            accuracy: self.accuracy.scaled(s),
            completeness: self.completeness.scaled(s),
            normal_angle_deg: self.normal_angle_deg,
        }
    }
}

/// A reference surface prepared once for many [`two_way_error`] calls: its BVH and
/// vertex normals.
#[derive(Debug)]
pub struct ReferenceSurface {
    mesh: TriMesh,
    index: MeshIndex,
    normals: Vec<Vec3>,
}

impl ReferenceSurface {
    /// Index `mesh` (errors on a mesh without faces).
    pub fn new(mesh: TriMesh) -> Result<Self> {
        let index = MeshIndex::build(&mesh)?;
        let normals = per_vertex_normals(&mesh);
        Ok(ReferenceSurface {
            mesh,
            index,
            normals,
        })
    }

    pub fn mesh(&self) -> &TriMesh {
        &self.mesh
    }

    pub fn index(&self) -> &MeshIndex {
        &self.index
    }

    /// The unit normal at a closest point: its face's vertex normals blended by the
    /// barycentrics (the face normal where they cancel).
    pub fn normal_at(&self, hit: &ClosestPoint) -> Vec3 {
        let f = self.mesh.faces()[hit.face as usize];
        let n: Vec3 = (0..3)
            .map(|k| hit.bary[k] * self.normals[f[k] as usize])
            .sum();
        n.try_normalize().unwrap_or_else(|| {
            let [a, b, c] = self.mesh.triangle(hit.face as usize);
            (b - a).cross(c - a).normalize_or_zero()
        })
    }
}

/// Closest-point distance from every point to the surface, `[Q]`.
pub fn point_to_surface_distances(points: &[Vec3], surface: &MeshIndex) -> Vec<f64> {
    surface
        .closest_points(points)
        .iter()
        .map(|h| (h.dist2 as f64).sqrt())
        .collect()
}

/// Accuracy, completeness and the normal angle between `result` and `reference`, over
/// their vertices (so both should be sampled densely; a vertex stands for its
/// neighbourhood whatever its area). Errors on a result without vertices or faces.
pub fn two_way_error(result: &TriMesh, reference: &ReferenceSurface) -> Result<TwoWayError> {
    if result.num_vertices() == 0 {
        return Err(GeomError::InvalidMesh(
            "the result mesh has no vertices".into(),
        ));
    }
    let result_index = MeshIndex::build(result)?;
    let hits = reference.index.closest_points(result.positions());
    let accuracy: Vec<f64> = hits.iter().map(|h| (h.dist2 as f64).sqrt()).collect();
    let normals = per_vertex_normals(result);
    let angles: Vec<f64> = hits
        .iter()
        .zip(&normals)
        .map(|(h, n)| {
            let cos = n.dot(reference.normal_at(h)).clamp(-1.0, 1.0) as f64;
            cos.acos().to_degrees()
        })
        .collect();
    let completeness = point_to_surface_distances(reference.mesh.positions(), &result_index);
    Ok(TwoWayError {
        accuracy: DistanceStats::of(&accuracy).expect("a result vertex"),
        completeness: DistanceStats::of(&completeness).expect("a reference vertex"),
        normal_angle_deg: angles.iter().sum::<f64>() / angles.len() as f64,
    })
}

/// Distances from scan points to a registration over the region the registration covers.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CoveredDistance {
    /// Over the covered points; `None` when no point is covered.
    pub stats: Option<DistanceStats>,
    /// Covered points / all points.
    pub covered_fraction: f64,
}

impl CoveredDistance {
    /// Distances multiplied by `s`.
    pub fn scaled(self, s: f64) -> CoveredDistance {
        CoveredDistance {
            stats: self.stats.map(|d| d.scaled(s)),
            covered_fraction: self.covered_fraction,
        }
    }
}

/// Scan → registration distances over the part of the scan the registration covers,
/// for scans without ground truth.
///
/// A scan point is covered when (a) its closest point on `surface` lies on no boundary
/// of it — not on a boundary edge (an edge of one face) nor at a boundary vertex, up to a
/// barycentric tolerance of `1e-4` — and (b) it is at most `cap` from it. (a) removes
/// what lies beyond an open template (shoulders below a neck boundary): such points
/// project onto the boundary. (b) removes what the template does not reach at all
/// (stray hair, outliers) and should be a few times the expected error. Errors on a
/// surface without faces or a negative or non-finite `cap`.
pub fn covered_scan_distance(
    points: &[Vec3],
    surface: &TriMesh,
    cap: f64,
) -> Result<CoveredDistance> {
    if !(cap.is_finite() && cap >= 0.0) {
        return Err(GeomError::InvalidArgument(format!(
            "the coverage cap must be finite and ≥ 0, got {cap}"
        )));
    }
    let index = MeshIndex::build(surface)?;
    let loops = boundary_loops(surface.faces());
    let mut boundary_vertex = vec![false; surface.num_vertices()];
    let mut boundary_edge = HashSet::new();
    for lp in &loops {
        for (k, &v) in lp.iter().enumerate() {
            let w = lp[(k + 1) % lp.len()];
            boundary_vertex[v as usize] = true;
            boundary_edge.insert((v.min(w), v.max(w)));
        }
    }
    const TOL: f32 = 1e-4;
    let on_boundary = |h: &ClosestPoint| {
        let f = surface.faces()[h.face as usize];
        (0..3).any(|k| {
            let (a, b) = (f[(k + 1) % 3], f[(k + 2) % 3]);
            let at_vertex = h.bary[k] > 1.0 - TOL && boundary_vertex[f[k] as usize];
            let on_edge = h.bary[k] < TOL && boundary_edge.contains(&(a.min(b), a.max(b)));
            at_vertex || on_edge
        })
    };
    let hits = index.closest_points(points);
    let covered: Vec<f64> = hits
        .iter()
        .filter(|h| h.face != u32::MAX && !on_boundary(h))
        .map(|h| (h.dist2 as f64).sqrt())
        .filter(|&d| d <= cap)
        .collect();
    Ok(CoveredDistance {
        stats: DistanceStats::of(&covered),
        covered_fraction: covered.len() as f64 / points.len().max(1) as f64,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::primitives::{grid_plane, icosphere};
    use crate::mesh::{ScanCleanup, prepare_soup};

    /// An `n × n`-vertex grid on `[0, extent]²` at height `z`, normals `+z`.
    fn plane(n: u32, z: f32, extent: f32) -> TriMesh {
        grid_plane(n, extent)
            .map_positions(|p| p + Vec3::Z * z)
            .unwrap()
    }

    #[test]
    fn stats_of_known_values() {
        let d: Vec<f64> = (1..=10).map(f64::from).collect();
        let s = DistanceStats::of(&d).unwrap();
        assert_eq!(
            (s.mean, s.median, s.p90, s.max, s.count),
            (5.5, 5.5, 9.0, 10.0, 10)
        );
        assert_eq!(DistanceStats::of(&[]), None);
        assert_eq!(s.scaled(2.0).p90, 18.0);
    }

    #[test]
    fn identical_surfaces_have_no_error_either_way() {
        let m = icosphere(3);
        let e = two_way_error(&m, &ReferenceSurface::new(m.clone()).unwrap()).unwrap();
        assert!(e.accuracy.max < 1e-6 && e.completeness.max < 1e-6, "{e:?}");
        assert!(e.normal_angle_deg < 0.1, "{e:?}");
    }

    #[test]
    fn half_a_surface_is_accurate_but_incomplete() {
        let truth = icosphere(3);
        let upper: Vec<[u32; 3]> = truth
            .faces()
            .iter()
            .copied()
            .filter(|f| {
                f.iter()
                    .map(|&v| truth.positions()[v as usize].z)
                    .sum::<f32>()
                    > 0.0
            })
            .collect();
        let only_faces = ScanCleanup {
            drop_isolated_vertices: true,
            ..ScanCleanup::none()
        };
        let half = prepare_soup(truth.positions(), &upper, None, &only_faces)
            .unwrap()
            .mesh;
        let e = two_way_error(&half, &ReferenceSurface::new(truth).unwrap()).unwrap();
        assert!(e.accuracy.max < 1e-6, "{e:?}");
        // The lower hemisphere's vertices lie up to √2 from the rim.
        assert!(
            e.completeness.mean > 0.2 && e.completeness.p90 > 0.8,
            "{e:?}"
        );
        assert!(e.completeness.max > 1.3, "{e:?}");
        // Only the rim's vertex normals differ (their lower faces are gone).
        assert!(e.normal_angle_deg < 2.0, "{e:?}");
    }

    #[test]
    fn an_offset_plane_is_off_by_the_offset_at_no_angle() {
        let truth = plane(21, 0.0, 1.0);
        let result = plane(21, 0.25, 1.0);
        let e = two_way_error(&result, &ReferenceSurface::new(truth).unwrap()).unwrap();
        for s in [e.accuracy, e.completeness] {
            assert!(
                (s.mean - 0.25).abs() < 1e-6 && (s.p90 - 0.25).abs() < 1e-6,
                "{e:?}"
            );
        }
        assert!(e.normal_angle_deg < 0.01, "{e:?}");
        let flipped = TriMesh::new(
            plane(21, 0.25, 1.0).positions().to_vec(),
            plane(21, 0.25, 1.0)
                .faces()
                .iter()
                .map(|&[a, b, c]| [a, c, b])
                .collect(),
            None,
        )
        .unwrap();
        let reversed = two_way_error(
            &flipped,
            &ReferenceSurface::new(plane(21, 0.0, 1.0)).unwrap(),
        );
        assert!((reversed.unwrap().normal_angle_deg - 180.0).abs() < 0.01);
    }

    #[test]
    fn coverage_excludes_what_projects_onto_the_boundary_or_past_the_cap() {
        let registration = plane(11, 0.0, 1.0);
        // A scan twice as wide at height 0.1, and one far point above the middle.
        let mut scan = plane(41, 0.1, 2.0).positions().to_vec();
        scan.iter_mut().for_each(|p| *p -= Vec3::new(0.5, 0.5, 0.0));
        scan.push(Vec3::new(0.5, 0.5, 3.0));
        let c = covered_scan_distance(&scan, &registration, 1.0).unwrap();
        let s = c.stats.unwrap();
        // Strictly inside (0, 1)²: 19 × 19 of the 41 × 41 grid points (spacing 0.05).
        assert_eq!(s.count, 19 * 19);
        assert!(
            (s.median - 0.1).abs() < 1e-6 && (s.max - 0.1).abs() < 1e-6,
            "{s:?}"
        );
        assert!((c.covered_fraction - 361.0 / 1682.0).abs() < 1e-12);
        assert!(covered_scan_distance(&scan, &registration, f64::NAN).is_err());
    }
}
