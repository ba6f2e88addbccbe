//! The registration template cut from the ICT Face Model: which polygons it keeps, their
//! triangulation, and the two-half UV layout HeadCraft bakes into.
//!
//! - **Parts.** Skin (`M_Face`, `M_BackHead`) is the surface that registration moves;
//!   the inner mouth (`M_GumsTongue`, `M_Teeth`) and the eyes (`M_Sclera*`, `M_Iris*`)
//!   are separate parts that it keeps frozen, as HeadCraft freezes FLAME's eyeballs.
//!   Everything else (lashes, lacrimal fluid, the eye blend and occlusion shells) is
//!   dropped with its vertices. Skin faces come first.
//! - **Triangles.** Each quad is split along its shorter diagonal on the neutral mesh.
//! - **UVs.** ICT puts each material in its own unit tile (u ∈ [k, k + 1]). Halving u maps
//!   the face tile to the left half of the map and the scalp tile to the right half — the
//!   split of HeadCraft's custom FLAME layout. Each frozen part's tile is shrunk into a
//!   free square of that layout (found by rasterising the skin's UV coverage), so no part
//!   reads the skin's texels.

use glam::{Vec2, Vec3};
use hc_geom::TriMesh;

use super::arrays::IctArrays;
use crate::error::{OptimError, Result};

/// What a template face belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum IctPart {
    /// `M_Face`: face, ears and the front of the neck.
    Face,
    /// `M_BackHead`: scalp, back of the neck, mouth bag, eye sockets, ear canals.
    BackHead,
    /// `M_GumsTongue`, `M_Teeth`.
    InnerMouth,
    /// `M_ScleraLeft`, `M_IrisLeft` (the subject's left, +x).
    LeftEye,
    /// `M_ScleraRight`, `M_IrisRight`.
    RightEye,
}

impl IctPart {
    /// The part of ICT material `name`, or `None` for a dropped material.
    pub fn of_material(name: &str) -> Option<IctPart> {
        Some(match name {
            "M_Face" => IctPart::Face,
            "M_BackHead" => IctPart::BackHead,
            "M_GumsTongue" | "M_Teeth" => IctPart::InnerMouth,
            "M_ScleraLeft" | "M_IrisLeft" => IctPart::LeftEye,
            "M_ScleraRight" | "M_IrisRight" => IctPart::RightEye,
            _ => return None,
        })
    }

    /// Skin parts are registered; the others are frozen.
    pub fn is_skin(self) -> bool {
        matches!(self, IctPart::Face | IctPart::BackHead)
    }
}

/// The template mesh (centimetres, as ICT) and how it maps back onto ICT's arrays.
#[derive(Clone, Debug)]
pub struct IctTemplate {
    /// Triangles with face-corner UVs, neutral positions in centimetres.
    pub mesh: TriMesh,
    /// ICT vertex of each template vertex.
    pub source_vertex: Vec<u32>,
    /// Part of each template face.
    pub face_part: Vec<IctPart>,
    /// UV island of each template face in ICT's own numbering: polygons sharing a UV
    /// index are in one island. (ICT's islands can touch with equal coordinates under
    /// different indices — the scalp and the back of the neck do — so islands are taken
    /// from the indices, not the values.)
    pub face_island: Vec<u32>,
    /// The first `skin_faces` faces are skin.
    pub skin_faces: usize,
}

/// Side of the grid the skin's UV coverage is rasterised on to find free squares.
const COVERAGE_GRID: usize = 128;
/// Side of each frozen part's square, in grid cells (1/16 of the map).
const PART_CELLS: usize = 8;

