//! Baking per-vertex values into UV maps, offset maps, and reading them back per vertex.
//!
//! `map[c, texel] = Σ_k λ_k · values[vertex_k, c]` over the face covering the texel centre
//! ([`crate::uv::rasterise`]), then islands are padded ([`crate::uv::pad_islands`]). The
//! HeadCraft offset map (`docs/method.md` §4) is `render(registered) − render(template)`; by
//! linearity that is the bake of the per-vertex offsets `registered − template`.

use glam::Vec2;
use rayon::prelude::*;

use super::layout::{SEAM_TOLERANCE, UvLayout, UvMesh, split_seams, uv_islands, vertex_corner_uvs};
use super::map::UvMap;
use super::pad::pad_islands;
use super::raster::{Coverage, rasterise};
use super::sampler::sample_bilinear_cpu;
use crate::error::{GeomError, Result};
use crate::mesh::TriMesh;

/// Map size and padding of a bake.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BakeOptions {
    pub width: usize,
    pub height: usize,
    /// Texels each island grows outward after rasterisation.
    pub padding: u32,
}

impl BakeOptions {
    /// A `res × res` map padded by `padding` texels.
    pub fn square(res: usize, padding: u32) -> BakeOptions {
        BakeOptions {
            width: res,
            height: res,
            padding,
        }
    }
}

/// A baked map with its `[H·W]` coverage before padding (`covered`) and after (`filled`).
#[derive(Clone, Debug)]
pub struct Baked {
    pub map: UvMap,
    pub covered: Vec<bool>,
    pub filled: Vec<bool>,
    /// The seam-split mesh that was rasterised.
    pub mesh: UvMesh,
    /// `[V']` island of each vertex copy of `mesh` ([`uv_islands`]).
    pub copy_island: Vec<u32>,
    /// `[H·W]` island whose value each texel holds after padding (`u32::MAX` empty).
    pub texel_island: Vec<u32>,
    /// `[H·W]` the value each texel holds (after padding) comes from a texel whose centre
    /// lies in several faces ([`Coverage::contested`]).
    pub texel_contested: Vec<bool>,
    /// Sorted source faces that overlap a lower-index face in UV space and lost texels to
    /// it (see [`Coverage::overlapped`]): their vertices read the other face's values.
    pub overlapped_faces: Vec<u32>,
}

/// `[C, H, W]` barycentric interpolation of per-vertex `values` (`[V·C]`, row-major
/// `[V, C]`, indexed by `mesh.source_vertex`) over a coverage; uncovered texels are 0.
pub fn interpolate_coverage(
    mesh: &UvMesh,
    coverage: &Coverage,
    values: &[f32],
    channels: usize,
) -> Result<UvMap> {
    let (h, w) = (coverage.height, coverage.width);
    let mut map = UvMap::zeros(channels, h, w)?;
    let n = h * w;
    let texel = |i: usize, c: usize| -> f32 {
        let f = coverage.face[i];
        if f == Coverage::NONE {
            return 0.0;
        }
        let l = coverage.bary[i];
        let face = mesh.faces[f as usize];
        (0..3)
            .map(|k| {
                let v = mesh.source_vertex[face[k] as usize] as usize;
                l[k] * values[v * channels + c]
            })
            .sum()
    };
    map.data_mut()
        .par_chunks_mut(n)
        .enumerate()
        .for_each(|(c, plane)| {
            plane
                .iter_mut()
                .enumerate()
                .for_each(|(i, out)| *out = texel(i, c))
        });
    Ok(map)
}

