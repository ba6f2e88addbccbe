//! Half-edge connectivity for the stencils, built once per refinement step.
//!
//! Half-edge `h = 3f + k` runs from `faces[f][k]` to `faces[f][(k + 1) % 3]`. Twins are found
//! by one parallel sort of the undirected keys, so the build is `O(F log F)` with flat arrays
//! only. The build doubles as the manifold check the stencils need: every edge has one or two
//! faces, the two faces of an interior edge traverse it in opposite directions, and the faces
//! around every vertex form a single fan (a disk, or a half-disk on the boundary).

use rayon::prelude::*;

use crate::error::{GeomError, Result};

/// "No such half-edge / vertex".
pub(crate) const NONE: u32 = u32::MAX;

/// Half-edges, edges and per-vertex fans of a manifold, consistently oriented triangle mesh.
pub(crate) struct HalfEdges<'a> {
    faces: &'a [[u32; 3]],
    /// `[3F]` opposite half-edge, [`NONE`] on the boundary.
    pub twin: Vec<u32>,
    /// `[3F]` undirected edge of every half-edge.
    pub edge_of: Vec<u32>,
    /// `[E]` undirected edges `[lo, hi]`, sorted (the order of `mesh::unique_edges`).
    pub edges: Vec<[u32; 2]>,
    /// `[E]` one half-edge of every edge (the only one for a boundary edge).
    pub edge_half: Vec<u32>,
    /// `[V]` an outgoing half-edge; for a boundary vertex the boundary one, from which a
    /// counter-clockwise walk visits the whole fan. [`NONE`] for an isolated vertex.
    pub vert_out: Vec<u32>,
    /// `[V]` number of neighbouring vertices.
    pub valence: Vec<u32>,
    /// `[V]` the vertex lies on the boundary.
    pub on_boundary: Vec<bool>,
    /// `[V]` next / previous vertex along the boundary loop (faces on the left), or [`NONE`].
    pub bnd_next: Vec<u32>,
    pub bnd_prev: Vec<u32>,
}

impl<'a> HalfEdges<'a> {
    /// Build the connectivity of `faces` over `num_vertices` vertices, or explain why the
    /// mesh is not a manifold the Butterfly stencils can be evaluated on.
    pub fn build(num_vertices: usize, faces: &'a [[u32; 3]]) -> Result<Self> {
        let nh = 3 * faces.len();
        if nh >= NONE as usize {
            return Err(GeomError::InvalidArgument(format!(
                "{} faces is too many for 32-bit half-edge indices",
                faces.len()
            )));
        }
        let mut keyed: Vec<(u64, u32)> = (0..nh as u32)
            .into_par_iter()
            .map(|h| {
                let (a, b) = (orig_of(faces, h), dest_of(faces, h));
                let (lo, hi) = if a < b { (a, b) } else { (b, a) };
                ((u64::from(lo) << 32) | u64::from(hi), h)
            })
            .collect();
        keyed.par_sort_unstable();

        let mut twin = vec![NONE; nh];
        let mut edge_of = vec![NONE; nh];
        let mut edges = Vec::with_capacity(nh / 2 + 1);
        let mut edge_half = Vec::with_capacity(nh / 2 + 1);
        let mut i = 0;
        while i < nh {
            let key = keyed[i].0;
            let mut j = i + 1;
            while j < nh && keyed[j].0 == key {
                j += 1;
            }
            let e = edges.len() as u32;
            let lohi = [(key >> 32) as u32, key as u32];
            match j - i {
                1 => edge_of[keyed[i].1 as usize] = e,
                2 => {
                    let (h0, h1) = (keyed[i].1, keyed[i + 1].1);
                    if orig_of(faces, h0) != dest_of(faces, h1) {
                        return Err(GeomError::InvalidMesh(format!(
                            "faces {} and {} traverse edge ({}, {}) in the same direction \
                             (inconsistent orientation); Butterfly needs an oriented manifold",
                            h0 / 3,
                            h1 / 3,
                            lohi[0],
                            lohi[1]
                        )));
                    }
                    twin[h0 as usize] = h1;
                    twin[h1 as usize] = h0;
                    edge_of[h0 as usize] = e;
                    edge_of[h1 as usize] = e;
                }
                n => {
                    return Err(GeomError::InvalidMesh(format!(
                        "non-manifold edge ({}, {}) shared by {n} faces; Butterfly stencils \
                         need at most two faces per edge",
                        lohi[0], lohi[1]
                    )));
                }
            }
            edges.push(lohi);
            edge_half.push(keyed[i].1);
            i = j;
        }

        let mut vert_out = vec![NONE; num_vertices];
        let mut out_degree = vec![0u32; num_vertices];
        let mut on_boundary = vec![false; num_vertices];
        let mut bnd_next = vec![NONE; num_vertices];
        let mut bnd_prev = vec![NONE; num_vertices];
        for h in 0..nh as u32 {
            let v = orig_of(faces, h) as usize;
            out_degree[v] += 1;
            if twin[h as usize] == NONE {
                let d = dest_of(faces, h) as usize;
                if bnd_next[v] != NONE || bnd_prev[d] != NONE {
                    let bad = if bnd_next[v] != NONE { v } else { d };
                    return Err(GeomError::InvalidMesh(format!(
                        "non-manifold vertex {bad}: two boundary loops touch it; Butterfly \
                         needs a single fan of faces around every vertex"
                    )));
                }
                bnd_next[v] = d as u32;
                bnd_prev[d] = v as u32;
                on_boundary[v] = true;
                vert_out[v] = h;
            } else if vert_out[v] == NONE {
                vert_out[v] = h;
            }
        }

        let mut he = HalfEdges {
            faces,
            twin,
            edge_of,
            edges,
            edge_half,
            vert_out,
            valence: Vec::new(),
            on_boundary,
            bnd_next,
            bnd_prev,
        };
        // Walk each fan once: its length is the valence, and a fan that misses some of the
        // vertex's faces means several fans glued at one vertex.
        let fans: Vec<(u32, u32)> = (0..num_vertices)
            .into_par_iter()
            .map(|v| {
                let start = he.vert_out[v];
                if start == NONE {
                    return (0, 0);
                }
                let mut count = 1u32;
                let mut h = start;
                while let Some(n) = he.rotate_ccw(h) {
                    if n == start || count > out_degree[v] {
                        break;
                    }
                    h = n;
                    count += 1;
                }
                (count, count + u32::from(he.on_boundary[v]))
            })
            .collect();
        if let Some(v) = (0..num_vertices).find(|&v| fans[v].0 != out_degree[v]) {
            return Err(GeomError::InvalidMesh(format!(
                "non-manifold vertex {v}: its {} faces form more than one fan; Butterfly needs \
                 a single fan of faces around every vertex",
                out_degree[v]
            )));
        }
        he.valence = fans.into_iter().map(|(_, k)| k).collect();
        Ok(he)
    }