impl IctTemplate {
    /// Cut the template from `arrays`.
    pub fn build(arrays: &IctArrays) -> Result<Self> {
        let parts: Vec<Option<IctPart>> = arrays
            .material_names
            .iter()
            .map(|n| IctPart::of_material(n))
            .collect();
        for required in ["M_Face", "M_BackHead"] {
            if arrays.material(required).is_none() {
                return Err(OptimError::BadValue {
                    origin: arrays.origin.clone(),
                    key: "material_names".into(),
                    reason: format!("no `{required}` material (the skin)"),
                });
            }
        }
        // Polygons in template order: skin, inner mouth, eyes; in ICT order within each.
        let order = [
            IctPart::Face,
            IctPart::BackHead,
            IctPart::InnerMouth,
            IctPart::LeftEye,
            IctPart::RightEye,
        ];
        let mut polygons: Vec<(usize, IctPart, usize)> = Vec::new();
        for (f, &m) in arrays.face_material.iter().enumerate() {
            if let Some(part) = parts[m as usize] {
                let rank = order.iter().position(|p| *p == part).unwrap_or(order.len());
                polygons.push((rank, part, f));
            }
        }
        polygons.sort_by_key(|&(rank, _, f)| (rank, f));

        // Keep the vertices the kept polygons use, in ICT order.
        let nv = arrays.num_vertices();
        let mut used = vec![false; nv];
        for &(_, _, f) in &polygons {
            for &v in corners(&arrays.face_vertices, f) {
                used[v as usize] = true;
            }
        }
        let mut remap = vec![u32::MAX; nv];
        let mut source_vertex = Vec::new();
        for (v, _) in used.iter().enumerate().filter(|(_, u)| **u) {
            remap[v] = source_vertex.len() as u32;
            source_vertex.push(v as u32);
        }
        let position = |v: i64| {
            let i = 3 * v as usize;
            Vec3::new(
                arrays.neutral[i],
                arrays.neutral[i + 1],
                arrays.neutral[i + 2],
            )
        };
        let uv_at = |t: i64| Vec2::new(arrays.uv[2 * t as usize], arrays.uv[2 * t as usize + 1]);

        // Free squares for the frozen parts, one per ICT material of each part.
        let skin_uvs: Vec<[Vec2; 3]> = polygons
            .iter()
            .filter(|(_, p, _)| p.is_skin())
            .flat_map(|&(_, _, f)| {
                triangulate(f, arrays, &position)
                    .into_iter()
                    .map(|(_, t)| t.map(|t| skin_uv(uv_at(t))))
            })
            .collect();
        let mut free = FreeSquares::new(&skin_uvs);
        let mut boxes: std::collections::BTreeMap<i64, (Vec2, f32)> = Default::default();

        let island_of = uv_index_islands(arrays);
        let mut faces = Vec::new();
        let mut uvs = Vec::new();
        let mut face_part = Vec::new();
        let mut face_island = Vec::new();
        for &(_, part, f) in &polygons {
            let material = arrays.face_material[f];
            let place = if part.is_skin() {
                None
            } else {
                let b = match boxes.get(&material) {
                    Some(b) => *b,
                    None => {
                        let b = free.take().ok_or_else(|| OptimError::BadValue {
                            origin: arrays.origin.clone(),
                            key: "uv".into(),
                            reason: "no free square left in the skin's UV layout for the \
                                     eyes and inner mouth"
                                .into(),
                        })?;
                        boxes.insert(material, b);
                        b
                    }
                };
                Some(b)
            };
            for (v, t) in triangulate(f, arrays, &position) {
                faces.push(v.map(|v| remap[v as usize]));
                uvs.push(t.map(|t| {
                    let uv = uv_at(t);
                    match place {
                        None => skin_uv(uv),
                        Some((origin, side)) => {
                            origin + Vec2::new(uv.x - uv.x.floor(), uv.y.clamp(0.0, 1.0)) * side
                        }
                    }
                }));
                face_part.push(part);
                face_island.push(island_of[f]);
            }
        }
        let skin_faces = face_part.iter().take_while(|p| p.is_skin()).count();
        let rest: Vec<Vec3> = source_vertex.iter().map(|&v| position(v as i64)).collect();
        let mesh = TriMesh::new(rest, faces, Some(uvs)).map_err(|e| OptimError::BadValue {
            origin: arrays.origin.clone(),
            key: "face_vertices".into(),
            reason: e.to_string(),
        })?;
        Ok(IctTemplate {
            mesh,
            source_vertex,
            face_part,
            face_island,
            skin_faces,
        })
    }
}

