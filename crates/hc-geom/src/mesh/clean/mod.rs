//! Scan preparation: weld, drop degenerate, duplicated, overstretched and non-manifold
//! faces, small components and unreferenced vertices; outliers and normals of point
//! clouds. Each step is one function here; [`prepare_soup`] chains them.
//!
//! Thresholds are relative to the scan's bounding-box diagonal `d` (lengths `· d`, areas
//! `· d²`) or to its median edge length, so one configuration holds for scans in metres,
//! millimetres or NPHM units.

mod components;
mod faces;
mod manifold;
mod outliers;
mod weld;

use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};

use crate::error::{GeomError, Result};
use crate::mesh::{TriMesh, estimate_point_normals, per_vertex_normals};

pub use components::{face_components, small_component_faces};
pub use faces::{
    duplicate_faces, long_edge_faces, median_edge_length, repeats_vertex, zero_area_faces,
};
pub use manifold::{Orientation, non_manifold_faces, orient_faces};
pub use outliers::statistical_outliers;
pub use weld::{Weld, weld_vertices};

/// Which cleanup steps run, and their thresholds. Every step is on by default.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScanCleanup {
    /// Weld vertices at the same position or within `merge_tolerance · d`.
    pub merge_vertices: bool,
    /// Default `1e-6` (at most `1e-3`): well below any scanner's sampling, above f32
    /// rounding of `d`.
    pub merge_tolerance: f32,
    /// Drop faces that repeat a vertex (after welding) or have area `< degenerate_area · d²`.
    pub drop_degenerate_faces: bool,
    /// Default `1e-10` (for a 0.5 m head, 25 µm²: a float-rounded sliver, never a
    /// scanned triangle).
    pub degenerate_area: f32,
    /// Drop faces on the same three vertices as an earlier face (either orientation).
    pub drop_duplicate_faces: bool,
    /// Drop faces with an edge longer than `long_edge_factor` × the median edge length.
    pub drop_long_edge_faces: bool,
    /// Default `8`.
    pub long_edge_factor: f32,
    /// Keep two faces per edge, orient each component consistently, drop what cannot be.
    pub make_edge_manifold: bool,
    /// Drop components with fewer than `min_component_faces` faces or less than
    /// `min_component_area` × the largest component's area.
    pub drop_small_components: bool,
    /// Default `3`: single faces and pairs (a synthetic scan's fragments of a few faces
    /// carry real surface: dropping components under 10 faces or 1 % of the area cost
    /// 5 % of the registration's completeness).
    pub min_component_faces: usize,
    /// Default `1e-4`.
    pub min_component_area: f32,
    /// Drop vertices no face references (meshes only).
    pub drop_isolated_vertices: bool,
    /// Point clouds: drop points whose mean distance to their `outlier_neighbors` nearest
    /// neighbours exceeds `μ + outlier_std_ratio · σ`.
    pub drop_outlier_points: bool,
    /// Default `20` (Open3D's example).
    pub outlier_neighbors: usize,
    /// Default `3`.
    pub outlier_std_ratio: f32,
    /// Point clouds that come without normals: estimate them (PCA over
    /// `normal_neighbors` neighbours, oriented by propagation, outward).
    pub estimate_normals: bool,
    /// Default `12`.
    pub normal_neighbors: usize,
}

impl Default for ScanCleanup {
    fn default() -> Self {
        ScanCleanup {
            merge_vertices: true,
            merge_tolerance: 1e-6,
            drop_degenerate_faces: true,
            degenerate_area: 1e-10,
            drop_duplicate_faces: true,
            drop_long_edge_faces: true,
            long_edge_factor: 8.0,
            make_edge_manifold: true,
            drop_small_components: true,
            min_component_faces: 3,
            min_component_area: 1e-4,
            drop_isolated_vertices: true,
            drop_outlier_points: true,
            outlier_neighbors: 20,
            outlier_std_ratio: 3.0,
            estimate_normals: true,
            normal_neighbors: 12,
        }
    }
}