    /// Origin vertex of half-edge `h`.
    #[inline]
    pub fn orig(&self, h: u32) -> u32 {
        orig_of(self.faces, h)
    }

    /// Destination vertex of half-edge `h`.
    #[inline]
    pub fn dest(&self, h: u32) -> u32 {
        dest_of(self.faces, h)
    }

    /// The vertex of `h`'s face opposite `h`.
    #[inline]
    pub fn opposite(&self, h: u32) -> u32 {
        self.faces[(h / 3) as usize][((h % 3 + 2) % 3) as usize]
    }

    /// The next half-edge in `h`'s face.
    #[inline]
    pub fn next(h: u32) -> u32 {
        h / 3 * 3 + (h % 3 + 1) % 3
    }

    /// The previous half-edge in `h`'s face.
    #[inline]
    pub fn prev(h: u32) -> u32 {
        h / 3 * 3 + (h % 3 + 2) % 3
    }

    /// The outgoing half-edge after `h` counter-clockwise around its origin, `None` at the
    /// boundary. For face `(v, a, b)` and `h = v→a` it is `v→b`.
    #[inline]
    pub fn rotate_ccw(&self, h: u32) -> Option<u32> {
        let t = self.twin[Self::prev(h) as usize];
        (t != NONE).then_some(t)
    }

    /// The ring of an interior vertex, counter-clockwise from `dest(start)`; `start` must
    /// leave that vertex.
    pub fn ring_from(&self, start: u32, out: &mut Vec<u32>) {
        out.clear();
        let mut h = start;
        loop {
            out.push(self.dest(h));
            match self.rotate_ccw(h) {
                Some(n) if n != start => h = n,
                _ => break,
            }
        }
    }
}

#[inline]
fn orig_of(faces: &[[u32; 3]], h: u32) -> u32 {
    faces[(h / 3) as usize][(h % 3) as usize]
}

#[inline]
fn dest_of(faces: &[[u32; 3]], h: u32) -> u32 {
    faces[(h / 3) as usize][((h % 3 + 1) % 3) as usize]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn octahedron() -> Vec<[u32; 3]> {
        crate::mesh::primitives::octahedron_faces()
    }

    #[test]
    fn octahedron_fans_have_valence_four_and_match_unique_edges() {
        let f = octahedron();
        let he = HalfEdges::build(6, &f).unwrap();
        assert!(he.valence.iter().all(|&k| k == 4));
        assert_eq!(he.edges, crate::mesh::unique_edges(&f));
        assert!(he.twin.iter().all(|&t| t != NONE));
        // ring of vertex 4 is counter-clockwise: 0, 2, 1, 3 seen from +z.
        let h = he.vert_out[4];
        let mut ring = Vec::new();
        he.ring_from(h, &mut ring);
        assert_eq!(ring.len(), 4);
        for (i, &r) in ring.iter().enumerate() {
            let n = ring[(i + 1) % 4];
            assert!(f.contains(&[4, r, n]) || f.contains(&[r, n, 4]) || f.contains(&[n, 4, r]));
        }
    }

    #[test]
    fn boundary_vertices_count_the_extra_neighbour() {
        let mut f = octahedron();
        f.remove(0);
        let he = HalfEdges::build(6, &f).unwrap();
        for v in [0usize, 2, 4] {
            assert!(he.on_boundary[v]);
            assert_eq!(he.valence[v], 4);
        }
        assert_eq!(he.bnd_next[0], 4);
        assert_eq!(he.bnd_prev[0], 2);
    }

    #[test]
    fn rejects_non_manifold_inputs() {
        let three = vec![[0, 1, 2], [1, 0, 3], [0, 1, 4]];
        assert!(HalfEdges::build(5, &three).is_err());
        let mut flipped = octahedron();
        flipped[0] = [0, 4, 2];
        assert!(HalfEdges::build(6, &flipped).is_err());
        let bow_tie = vec![[0, 1, 2], [0, 3, 4]];
        assert!(HalfEdges::build(5, &bow_tie).is_err());
    }
}
