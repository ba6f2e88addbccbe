//! Layout transfer: UVs of a dense (subdivided) mesh in any layout of its coarse template.
//!
//! Every corner of a dense face is a point of some coarse face with barycentrics `λ`; its
//! UV in a coarse layout `U` is `Σ_k λ_k U[f][k]` (`docs/method.md` §4: the official
//! baking derives its custom-layout dense UVs this way). Two routes give `(f, λ)`:
//!
//! - [`subdivide_with_parents`]: exact, from the subdivision itself. Each dense face lies
//!   in one coarse face (`Subdivision::face_parent`) and its corners are barycentric in
//!   *that* face, so no dense face can straddle a seam of any coarse layout.
//! - [`locate_vertices`] + [`corner_parents_from_locations`]: per dense *vertex* (closest
//!   point on the coarse mesh), for dense meshes that come without their subdivision. A
//!   dense face whose corners fall in coarse faces on two sides of a seam would smear
//!   across the map; [`transfer_layout`] detects and excludes it.

use glam::{Vec2, Vec3};
use rayon::prelude::*;

use super::layout::UvLayout;
use crate::error::{GeomError, Result};
use crate::mesh::TriMesh;
use crate::spatial::MeshIndex;
use crate::subdiv::{Subdivision, SubdivisionParams, subdivide};

/// For every corner of every dense face `[F'][3]`: the coarse face it lies in and its
/// barycentrics there (summing to one).
#[derive(Clone, Debug, PartialEq)]
pub struct CornerParents {
    /// `[F'][3]` coarse face of each dense corner.
    pub face: Vec<[u32; 3]>,
    /// `[F'][3]` barycentrics of each dense corner in its coarse face.
    pub bary: Vec<[Vec3; 3]>,
}

/// Subdivide `coarse` with `params` and record, for every dense corner, its coarse face and
/// barycentrics.
///
/// How: subdivision carries face-corner UVs as within-face midpoints (linear in the
/// parent corners), so subdividing with the unit-triangle UVs `(0,0), (1,0), (0,1)` on every
/// face makes each dense corner UV `(λ₁, λ₂)` exactly (dyadic fractions are exact in f32).
/// The edge choices depend on positions only, so the topology is the one `subdivide` gives.
/// The returned mesh carries `coarse`'s own UVs (if any) transferred the same way.
pub fn subdivide_with_parents(
    coarse: &TriMesh,
    params: &SubdivisionParams,
) -> Result<(Subdivision, CornerParents)> {
    let unit = [Vec2::ZERO, Vec2::X, Vec2::Y];
    let probe = coarse.with_corner_uvs(Some(vec![unit; coarse.num_faces()]))?;
    let mut sub = subdivide(&probe, params)?;
    let uvs = sub.mesh.corner_uvs().ok_or_else(|| {
        GeomError::InvalidArgument("subdivision dropped the face-corner UVs".into())
    })?;
    let bary = uvs
        .iter()
        .map(|c| c.map(|uv| Vec3::new(1.0 - uv.x - uv.y, uv.x, uv.y)))
        .collect();
    let parents = CornerParents {
        face: sub.face_parent.iter().map(|&p| [p; 3]).collect(),
        bary,
    };
    let own = match coarse.corner_uvs() {
        Some(_) => {
            let layout = UvLayout::from_mesh(coarse)?;
            Some(
                transfer_layout(&parents, coarse.faces(), &layout)?
                    .corner_uvs()
                    .to_vec(),
            )
        }
        None => None,
    };
    sub.mesh = sub.mesh.with_corner_uvs(own)?;
    Ok((sub, parents))
}

/// `[N]` (coarse face, barycentrics) of the closest point of `coarse` to every point.
pub fn locate_vertices(coarse: &TriMesh, points: &[Vec3]) -> Result<Vec<(u32, Vec3)>> {
    let index = MeshIndex::build(coarse)?;
    Ok(index
        .closest_points(points)
        .into_iter()
        .map(|c| (c.face, Vec3::from_array(c.bary)))
        .collect())
}

/// Corner parents of dense faces `[F'][3]` from per-vertex locations `[V']` (each corner
/// takes its vertex's coarse face and barycentrics).
pub fn corner_parents_from_locations(
    dense_faces: &[[u32; 3]],
    locations: &[(u32, Vec3)],
) -> Result<CornerParents> {
    let n = locations.len();
    if let Some(f) = dense_faces
        .iter()
        .position(|f| f.iter().any(|&v| v as usize >= n))
    {
        return Err(GeomError::ShapeMismatch(format!(
            "dense face {f} references a vertex >= {n} (the number of locations)"
        )));
    }
    Ok(CornerParents {
        face: dense_faces
            .iter()
            .map(|f| f.map(|v| locations[v as usize].0))
            .collect(),
        bary: dense_faces
            .iter()
            .map(|f| f.map(|v| locations[v as usize].1))
            .collect(),
    })
}

