//! `headcraft mesh info` and `headcraft mesh subdivide`: flags → [`crate::pipeline::mesh`].

use std::path::PathBuf;

use anyhow::bail;
use clap::{Args, Subcommand};

use super::{Report, flag_named};
use crate::pipeline::mesh::{
    MeshInfo, SubdivideOptions, SubdivideSummary, SubdivisionMode, mesh_info, subdivide,
};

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
    /// Where to write the subdivided mesh (OBJ or PLY, by extension; a new file).
    #[arg(long)]
    pub out: PathBuf,
    /// Print a JSON summary instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn run(cmd: MeshCommand) -> anyhow::Result<()> {
    match cmd {
        MeshCommand::Info(args) => mesh_info(&args.path)?.print(args.json),
        MeshCommand::Subdivide(args) => {
            let options = SubdivideOptions {
                input: args.path.clone(),
                mode: mode(&args)?,
                out: args.out.clone(),
            };
            subdivide(&options)
                .map_err(|e| flag_named(e, &[]))?
                .print(args.json)
        }
    }
}

/// The subdivision the flags name.
fn mode(args: &SubdivideArgs) -> anyhow::Result<SubdivisionMode> {
    Ok(match (args.levels, args.max_edge, args.iterations) {
        (Some(levels), None, None) => SubdivisionMode::Uniform { levels },
        (None, Some(max_edge), Some(iterations)) => SubdivisionMode::Adaptive {
            max_edge,
            iterations,
            scale: args.scale,
        },
        _ => bail!("give either --levels N, or --max-edge T with --iterations K"),
    })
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
