//! `headcraft mesh info` and `headcraft mesh subdivide`: a mesh's topology report, and
//! Modified Butterfly subdivision of a mesh file into a new file.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use hc_geom::io::{read_mesh, write_mesh};
use hc_geom::mesh::{Aabb, Topology};
use hc_geom::subdiv::{Subdivision, butterfly_adaptive, butterfly_uniform};
use serde::Serialize;

use super::OptionOutOfRange;

/// What `mesh info` reports: counts, UVs, boundary, manifoldness, bounding box.
#[derive(Debug, Serialize)]
pub struct MeshInfo {
    pub path: PathBuf,
    pub vertices: usize,
    pub faces: usize,
    pub edges: usize,
    pub has_uvs: bool,
    pub boundary_loops: usize,
    pub boundary_edges: usize,
    pub closed: bool,
    pub manifold: bool,
    pub edge_manifold: bool,
    pub vertex_manifold: bool,
    pub isolated_vertices: usize,
    pub euler_characteristic: i64,
    pub bounding_box: Option<Aabb>,
}

/// The topology report of the mesh file at `path` (OBJ or PLY); errors name the file.
pub fn mesh_info(path: &Path) -> anyhow::Result<MeshInfo> {
    let mesh = read_mesh(path)?;
    let topo = Topology::of(mesh.num_vertices(), mesh.faces());
    Ok(MeshInfo {
        path: path.to_path_buf(),
        vertices: topo.num_vertices,
        faces: topo.num_faces,
        edges: topo.num_edges,
        has_uvs: mesh.corner_uvs().is_some(),
        boundary_loops: topo.boundary_loops,
        boundary_edges: topo.boundary_edges,
        closed: topo.is_closed(),
        manifold: topo.is_manifold(),
        edge_manifold: topo.edge_manifold,
        vertex_manifold: topo.vertex_manifold,
        isolated_vertices: topo.isolated_vertices,
        euler_characteristic: topo.euler_characteristic,
        bounding_box: mesh.bounding_box(),
    })
}

/// Which Modified Butterfly subdivision to run.
#[derive(Clone, Copy, Debug)]
pub enum SubdivisionMode {
    /// Split every edge, `levels` times (1–3).
    Uniform { levels: u32 },
    /// MeshLab's adaptive mode: `iterations` passes splitting the edges longer than
    /// `max_edge`, measured on the mesh scaled by `scale` (> 0); the output keeps the
    /// file's units.
    Adaptive {
        max_edge: f32,
        iterations: u32,
        scale: f32,
    },
}

impl SubdivisionMode {
    /// Every number within its range (the subdivision checks the rest).
    pub fn validate(&self) -> Result<(), OptionOutOfRange> {
        match *self {
            SubdivisionMode::Uniform { .. } => Ok(()),
            SubdivisionMode::Adaptive { scale, .. } if !(scale.is_finite() && scale > 0.0) => {
                OptionOutOfRange::err("scale", "a positive number", scale)
            }
            SubdivisionMode::Adaptive { .. } => Ok(()),
        }
    }

    fn describe(&self) -> String {
        match *self {
            SubdivisionMode::Uniform { levels } => format!("uniform, {levels} level(s)"),
            SubdivisionMode::Adaptive {
                max_edge,
                iterations,
                scale,
            } => {
                format!("adaptive, {iterations} iteration(s), edges > {max_edge} at scale {scale}")
            }
        }
    }
}

/// What `mesh subdivide` does: `input` → `out` (a new OBJ or PLY file, by extension).
#[derive(Clone, Debug)]
pub struct SubdivideOptions {
    pub input: PathBuf,
    pub mode: SubdivisionMode,
    pub out: PathBuf,
}

/// What `mesh subdivide` wrote.
#[derive(Debug, Serialize)]
pub struct SubdivideSummary {
    pub input: PathBuf,
    pub output: PathBuf,
    pub mode: String,
    pub vertices_before: usize,
    pub faces_before: usize,
    pub vertices: usize,
    pub faces: usize,
}

/// Subdivide `options.input` into `options.out`. An existing output file is refused before
/// anything is read (never overwritten); the file is written atomically.
pub fn subdivide(options: &SubdivideOptions) -> anyhow::Result<SubdivideSummary> {
    options.mode.validate()?;
    if std::fs::symlink_metadata(&options.out).is_ok() {
        bail!(
            "{} already exists; give a new file for --out",
            options.out.display()
        );
    }
    let mesh = read_mesh(&options.input)?;
    let result = match options.mode {
        SubdivisionMode::Uniform { levels } => butterfly_uniform(&mesh, levels)?,
        SubdivisionMode::Adaptive {
            max_edge,
            iterations,
            scale,
        } => {
            let scaled = mesh.map_positions(|p| p * scale)?;
            let sub = butterfly_adaptive(&scaled, max_edge, iterations)?;
            let inv = 1.0 / scale;
            let mesh = sub.mesh.map_positions(|p| p * inv)?;
            Subdivision { mesh, ..sub }
        }
    };
    write_mesh(&options.out, &result.mesh)
        .with_context(|| format!("writing {}", options.out.display()))?;
    Ok(SubdivideSummary {
        input: options.input.clone(),
        output: options.out.clone(),
        mode: options.mode.describe(),
        vertices_before: mesh.num_vertices(),
        faces_before: mesh.num_faces(),
        vertices: result.mesh.num_vertices(),
        faces: result.mesh.num_faces(),
    })
}
