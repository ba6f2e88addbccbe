//! Planted corruptions are removed and counted exactly; clean meshes pass unchanged;
//! point-cloud normals match analytic ones; random soups come out edge-manifold.

use glam::{Vec2, Vec3};
use proptest::prelude::*;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use super::*;
use crate::mesh::primitives::{icosahedron, icosphere};
use crate::mesh::{is_edge_manifold, unique_edges};

fn zeroed(report: &CleanupReport) -> CleanupReport {
    CleanupReport {
        input_vertices: report.input_vertices,
        input_faces: report.input_faces,
        output_vertices: report.output_vertices,
        output_faces: report.output_faces,
        ..CleanupReport::default()
    }
}

#[test]
fn a_clean_mesh_passes_through_unchanged() {
    let m = icosphere(2);
    let uvs: Vec<[Vec2; 3]> = (0..m.num_faces())
        .map(|f| [Vec2::splat(f as f32 / 400.0), Vec2::X, Vec2::Y])
        .collect();
    let m = m.with_corner_uvs(Some(uvs)).unwrap();
    let p = prepare_soup(
        m.positions(),
        m.faces(),
        m.corner_uvs(),
        &ScanCleanup::default(),
    )
    .unwrap();
    assert_eq!(p.mesh, m);
    assert_eq!(p.report, zeroed(&p.report));
    assert_eq!(
        p.vertex_map,
        (0..m.num_vertices() as u32).map(Some).collect::<Vec<_>>()
    );
    let (same, report) = prepare_scan(&m, &ScanCleanup::default()).unwrap();
    assert_eq!((same, report), (m, p.report));
}

/// Every corruption planted in one icosphere: the output is the icosphere again and each
/// count is exact.
#[test]
fn planted_corruptions_are_removed_and_counted() {
    let clean = icosphere(2);
    let (mut p, mut f) = (clean.positions().to_vec(), clean.faces().to_vec());
    let (v, nf) = (p.len() as u32, f.len());
    let diag = 2.0 * 3f32.sqrt();
    // An exact copy of vertex 0 and a copy of vertex 1 moved by 1e-8·d, both taken by faces.
    p.push(p[0]);
    p.push(p[1] + Vec3::X * 1e-8 * diag);
    let (dup0, dup1) = (v, v + 1);
    let mut used0 = 0;
    for face in f.iter_mut() {
        for c in face.iter_mut() {
            if *c == 0 && used0 < 2 {
                *c = dup0;
                used0 += 1;
            } else if *c == 1 {
                *c = dup1;
            }
        }
    }
    assert_eq!(used0, 2);
    // Five isolated vertices.
    for k in 0..5 {
        p.push(Vec3::splat(3.0 + k as f32));
    }
    // A face repeating a vertex; a zero-area face through an edge's midpoint.
    let [a, b] = unique_edges(clean.faces())[10];
    f.push([a, a, b]);
    p.push(0.5 * (p[a as usize] + p[b as usize]));
    let mid = p.len() as u32 - 1;
    f.push([a, mid, b]);
    // Two duplicates of existing faces, one reversed.
    f.push(f[3]);
    let [x, y, z] = f[4];
    f.push([z, y, x]);
    // A small fin on an edge (a third face), slightly outside the sphere.
    let [c, d] = unique_edges(clean.faces())[40];
    p.push(0.5 * (p[c as usize] + p[d as usize]) * 1.02);
    f.push([c, d, p.len() as u32 - 1]);
    // A flying pixel: a face reaching far out.
    let e = unique_edges(clean.faces())[70];
    p.push(p[e[0] as usize] * 5.0);
    f.push([e[1], e[0], p.len() as u32 - 1]);
    // One face reversed.
    f[7].swap(1, 2);
    // A floater: a tiny icosahedron away from the head.
    let floater = icosahedron();
    let base = p.len() as u32;
    p.extend(
        floater
            .positions()
            .iter()
            .map(|q| *q * 0.005 + Vec3::X * 1.5),
    );
    f.extend(floater.faces().iter().map(|t| t.map(|i| i + base)));

    let out = prepare_soup(&p, &f, None, &ScanCleanup::default()).unwrap();
    let r = &out.report;
    assert_eq!((r.merged_exact_vertices, r.merged_close_vertices), (1, 1));
    assert_eq!(r.isolated_vertices, 5);
    assert_eq!((r.repeated_index_faces, r.zero_area_faces), (1, 1));
    assert_eq!(r.duplicate_faces, 2);
    assert_eq!(r.non_manifold_faces, 1);
    assert_eq!(r.long_edge_faces, 1);
    assert_eq!((r.flipped_faces, r.unorientable_faces), (1, 0));
    assert_eq!((r.small_components, r.small_component_faces), (1, 20));
    // Orphaned: the midpoint, the fin's tip, the flying pixel, the floater's 12.
    assert_eq!(r.orphaned_vertices, 3 + 12);
    assert_eq!((r.input_faces, r.output_faces), (f.len(), nf));
    assert_eq!(out.mesh, clean);
    assert_eq!(out.vertex_map[dup0 as usize], Some(0));
    assert_eq!(out.vertex_map[dup1 as usize], Some(1));
    assert_eq!(out.vertex_map[v as usize + 2], None);
}

