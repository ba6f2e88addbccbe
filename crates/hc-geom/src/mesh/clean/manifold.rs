//! Edge-manifold repair: at most two faces per edge, traversing it in opposite directions.

use std::collections::VecDeque;

use crate::mesh::edge_faces;

/// Faces to drop so that no edge has more than two (true = drop), `[F]`.
///
/// Per edge with more than two live faces (edges in sorted order; a face dropped at one
/// edge no longer counts at the others, so one pass suffices, as removing faces never
/// adds any): keep the largest face, then the largest face traversing the edge opposite
/// to it (a consistently oriented pair), or the second largest when none does; drop the
/// rest.
pub fn non_manifold_faces(faces: &[[u32; 3]], areas: &[f32]) -> Vec<bool> {
    let (edges, incident) = edge_faces(faces);
    let mut drop = vec![false; faces.len()];
    for (e, inc) in edges.iter().zip(&incident) {
        let mut live: Vec<u32> = inc.iter().copied().filter(|&f| !drop[f as usize]).collect();
        if live.len() <= 2 {
            continue;
        }
        live.sort_by(|&a, &b| {
            areas[b as usize]
                .total_cmp(&areas[a as usize])
                .then(a.cmp(&b))
        });
        let first = live[0];
        let forward = |f: u32| traverses(faces[f as usize], e[0], e[1]);
        let partner = live[1..]
            .iter()
            .copied()
            .find(|&f| forward(f) != forward(first))
            .unwrap_or(live[1]);
        for f in live {
            if f != first && f != partner {
                drop[f as usize] = true;
            }
        }
    }
    drop
}

/// Whether face `f` contains the directed edge `u → v`.
fn traverses(f: [u32; 3], u: u32, v: u32) -> bool {
    (0..3).any(|k| f[k] == u && f[(k + 1) % 3] == v)
}

/// Consistent orientation of a mesh whose edges have at most two faces.
#[derive(Clone, Debug, PartialEq)]
pub struct Orientation {
    /// Faces to reverse, `[F]`.
    pub flip: Vec<bool>,
    /// Faces to drop because no choice of flips orients them with their neighbours
    /// (a Möbius strip, or a face folded back on its neighbour), `[F]`.
    pub drop: Vec<bool>,
}

/// Orient every edge-connected component consistently (both faces of an edge traverse it
/// in opposite directions), flipping as few faces as the propagation allows.
///
/// Breadth-first over faces from each component's first face: a neighbour is flipped
/// when it traverses the shared edge in the same direction. When a component ends up
/// with more than half its area flipped, every flip in it is reversed, so the input's
/// majority orientation (outward, for a scan) is kept. An edge whose two faces still
/// agree in direction (non-orientable) loses its smaller face. Faces marked in
/// `dropped` are ignored; every edge must have at most two of the others.
pub fn orient_faces(faces: &[[u32; 3]], areas: &[f32], dropped: &[bool]) -> Orientation {
    let live: Vec<u32> = (0..faces.len() as u32)
        .filter(|&f| !dropped[f as usize])
        .collect();
    let sub: Vec<[u32; 3]> = live.iter().map(|&f| faces[f as usize]).collect();
    let (edges, incident) = edge_faces(&sub);
    let mut neighbours: Vec<Vec<(u32, usize)>> = vec![Vec::new(); sub.len()];
    for (ei, inc) in incident.iter().enumerate() {
        if let [a, b] = inc[..] {
            neighbours[a as usize].push((b, ei));
            neighbours[b as usize].push((a, ei));
        }
    }
    let area = |f: usize| areas[live[f] as usize];
    let mut flip = vec![false; sub.len()];
    let mut seen = vec![false; sub.len()];
    let mut queue = VecDeque::new();
    for seed in 0..sub.len() {
        if seen[seed] {
            continue;
        }
        seen[seed] = true;
        queue.push_back(seed);
        let mut component = Vec::new();
        while let Some(f) = queue.pop_front() {
            component.push(f);
            for &(g, ei) in &neighbours[f] {
                let g = g as usize;
                if seen[g] {
                    continue;
                }
                let [u, v] = edges[ei];
                let same = traverses(sub[f], u, v) == traverses(sub[g], u, v);
                flip[g] = flip[f] ^ same;
                seen[g] = true;
                queue.push_back(g);
            }
        }
        let flipped: f64 = component
            .iter()
            .filter(|&&f| flip[f])
            .map(|&f| area(f) as f64)
            .sum();
        let total: f64 = component.iter().map(|&f| area(f) as f64).sum();
        if 2.0 * flipped > total {
            for &f in &component {
                flip[f] = !flip[f];
            }
        }
    }
    let mut drop = vec![false; sub.len()];
    for (ei, inc) in incident.iter().enumerate() {
        if let [a, b] = inc[..] {
            let (a, b) = (a as usize, b as usize);
            let [u, v] = edges[ei];
            let agree = (traverses(sub[a], u, v) ^ flip[a]) == (traverses(sub[b], u, v) ^ flip[b]);
            if agree && !drop[a] && !drop[b] {
                let smaller = if area(a) < area(b) || (area(a) == area(b) && a > b) {
                    a
                } else {
                    b
                };
                drop[smaller] = true;
            }
        }
    }
    let mut out = Orientation {
        flip: vec![false; faces.len()],
        drop: vec![false; faces.len()],
    };
    for (k, &f) in live.iter().enumerate() {
        out.flip[f as usize] = flip[k] && !drop[k];
        out.drop[f as usize] = drop[k];
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::is_edge_manifold;
    use crate::mesh::primitives::octahedron_faces;

    #[test]
    fn a_fin_on_an_edge_is_dropped_and_the_pair_kept() {
        let mut f = octahedron_faces();
        f.push([0, 2, 6]); // a third face on edge 0–2
        let mut areas = vec![1.0; f.len()];
        areas[8] = 0.5;
        let drop = non_manifold_faces(&f, &areas);
        assert_eq!(drop.iter().filter(|d| **d).count(), 1);
        assert!(drop[8]);
    }

    #[test]
    fn one_reversed_face_is_flipped_back() {
        let mut f = octahedron_faces();
        f[3] = [0, 3, 4];
        let o = orient_faces(&f, &[1.0; 8], &[false; 8]);
        assert_eq!(o.flip.iter().filter(|x| **x).count(), 1);
        assert!(o.flip[3] && !o.drop.iter().any(|d| *d));
        let fixed: Vec<[u32; 3]> = f
            .iter()
            .zip(&o.flip)
            .map(|(&[a, b, c], &fl)| if fl { [a, c, b] } else { [a, b, c] })
            .collect();
        assert!(is_edge_manifold(&fixed));
    }
}