impl ScanCleanup {
    /// Every step off: the input passes through unchanged.
    pub fn none() -> Self {
        ScanCleanup {
            merge_vertices: false,
            drop_degenerate_faces: false,
            drop_duplicate_faces: false,
            drop_long_edge_faces: false,
            make_edge_manifold: false,
            drop_small_components: false,
            drop_isolated_vertices: false,
            drop_outlier_points: false,
            estimate_normals: false,
            ..ScanCleanup::default()
        }
    }

    /// Refuse thresholds outside their meaningful range (naming the field).
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &str, why: String| {
            Err(GeomError::InvalidArgument(format!(
                "scan cleanup: {field} {why}"
            )))
        };
        let finite_nonneg = |v: f32| v.is_finite() && v >= 0.0;
        // Above 1e-3 · d welding erases scanned detail, and a grid cell would hold so many
        // vertices that comparing them all grows quadratically.
        if !(0.0..=1e-3).contains(&self.merge_tolerance) {
            return bad(
                "merge_tolerance",
                format!("must be within 0..=1e-3, got {}", self.merge_tolerance),
            );
        }
        if !finite_nonneg(self.degenerate_area) {
            return bad(
                "degenerate_area",
                format!("must be finite and ≥ 0, got {}", self.degenerate_area),
            );
        }
        if !(self.long_edge_factor.is_finite() && self.long_edge_factor > 1.0) {
            return bad(
                "long_edge_factor",
                format!("must be finite and > 1, got {}", self.long_edge_factor),
            );
        }
        if !(0.0..=1.0).contains(&self.min_component_area) {
            return bad(
                "min_component_area",
                format!("must be within 0..=1, got {}", self.min_component_area),
            );
        }
        if !(1..=256).contains(&self.outlier_neighbors) {
            return bad(
                "outlier_neighbors",
                format!("must be within 1..=256, got {}", self.outlier_neighbors),
            );
        }
        if !(self.outlier_std_ratio.is_finite() && self.outlier_std_ratio >= 0.0) {
            return bad(
                "outlier_std_ratio",
                format!("must be finite and ≥ 0, got {}", self.outlier_std_ratio),
            );
        }
        if !(3..=256).contains(&self.normal_neighbors) {
            return bad(
                "normal_neighbors",
                format!("must be within 3..=256, got {}", self.normal_neighbors),
            );
        }
        Ok(())
    }
}

/// What each step removed, merged or changed.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CleanupReport {
    pub input_vertices: usize,
    pub input_faces: usize,
    /// Vertices welded into another at the same position.
    pub merged_exact_vertices: usize,
    /// Vertices welded into another within the tolerance.
    pub merged_close_vertices: usize,
    /// Faces that repeat a vertex (in the input or after welding).
    pub repeated_index_faces: usize,
    pub zero_area_faces: usize,
    pub duplicate_faces: usize,
    pub long_edge_faces: usize,
    /// Faces beyond the two kept on an edge.
    pub non_manifold_faces: usize,
    /// Faces reversed to agree with their component's orientation.
    pub flipped_faces: usize,
    /// Faces dropped because their component cannot be oriented consistently.
    pub unorientable_faces: usize,
    pub small_components: usize,
    pub small_component_faces: usize,
    /// Vertices no input face references (after welding).
    pub isolated_vertices: usize,
    /// Vertices left without faces by the face filters.
    pub orphaned_vertices: usize,
    /// Point-cloud points dropped as statistical outliers.
    pub outlier_points: usize,
    /// Whether the point normals were estimated here.
    pub estimated_normals: bool,
    pub output_vertices: usize,
    pub output_faces: usize,
}

/// A prepared scan: the mesh (no faces for a point cloud), one unit normal per vertex
/// (area-weighted for a mesh, zero at a vertex without faces; the given or estimated
/// ones for a point cloud), where each input vertex went, and the report.
#[derive(Clone, Debug)]
pub struct PreparedScan {
    pub mesh: TriMesh,
    pub normals: Vec<Vec3>,
    /// `[V_in]`: the output index of each input vertex (a welded vertex maps to its
    /// representative's), `None` when it was dropped.
    pub vertex_map: Vec<Option<u32>>,
    pub report: CleanupReport,
}