#[test]
fn steps_switched_off_keep_what_they_would_remove() {
    let clean = icosphere(1);
    let mut p = clean.positions().to_vec();
    p.push(Vec3::splat(4.0));
    let opts = ScanCleanup {
        drop_isolated_vertices: false,
        ..ScanCleanup::default()
    };
    let out = prepare_soup(&p, clean.faces(), None, &opts).unwrap();
    assert_eq!(out.mesh.num_vertices(), p.len());
    let none = prepare_soup(&p, clean.faces(), None, &ScanCleanup::none()).unwrap();
    assert_eq!(none.mesh.positions(), &p[..]);
    assert_eq!(none.report, zeroed(&none.report));
}

#[test]
fn hostile_inputs_are_typed_errors() {
    let o = ScanCleanup::default();
    let tri = [[0u32, 1, 2]];
    let p = [Vec3::ZERO, Vec3::X, Vec3::Y];
    let nan = [Vec3::ZERO, Vec3::new(f32::NAN, 0.0, 0.0), Vec3::Y];
    let cases: Vec<(Result<PreparedScan>, &str)> = vec![
        (prepare_soup(&[], &[], None, &o), "no vertices"),
        (prepare_soup(&nan, &tri, None, &o), "vertex 1"),
        (
            prepare_soup(&p, &[[0, 1, 7]], None, &o),
            "references vertex 7",
        ),
        (prepare_soup(&p, &tri, Some(&[]), &o), "UV"),
        (prepare_points(&nan, None, &o), "vertex 1"),
        (prepare_points(&p, Some(&[Vec3::Z]), &o), "normals"),
        (
            prepare_soup(
                &p,
                &tri,
                None,
                &ScanCleanup {
                    merge_tolerance: f32::NAN,
                    ..o.clone()
                },
            ),
            "merge_tolerance",
        ),
        (
            prepare_points(
                &p,
                None,
                &ScanCleanup {
                    normal_neighbors: 1 << 20,
                    ..o.clone()
                },
            ),
            "normal_neighbors",
        ),
    ];
    for (result, needle) in cases {
        let e = result.expect_err(needle).to_string();
        assert!(e.contains(needle) && !e.contains('\n'), "{needle}: {e}");
    }
}

/// `n` seeded points uniform on the unit sphere.
fn sphere_points(n: usize, seed: u64) -> Vec<Vec3> {
    let mut rng = StdRng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let z: f32 = rng.random_range(-1.0..1.0);
            let phi: f32 = rng.random_range(0.0..std::f32::consts::TAU);
            let r = (1.0 - z * z).sqrt();
            Vec3::new(r * phi.cos(), r * phi.sin(), z)
        })
        .collect()
}

