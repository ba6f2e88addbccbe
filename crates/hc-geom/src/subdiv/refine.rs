//! One refinement step shared by the uniform and adaptive modes: insert a Butterfly vertex on
//! every selected edge, then re-triangulate each face by how many of its edges were split
//! (the cases of vcg's `RefineE`), so no T-junction can appear.

use glam::{DVec3, Vec2, Vec3};
use rayon::prelude::*;

use super::connectivity::{HalfEdges, NONE};
use super::csr::Csr;
use super::stencil::{Scratch, edge_stencil};

/// The result of one step, in the numbering of the step's input mesh.
pub(crate) struct Step {
    /// `[V + S]` old positions, then one per split edge.
    pub positions: Vec<Vec3>,
    pub faces: Vec<[u32; 3]>,
    pub corner_uvs: Option<Vec<[Vec2; 3]>>,
    /// `[F']` the input face every output face lies in.
    pub face_parent: Vec<u32>,
    /// `[S]` stencil rows of the new vertices over the input vertices.
    pub stencils: Csr,
    /// `[S]` the edge `[lo, hi]` each new vertex splits.
    pub parents: Vec<[u32; 2]>,
}

/// Split the edges `split` selects (all when `None`) of a mesh whose connectivity is `he`.
pub(crate) fn refine_step(
    positions: &[Vec3],
    faces: &[[u32; 3]],
    corner_uvs: Option<&[[Vec2; 3]]>,
    he: &HalfEdges,
    split: Option<&[bool]>,
) -> Step {
    let nv = positions.len();
    let split_edges: Vec<u32> = match split {
        None => (0..he.edges.len() as u32).collect(),
        Some(s) => (0..he.edges.len() as u32)
            .filter(|&e| s[e as usize])
            .collect(),
    };
    let mut new_vertex = vec![NONE; he.edges.len()];
    for (i, &e) in split_edges.iter().enumerate() {
        new_vertex[e as usize] = (nv + i) as u32;
    }
    let stencils = Csr::build(split_edges.len(), Scratch::default, |scratch, r, out| {
        edge_stencil(he, split_edges[r] as usize, scratch, out)
    });
    let mut new_positions = Vec::with_capacity(nv + split_edges.len());
    new_positions.extend_from_slice(positions);
    new_positions.par_extend((0..split_edges.len()).into_par_iter().map(|r| {
        let (c, w) = stencils.row(r);
        let p: DVec3 = c
            .iter()
            .zip(w)
            .map(|(&c, &w)| positions[c as usize].as_dvec3() * w)
            .sum();
        p.as_vec3()
    }));
    let parents = split_edges.iter().map(|&e| he.edges[e as usize]).collect();

    let pieces: Vec<Pieces> = (0..faces.len())
        .into_par_iter()
        .map(|f| {
            let mids = [0, 1, 2].map(|k| new_vertex[he.edge_of[3 * f + k] as usize]);
            let uv = corner_uvs.map(|u| u[f]);
            split_face(faces[f], uv, mids, &new_positions)
        })
        .collect();
    let total: usize = pieces.iter().map(|p| p.n as usize).sum();
    let mut out_faces = Vec::with_capacity(total);
    let mut out_uvs = corner_uvs.map(|_| Vec::with_capacity(total));
    let mut face_parent = Vec::with_capacity(total);
    for (f, p) in pieces.iter().enumerate() {
        let n = p.n as usize;
        out_faces.extend_from_slice(&p.faces[..n]);
        if let Some(u) = &mut out_uvs {
            u.extend_from_slice(&p.uvs[..n]);
        }
        face_parent.extend(std::iter::repeat_n(f as u32, n));
    }
    Step {
        positions: new_positions,
        faces: out_faces,
        corner_uvs: out_uvs,
        face_parent,
        stencils,
        parents,
    }
}

/// Up to four child faces of one face.
struct Pieces {
    n: u8,
    faces: [[u32; 3]; 4],
    uvs: [[Vec2; 3]; 4],
}

/// Re-triangulate face `v` whose edge `k` (`v[k] → v[k+1]`) carries new vertex `mids[k]`
/// (or [`NONE`]). A new corner's UV is the midpoint of its edge's two corner UVs *in this
/// face*, so UV seams stay exact. Orientation is kept in every case.
fn split_face(v: [u32; 3], uv: Option<[Vec2; 3]>, mids: [u32; 3], pos: &[Vec3]) -> Pieces {
    let uv = uv.unwrap_or([Vec2::ZERO; 3]);
    let count = mids.iter().filter(|&&m| m != NONE).count();
    let mut out = Pieces {
        n: 0,
        faces: [[0; 3]; 4],
        uvs: [[Vec2::ZERO; 3]; 4],
    };
    let mut push = |f: [u32; 3], t: [Vec2; 3]| {
        out.faces[out.n as usize] = f;
        out.uvs[out.n as usize] = t;
        out.n += 1;
    };
    // Rotate so the case's distinguished edge comes first: for one split edge the split one,
    // for two the unsplit one last (split edges 0 = a→b and 1 = b→c).
    let r = match count {
        1 => mids.iter().position(|&m| m != NONE).unwrap_or(0),
        2 => (mids.iter().position(|&m| m == NONE).unwrap_or(2) + 1) % 3,
        _ => 0,
    };
    let [a, b, c] = [v[r], v[(r + 1) % 3], v[(r + 2) % 3]];
    let [ta, tb, tc] = [uv[r], uv[(r + 1) % 3], uv[(r + 2) % 3]];
    let [mab, mbc, mca] = [mids[r], mids[(r + 1) % 3], mids[(r + 2) % 3]];
    let (tab, tbc, tca) = ((ta + tb) * 0.5, (tb + tc) * 0.5, (tc + ta) * 0.5);
    match count {
        0 => push([a, b, c], [ta, tb, tc]),
        1 => {
            push([a, mab, c], [ta, tab, tc]);
            push([mab, b, c], [tab, tb, tc]);
        }
        2 => {
            push([mab, b, mbc], [tab, tb, tbc]);
            // Quad a, mab, mbc, c: cut along its shorter diagonal (vcg's RefineE does the
            // same); ties go to a–mbc so the choice is deterministic.
            let d1 = pos[a as usize].distance_squared(pos[mbc as usize]);
            let d2 = pos[mab as usize].distance_squared(pos[c as usize]);
            if d1 <= d2 {
                push([a, mab, mbc], [ta, tab, tbc]);
                push([a, mbc, c], [ta, tbc, tc]);
            } else {
                push([a, mab, c], [ta, tab, tc]);
                push([mab, mbc, c], [tab, tbc, tc]);
            }
        }
        _ => {
            push([a, mab, mca], [ta, tab, tca]);
            push([mab, b, mbc], [tab, tb, tbc]);
            push([mca, mbc, c], [tca, tbc, tc]);
            push([mab, mbc, mca], [tab, tbc, tca]);
        }
    }
    out
}
