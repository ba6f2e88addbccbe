//! Triangle meshes on the CPU side: positions, faces, optional face-corner UVs.
//!
//! UVs are stored per face corner (`[F][3]`), never per vertex: on a seam one vertex has
//! several UVs, and collapsing them silently would smear maps across the seam.

pub mod clean;
mod disjoint_sets;
mod normals;
mod point_normals;
pub mod primitives;
mod regions;
mod topology;
mod trimesh;

pub use clean::{
    CleanupReport, PreparedScan, ScanCleanup, prepare_points, prepare_scan, prepare_soup,
};
pub use disjoint_sets::DisjointSets;
pub use point_normals::{estimate_point_normals, orient_normals, pca_normals};

pub use normals::{face_areas, face_normals, per_vertex_normals, per_vertex_normals_of};
pub use regions::VertexRegions;
pub use topology::{
    Topology, boundary_loops, edge_faces, is_edge_manifold, is_vertex_manifold, unique_edges,
    vertex_one_rings,
};
pub use trimesh::{Aabb, TriMesh};
