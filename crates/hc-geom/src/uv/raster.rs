//! Texel coverage of a UV mesh: which face covers each texel centre, with barycentrics.
//!
//! Rule: texel `(row, col)` is covered by a face when its centre
//! `(col + ½, row + ½)` (pixel space, `x = u·W`, `y = (1 − v)·H`) lies inside the face's UV
//! triangle. Edge functions are evaluated exactly on a fixed-point grid (1/256 texel), so a
//! centre on an edge shared by two faces is given to exactly one of them (the top-left rule
//! of Direct3D/OpenGL rasterisers); where faces overlap in UV space the lowest face index
//! wins. The result is deterministic and independent of the thread count. Degenerate (zero
//! area) UV triangles cover nothing.

use glam::Vec2;
use rayon::prelude::*;

use super::layout::UvMesh;
use crate::error::{GeomError, Result};

/// Sub-texel steps of the fixed-point grid.
const SUB: i64 = 256;
/// Rows per parallel band.
const BAND: usize = 16;
/// Largest map side accepted.
pub const MAX_SIDE: usize = 16384;

/// Which UV-mesh face covers each texel `[H·W]` (row-major) and the barycentrics of the
/// texel centre in it.
#[derive(Clone, Debug, PartialEq)]
pub struct Coverage {
    pub width: usize,
    pub height: usize,
    /// `[H·W]` covering face (index into `UvMesh::faces`), `u32::MAX` where uncovered.
    pub face: Vec<u32>,
    /// `[H·W]` barycentrics of the texel centre (zeros where uncovered).
    pub bary: Vec<[f32; 3]>,
    /// Sorted UV-mesh faces that contain a texel centre already given to a lower-index
    /// face: they overlap another face in UV space (e.g. FLAME's two eyeballs share one
    /// island of the custom layout), so the map cannot hold their values there.
    pub overlapped: Vec<u32>,
    /// `[H·W]` the texel centre lies in more than one face (UV overlap, e.g. the front and
    /// back of FLAME's eyeballs map onto one disc): the texel holds the lowest face's value.
    pub contested: Vec<bool>,
}

impl Coverage {
    /// Marker of an uncovered texel in [`Coverage::face`].
    pub const NONE: u32 = u32::MAX;

    /// `[H·W]` whether each texel is covered.
    pub fn mask(&self) -> Vec<bool> {
        self.face.iter().map(|&f| f != Coverage::NONE).collect()
    }

    /// Number of covered texels.
    pub fn num_covered(&self) -> usize {
        self.face.iter().filter(|&&f| f != Coverage::NONE).count()
    }
}

/// A UV triangle on the fixed-point grid, wound so its doubled area is positive.
struct FixedTri {
    p: [[i64; 2]; 3],
    /// Corner order after winding: `p[i]` is source corner `perm[i]`.
    perm: [usize; 3],
    area: i64,
    rows: (usize, usize),
    cols: (usize, usize),
}

fn to_fixed(uv: Vec2, width: usize, height: usize) -> [i64; 2] {
    let x = (uv.x as f64 * width as f64 * SUB as f64).round();
    let y = ((1.0 - uv.y as f64) * height as f64 * SUB as f64).round();
    // Clamp far-away UVs so products stay in i64 (they cover nothing in the map anyway).
    let lim = 4.0 * MAX_SIDE as f64 * SUB as f64;
    [x.clamp(-lim, lim) as i64, y.clamp(-lim, lim) as i64]
}