/// Bake per-vertex `values` (`[V·C]`, row-major `[V, C]`) of a mesh with `faces`
/// (`[F][3]`) through `layout` into a `[C, H, W]` map, padded by `options.padding`.
pub fn bake_vertex_values(
    num_vertices: usize,
    faces: &[[u32; 3]],
    layout: &UvLayout,
    values: &[f32],
    channels: usize,
    options: &BakeOptions,
) -> Result<Baked> {
    if channels == 0 || values.len() != num_vertices * channels {
        return Err(GeomError::ShapeMismatch(format!(
            "{} values for {num_vertices} vertices × {channels} channels",
            values.len()
        )));
    }
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(GeomError::InvalidArgument(format!(
            "value {i} to bake is not finite"
        )));
    }
    let mesh = split_seams(num_vertices, faces, layout, SEAM_TOLERANCE)?;
    let coverage = rasterise(&mesh, options.width, options.height)?;
    let mut map = interpolate_coverage(&mesh, &coverage, values, channels)?;
    let covered = coverage.mask();
    let source = pad_islands(&mut map, &covered, options.padding)?;
    let filled = source.iter().map(|&s| s != u32::MAX).collect();
    let copy_island = uv_islands(&mesh);
    let texel_island = source
        .iter()
        .map(|&s| match s {
            u32::MAX => u32::MAX,
            s => copy_island[mesh.faces[coverage.face[s as usize] as usize][0] as usize],
        })
        .collect();
    let texel_contested = source
        .iter()
        .map(|&s| s != u32::MAX && coverage.contested[s as usize])
        .collect();
    let mut overlapped_faces: Vec<u32> = coverage
        .overlapped
        .iter()
        .map(|&f| mesh.source_face[f as usize])
        .collect();
    overlapped_faces.sort_unstable();
    overlapped_faces.dedup();
    Ok(Baked {
        map,
        covered,
        filled,
        mesh,
        copy_island,
        texel_island,
        texel_contested,
        overlapped_faces,
    })
}

impl Baked {
    /// `[V]` flags (`num_vertices` source vertices): some UV copy of the vertex reads, among
    /// its four bilinear texels, a value that is not unambiguously its own surface's — one
    /// from another UV island (islands overlapping, as FLAME's two eyeballs do in the
    /// custom layout, or abutting closer than a texel) or from a contested texel (the layout
    /// folds over itself, as each eyeball's front and back do). Such vertices cannot get
    /// their own values back from the map.
    pub fn vertices_reading_foreign_texels(&self, num_vertices: usize) -> Vec<bool> {
        let (w, h) = (self.map.width(), self.map.height());
        let mut out = vec![false; num_vertices];
        for (copy, (&uv, &v)) in self
            .mesh
            .uvs
            .iter()
            .zip(&self.mesh.source_vertex)
            .enumerate()
        {
            let p = super::sampler::uv_to_pixel(uv, w, h);
            let (x0, y0) = (p.x.floor(), p.y.floor());
            let cl = |i: f32, n: usize| (i.max(0.0) as usize).min(n - 1);
            for (dy, dx) in [(0.0, 0.0), (0.0, 1.0), (1.0, 0.0), (1.0, 1.0)] {
                let i = cl(y0 + dy, h) * w + cl(x0 + dx, w);
                let t = self.texel_island[i];
                let foreign = t != u32::MAX && t != self.copy_island[copy];
                if (foreign || self.texel_contested[i]) && (v as usize) < num_vertices {
                    out[v as usize] = true;
                }
            }
        }
        out
    }
}

/// The HeadCraft offset map `registered − template` (`[3, H, W]`, in the meshes' units)
/// through `layout`. The two meshes must share faces (same topology).
pub fn bake_offset_map(
    template: &TriMesh,
    registered: &TriMesh,
    layout: &UvLayout,
    options: &BakeOptions,
) -> Result<Baked> {
    if template.num_vertices() != registered.num_vertices()
        || template.faces() != registered.faces()
    {
        return Err(GeomError::ShapeMismatch(format!(
            "the registered mesh ({} vertices, {} faces) does not share the template's \
             topology ({} vertices, {} faces)",
            registered.num_vertices(),
            registered.num_faces(),
            template.num_vertices(),
            template.num_faces()
        )));
    }
    let values: Vec<f32> = registered
        .positions()
        .iter()
        .zip(template.positions())
        .flat_map(|(r, t)| (*r - *t).to_array())
        .collect();
    bake_vertex_values(
        template.num_vertices(),
        template.faces(),
        layout,
        &values,
        3,
        options,
    )
}