/// [`prepare_soup`] of a validated mesh, keeping its face-corner UVs on the faces that
/// stay: the cleaned mesh and the report.
pub fn prepare_scan(mesh: &TriMesh, options: &ScanCleanup) -> Result<(TriMesh, CleanupReport)> {
    let p = prepare_soup(mesh.positions(), mesh.faces(), mesh.corner_uvs(), options)?;
    Ok((p.mesh, p.report))
}

/// Clean a triangle soup as a scanner or a converter writes it (faces may repeat a
/// vertex; positions must be finite and indices in range): weld → drop faces that repeat
/// a vertex or have no area → drop duplicate faces → drop long-edge faces → make
/// edge-manifold and consistently oriented → drop small components → drop unreferenced
/// vertices. Vertex order is kept (the output is the input's surviving vertices in
/// input order); faces keep their order, with their corner UVs when `corner_uvs` is given.
///
/// Without faces the input is a point cloud: see [`prepare_points`] (here without
/// normals). Errors (typed, one line): no vertices, a non-finite position, a face index
/// out of range, `corner_uvs` not one triple per face, invalid `options`.
pub fn prepare_soup(
    positions: &[Vec3],
    faces: &[[u32; 3]],
    corner_uvs: Option<&[[Vec2; 3]]>,
    options: &ScanCleanup,
) -> Result<PreparedScan> {
    options.validate()?;
    check_positions(positions)?;
    if faces.is_empty() {
        return prepare_points(positions, None, options);
    }
    let n = positions.len();
    if let Some((fi, v)) = faces
        .iter()
        .enumerate()
        .find_map(|(fi, f)| f.iter().find(|&&v| v as usize >= n).map(|&v| (fi, v)))
    {
        return Err(GeomError::InvalidMesh(format!(
            "face {fi} references vertex {v}, but there are only {n} vertices"
        )));
    }
    if let Some(uvs) = corner_uvs
        && uvs.len() != faces.len()
    {
        return Err(GeomError::InvalidMesh(format!(
            "{} faces but {} face-corner UV triples",
            faces.len(),
            uvs.len()
        )));
    }
    let diag = diagonal(positions);
    let mut report = CleanupReport {
        input_vertices: n,
        input_faces: faces.len(),
        ..CleanupReport::default()
    };
    let representative: Vec<u32> = if options.merge_vertices {
        let w = weld_vertices(positions, options.merge_tolerance * diag);
        report.merged_exact_vertices = w.exact;
        report.merged_close_vertices = w.close;
        w.representative
    } else {
        (0..n as u32).collect()
    };
    let mut faces: Vec<[u32; 3]> = faces
        .iter()
        .map(|f| f.map(|v| representative[v as usize]))
        .collect();
    let mut uvs: Option<Vec<[Vec2; 3]>> = corner_uvs.map(<[_]>::to_vec);
    let referenced_in_input = referenced(n, &faces, &vec![false; faces.len()]);

    // Faces that repeat a vertex are never kept: no valid mesh holds them.
    let mut dropped: Vec<bool> = faces.iter().map(|f| repeats_vertex(*f)).collect();
    report.repeated_index_faces = count(&dropped);
    let areas: Vec<f32> = faces
        .iter()
        .map(|&[a, b, c]| {
            let p = |v: u32| positions[v as usize];
            0.5 * (p(b) - p(a)).cross(p(c) - p(a)).length()
        })
        .collect();
    if options.drop_degenerate_faces {
        let tiny = zero_area_faces(positions, &faces, options.degenerate_area * diag * diag);
        report.zero_area_faces = drop_where(&mut dropped, &tiny);
    }
    if options.drop_duplicate_faces {
        let dup = duplicate_faces_among(&faces, &dropped);
        report.duplicate_faces = drop_where(&mut dropped, &dup);
    }
    if options.drop_long_edge_faces {
        let live = live_faces(&faces, &dropped);
        let long = long_edge_faces(positions, &live.1, options.long_edge_factor);
        report.long_edge_faces = drop_where(&mut dropped, &scatter(&live.0, &long, faces.len()));
    }
    let mut flip = vec![false; faces.len()];
    if options.make_edge_manifold {
        let live = live_faces(&faces, &dropped);
        let live_areas: Vec<f32> = live.0.iter().map(|&f| areas[f]).collect();
        let extra = non_manifold_faces(&live.1, &live_areas);
        report.non_manifold_faces =
            drop_where(&mut dropped, &scatter(&live.0, &extra, faces.len()));
        let o = orient_faces(&faces, &areas, &dropped);
        report.unorientable_faces = drop_where(&mut dropped, &o.drop);
        flip = o.flip;
        report.flipped_faces = count(&flip);
    }
    if options.drop_small_components {
        let (small, components) = small_component_faces(
            n,
            &faces,
            &areas,
            &dropped,
            options.min_component_faces,
            options.min_component_area,
        );
        report.small_components = components;
        report.small_component_faces = drop_where(&mut dropped, &small);
    }
    for (f, &fl) in flip.iter().enumerate() {
        if fl && !dropped[f] {
            faces[f].swap(1, 2);
            if let Some(uvs) = &mut uvs {
                uvs[f].swap(1, 2);
            }
        }
    }

    let used = referenced(n, &faces, &dropped);
    let keep: Vec<bool> = (0..n)
        .map(|v| {
            let welded_away = representative[v] != v as u32;
            !welded_away && (used[v] || !options.drop_isolated_vertices)
        })
        .collect();
    if options.drop_isolated_vertices {
        let unwelded = |v: usize| representative[v] == v as u32;
        report.isolated_vertices = (0..n)
            .filter(|&v| unwelded(v) && !referenced_in_input[v])
            .count();
        report.orphaned_vertices = (0..n)
            .filter(|&v| unwelded(v) && referenced_in_input[v] && !used[v])
            .count();
    }
    let (new_index, new_positions) = compact(positions, &keep);
    let vertex_map: Vec<Option<u32>> = representative
        .iter()
        .map(|&r| new_index[r as usize])
        .collect();
    let kept_faces: Vec<[u32; 3]> = faces
        .iter()
        .zip(&dropped)
        .filter(|(_, d)| !**d)
        .map(|(f, _)| f.map(|v| new_index[v as usize].expect("a face's vertex is kept")))
        .collect();
    let kept_uvs = uvs.map(|u| {
        u.into_iter()
            .zip(&dropped)
            .filter(|(_, d)| !**d)
            .map(|(t, _)| t)
            .collect()
    });
    let mesh = TriMesh::new(new_positions, kept_faces, kept_uvs)?;
    report.output_vertices = mesh.num_vertices();
    report.output_faces = mesh.num_faces();
    Ok(PreparedScan {
        normals: per_vertex_normals(&mesh),
        mesh,
        vertex_map,
        report,
    })
}

