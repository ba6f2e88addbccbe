//! Combinatorial structure of a triangle mesh: edges, one-rings, boundaries, manifoldness.

use std::collections::HashMap;

/// An undirected edge as `(lo, hi)` vertex indices with `lo < hi`.
pub type Edge = [u32; 2];

fn edge_key(a: u32, b: u32) -> Edge {
    if a < b { [a, b] } else { [b, a] }
}

/// The unique undirected edges of `faces`, sorted, each as `[lo, hi]`.
///
/// For a closed manifold mesh `E = 3F/2`; Euler: `V − E + F = 2 − 2g`.
pub fn unique_edges(faces: &[[u32; 3]]) -> Vec<Edge> {
    let mut edges: Vec<Edge> = faces
        .iter()
        .flat_map(|&[a, b, c]| [edge_key(a, b), edge_key(b, c), edge_key(c, a)])
        .collect();
    edges.sort_unstable();
    edges.dedup();
    edges
}

/// For every unique edge (in [`unique_edges`] order), the faces that contain it.
///
/// Returns `(edges, faces_of_edge)`; an interior edge of a manifold mesh has two faces, a
/// boundary edge one, a non-manifold edge three or more.
pub fn edge_faces(faces: &[[u32; 3]]) -> (Vec<Edge>, Vec<Vec<u32>>) {
    let edges = unique_edges(faces);
    let index: HashMap<Edge, usize> = edges.iter().enumerate().map(|(i, &e)| (e, i)).collect();
    let mut incident = vec![Vec::with_capacity(2); edges.len()];
    for (fi, &[a, b, c]) in faces.iter().enumerate() {
        for (u, v) in [(a, b), (b, c), (c, a)] {
            incident[index[&edge_key(u, v)]].push(fi as u32);
        }
    }
    (edges, incident)
}

/// The neighbours of every vertex (vertices sharing an edge with it), sorted ascending.
///
/// `num_vertices` may exceed the largest index in `faces`: isolated vertices get an empty ring.
pub fn vertex_one_rings(num_vertices: usize, faces: &[[u32; 3]]) -> Vec<Vec<u32>> {
    let mut rings = vec![Vec::new(); num_vertices];
    for [a, b] in unique_edges(faces) {
        rings[a as usize].push(b);
        rings[b as usize].push(a);
    }
    for r in &mut rings {
        r.sort_unstable();
    }
    rings
}

/// The boundary of the mesh as closed loops of vertex indices.
///
/// A boundary edge belongs to exactly one face; each loop follows the orientation of its
/// faces (the face lies to the left of each step). Loops are returned starting at their
/// smallest vertex index, sorted by that index, so the result is deterministic. Boundary
/// edges that cannot be chained into a loop (non-manifold boundary vertices) still end
/// up in some loop: a vertex where several boundary edges start is visited once per edge.
pub fn boundary_loops(faces: &[[u32; 3]]) -> Vec<Vec<u32>> {
    let (edges, incident) = edge_faces(faces);
    // Directed boundary half-edges u -> v as oriented in their single face.
    let mut next: HashMap<u32, Vec<u32>> = HashMap::new();
    for (e, inc) in edges.iter().zip(&incident) {
        if inc.len() != 1 {
            continue;
        }
        let f = faces[inc[0] as usize];
        let (u, v) = oriented_in_face(f, e[0], e[1]);
        next.entry(u).or_default().push(v);
    }
    for targets in next.values_mut() {
        targets.sort_unstable();
    }
    let mut starts: Vec<u32> = next.keys().copied().collect();
    starts.sort_unstable();
    let mut loops = Vec::new();
    for start in starts {
        while let Some(first) = next.get_mut(&start).and_then(|t| t.pop()) {
            let mut lp = vec![start];
            let mut cur = first;
            while cur != start {
                lp.push(cur);
                match next.get_mut(&cur).and_then(|t| t.pop()) {
                    Some(n) => cur = n,
                    None => break, // open chain: non-manifold boundary
                }
            }
            loops.push(lp);
        }
    }
    loops
}

/// `(u, v)` such that the directed edge u→v appears in face `f`.
fn oriented_in_face(f: [u32; 3], a: u32, b: u32) -> (u32, u32) {
    for k in 0..3 {
        let (u, v) = (f[k], f[(k + 1) % 3]);
        if (u, v) == (a, b) {
            return (a, b);
        }
        if (u, v) == (b, a) {
            return (b, a);
        }
    }
    (a, b)
}

/// True when every edge has at most two faces and the two faces of each interior edge
/// traverse it in opposite directions (consistent orientation).
pub fn is_edge_manifold(faces: &[[u32; 3]]) -> bool {
    let mut directed: HashMap<(u32, u32), u32> = HashMap::new();
    for &[a, b, c] in faces {
        for (u, v) in [(a, b), (b, c), (c, a)] {
            let count = directed.entry((u, v)).or_insert(0);
            *count += 1;
            if *count > 1 {
                return false; // same directed edge twice: flipped neighbour or >2 faces
            }
        }
    }
    let (_, incident) = edge_faces(faces);
    incident.iter().all(|f| f.len() <= 2)
}

