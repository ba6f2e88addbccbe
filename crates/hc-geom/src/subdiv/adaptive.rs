//! MeshLab's adaptive Butterfly: each iteration splits only the edges longer than a
//! threshold (vcg `RefineE` with the `EdgeLen` predicate and `MidPointButterfly`).

use rayon::prelude::*;

use super::{EdgeSelection, Subdivision, run_steps};
use crate::error::{GeomError, Result};
use crate::mesh::TriMesh;

/// Largest number of adaptive iterations accepted (each can at most quadruple the faces).
pub const MAX_ADAPTIVE_ITERATIONS: u32 = 6;

/// `iterations` rounds of threshold-driven Modified Butterfly refinement, as MeshLab's
/// "Subdivision Surfaces: Butterfly Subdivision" filter with an edge threshold.
///
/// In every iteration the edges of the current mesh with length `‖p_a − p_b‖ > max_edge`
/// get a Butterfly vertex (stencils evaluated on the current mesh, before any split); then
/// each face is re-triangulated by how many of its edges were split — 1: two faces through
/// the opposite corner, 2: the corner triangle plus the remaining quad cut along its shorter
/// diagonal, 3: the 1-to-4 split — so neighbouring faces always agree on their shared edge
/// and no T-junction appears. Iteration stops early when no edge is longer than `max_edge`.
///
/// HeadCraft runs 3 iterations at `max_edge = 0.2` working units (FLAME metres × 120); on
/// `sample_flame.ply` this gives 98,589 vertices against the published 96,161 (+2.5%).
/// MeshLab's filter evaluates vcg's `MidPointButterfly`, the original 8-point Butterfly at
/// every edge, where extraordinary vertices here get Zorin's rules (see [`super::stencil`]);
/// with the 8-point rule everywhere the same run gives 98,756 vertices, so the stencil is not
/// what separates the counts; the published figure presumably comes from another FLAME fit
/// (the reference gives ≈96K "for a FLAME fit"), whose edge lengths differ.
///
/// Input `mesh`: `[V]` positions, `[F]` faces, optional `[F][3]` corner UVs, an oriented
/// 2-manifold possibly with boundary. `max_edge` must be finite and positive, `iterations`
/// in `1..=`[`MAX_ADAPTIVE_ITERATIONS`] (else [`GeomError::InvalidArgument`]).
pub fn butterfly_adaptive(mesh: &TriMesh, max_edge: f32, iterations: u32) -> Result<Subdivision> {
    if !(max_edge.is_finite() && max_edge > 0.0) {
        return Err(GeomError::InvalidArgument(format!(
            "butterfly_adaptive: max_edge must be finite and positive, got {max_edge}"
        )));
    }
    if !(1..=MAX_ADAPTIVE_ITERATIONS).contains(&iterations) {
        return Err(GeomError::InvalidArgument(format!(
            "butterfly_adaptive: iterations must be 1..={MAX_ADAPTIVE_ITERATIONS}, got \
             {iterations}"
        )));
    }
    let max_sq = max_edge * max_edge;
    run_steps(mesh, iterations, |positions, edges| {
        let split: Vec<bool> = edges
            .par_iter()
            .map(|&[a, b]| positions[a as usize].distance_squared(positions[b as usize]) > max_sq)
            .collect();
        if split.contains(&true) {
            EdgeSelection::Some(split)
        } else {
            EdgeSelection::Stop
        }
    })
}