/// Per-vertex values `[V·C]` read back from `map`: the mean of the bilinear samples at the
/// vertex's distinct corner UVs (one on most vertices, one per side on seams; padding
/// makes the sides agree). Vertices in no face read 0.
pub fn sample_vertex_values(
    map: &UvMap,
    num_vertices: usize,
    faces: &[[u32; 3]],
    layout: &UvLayout,
) -> Result<Vec<f32>> {
    let uvs = vertex_corner_uvs(num_vertices, faces, layout, SEAM_TOLERANCE)?;
    let c = map.channels();
    let mut out = vec![0.0f32; num_vertices * c];
    out.par_chunks_mut(c)
        .zip(&uvs)
        .for_each(|(o, list): (&mut [f32], &Vec<Vec2>)| {
            if list.is_empty() {
                return;
            }
            let s = sample_bilinear_cpu(map, list);
            for chunk in s.chunks_exact(c) {
                for ch in 0..c {
                    o[ch] += chunk[ch] / list.len() as f32;
                }
            }
        });
    Ok(out)
}

/// How far the copies of seam vertices disagree in a map.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct SeamReport {
    /// Number of vertices with more than one distinct UV, compared below.
    pub seam_vertices: usize,
    /// Seam vertices left out because a UV copy lies outside `[0, 1]²` (it reads the
    /// clamped border; FLAME's custom layout puts neck triangles above `v = 1`).
    pub outside_map: usize,
    /// Largest `|sample(uv_a) − sample(uv_b)|` over seam vertices, copy pairs, channels.
    pub max_difference: f32,
    /// Mean over seam vertices of their largest difference.
    pub mean_difference: f32,
}

/// Compare the samples of `map` at every pair of UV copies of each seam vertex, leaving
/// out vertices flagged in `skip` (`[V]`, e.g. [`Baked::vertices_reading_foreign_texels`]).
pub fn seam_report(
    map: &UvMap,
    num_vertices: usize,
    faces: &[[u32; 3]],
    layout: &UvLayout,
    skip: Option<&[bool]>,
) -> Result<SeamReport> {
    let uvs = vertex_corner_uvs(num_vertices, faces, layout, SEAM_TOLERANCE)?;
    if let Some(s) = skip
        && s.len() != num_vertices
    {
        return Err(GeomError::ShapeMismatch(format!(
            "{} skip flags for {num_vertices} vertices",
            s.len()
        )));
    }
    let c = map.channels();
    let inside = |l: &[Vec2]| {
        l.iter()
            .all(|uv| (0.0..=1.0).contains(&uv.x) && (0.0..=1.0).contains(&uv.y))
    };
    let compared = |v: usize, l: &[Vec2]| l.len() > 1 && !skip.is_some_and(|s| s[v]);
    let outside_map = uvs
        .iter()
        .enumerate()
        .filter(|(v, l)| compared(*v, l) && !inside(l))
        .count();
    let diffs: Vec<f32> = uvs
        .par_iter()
        .enumerate()
        .filter(|(v, l)| compared(*v, l) && inside(l))
        .map(|(_, l)| {
            let s = sample_bilinear_cpu(map, l);
            let mut worst = 0.0f32;
            for a in 0..l.len() {
                for b in a + 1..l.len() {
                    for ch in 0..c {
                        worst = worst.max((s[a * c + ch] - s[b * c + ch]).abs());
                    }
                }
            }
            worst
        })
        .collect();
    let n = diffs.len();
    Ok(SeamReport {
        seam_vertices: n,
        outside_map,
        max_difference: diffs.iter().copied().fold(0.0, f32::max),
        mean_difference: if n == 0 {
            0.0
        } else {
            diffs.iter().sum::<f32>() / n as f32
        },
    })
}