/// True when the faces around every vertex form a single fan (a disk or a half-disk).
///
/// Checked by walking the faces around each vertex through shared edges; two cones of faces
/// glued at one vertex (a "bow-tie") fail it.
pub fn is_vertex_manifold(num_vertices: usize, faces: &[[u32; 3]]) -> bool {
    let mut vertex_faces = vec![Vec::new(); num_vertices];
    for (fi, f) in faces.iter().enumerate() {
        for &v in f {
            vertex_faces[v as usize].push(fi);
        }
    }
    for (v, vf) in vertex_faces.iter().enumerate() {
        if vf.len() <= 1 {
            continue;
        }
        // Union the faces of the star that share an edge through v.
        let mut parent: Vec<usize> = (0..vf.len()).collect();
        fn find(p: &mut [usize], i: usize) -> usize {
            let mut r = i;
            while p[r] != r {
                r = p[r];
            }
            p[i] = r;
            r
        }
        let mut by_other: HashMap<u32, usize> = HashMap::new();
        for (k, &fi) in vf.iter().enumerate() {
            for &w in &faces[fi] {
                if w as usize == v {
                    continue;
                }
                if let Some(&j) = by_other.get(&w) {
                    let (a, b) = (find(&mut parent, k), find(&mut parent, j));
                    parent[a] = b;
                } else {
                    by_other.insert(w, k);
                }
            }
        }
        let root = find(&mut parent, 0);
        if (1..vf.len()).any(|k| find(&mut parent, k) != root) {
            return false;
        }
    }
    true
}

/// The topological summary `headcraft mesh info` prints.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Topology {
    pub num_vertices: usize,
    pub num_faces: usize,
    pub num_edges: usize,
    pub boundary_loops: usize,
    pub boundary_edges: usize,
    pub edge_manifold: bool,
    pub vertex_manifold: bool,
    /// Vertices referenced by no face.
    pub isolated_vertices: usize,
    /// `V − E + F`.
    pub euler_characteristic: i64,
}

impl Topology {
    /// Analyse `faces` over `num_vertices` vertices.
    pub fn of(num_vertices: usize, faces: &[[u32; 3]]) -> Topology {
        let (edges, incident) = edge_faces(faces);
        let mut used = vec![false; num_vertices];
        for f in faces {
            for &v in f {
                used[v as usize] = true;
            }
        }
        Topology {
            num_vertices,
            num_faces: faces.len(),
            num_edges: edges.len(),
            boundary_loops: boundary_loops(faces).len(),
            boundary_edges: incident.iter().filter(|f| f.len() == 1).count(),
            edge_manifold: is_edge_manifold(faces),
            vertex_manifold: is_vertex_manifold(num_vertices, faces),
            isolated_vertices: used.iter().filter(|u| !**u).count(),
            euler_characteristic: num_vertices as i64 - edges.len() as i64 + faces.len() as i64,
        }
    }

    /// Closed: no boundary edge.
    pub fn is_closed(&self) -> bool {
        self.boundary_edges == 0
    }

    /// Edge- and vertex-manifold.
    pub fn is_manifold(&self) -> bool {
        self.edge_manifold && self.vertex_manifold
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An octahedron: closed, 6 vertices, 12 edges, 8 faces.
    fn octahedron() -> Vec<[u32; 3]> {
        crate::mesh::primitives::octahedron_faces()
    }

    #[test]
    fn octahedron_is_closed_manifold_genus_zero() {
        let t = Topology::of(6, &octahedron());
        assert_eq!((t.num_edges, t.boundary_loops), (12, 0));
        assert!(t.is_closed() && t.is_manifold());
        assert_eq!(t.euler_characteristic, 2);
        assert!(
            vertex_one_rings(6, &octahedron())
                .iter()
                .all(|r| r.len() == 4)
        );
    }

    #[test]
    fn removing_a_face_opens_one_oriented_loop() {
        let mut f = octahedron();
        f.remove(0); // [0, 2, 4]
        let loops = boundary_loops(&f);
        assert_eq!(loops.len(), 1);
        // The hole is traversed opposite to the removed face: 0 -> 4 -> 2.
        assert_eq!(loops[0], vec![0, 4, 2]);
    }

    #[test]
    fn flipped_face_breaks_edge_manifoldness() {
        let mut f = octahedron();
        f[0] = [0, 4, 2];
        assert!(!is_edge_manifold(&f));
    }

    #[test]
    fn bow_tie_is_not_vertex_manifold() {
        // Two triangles sharing only vertex 0.
        let f = vec![[0, 1, 2], [0, 3, 4]];
        assert!(is_edge_manifold(&f));
        assert!(!is_vertex_manifold(5, &f));
        assert_eq!(boundary_loops(&f).len(), 2);
    }
}