#[test]
fn point_normals_match_sphere_and_ellipsoid_normals() {
    let axes = Vec3::new(1.0, 0.7, 0.5);
    for (name, scale) in [("sphere", Vec3::ONE), ("ellipsoid", axes)] {
        let points: Vec<Vec3> = sphere_points(4000, 3).iter().map(|p| *p * scale).collect();
        // Outlier removal off: on a random sample it trims the sparsest few points.
        let opts = ScanCleanup {
            drop_outlier_points: false,
            ..ScanCleanup::default()
        };
        let out = prepare_points(&points, None, &opts).unwrap();
        assert!(out.report.estimated_normals);
        assert_eq!(
            out.mesh.num_vertices(),
            points.len(),
            "{name}: nothing to remove"
        );
        let (mut aligned, mut outward) = (0, 0);
        for (p, n) in out.mesh.positions().iter().zip(&out.normals) {
            let truth = (*p / (scale * scale)).normalize();
            aligned += usize::from(n.dot(truth).abs() > 0.99);
            outward += usize::from(n.dot(truth) > 0.0);
        }
        let frac = |k: usize| k as f64 / points.len() as f64;
        println!(
            "{name}: |cos| > 0.99 for {:.4}, outward {:.4}",
            frac(aligned),
            frac(outward)
        );
        assert!(frac(aligned) > 0.99, "{name}: {}", frac(aligned));
        assert!(frac(outward) > 0.99, "{name}: {}", frac(outward));
    }
}

#[test]
fn planted_outliers_and_duplicates_leave_a_point_cloud() {
    let mut points = sphere_points(2000, 5);
    let far = sphere_points(20, 6);
    let mut rng = StdRng::seed_from_u64(7);
    points.extend(far.iter().map(|d| *d * rng.random_range(2.0..4.0)));
    points.push(points[10]);
    let normals: Vec<Vec3> = points.iter().map(|p| p.normalize()).collect();
    let out = prepare_points(&points, Some(&normals), &ScanCleanup::default()).unwrap();
    assert_eq!(out.report.outlier_points, 20);
    assert_eq!(out.report.merged_exact_vertices, 1);
    assert!(!out.report.estimated_normals);
    assert!(
        out.mesh.positions() == &points[..2000],
        "the inliers, in order"
    );
    assert!(out.normals == normals[..2000], "their normals");
    assert_eq!(out.vertex_map[2020], Some(10));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// Random soups (on a coarse grid, so that duplicates, collinear and coincident
    /// vertices occur) come out edge-manifold and consistently oriented, with every
    /// vertex referenced and every face one of the input's.
    #[test]
    fn output_is_edge_manifold(
        grid in prop::collection::vec((0u8..4, 0u8..4, 0u8..3), 3..30),
        picks in prop::collection::vec((0usize..1000, 0usize..1000, 0usize..1000), 0..60),
    ) {
        let p: Vec<Vec3> = grid.iter().map(|&(x, y, z)| Vec3::new(x as f32, y as f32, z as f32)).collect();
        let n = p.len();
        let f: Vec<[u32; 3]> = picks.iter().map(|&(a, b, c)| [(a % n) as u32, (b % n) as u32, (c % n) as u32]).collect();
        let out = prepare_soup(&p, &f, None, &ScanCleanup::default()).unwrap();
        let faces = out.mesh.faces();
        prop_assert!(is_edge_manifold(faces));
        let mut used = vec![false; out.mesh.num_vertices()];
        for t in faces { for &v in t { used[v as usize] = true; } }
        prop_assert!(f.is_empty() || used.iter().all(|u| *u));
        let key = |t: [Vec3; 3]| { let mut k = t.map(|q| q.to_array().map(f32::to_bits)); k.sort(); k };
        let inputs: std::collections::HashSet<_> = f.iter().map(|t| key(t.map(|v| p[v as usize]))).collect();
        for t in 0..faces.len() {
            prop_assert!(inputs.contains(&key(out.mesh.triangle(t))));
        }
        prop_assert_eq!(out.report.output_faces, faces.len());
    }
}
