//! Face and vertex normals on the CPU side (the differentiable versions live in `diff`).

use glam::Vec3;
use rayon::prelude::*;

use super::TriMesh;

/// Unit normal of every face, `n_f = (b − a) × (c − a) / ‖·‖`; zero for a degenerate face.
pub fn face_normals(mesh: &TriMesh) -> Vec<Vec3> {
    (0..mesh.num_faces())
        .into_par_iter()
        .map(|f| {
            let [a, b, c] = mesh.triangle(f);
            (b - a).cross(c - a).normalize_or_zero()
        })
        .collect()
}

/// Area of every face, `½‖(b − a) × (c − a)‖`.
pub fn face_areas(mesh: &TriMesh) -> Vec<f32> {
    (0..mesh.num_faces())
        .into_par_iter()
        .map(|f| {
            let [a, b, c] = mesh.triangle(f);
            0.5 * (b - a).cross(c - a).length()
        })
        .collect()
}

/// Area-weighted vertex normals: `n_v = normalize(Σ_{f ∋ v} (b − a) × (c − a))`.
///
/// The unnormalised cross product is twice the face area times its unit normal, so the sum
/// weights each face by its area (PyTorch3D's `verts_normals`, libigl's
/// `PER_VERTEX_NORMALS_WEIGHTING_TYPE_AREA`). Isolated vertices get a zero normal.
pub fn per_vertex_normals(mesh: &TriMesh) -> Vec<Vec3> {
    per_vertex_normals_of(mesh.positions(), mesh.faces())
}

/// [`per_vertex_normals`] of `positions` (`[V]`) over `faces` (`[F][3]`, indices `< V`,
/// e.g. a validated mesh's faces with new positions): no mesh is built, for loops that move
/// the vertices every iteration.
pub fn per_vertex_normals_of(p: &[Vec3], faces: &[[u32; 3]]) -> Vec<Vec3> {
    let mut acc = vec![Vec3::ZERO; p.len()];
    for &[a, b, c] in faces {
        let (pa, pb, pc) = (p[a as usize], p[b as usize], p[c as usize]);
        let n = (pb - pa).cross(pc - pa);
        acc[a as usize] += n;
        acc[b as usize] += n;
        acc[c as usize] += n;
    }
    acc.into_iter().map(Vec3::normalize_or_zero).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_right_triangle() {
        let m = TriMesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]], None).unwrap();
        assert_eq!(face_normals(&m), vec![Vec3::Z]);
        assert_eq!(face_areas(&m), vec![0.5]);
        assert!(per_vertex_normals(&m).iter().all(|n| *n == Vec3::Z));
    }

    #[test]
    fn vertex_normal_weights_faces_by_area() {
        // Vertex 0 shared by a big face in the z=0 plane and a small one in the x=0 plane.
        let m = TriMesh::new(
            vec![Vec3::ZERO, 3.0 * Vec3::X, 3.0 * Vec3::Y, Vec3::Z],
            vec![[0, 1, 2], [0, 2, 3]],
            None,
        )
        .unwrap();
        let n = per_vertex_normals(&m)[0];
        // big face normal +z with weight 9, small face normal +x with weight 3.
        let expect = Vec3::new(3.0, 0.0, 9.0).normalize();
        assert!((n - expect).length() < 1e-6, "{n:?}");
    }
}