/// Clean a point cloud: weld duplicates → drop statistical outliers → normals (the given
/// ones, carried; or estimated when `normals` is `None` and the option is on; zero
/// otherwise). Errors as [`prepare_soup`], and on `normals` not one per point or not finite.
pub fn prepare_points(
    points: &[Vec3],
    normals: Option<&[Vec3]>,
    options: &ScanCleanup,
) -> Result<PreparedScan> {
    options.validate()?;
    check_positions(points)?;
    if let Some(nr) = normals {
        if nr.len() != points.len() {
            return Err(GeomError::ShapeMismatch(format!(
                "{} points but {} normals",
                points.len(),
                nr.len()
            )));
        }
        if let Some(i) = nr.iter().position(|v| !v.is_finite()) {
            return Err(GeomError::InvalidArgument(format!(
                "normal {i} is not finite ({})",
                nr[i]
            )));
        }
    }
    let n = points.len();
    let mut report = CleanupReport {
        input_vertices: n,
        ..CleanupReport::default()
    };
    let representative: Vec<u32> = if options.merge_vertices {
        let w = weld_vertices(points, options.merge_tolerance * diagonal(points));
        report.merged_exact_vertices = w.exact;
        report.merged_close_vertices = w.close;
        w.representative
    } else {
        (0..n as u32).collect()
    };
    let mut keep: Vec<bool> = (0..n).map(|v| representative[v] == v as u32).collect();
    if options.drop_outlier_points {
        let (ids, welded) = live_points(points, &keep);
        let out = statistical_outliers(
            &welded,
            options.outlier_neighbors,
            options.outlier_std_ratio,
        )?;
        for (&i, &o) in ids.iter().zip(&out) {
            keep[i] &= !o;
        }
        report.outlier_points = count(&out);
    }
    let (new_index, kept) = compact(points, &keep);
    let vertex_map: Vec<Option<u32>> = representative
        .iter()
        .map(|&r| new_index[r as usize])
        .collect();
    let normals = match normals {
        Some(nr) => (0..n).filter(|&v| keep[v]).map(|v| nr[v]).collect(),
        None if options.estimate_normals && kept.len() >= 3 => {
            report.estimated_normals = true;
            estimate_point_normals(&kept, options.normal_neighbors.min(kept.len()))?
        }
        None => vec![Vec3::ZERO; kept.len()],
    };
    let mesh = TriMesh::new(kept, Vec::new(), None)?;
    report.output_vertices = mesh.num_vertices();
    Ok(PreparedScan {
        mesh,
        normals,
        vertex_map,
        report,
    })
}