/// The UV island of every ICT polygon: connected components of polygons sharing a UV
/// index (union–find), numbered by their smallest polygon.
fn uv_index_islands(arrays: &IctArrays) -> Vec<u32> {
    let nf = arrays.face_material.len();
    let mut parent: Vec<usize> = (0..nf).collect();
    fn find(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    let mut owner = vec![usize::MAX; arrays.uv.len() / 2];
    for f in 0..nf {
        for &t in corners(&arrays.face_uvs, f) {
            let t = t as usize;
            if owner[t] == usize::MAX {
                owner[t] = f;
            } else {
                let (a, b) = (find(&mut parent, f), find(&mut parent, owner[t]));
                parent[a.max(b)] = a.min(b);
            }
        }
    }
    (0..nf).map(|f| find(&mut parent, f) as u32).collect()
}

/// The (3 or 4) vertex corners of polygon `f` in a `[F · 4]` corner array.
fn corners(table: &[i64], f: usize) -> &[i64] {
    let c = &table[4 * f..4 * f + 4];
    if c[3] < 0 { &c[..3] } else { c }
}

/// Polygon `f` as one or two triangles of (vertex, uv) corner indices; a quad is split
/// along its shorter diagonal.
fn triangulate(
    f: usize,
    arrays: &IctArrays,
    position: &impl Fn(i64) -> Vec3,
) -> Vec<([i64; 3], [i64; 3])> {
    let v = corners(&arrays.face_vertices, f);
    let t = &arrays.face_uvs[4 * f..4 * f + 4];
    if v.len() == 3 {
        return vec![([v[0], v[1], v[2]], [t[0], t[1], t[2]])];
    }
    let d02 = position(v[0]).distance_squared(position(v[2]));
    let d13 = position(v[1]).distance_squared(position(v[3]));
    if d02 <= d13 {
        vec![
            ([v[0], v[1], v[2]], [t[0], t[1], t[2]]),
            ([v[0], v[2], v[3]], [t[0], t[2], t[3]]),
        ]
    } else {
        vec![
            ([v[0], v[1], v[3]], [t[0], t[1], t[3]]),
            ([v[1], v[2], v[3]], [t[1], t[2], t[3]]),
        ]
    }
}

/// A skin UV in the two-half layout: ICT's face tile u ∈ [0, 1] → [0, ½], scalp tile
/// u ∈ [1, 2] → [½, 1].
fn skin_uv(uv: Vec2) -> Vec2 {
    Vec2::new(0.5 * uv.x, uv.y)
}

/// Squares of the unit UV square that no skin triangle touches (one cell of margin),
/// handed out top row first, left to right.
struct FreeSquares {
    occupied: Vec<bool>,
}

impl FreeSquares {
    fn new(triangles: &[[Vec2; 3]]) -> Self {
        let g = COVERAGE_GRID;
        let mut occupied = vec![false; g * g];
        let cell = |x: f32| ((x * g as f32).floor() as i64).clamp(0, g as i64 - 1) as usize;
        for t in triangles {
            // The bounding box, grown by one cell: conservative for the small skin
            // triangles, and the margin keeps bilinear taps off the skin.
            let lo = t[0].min(t[1]).min(t[2]);
            let hi = t[0].max(t[1]).max(t[2]);
            let (c0, c1) = (cell(lo.x).saturating_sub(1), (cell(hi.x) + 1).min(g - 1));
            let (r0, r1) = (cell(lo.y).saturating_sub(1), (cell(hi.y) + 1).min(g - 1));
            for r in r0..=r1 {
                occupied[r * g + c0..=r * g + c1].fill(true);
            }
        }
        FreeSquares { occupied }
    }

    /// The next free square as (lower-left corner, side), marked as taken.
    fn take(&mut self) -> Option<(Vec2, f32)> {
        let (g, s) = (COVERAGE_GRID, PART_CELLS);
        for r in (0..=g - s).rev() {
            for c in 0..=g - s {
                let free =
                    (r..r + s).all(|rr| !self.occupied[rr * g + c..rr * g + c + s].contains(&true));
                if free {
                    // Leave a cell between parts as well.
                    for rr in r.saturating_sub(1)..(r + s + 1).min(g) {
                        self.occupied
                            [rr * g + c.saturating_sub(1)..(rr * g + c + s + 1).min(rr * g + g)]
                            .fill(true);
                    }
                    let inset = 0.5 / g as f32;
                    return Some((
                        Vec2::new(c as f32 / g as f32 + inset, r as f32 / g as f32 + inset),
                        s as f32 / g as f32 - 2.0 * inset,
                    ));
                }
            }
        }
        None
    }
}