fn edge(a: [i64; 2], b: [i64; 2], p: [i64; 2]) -> i64 {
    (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
}

/// Whether a zero edge function on edge `a → b` counts as inside (top-left rule for
/// positively wound triangles): exactly one of `a → b` and `b → a` is accepted.
fn owns_edge(a: [i64; 2], b: [i64; 2]) -> bool {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    dy < 0 || (dy == 0 && dx > 0)
}

/// The texel index range `[lo, hi)` whose centres `(i + ½)·SUB` lie in `[min, max]`.
fn centre_range(min: i64, max: i64, n: usize) -> (usize, usize) {
    let lo = -(-(min - SUB / 2)).div_euclid(SUB);
    let hi = (max - SUB / 2).div_euclid(SUB) + 1;
    (
        lo.clamp(0, n as i64) as usize,
        hi.clamp(0, n as i64) as usize,
    )
}

fn fixed_tri(uv: [Vec2; 3], width: usize, height: usize) -> Option<FixedTri> {
    let mut p = uv.map(|u| to_fixed(u, width, height));
    let mut perm = [0, 1, 2];
    let mut area = edge(p[0], p[1], p[2]);
    if area == 0 {
        return None;
    }
    if area < 0 {
        p.swap(1, 2);
        perm.swap(1, 2);
        area = -area;
    }
    let xs = p.map(|q| q[0]);
    let ys = p.map(|q| q[1]);
    let cols = centre_range(*xs.iter().min()?, *xs.iter().max()?, width);
    let rows = centre_range(*ys.iter().min()?, *ys.iter().max()?, height);
    (cols.0 < cols.1 && rows.0 < rows.1).then_some(FixedTri {
        p,
        perm,
        area,
        rows,
        cols,
    })
}

/// Texel coverage of `mesh` (`[F']` faces over per-copy UVs) in a `width × height` map.
pub fn rasterise(mesh: &UvMesh, width: usize, height: usize) -> Result<Coverage> {
    if width == 0 || height == 0 || width > MAX_SIDE || height > MAX_SIDE {
        return Err(GeomError::InvalidArgument(format!(
            "map size {width}x{height}; each side must be 1 to {MAX_SIDE}"
        )));
    }
    let nv = mesh.uvs.len();
    if let Some(f) = mesh
        .faces
        .iter()
        .position(|f| f.iter().any(|&v| v as usize >= nv))
    {
        return Err(GeomError::ShapeMismatch(format!(
            "UV mesh face {f} references a vertex >= {nv}"
        )));
    }
    let tris: Vec<Option<FixedTri>> = mesh
        .faces
        .par_iter()
        .map(|f| fixed_tri(f.map(|v| mesh.uvs[v as usize]), width, height))
        .collect();
    // Bin faces by band, in face order (so the lowest index is tried first).
    let num_bands = height.div_ceil(BAND);
    let mut bins: Vec<Vec<u32>> = vec![Vec::new(); num_bands];
    for (fi, t) in tris.iter().enumerate() {
        if let Some(t) = t {
            for bin in bins
                .iter_mut()
                .take((t.rows.1 - 1) / BAND + 1)
                .skip(t.rows.0 / BAND)
            {
                bin.push(fi as u32);
            }
        }
    }
    let mut face = vec![Coverage::NONE; width * height];
    let mut bary = vec![[0.0f32; 3]; width * height];
    let mut contested = vec![false; width * height];
    let overlapped: Vec<Vec<u32>> = face
        .par_chunks_mut(BAND * width)
        .zip(bary.par_chunks_mut(BAND * width))
        .zip(contested.par_chunks_mut(BAND * width))
        .zip(&bins)
        .enumerate()
        .map(|(band, (((face, bary), contested), bin))| {
            let mut lost = Vec::new();
            let row0 = band * BAND;
            let rows_here = face.len() / width;
            for &fi in bin {
                let Some(t) = &tris[fi as usize] else {
                    continue;
                };
                let [a, b, c] = t.p;
                let own = [owns_edge(b, c), owns_edge(c, a), owns_edge(a, b)];
                let r_lo = t.rows.0.max(row0);
                let r_hi = t.rows.1.min(row0 + rows_here);
                for row in r_lo..r_hi {
                    let py = row as i64 * SUB + SUB / 2;
                    for col in t.cols.0..t.cols.1 {
                        let i = (row - row0) * width + col;
                        let q = [col as i64 * SUB + SUB / 2, py];
                        let w = [edge(b, c, q), edge(c, a, q), edge(a, b, q)];
                        let inside = (0..3).all(|k| w[k] > 0 || (w[k] == 0 && own[k]));
                        if inside && face[i] != Coverage::NONE {
                            contested[i] = true;
                            if lost.last() != Some(&fi) {
                                lost.push(fi);
                            }
                        } else if inside {
                            face[i] = fi;
                            let mut l = [0.0f32; 3];
                            for k in 0..3 {
                                l[t.perm[k]] = (w[k] as f64 / t.area as f64) as f32;
                            }
                            bary[i] = l;
                        }
                    }
                }
            }
            lost
        })
        .collect();
    let mut overlapped: Vec<u32> = overlapped.into_iter().flatten().collect();
    overlapped.sort_unstable();
    overlapped.dedup();
    Ok(Coverage {
        width,
        height,
        face,
        bary,
        overlapped,
        contested,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(flip: bool) -> UvMesh {
        // Two triangles tiling [0.25, 0.75]², optionally with mirrored (clockwise) UVs.
        let mut uvs = vec![
            Vec2::new(0.25, 0.25),
            Vec2::new(0.75, 0.25),
            Vec2::new(0.75, 0.75),
            Vec2::new(0.25, 0.75),
        ];
        if flip {
            uvs.iter_mut().for_each(|u| u.x = 1.0 - u.x);
        }
        UvMesh {
            uvs,
            faces: vec![[0, 1, 2], [0, 2, 3]],
            source_vertex: vec![0, 1, 2, 3],
            source_face: vec![0, 1],
        }
    }

    #[test]
    fn shared_edges_are_covered_once_and_barycentrics_reproduce_the_centre() {
        for flip in [false, true] {
            let m = square(flip);
            // 8×8: the square spans texels 2..6 each way (4×4 centres) and the shared
            // diagonal passes through 4 of them: each must be covered exactly once.
            let cov = rasterise(&m, 8, 8).unwrap();
            assert_eq!(cov.num_covered(), 16, "flip {flip}");
            for row in 0..8 {
                for col in 0..8 {
                    let i = row * 8 + col;
                    let f = cov.face[i];
                    if f == Coverage::NONE {
                        continue;
                    }
                    let l = cov.bary[i];
                    let tri = m.faces[f as usize].map(|v| m.uvs[v as usize]);
                    let uv = l[0] * tri[0] + l[1] * tri[1] + l[2] * tri[2];
                    let centre =
                        Vec2::new((col as f32 + 0.5) / 8.0, 1.0 - (row as f32 + 0.5) / 8.0);
                    assert!((uv - centre).length() < 1e-6);
                }
            }
            // 4×4: 2×2 centres, two of them on the shared diagonal.
            let cov = rasterise(&m, 4, 4).unwrap();
            assert_eq!(cov.num_covered(), 4);
        }
    }

    #[test]
    fn overlaps_go_to_the_lowest_face_and_bad_sizes_fail() {
        let mut m = square(false);
        m.faces.push([0, 1, 2]);
        m.source_face.push(2);
        let cov = rasterise(&m, 16, 16).unwrap();
        assert!(!cov.face.contains(&2));
        assert_eq!(cov.overlapped, vec![2]);
        assert_eq!(
            cov.contested.iter().filter(|c| **c).count(),
            cov.face.iter().filter(|&&f| f == 0).count(),
            "every texel of face 0 is also inside its copy"
        );
        assert!(
            rasterise(&square(false), 16, 16)
                .unwrap()
                .overlapped
                .is_empty()
        );
        assert!(rasterise(&m, 0, 4).is_err());
        m.faces.push([0, 1, 9]);
        assert!(rasterise(&m, 4, 4).is_err());
    }
}
