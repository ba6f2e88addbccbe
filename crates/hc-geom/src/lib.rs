//! # hc-geom
//!
//! Meshes, IO, subdivision, spatial queries and differentiable geometry on burn. Knows
//! nothing of heads or GANs (see `ARCHITECTURE.md` at the repository root).
//!
//! CPU-side meshes are [`mesh::TriMesh`] (glam vectors); graph-side tensors are `[N, 3]`
//! float and `[F, 3]` int, converted by [`tensor`]. Discrete pieces (nearest neighbours,
//! closest faces, rasterisation coverage) are computed on the CPU by [`spatial`] and enter
//! the graph as int index tensors.

pub mod backend;
pub mod depth;
pub mod diff;
pub mod error;
pub mod gradcheck;
pub mod io;
pub mod loss;
pub mod mesh;
pub mod metrics;
pub mod render;
pub mod sampling;
pub mod spatial;
pub mod subdiv;
pub mod tensor;
pub mod testdata;
pub mod uv;

pub use error::{GeomError, Result};
pub use mesh::TriMesh;
