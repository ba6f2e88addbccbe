//! Uniform Modified Butterfly: every level splits every edge (1-to-4 face split).

use super::{EdgeSelection, Subdivision, run_steps};
use crate::error::{GeomError, Result};
use crate::mesh::TriMesh;

/// Largest number of uniform levels accepted (level 3 on FLAME is ~320K vertices; each level
/// multiplies the face count by 4).
pub const MAX_UNIFORM_LEVELS: u32 = 3;

/// `levels` rounds of uniform Modified Butterfly subdivision.
///
/// Each level inserts one vertex per edge with the stencils of [`super::stencil`] and
/// replaces every face `(a, b, c)` by `(a, m_ab, m_ca)`, `(m_ab, b, m_bc)`,
/// `(m_ca, m_bc, c)`, `(m_ab, m_bc, m_ca)`: a level maps `(V, E, F)` to `(V + E, 2E + 3F, 4F)`
/// and keeps the input vertices (first `V` of the output) where they are. New vertex
/// `V + e` lies on edge `e` of `mesh::unique_edges`.
///
/// Input `mesh`: `[V]` positions, `[F]` faces, optional `[F][3]` corner UVs; it must be an
/// oriented 2-manifold, possibly with boundary (else [`GeomError::InvalidMesh`]). Output:
/// the fine mesh (corner UVs carried per corner), the composed operator `[V', V]`, and the
/// coarse parent of every fine face. `levels` must be `1..=`[`MAX_UNIFORM_LEVELS`].
///
/// Zorin, Schröder & Sweldens, "Interpolating subdivision for meshes with arbitrary
/// topology", SIGGRAPH 1996.
pub fn butterfly_uniform(mesh: &TriMesh, levels: u32) -> Result<Subdivision> {
    if !(1..=MAX_UNIFORM_LEVELS).contains(&levels) {
        return Err(GeomError::InvalidArgument(format!(
            "butterfly_uniform: levels must be 1..={MAX_UNIFORM_LEVELS}, got {levels}"
        )));
    }
    run_steps(mesh, levels, |_, _| EdgeSelection::All)
}
