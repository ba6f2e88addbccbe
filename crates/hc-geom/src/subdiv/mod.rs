//! Modified Butterfly subdivision (uniform and adaptive) and its linear operator.
//!
//! The Modified Butterfly scheme of Zorin, Schröder & Sweldens ("Interpolating subdivision
//! for meshes with arbitrary topology", SIGGRAPH 1996) is interpolating: input vertices stay
//! where they are and every new vertex, one per split edge, is an affine combination of
//! nearby input vertices ([`stencil`] documents the rules, including the boundary). It is
//! the scheme MeshLab applies in the HeadCraft pipeline, there in its adaptive form
//! ([`butterfly_adaptive`]: only edges longer than a threshold are split).
//!
//! Both modes return a [`Subdivision`]: the fine mesh, whose face-corner UVs are midpoints
//! of the parent corners *within the same face* (never averaged across faces, so UV seams
//! stay exact), and the [`SubdivisionOperator`], the composed linear map coarse → fine
//! vertices, which re-subdivides any attribute or deformed mesh of the same topology without
//! recomputing stencils, on the CPU ([`SubdivisionOperator::apply`]) or inside a burn
//! autodiff graph ([`SubdivisionOperator::apply_tensor`], [`TensorOperator`]).
//!
//! Inputs must be oriented 2-manifolds (every edge in one or two faces, the two traversing
//! it in opposite directions, a single fan of faces around each vertex); anything else is a
//! [`crate::GeomError::InvalidMesh`] naming the offending edge or vertex, because the
//! stencils walk one-rings and boundary loops that are undefined there. Isolated vertices
//! are allowed and carried unchanged.

mod adaptive;
mod connectivity;
mod csr;
mod operator;
mod refine;
pub mod stencil;
mod tensor_op;
mod uniform;

use glam::Vec3;
use serde::{Deserialize, Serialize};

pub use adaptive::{MAX_ADAPTIVE_ITERATIONS, butterfly_adaptive};
pub use operator::{RefinementStep, SubdivisionOperator};
pub use tensor_op::TensorOperator;
pub use uniform::{MAX_UNIFORM_LEVELS, butterfly_uniform};

use crate::error::Result;
use crate::mesh::TriMesh;
use connectivity::HalfEdges;

/// A subdivided mesh and the linear map that produced its vertices.
#[derive(Clone, Debug)]
pub struct Subdivision {
    /// The fine mesh `[V']` / `[F']`; its first `V` vertices are the input vertices.
    pub mesh: TriMesh,
    /// Coarse → fine vertex map `[V', V]`.
    pub operator: SubdivisionOperator,
    /// `[F']` the input face every fine face lies in.
    pub face_parent: Vec<u32>,
}

/// Which subdivision to run, e.g. from a pipeline config.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "mode", rename_all = "lowercase")]
pub enum SubdivisionParams {
    /// [`butterfly_uniform`] with `levels` levels.
    Uniform { levels: u32 },
    /// [`butterfly_adaptive`] splitting edges longer than `max_edge`, `iterations` times.
    Adaptive { max_edge: f32, iterations: u32 },
}

impl SubdivisionParams {
    /// The official HeadCraft setting: MeshLab Butterfly, 3 iterations, edge threshold 0.2
    /// working units (FLAME metres × 120).
    pub const HEADCRAFT: SubdivisionParams = SubdivisionParams::Adaptive {
        max_edge: 0.2,
        iterations: 3,
    };
}

impl SubdivisionParams {
    /// Its refinement passes: uniform levels or adaptive iterations.
    pub fn passes(&self) -> u32 {
        match *self {
            SubdivisionParams::Uniform { levels } => levels,
            SubdivisionParams::Adaptive { iterations, .. } => iterations,
        }
    }

    /// The same subdivision cut `fewer` passes before its end: `(head, tail)`, the first
    /// `passes() − fewer` passes and the last `fewer`. Every pass refines the mesh it is
    /// given (an adaptive pass picks its edges on it), so running `tail` on `head`'s output
    /// gives `self`'s mesh, with `head`'s vertices first (the levels nest), and `tail`'s
    /// operator is the prolongation from the coarser level to the finer (coarse-to-fine
    /// optimisation). `fewer` must be in `1..passes()`.
    pub fn split(&self, fewer: u32) -> Result<(SubdivisionParams, SubdivisionParams)> {
        let passes = self.passes();
        if fewer == 0 || fewer >= passes {
            return Err(crate::error::GeomError::InvalidArgument(format!(
                "a subdivision of {passes} passes can be cut 1..{passes} passes before its \
                 end, not {fewer}"
            )));
        }
        Ok(match *self {
            SubdivisionParams::Uniform { levels } => (
                SubdivisionParams::Uniform {
                    levels: levels - fewer,
                },
                SubdivisionParams::Uniform { levels: fewer },
            ),
            SubdivisionParams::Adaptive {
                max_edge,
                iterations,
            } => (
                SubdivisionParams::Adaptive {
                    max_edge,
                    iterations: iterations - fewer,
                },
                SubdivisionParams::Adaptive {
                    max_edge,
                    iterations: fewer,
                },
            ),
        })
    }
}

impl Default for SubdivisionParams {
    fn default() -> Self {
        SubdivisionParams::HEADCRAFT
    }
}

/// Run the subdivision `params` describes on `mesh`.
pub fn subdivide(mesh: &TriMesh, params: &SubdivisionParams) -> Result<Subdivision> {
    match *params {
        SubdivisionParams::Uniform { levels } => butterfly_uniform(mesh, levels),
        SubdivisionParams::Adaptive {
            max_edge,
            iterations,
        } => butterfly_adaptive(mesh, max_edge, iterations),
    }
}

/// Which edges a refinement step splits.
pub(crate) enum EdgeSelection {
    All,
    /// `[E]` flags in `unique_edges` order.
    Some(Vec<bool>),
    /// None: stop refining.
    Stop,
}

/// Up to `max_steps` refinement steps, each splitting the edges `select(positions, edges)`
/// picks on the current mesh, composed into one [`Subdivision`].
pub(crate) fn run_steps(
    mesh: &TriMesh,
    max_steps: u32,
    select: impl Fn(&[Vec3], &[[u32; 2]]) -> EdgeSelection,
) -> Result<Subdivision> {
    let num_coarse = mesh.num_vertices();
    let mut positions = mesh.positions().to_vec();
    let mut faces = mesh.faces().to_vec();
    let mut uvs = mesh.corner_uvs().map(<[_]>::to_vec);
    let mut face_parent: Vec<u32> = (0..faces.len() as u32).collect();
    let mut steps = Vec::with_capacity(max_steps as usize);
    for _ in 0..max_steps {
        let he = HalfEdges::build(positions.len(), &faces)?;
        let split = match select(&positions, &he.edges) {
            EdgeSelection::Stop => break,
            EdgeSelection::All => None,
            EdgeSelection::Some(s) => Some(s),
        };
        let step = refine::refine_step(&positions, &faces, uvs.as_deref(), &he, split.as_deref());
        let record = RefinementStep {
            first_new: positions.len() as u32,
            parents: step.parents,
        };
        steps.push((step.stencils, record));
        face_parent = step
            .face_parent
            .iter()
            .map(|&p| face_parent[p as usize])
            .collect();
        positions = step.positions;
        faces = step.faces;
        uvs = step.corner_uvs;
    }
    let operator = SubdivisionOperator::compose(num_coarse, steps);
    Ok(Subdivision {
        mesh: TriMesh::new(positions, faces, uvs)?,
        operator,
        face_parent,
    })
}