/// Whether coarse faces `a` and `b` are continuous in the layout: they share at least one
/// vertex and every shared vertex has the same UV in both.
fn continuous(coarse_faces: &[[u32; 3]], uvs: &[[Vec2; 3]], a: usize, b: usize) -> bool {
    if a == b {
        return true;
    }
    let mut shared = 0;
    for i in 0..3 {
        for j in 0..3 {
            if coarse_faces[a][i] == coarse_faces[b][j] {
                shared += 1;
                if (uvs[a][i] - uvs[b][j]).abs().max_element() > super::SEAM_TOLERANCE {
                    return false;
                }
            }
        }
    }
    shared > 0
}

/// Barycentric weights below this are zero when re-expressing a corner in a neighbour face.
const ON_EDGE: f32 = 1e-4;

/// `bary` (in coarse face `from`) re-expressed in face `to`, when the point lies on their
/// shared vertices (weights on the others below [`ON_EDGE`]).
fn rehome(coarse_faces: &[[u32; 3]], from: u32, bary: Vec3, to: u32) -> Option<Vec3> {
    if from == to {
        return Some(bary);
    }
    let (src, dst) = (coarse_faces[from as usize], coarse_faces[to as usize]);
    let mut out = [0.0f32; 3];
    for k in 0..3 {
        if bary[k] <= ON_EDGE {
            continue;
        }
        let j = dst.iter().position(|&v| v == src[k])?;
        out[j] += bary[k];
    }
    let s: f32 = out.iter().sum();
    (s > 0.0).then(|| Vec3::from_array(out) / s)
}

/// When the corners of a dense face lie in different coarse faces but all of them are
/// points of one of those faces (a vertex located on a shared edge was given the
/// neighbour), express them all in that face; otherwise leave them.
fn common_face(coarse_faces: &[[u32; 3]], f: [u32; 3], b: [Vec3; 3]) -> ([u32; 3], [Vec3; 3]) {
    if f[0] == f[1] && f[1] == f[2] {
        return (f, b);
    }
    for g in f {
        let moved = [0, 1, 2].map(|k| rehome(coarse_faces, f[k], b[k], g));
        if let [Some(a), Some(c), Some(d)] = moved {
            return ([g; 3], [a, c, d]);
        }
    }
    (f, b)
}

/// The dense layout `[F'][3]` UVs of `coarse_layout` (over `coarse_faces` `[F][3]`) at the
/// corners `parents`: `uv = Σ_k λ_k U[f][k]`. A dense face whose corners lie in coarse faces
/// that are not continuous in the layout (separated by a seam, or not adjacent) straddles
/// a seam: it is marked not rasterised, its UVs are still given per corner. Corners that
/// lie on an edge shared with the other corners' face are first re-expressed in that face,
/// so only faces that really cross a seam are excluded.
pub fn transfer_layout(
    parents: &CornerParents,
    coarse_faces: &[[u32; 3]],
    coarse_layout: &UvLayout,
) -> Result<UvLayout> {
    let nf = coarse_faces.len();
    if coarse_layout.num_faces() != nf {
        return Err(GeomError::ShapeMismatch(format!(
            "the coarse layout has {} faces but the coarse mesh has {nf}",
            coarse_layout.num_faces()
        )));
    }
    if parents.face.len() != parents.bary.len() {
        return Err(GeomError::ShapeMismatch(
            "corner parents: face and barycentric lists differ in length".into(),
        ));
    }
    if let Some(i) = parents
        .face
        .iter()
        .position(|f| f.iter().any(|&p| p as usize >= nf))
    {
        return Err(GeomError::ShapeMismatch(format!(
            "dense face {i} has a parent >= {nf} coarse faces"
        )));
    }
    let uvs = coarse_layout.corner_uvs();
    let (corner_uvs, rasterised): (Vec<[Vec2; 3]>, Vec<bool>) = parents
        .face
        .par_iter()
        .zip(&parents.bary)
        .map(|(f, b)| {
            let (f, b) = common_face(coarse_faces, *f, *b);
            let c = [0, 1, 2].map(|k| {
                let u = &uvs[f[k] as usize];
                b[k].x * u[0] + b[k].y * u[1] + b[k].z * u[2]
            });
            let ok = (0..3).all(|i| {
                (i + 1..3).all(|j| continuous(coarse_faces, uvs, f[i] as usize, f[j] as usize))
            });
            (c, ok)
        })
        .unzip();
    UvLayout::new(corner_uvs)?.with_rasterised(rasterised)
}
