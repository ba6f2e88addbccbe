//! Built-in closed meshes for tests, benches and the demo.

use std::collections::HashMap;

use glam::{Vec2, Vec3};

use super::TriMesh;

/// The regular icosahedron with unit circumradius: 12 vertices, 30 edges, 20 faces,
/// counter-clockwise seen from outside.
pub fn icosahedron() -> TriMesh {
    let t = (1.0 + 5.0f32.sqrt()) / 2.0;
    let positions: Vec<Vec3> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|p| Vec3::from_array(*p).normalize())
    .collect();
    let faces = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    TriMesh::new(positions, faces, None).expect("the icosahedron is a valid mesh")
}

/// The faces of the regular octahedron on vertices `±x = 0/1, ±y = 2/3, +z = 4, −z = 5`
/// (counter-clockwise seen from outside): closed, 6 vertices of valence 4, 12 edges.
pub fn octahedron_faces() -> Vec<[u32; 3]> {
    vec![
        [0, 2, 4],
        [2, 1, 4],
        [1, 3, 4],
        [3, 0, 4],
        [2, 0, 5],
        [1, 2, 5],
        [3, 1, 5],
        [0, 3, 5],
    ]
}

/// The unit sphere as an icosahedron whose faces are split 1→4 `levels` times with every new
/// vertex projected onto the sphere: `10·4^L + 2` vertices, `20·4^L` faces.
pub fn icosphere(levels: u32) -> TriMesh {
    let (mut positions, mut faces) = icosahedron().into_parts_no_uv();
    for _ in 0..levels {
        let mut midpoint: HashMap<(u32, u32), u32> = HashMap::new();
        let mut split = |a: u32, b: u32, positions: &mut Vec<Vec3>| -> u32 {
            let key = if a < b { (a, b) } else { (b, a) };
            *midpoint.entry(key).or_insert_with(|| {
                let m = (positions[a as usize] + positions[b as usize]).normalize();
                positions.push(m);
                (positions.len() - 1) as u32
            })
        };
        let mut next = Vec::with_capacity(faces.len() * 4);
        for [a, b, c] in faces {
            let ab = split(a, b, &mut positions);
            let bc = split(b, c, &mut positions);
            let ca = split(c, a, &mut positions);
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        faces = next;
    }
    TriMesh::new(positions, faces, None).expect("the icosphere is a valid mesh")
}

/// A square grid of `n × n` vertices (`n ≥ 2`) spanning `[0, size]²` in the `z = 0` plane,
/// each cell split on its `(x, y) → (x + 1, y + 1)` diagonal, counter-clockwise seen
/// from `+z`: `n²` vertices, `2(n − 1)²` faces, one boundary loop.
pub fn grid_plane(n: u32, size: f32) -> TriMesh {
    let n = n.max(2);
    let step = size / (n - 1) as f32;
    let positions = (0..n * n)
        .map(|i| Vec3::new((i % n) as f32 * step, (i / n) as f32 * step, 0.0))
        .collect();
    let mut faces = Vec::with_capacity(2 * ((n - 1) * (n - 1)) as usize);
    for y in 0..n - 1 {
        for x in 0..n - 1 {
            let i = y * n + x;
            faces.push([i, i + 1, i + n + 1]);
            faces.push([i, i + n + 1, i + n]);
        }
    }
    TriMesh::new(positions, faces, None).expect("the grid is a valid mesh")
}

/// A two-island face-corner layout for a mesh around the origin, shaped like HeadCraft's
/// custom layout: faces whose centroid has `x ≥ 0` go to the left half (island centred at
/// `(¼, ½)`), the others to the right half (`(¾, ½)`), each by an azimuthal equidistant
/// projection about `±x` (radius `0.22·θ/(π/2)` for the angle `θ` from the axis, mirrored on
/// the back so both islands keep the winding). Vertices with faces on both sides lie on the
/// seam and get one UV per island. `[F][3]`.
pub fn hemisphere_uvs(mesh: &TriMesh) -> Vec<[Vec2; 3]> {
    let project = |p: Vec3, front: bool| -> Vec2 {
        let d = p.normalize_or_zero();
        let (axis, centre, flip) = if front {
            (d.x, Vec2::new(0.25, 0.5), 1.0)
        } else {
            (-d.x, Vec2::new(0.75, 0.5), -1.0)
        };
        let theta = axis.clamp(-1.0, 1.0).acos();
        let r = 0.22 * theta / std::f32::consts::FRAC_PI_2;
        let phi = d.z.atan2(d.y);
        centre + r * Vec2::new(flip * phi.cos(), phi.sin())
    };
    mesh.faces()
        .iter()
        .map(|f| {
            let t = f.map(|v| mesh.positions()[v as usize]);
            let front = (t[0] + t[1] + t[2]).x >= 0.0;
            t.map(|p| project(p, front))
        })
        .collect()
}

impl TriMesh {
    fn into_parts_no_uv(self) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let (p, f, _) = self.into_parts();
        (p, f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{Topology, per_vertex_normals};

    #[test]
    fn icosphere_counts_closed_and_outward() {
        for level in 0..3 {
            let m = icosphere(level);
            let n = 4usize.pow(level);
            assert_eq!(m.num_vertices(), 10 * n + 2);
            assert_eq!(m.num_faces(), 20 * n);
            let t = Topology::of(m.num_vertices(), m.faces());
            assert!(t.is_closed() && t.is_manifold());
            assert_eq!(t.euler_characteristic, 2);
            for (p, n) in m.positions().iter().zip(per_vertex_normals(&m)) {
                assert!((p.length() - 1.0).abs() < 1e-6);
                assert!(p.dot(n) > 0.9, "normal must point outward");
            }
        }
    }
}
