//! `headcraft mesh info` and `headcraft mesh subdivide`.

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::{Args, Subcommand};
use hc_geom::io::{read_mesh, write_mesh};
use hc_geom::mesh::{Aabb, Topology};
use hc_geom::subdiv::{butterfly_adaptive, butterfly_uniform};
use serde::Serialize;

use super::Report;

#[derive(Debug, Subcommand)]
pub enum MeshCommand {
    /// Vertex and face counts, UVs, boundary loops, manifoldness, bounding box.
    Info(InfoArgs),
    /// Modified Butterfly subdivision: uniform levels, or MeshLab's adaptive mode.
    Subdivide(SubdivideArgs),
}

#[derive(Debug, Args)]
pub struct InfoArgs {
    /// An OBJ or PLY mesh.
    pub path: PathBuf,
    /// Print a JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct SubdivideArgs {
    /// An OBJ or PLY mesh.
    pub path: PathBuf,
    /// Uniform subdivision: split every edge, this many times (1–3).
    #[arg(long, conflicts_with_all = ["max_edge", "iterations"])]
    pub levels: Option<u32>,
    /// Adaptive subdivision: split only edges longer than this (in scaled units).
    #[arg(long, requires = "iterations")]
    pub max_edge: Option<f32>,
    /// Adaptive subdivision: number of passes.
    #[arg(long, requires = "max_edge")]
    pub iterations: Option<u32>,
    /// Units of `--max-edge` relative to the file's: the threshold applies to the mesh
    /// scaled by S (30 takes NPHM-scale FLAME to HeadCraft's working units). The output
    /// stays in the file's units.
    #[arg(long, default_value_t = 1.0)]
    pub scale: f32,
    /// Where to write the subdivided mesh (OBJ or PLY, by extension).
    #[arg(long)]
    pub out: PathBuf,
    /// Print a JSON summary instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn run(cmd: MeshCommand) -> anyhow::Result<()> {
    match cmd {
        MeshCommand::Info(args) => info(&args),
        MeshCommand::Subdivide(args) => subdivide(&args),
    }
}

/// What `mesh info` reports.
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

impl Report for MeshInfo {
    fn text(&self) -> String {
        let bbox = match &self.bounding_box {
            Some(b) => format!(
                "[{:.6}, {:.6}, {:.6}] .. [{:.6}, {:.6}, {:.6}] (size {:.6} x {:.6} x {:.6})",
                b.min.x,
                b.min.y,
                b.min.z,
                b.max.x,
                b.max.y,
                b.max.z,
                b.size().x,
                b.size().y,
                b.size().z
            ),
            None => "none".into(),
        };
        format!(
            "{}\n  vertices        {}\n  faces           {}\n  edges           {}\n  \
             face-corner UVs {}\n  boundary loops  {} ({} edges)\n  closed          {}\n  \
             manifold        {} (edge {}, vertex {})\n  isolated verts  {}\n  \
             Euler char.     {}\n  bounding box    {}",
            self.path.display(),
            self.vertices,
            self.faces,
            self.edges,
            yes_no(self.has_uvs),
            self.boundary_loops,
            self.boundary_edges,
            yes_no(self.closed),
            yes_no(self.manifold),
            yes_no(self.edge_manifold),
            yes_no(self.vertex_manifold),
            self.isolated_vertices,
            self.euler_characteristic,
            bbox
        )
    }
}

fn yes_no(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}

fn info(args: &InfoArgs) -> anyhow::Result<()> {
    let mesh = read_mesh(&args.path)?;
    let topo = Topology::of(mesh.num_vertices(), mesh.faces());
    MeshInfo {
        path: args.path.clone(),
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
    }
    .print(args.json)
}

/// What `mesh subdivide` reports.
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

impl Report for SubdivideSummary {
    fn text(&self) -> String {
        format!(
            "{} ({} vertices, {} faces) -> {} ({} vertices, {} faces), {}",
            self.input.display(),
            self.vertices_before,
            self.faces_before,
            self.output.display(),
            self.vertices,
            self.faces,
            self.mode
        )
    }
}

fn subdivide(args: &SubdivideArgs) -> anyhow::Result<()> {
    if !(args.scale.is_finite() && args.scale > 0.0) {
        bail!("--scale must be a positive number, got {}", args.scale);
    }
    let mesh = read_mesh(&args.path)?;
    let (result, mode) = match (args.levels, args.max_edge, args.iterations) {
        (Some(levels), None, None) => (
            butterfly_uniform(&mesh, levels)?,
            format!("uniform, {levels} level(s)"),
        ),
        (None, Some(max_edge), Some(iterations)) => {
            let scaled = mesh.map_positions(|p| p * args.scale)?;
            let sub = butterfly_adaptive(&scaled, max_edge, iterations)?;
            let inv = 1.0 / args.scale;
            let mesh = sub.mesh.map_positions(|p| p * inv)?;
            (
                hc_geom::subdiv::Subdivision { mesh, ..sub },
                format!(
                    "adaptive, {iterations} iteration(s), edges > {max_edge} at scale {}",
                    args.scale
                ),
            )
        }
        _ => bail!("give either --levels N, or --max-edge T with --iterations K"),
    };
    write_mesh(&args.out, &result.mesh)
        .with_context(|| format!("writing {}", args.out.display()))?;
    SubdivideSummary {
        input: args.path.clone(),
        output: args.out.clone(),
        mode,
        vertices_before: mesh.num_vertices(),
        faces_before: mesh.num_faces(),
        vertices: result.mesh.num_vertices(),
        faces: result.mesh.num_faces(),
    }
    .print(args.json)
}
