//! Area-weighted surface sampling: reproducibility, placement, weighting, uniformity.

use glam::Vec3;
use hc_geom::mesh::face_normals;
use hc_geom::sampling::sample_surface;
use hc_geom::{GeomError, TriMesh};
use proptest::prelude::*;

fn v(x: f32, y: f32, z: f32) -> Vec3 {
    Vec3::new(x, y, z)
}

/// Two disjoint triangles with areas 1/2 and 3/2 (ratio 1:3), not coplanar.
fn two_triangles() -> TriMesh {
    TriMesh::new(
        vec![
            v(0.0, 0.0, 0.0),
            v(1.0, 0.0, 0.0),
            v(0.0, 1.0, 0.0),
            v(5.0, 0.0, 0.0),
            v(5.0, 3.0, 0.0),
            v(5.0, 0.0, 1.0),
        ],
        vec![[0, 1, 2], [3, 4, 5]],
        None,
    )
    .unwrap()
}

/// |observed − expected| within 5 binomial standard deviations.
fn assert_binomial(count: usize, n: usize, p: f64, what: &str) {
    let mean = n as f64 * p;
    let sd = (n as f64 * p * (1.0 - p)).sqrt();
    assert!(
        (count as f64 - mean).abs() <= 5.0 * sd,
        "{what}: {count} of {n}, expected {mean:.1} ± {sd:.1}"
    );
}

fn check_on_faces(mesh: &TriMesh, s: &hc_geom::sampling::SurfaceSamples) {
    let normals = face_normals(mesh);
    for i in 0..s.len() {
        let f = s.face_ids[i] as usize;
        let [a, b, c] = mesh.triangle(f);
        let w = s.bary[i];
        assert!(w.iter().all(|x| (0.0..=1.0).contains(x)), "bary {w:?}");
        assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-5, "bary {w:?}");
        let p = w[0] * a + w[1] * b + w[2] * c;
        assert!(
            (p - s.points[i]).length() < 1e-5,
            "sample {i} is not on face {f}"
        );
        assert_eq!(s.normals[i], normals[f]);
    }
}

#[test]
fn same_seed_same_samples_other_seed_other_samples() {
    let m = two_triangles();
    let a = sample_surface(&m, 500, 7).unwrap();
    let b = sample_surface(&m, 500, 7).unwrap();
    let c = sample_surface(&m, 500, 8).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.len(), 500);
    assert_ne!(a.points, c.points);
    // A prefix property: asking for fewer samples gives the first ones.
    assert_eq!(sample_surface(&m, 100, 7).unwrap().points, a.points[..100]);
    assert!(sample_surface(&m, 0, 7).unwrap().is_empty());
}

#[test]
fn faces_are_weighted_by_area() {
    let m = two_triangles();
    let n = 40_000;
    let s = sample_surface(&m, n, 1).unwrap();
    check_on_faces(&m, &s);
    let on_small = s.face_ids.iter().filter(|&&f| f == 0).count();
    assert_binomial(on_small, n, 0.25, "samples on the 1/4-area face");
}

#[test]
fn samples_are_uniform_inside_a_triangle() {
    let m = TriMesh::new(
        vec![v(0.0, 0.0, 0.0), v(2.0, 0.0, 0.0), v(0.0, 1.0, 0.0)],
        vec![[0, 1, 2]],
        None,
    )
    .unwrap();
    let n = 40_000;
    let s = sample_surface(&m, n, 3).unwrap();
    check_on_faces(&m, &s);
    // The corner sub-triangle where wa > 1/2 has 1/4 of the area, and so do the three
    // others of the midpoint subdivision; the central one is where all w < 1/2.
    for k in 0..3 {
        let count = s.bary.iter().filter(|w| w[k] > 0.5).count();
        assert_binomial(count, n, 0.25, &format!("corner sub-triangle {k}"));
    }
    let central = s.bary.iter().filter(|w| w.iter().all(|x| *x < 0.5)).count();
    assert_binomial(central, n, 0.25, "central sub-triangle");
    // The mean is the centroid (each coordinate's sd over n samples ≪ 0.01).
    let mean = s.points.iter().copied().sum::<Vec3>() / n as f32;
    assert!(
        (mean - v(2.0 / 3.0, 1.0 / 3.0, 0.0)).length() < 0.01,
        "{mean:?}"
    );
}

#[test]
fn degenerate_faces_are_never_sampled() {
    // Face 1 is collinear (zero area).
    let m = TriMesh::new(
        vec![
            v(0.0, 0.0, 0.0),
            v(1.0, 0.0, 0.0),
            v(0.0, 1.0, 0.0),
            v(2.0, 0.0, 0.0),
        ],
        vec![[0, 1, 2], [0, 1, 3]],
        None,
    )
    .unwrap();
    let s = sample_surface(&m, 2000, 5).unwrap();
    assert!(s.face_ids.iter().all(|&f| f == 0));
}

#[test]
fn errors_on_meshes_without_area() {
    let no_faces = TriMesh::new(vec![Vec3::ZERO], vec![], None).unwrap();
    assert!(matches!(
        sample_surface(&no_faces, 10, 0),
        Err(GeomError::InvalidMesh(_))
    ));
    let flat = TriMesh::new(
        vec![v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(2.0, 0.0, 0.0)],
        vec![[0, 1, 2]],
        None,
    )
    .unwrap();
    assert!(matches!(
        sample_surface(&flat, 10, 0),
        Err(GeomError::InvalidMesh(_))
    ));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// On random soups every sample lies on its face with that face's normal.
    #[test]
    fn samples_lie_on_their_faces(
        tris in prop::collection::vec(
            prop::array::uniform3((-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0)), 1..30),
        seed in any::<u64>(),
    ) {
        let positions: Vec<Vec3> = tris.iter().flatten().map(|&(x, y, z)| v(x, y, z)).collect();
        let faces = (0..tris.len() as u32).map(|f| [3 * f, 3 * f + 1, 3 * f + 2]).collect();
        let m = TriMesh::new(positions, faces, None).unwrap();
        let s = sample_surface(&m, 300, seed).unwrap();
        check_on_faces(&m, &s);
    }
}

#[test]
fn flame_samples_lie_on_the_surface_by_area() {
    let Some(dir) =
        hc_geom::testdata::flame_dir_or_skip(env!("CARGO_MANIFEST_DIR"), "sampling FLAME")
    else {
        return;
    };
    let m = hc_geom::io::read_obj(dir.join("flame_uv_mod.obj")).unwrap();
    let n = 50_000;
    let s = sample_surface(&m, n, 11).unwrap();
    check_on_faces(&m, &s);
    // Area weighting on real data: the faces making up the larger half of the area get
    // their share of samples.
    let areas = hc_geom::mesh::face_areas(&m);
    let total: f64 = areas.iter().map(|&a| a as f64).sum();
    let mut order: Vec<usize> = (0..areas.len()).collect();
    order.sort_by(|&a, &b| areas[b].total_cmp(&areas[a]));
    let mut big = vec![false; areas.len()];
    let mut acc = 0.0;
    for &f in &order {
        if acc >= 0.5 * total {
            break;
        }
        big[f] = true;
        acc += areas[f] as f64;
    }
    let count = s.face_ids.iter().filter(|&&f| big[f as usize]).count();
    assert_binomial(count, n, acc / total, "samples on the largest faces");
}