fn check_positions(positions: &[Vec3]) -> Result<()> {
    if positions.is_empty() {
        return Err(GeomError::InvalidMesh("the scan has no vertices".into()));
    }
    if u32::try_from(positions.len()).is_err() {
        return Err(GeomError::InvalidMesh(format!(
            "{} vertices exceed the u32 index range",
            positions.len()
        )));
    }
    if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
        return Err(GeomError::InvalidMesh(format!(
            "vertex {i} has a non-finite coordinate {}",
            positions[i]
        )));
    }
    Ok(())
}

/// The length of the bounding-box diagonal.
fn diagonal(positions: &[Vec3]) -> f32 {
    crate::mesh::Aabb::from_points(positions).map_or(0.0, |b| b.size().length())
}

fn count(mask: &[bool]) -> usize {
    mask.iter().filter(|m| **m).count()
}

/// Mark in `dropped` the faces `mask` selects that were not dropped yet; how many.
fn drop_where(dropped: &mut [bool], mask: &[bool]) -> usize {
    let mut k = 0;
    for (d, &m) in dropped.iter_mut().zip(mask) {
        if m && !*d {
            *d = true;
            k += 1;
        }
    }
    k
}

/// The faces not dropped: their indices and the faces.
fn live_faces(faces: &[[u32; 3]], dropped: &[bool]) -> (Vec<usize>, Vec<[u32; 3]>) {
    (0..faces.len())
        .filter(|&f| !dropped[f])
        .map(|f| (f, faces[f]))
        .unzip()
}

/// The points kept: their indices and positions.
fn live_points(points: &[Vec3], keep: &[bool]) -> (Vec<usize>, Vec<Vec3>) {
    (0..points.len())
        .filter(|&v| keep[v])
        .map(|v| (v, points[v]))
        .unzip()
}

/// A mask over a subset (`ids`) spread back over all `n` faces.
fn scatter(ids: &[usize], mask: &[bool], n: usize) -> Vec<bool> {
    let mut out = vec![false; n];
    for (&f, &m) in ids.iter().zip(mask) {
        out[f] = m;
    }
    out
}

/// [`duplicate_faces`] among the faces not dropped.
fn duplicate_faces_among(faces: &[[u32; 3]], dropped: &[bool]) -> Vec<bool> {
    let (ids, live) = live_faces(faces, dropped);
    scatter(&ids, &duplicate_faces(&live), faces.len())
}

/// Which of `n` vertices a face not dropped references.
fn referenced(n: usize, faces: &[[u32; 3]], dropped: &[bool]) -> Vec<bool> {
    let mut used = vec![false; n];
    for (f, d) in faces.iter().zip(dropped) {
        if !d {
            for &v in f {
                used[v as usize] = true;
            }
        }
    }
    used
}

/// The kept positions in order and each vertex's new index.
fn compact(positions: &[Vec3], keep: &[bool]) -> (Vec<Option<u32>>, Vec<Vec3>) {
    let mut next = 0u32;
    let mut out = Vec::with_capacity(positions.len());
    let index = keep
        .iter()
        .zip(positions)
        .map(|(&k, &p)| {
            k.then(|| {
                out.push(p);
                next += 1;
                next - 1
            })
        })
        .collect();
    (index, out)
}

#[cfg(test)]
mod tests;
