//! Connected components of a face set, and the small ones a scan's floaters form.

use crate::mesh::DisjointSets;

/// The vertex-connected component of every face, numbered `0..C` in order of each
/// component's first face, `[F]`; and `C`. Faces marked in `dropped` get `u32::MAX`.
pub fn face_components(
    num_vertices: usize,
    faces: &[[u32; 3]],
    dropped: &[bool],
) -> (Vec<u32>, usize) {
    let mut sets = DisjointSets::new(num_vertices);
    for (f, &[a, b, c]) in faces.iter().enumerate() {
        if !dropped[f] {
            sets.union(a, b);
            sets.union(a, c);
        }
    }
    let mut number = vec![u32::MAX; num_vertices];
    let mut count = 0u32;
    let ids = faces
        .iter()
        .enumerate()
        .map(|(f, &[a, ..])| {
            if dropped[f] {
                return u32::MAX;
            }
            let root = sets.find(a) as usize;
            if number[root] == u32::MAX {
                number[root] = count;
                count += 1;
            }
            number[root]
        })
        .collect();
    (ids, count as usize)
}

/// Faces of small components (true = in a small component), `[F]`, and how many
/// components that is: a component is small when it has fewer than `min_faces` faces or
/// less than `min_area_fraction` of the largest component's area.
pub fn small_component_faces(
    num_vertices: usize,
    faces: &[[u32; 3]],
    areas: &[f32],
    dropped: &[bool],
    min_faces: usize,
    min_area_fraction: f32,
) -> (Vec<bool>, usize) {
    let (ids, count) = face_components(num_vertices, faces, dropped);
    let mut size = vec![0usize; count];
    let mut area = vec![0f64; count];
    for (f, &c) in ids.iter().enumerate() {
        if c != u32::MAX {
            size[c as usize] += 1;
            area[c as usize] += areas[f] as f64;
        }
    }
    let largest = area.iter().copied().fold(0.0, f64::max);
    let small: Vec<bool> = (0..count)
        .map(|c| size[c] < min_faces || area[c] < min_area_fraction as f64 * largest)
        .collect();
    let faces_out = ids
        .iter()
        .map(|&c| c != u32::MAX && small[c as usize])
        .collect();
    (faces_out, small.iter().filter(|s| **s).count())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn components_by_shared_vertices() {
        let f = [[0, 1, 2], [5, 6, 7], [2, 3, 4], [8, 9, 10]];
        let (ids, n) = face_components(11, &f, &[false; 4]);
        assert_eq!((ids, n), (vec![0, 1, 0, 2], 3));
        let areas = [1.0, 0.001, 1.0, 0.5];
        let (small, k) = small_component_faces(11, &f, &areas, &[false; 4], 1, 0.01);
        assert_eq!((small, k), (vec![false, true, false, false], 1));
    }
}
