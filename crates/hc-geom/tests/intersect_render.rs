//! Triangle–triangle intersection, the BVH self-intersection check against brute force,
//! and the orthographic preview renderer.

use glam::Vec3;
use hc_geom::TriMesh;
use hc_geom::mesh::primitives::icosphere;
use hc_geom::render::{OrthoView, render_shaded, render_shaded_views};
use hc_geom::spatial::{faces_intersect, self_intersections, triangles_intersect};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

#[test]
fn crossing_and_separate_triangles() {
    let a = [
        Vec3::new(-1.0, 0.0, 0.0),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
    ];
    // Pierces a's interior along z.
    let b = [
        Vec3::new(0.0, 0.3, -1.0),
        Vec3::new(0.0, 0.3, 1.0),
        Vec3::new(0.2, 0.5, 1.0),
    ];
    assert!(triangles_intersect(a, b) && triangles_intersect(b, a));
    // The same triangle moved away.
    let c = b.map(|p| p + Vec3::new(3.0, 0.0, 0.0));
    assert!(!triangles_intersect(a, c));
    // Parallel planes.
    let d = a.map(|p| p + Vec3::new(0.0, 0.0, 0.01));
    assert!(!triangles_intersect(a, d));
}

#[test]
fn closed_sphere_has_none_and_dents_through_it_are_found() {
    let s = icosphere(3);
    assert!(self_intersections(&s).unwrap().is_empty());
    // Push vertex 0 through the sphere to the far side: its fan now crosses the surface.
    let mut p = s.positions().to_vec();
    p[0] = -1.3 * p[0];
    let dented = s.with_positions(p).unwrap();
    let pairs = self_intersections(&dented).unwrap();
    assert!(!pairs.is_empty());
    assert!(pairs.iter().all(|&[a, b]| a < b));
}

fn union(a: &TriMesh, b: &TriMesh) -> TriMesh {
    let mut p = a.positions().to_vec();
    p.extend_from_slice(b.positions());
    let o = a.num_vertices() as u32;
    let mut f = a.faces().to_vec();
    f.extend(b.faces().iter().map(|t| t.map(|i| i + o)));
    TriMesh::new(p, f, None).unwrap()
}

#[test]
fn bvh_check_equals_brute_force() {
    let s = icosphere(2);
    let moved = s.map_positions(|p| p + Vec3::new(1.2, 0.3, 0.0)).unwrap();
    let far = s.map_positions(|p| p + Vec3::new(3.0, 0.0, 0.0)).unwrap();
    assert!(self_intersections(&union(&s, &far)).unwrap().is_empty());
    // Random triangle soups and two overlapping spheres.
    let mut rng = StdRng::seed_from_u64(3);
    let mut meshes = vec![union(&s, &moved)];
    for _ in 0..3 {
        let p: Vec<Vec3> = (0..120)
            .map(|_| {
                Vec3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                )
            })
            .collect();
        let f: Vec<[u32; 3]> = (0..40).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
        let p: Vec<Vec3> = p
            .chunks(3)
            .flat_map(|t| {
                let c = (t[0] + t[1] + t[2]) / 3.0;
                t.iter()
                    .map(move |q| c + 0.3 * (*q - c))
                    .collect::<Vec<_>>()
            })
            .collect();
        meshes.push(TriMesh::new(p, f, None).unwrap());
    }
    for m in &meshes {
        let mut brute = Vec::new();
        for a in 0..m.num_faces() {
            for b in a + 1..m.num_faces() {
                if faces_intersect(m, a, b) {
                    brute.push([a as u32, b as u32]);
                }
            }
        }
        let fast = self_intersections(m).unwrap();
        assert!(!brute.is_empty());
        assert_eq!(fast, brute);
    }
}

#[test]
fn renders_a_shaded_disk() {
    let s = icosphere(3);
    let im = render_shaded(&s, &OrthoView::looking(-Vec3::Z, 64)).unwrap();
    assert_eq!(
        (im.width, im.height, im.channels, im.bit_depth),
        (64, 64, 1, 8)
    );
    let at = |x: u32, y: u32| im.data[(y * 64 + x) as usize];
    assert_eq!(at(0, 0), 255, "background");
    assert!(
        at(32, 32) < 255 && at(32, 32) > 150,
        "lit centre {}",
        at(32, 32)
    );
    // The lower rim is darker than the centre (grazing light from above the camera).
    assert!(at(32, 46) < at(32, 32), "lower rim {}", at(32, 46));
    let two = render_shaded_views(
        &s,
        &[
            OrthoView::looking(-Vec3::Z, 32),
            OrthoView::looking(Vec3::X, 48),
        ],
    )
    .unwrap();
    assert_eq!((two.width, two.height), (80, 48));
    assert!(
        render_shaded(&s, &OrthoView::looking(Vec3::Y, 16)).is_err(),
        "up parallel to view"
    );
}
