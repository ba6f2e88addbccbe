//! Spatial queries against brute force, and the triangle kernels on constructed cases.

use glam::Vec3;
use hc_geom::spatial::{
    ClosestPoint, MeshIndex, Neighbor, PointIndex, TrackedNearest, closest_point_on_triangle,
    point_triangle_dist2, ray_triangle_intersect,
};
use hc_geom::{GeomError, TriMesh};
use proptest::prelude::*;

// ---------------------------------------------------------------- helpers

fn v(x: f32, y: f32, z: f32) -> Vec3 {
    Vec3::new(x, y, z)
}

fn vec3_in(lo: f32, hi: f32) -> impl Strategy<Value = Vec3> {
    (lo..hi, lo..hi, lo..hi).prop_map(|(x, y, z)| v(x, y, z))
}

/// Points on a coarse grid, so clouds have exact duplicates and distance ties.
fn grid_vec3() -> impl Strategy<Value = Vec3> {
    (-4i32..=4, -4i32..=4, -4i32..=4).prop_map(|(x, y, z)| v(x as f32, y as f32, z as f32) * 0.25)
}

fn close(a: f32, b: f32, tol: f32) -> bool {
    (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
}

fn reconstruct(bary: [f32; 3], [a, b, c]: [Vec3; 3]) -> Vec3 {
    bary[0] * a + bary[1] * b + bary[2] * c
}

fn assert_valid_bary(bary: [f32; 3]) {
    let sum: f32 = bary.iter().sum();
    assert!((sum - 1.0).abs() < 1e-5, "bary {bary:?} sums to {sum}");
    assert!(
        bary.iter().all(|w| *w >= -1e-6 && *w <= 1.0 + 1e-6),
        "bary {bary:?}"
    );
}

fn brute_nearest(points: &[Vec3], q: Vec3) -> f32 {
    points
        .iter()
        .map(|p| (*p - q).length_squared())
        .fold(f32::INFINITY, f32::min)
}

/// A soup of independent triangles as a mesh (3 fresh vertices per face).
fn soup(tris: &[[Vec3; 3]]) -> TriMesh {
    let positions = tris.iter().flatten().copied().collect();
    let faces = (0..tris.len() as u32)
        .map(|f| [3 * f, 3 * f + 1, 3 * f + 2])
        .collect();
    TriMesh::new(positions, faces, None).unwrap()
}

/// A connected height-field mesh: an `n × n` vertex grid over [0, 1]² with heights `h`.
fn height_field(n: usize, h: &[f32]) -> TriMesh {
    let mut positions = Vec::with_capacity(n * n);
    for j in 0..n {
        for i in 0..n {
            let (x, y) = (i as f32 / (n - 1) as f32, j as f32 / (n - 1) as f32);
            positions.push(v(x, y, h[(j * n + i) % h.len()]));
        }
    }
    let mut faces = Vec::new();
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let k = (j * n + i) as u32;
            let n = n as u32;
            faces.push([k, k + 1, k + n + 1]);
            faces.push([k, k + n + 1, k + n]);
        }
    }
    TriMesh::new(positions, faces, None).unwrap()
}

/// A closed UV sphere of radius `r` with `rings × segments` quads.
fn uv_sphere(r: f32, rings: usize, segments: usize) -> TriMesh {
    let mut positions = vec![v(0.0, 0.0, r)];
    for i in 1..rings {
        let theta = std::f32::consts::PI * i as f32 / rings as f32;
        for j in 0..segments {
            let phi = std::f32::consts::TAU * j as f32 / segments as f32;
            positions.push(
                r * v(
                    theta.sin() * phi.cos(),
                    theta.sin() * phi.sin(),
                    theta.cos(),
                ),
            );
        }
    }
    positions.push(v(0.0, 0.0, -r));
    let south = positions.len() as u32 - 1;
    let ring = |i: usize, j: usize| (1 + (i - 1) * segments + j % segments) as u32;
    let mut faces = Vec::new();
    for j in 0..segments {
        faces.push([0, ring(1, j), ring(1, j + 1)]);
        faces.push([south, ring(rings - 1, j + 1), ring(rings - 1, j)]);
    }
    for i in 1..rings - 1 {
        for j in 0..segments {
            let (a, b, c, d) = (
                ring(i, j),
                ring(i, j + 1),
                ring(i + 1, j + 1),
                ring(i + 1, j),
            );
            faces.push([a, d, c]);
            faces.push([a, c, b]);
        }
    }
    TriMesh::new(positions, faces, None).unwrap()
}

fn brute_closest(mesh: &TriMesh, q: Vec3) -> f32 {
    (0..mesh.num_faces())
        .map(|f| {
            let [a, b, c] = mesh.triangle(f);
            point_triangle_dist2(q, a, b, c)
        })
        .fold(f32::INFINITY, f32::min)
}

/// First hit by brute force: smallest t over all faces, with that face.
fn brute_raycast(mesh: &TriMesh, o: Vec3, d: Vec3, t_max: f32) -> Option<(f32, u32)> {
    let mut best: Option<(f32, u32)> = None;
    for f in 0..mesh.num_faces() {
        let [a, b, c] = mesh.triangle(f);
        if let Some((t, _)) = ray_triangle_intersect(o, d, a, b, c, 0.0, t_max)
            && t < t_max
            && best.is_none_or(|(bt, _)| t < bt)
        {
            best = Some((t, f as u32));
        }
    }
    best
}

fn check_closest(mesh: &TriMesh, q: Vec3, cp: &ClosestPoint) {
    let brute = brute_closest(mesh, q);
    assert!(
        close(cp.dist2, brute, 1e-5),
        "q {q:?}: index {} vs brute {brute}",
        cp.dist2
    );
    let tri = mesh.triangle(cp.face as usize);
    assert_valid_bary(cp.bary);
    assert!((reconstruct(cp.bary, tri) - cp.point).length() < 1e-5);
    assert!(close((cp.point - q).length_squared(), cp.dist2, 1e-6));
}

// ---------------------------------------------------------------- closest point on a triangle

#[test]
fn closest_point_each_voronoi_region() {
    let (a, b, c) = (v(0.0, 0.0, 0.0), v(2.0, 0.0, 0.0), v(0.0, 2.0, 0.0));
    // (query, expected point, expected barycentrics)
    let cases = [
        (v(-1.0, -1.0, 0.5), a, [1.0, 0.0, 0.0]), // vertex a
        (v(3.0, -0.5, -1.0), b, [0.0, 1.0, 0.0]), // vertex b
        (v(-0.2, 3.0, 2.0), c, [0.0, 0.0, 1.0]),  // vertex c
        (v(0.5, -1.0, 0.3), v(0.5, 0.0, 0.0), [0.75, 0.25, 0.0]), // edge ab
        (v(-2.0, 1.5, -0.7), v(0.0, 1.5, 0.0), [0.25, 0.0, 0.75]), // edge ac
        (v(1.5, 1.5, 4.0), v(1.0, 1.0, 0.0), [0.0, 0.5, 0.5]), // edge bc
        (v(0.5, 0.25, -3.0), v(0.5, 0.25, 0.0), [0.625, 0.25, 0.125]), // interior
    ];
    for (p, want, want_bary) in cases {
        let (q, bary) = closest_point_on_triangle(p, a, b, c);
        assert!(
            (q - want).length() < 1e-6,
            "p {p:?}: got {q:?}, want {want:?}"
        );
        for (g, w) in bary.iter().zip(want_bary) {
            assert!(
                (g - w).abs() < 1e-6,
                "p {p:?}: bary {bary:?}, want {want_bary:?}"
            );
        }
        assert!((reconstruct(bary, [a, b, c]) - q).length() < 1e-6);
    }
}

#[test]
fn closest_point_on_degenerate_triangles_is_finite_and_right() {
    let p = v(0.3, 0.8, -0.4);
    let (a, b) = (v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0));
    // Point triangle: the point itself.
    let (q, bary) = closest_point_on_triangle(p, a, a, a);
    assert_eq!(q, a);
    assert_valid_bary(bary);
    // Two equal corners and collinear corners: the closest point on segment ab.
    let want = v(0.3, 0.0, 0.0);
    for (x, y, z) in [
        (a, a, b),
        (a, b, b),
        (b, a, a),
        (a, v(0.5, 0.0, 0.0), b),
        (a, b, v(0.5, 0.0, 0.0)),
    ] {
        let (q, bary) = closest_point_on_triangle(p, x, y, z);
        assert!(
            q.is_finite() && bary.iter().all(|w| w.is_finite()),
            "{x:?} {y:?} {z:?}"
        );
        assert!((q - want).length() < 1e-6, "{x:?} {y:?} {z:?}: {q:?}");
        assert_valid_bary(bary);
        assert!((reconstruct(bary, [x, y, z]) - q).length() < 1e-6);
    }
    // Beyond the end of a collinear triangle: its far corner.
    let (q, _) = closest_point_on_triangle(v(5.0, 1.0, 0.0), a, v(0.5, 0.0, 0.0), b);
    assert!((q - b).length() < 1e-6);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// The answer lies on the triangle and no point of a dense barycentric grid on it
    /// (corners and edges included) is closer.
    #[test]
    fn closest_point_beats_a_dense_grid(
        a in vec3_in(-1.0, 1.0), b in vec3_in(-1.0, 1.0), c in vec3_in(-1.0, 1.0),
        p in vec3_in(-2.0, 2.0),
    ) {
        let (q, bary) = closest_point_on_triangle(p, a, b, c);
        assert_valid_bary(bary);
        prop_assert!((reconstruct(bary, [a, b, c]) - q).length() < 1e-5);
        let d = (q - p).length();
        let n = 40;
        for i in 0..=n {
            for j in 0..=n - i {
                let (wb, wc) = (i as f32 / n as f32, j as f32 / n as f32);
                let x = (1.0 - wb - wc) * a + wb * b + wc * c;
                prop_assert!((x - p).length() >= d - 1e-5, "grid point {x:?} closer than {q:?}");
            }
        }
    }
}

// ---------------------------------------------------------------- ray–triangle

#[test]
fn ray_triangle_known_answers() {
    let (a, b, c) = (v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, 1.0, 0.0));
    let (t, bary) =
        ray_triangle_intersect(v(0.25, 0.5, 2.0), v(0.0, 0.0, -2.0), a, b, c, 0.0, 10.0)
            .expect("hit");
    assert!((t - 1.0).abs() < 1e-6);
    assert!(
        (bary[0] - 0.25).abs() < 1e-6
            && (bary[1] - 0.25).abs() < 1e-6
            && (bary[2] - 0.5).abs() < 1e-6
    );
    // From behind: both sides count.
    assert!(ray_triangle_intersect(v(0.2, 0.2, -1.0), Vec3::Z, a, b, c, 0.0, 10.0).is_some());
    // Outside, parallel, behind the origin, beyond t_max, degenerate triangle.
    assert!(ray_triangle_intersect(v(0.8, 0.8, 1.0), -Vec3::Z, a, b, c, 0.0, 10.0).is_none());
    assert!(ray_triangle_intersect(v(0.2, 0.2, 1.0), Vec3::X, a, b, c, 0.0, 10.0).is_none());
    assert!(ray_triangle_intersect(v(0.2, 0.2, 1.0), Vec3::Z, a, b, c, 0.0, 10.0).is_none());
    assert!(ray_triangle_intersect(v(0.2, 0.2, 5.0), -Vec3::Z, a, b, c, 0.0, 4.0).is_none());
    assert!(ray_triangle_intersect(v(0.2, 0.0, 1.0), -Vec3::Z, a, b, b, 0.0, 10.0).is_none());
}

// ---------------------------------------------------------------- PointIndex

#[test]
fn point_index_rejects_empty_and_non_finite() {
    assert!(matches!(
        PointIndex::build(&[]),
        Err(GeomError::InvalidArgument(_))
    ));
    let bad = [v(0.0, 0.0, 0.0), v(f32::NAN, 0.0, 0.0)];
    let err = PointIndex::build(&bad).unwrap_err();
    assert!(
        matches!(err, GeomError::InvalidArgument(ref m) if m.contains("point 1")),
        "{err}"
    );
    assert!(PointIndex::build(&[v(f32::INFINITY, 0.0, 0.0)]).is_err());
}

#[test]
fn point_index_small_known_answers() {
    let pts = [
        v(0.0, 0.0, 0.0),
        v(1.0, 0.0, 0.0),
        v(0.0, 2.0, 0.0),
        v(0.0, 0.0, 3.0),
    ];
    let idx = PointIndex::build(&pts).unwrap();
    assert_eq!(idx.len(), 4);
    assert_eq!(idx.points(), &pts);
    assert_eq!(
        idx.nearest(v(0.9, 0.1, 0.0)),
        Neighbor {
            index: 1,
            dist2: (v(0.9, 0.1, 0.0) - pts[1]).length_squared()
        }
    );
    let knn: Vec<u32> = idx
        .knn(v(0.0, 0.0, 0.0), 3)
        .iter()
        .map(|n| n.index)
        .collect();
    assert_eq!(knn, vec![0, 1, 2]);
    assert_eq!(idx.knn(Vec3::ZERO, 10).len(), 4);
    assert!(idx.knn(Vec3::ZERO, 0).is_empty());
    assert_eq!(idx.nearest(v(f32::NAN, 0.0, 0.0)).index, u32::MAX);
    // A single point.
    let one = PointIndex::build(&[v(1.0, 1.0, 1.0)]).unwrap();
    assert_eq!(one.nearest(v(-5.0, 3.0, 2.0)).index, 0);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// nearest, nearest_batch and knn equal brute force on random clouds (with duplicate
    /// points and distance ties from the grid).
    #[test]
    fn point_index_matches_brute_force(
        cloud in prop_oneof![
            prop::collection::vec(vec3_in(-1.0, 1.0), 1..400),
            prop::collection::vec(grid_vec3(), 1..400),
        ],
        queries in prop::collection::vec(prop_oneof![vec3_in(-1.5, 1.5), grid_vec3()], 1..40),
        k in 1usize..12,
    ) {
        let idx = PointIndex::build(&cloud).unwrap();
        let batch = idx.nearest_batch(&queries);
        prop_assert_eq!(batch.len(), queries.len());
        for (q, nb) in queries.iter().zip(&batch) {
            let brute = brute_nearest(&cloud, *q);
            prop_assert_eq!(*nb, idx.nearest(*q));
            prop_assert!(close(nb.dist2, brute, 1e-6), "q {:?}: {} vs {}", q, nb.dist2, brute);
            prop_assert!(close((cloud[nb.index as usize] - *q).length_squared(), nb.dist2, 0.0));

            let knn = idx.knn(*q, k);
            let mut all: Vec<f32> = cloud.iter().map(|p| (*p - *q).length_squared()).collect();
            all.sort_by(f32::total_cmp);
            prop_assert_eq!(knn.len(), k.min(cloud.len()));
            let mut seen = std::collections::HashSet::new();
            for (i, n) in knn.iter().enumerate() {
                prop_assert!(seen.insert(n.index), "duplicate index {}", n.index);
                prop_assert!(close(n.dist2, all[i], 1e-6), "rank {}: {} vs {}", i, n.dist2, all[i]);
                if i > 0 { prop_assert!(knn[i - 1].dist2 <= n.dist2); }
            }
        }
    }
}

/// A pseudo-random unit-cube jitter of `v` by up to `amp` per axis (deterministic).
fn jitter(v: Vec3, i: usize, amp: f32) -> Vec3 {
    let h = |k: usize| {
        let x = ((i * 3 + k) as f32 * 12.9898).sin() * 43_758.547;
        (x - x.floor()) * 2.0 - 1.0
    };
    v + Vec3::new(h(0), h(1), h(2)) * amp
}

/// What a warm query must return for `q` against `cloud`: the nearest distance whenever it
/// is below the cutoff, otherwise any point beyond `cutoff · (1 + 1e-5)`.
fn check_warm(cloud: &[Vec3], q: Vec3, nb: Neighbor, cutoff2: Option<f32>) -> Result<(), String> {
    let brute = brute_nearest(cloud, q);
    let own = (cloud[nb.index as usize] - q).length_squared();
    if own != nb.dist2 {
        return Err(format!("dist2 {} is not the point's own {}", nb.dist2, own));
    }
    match cutoff2 {
        Some(c) if brute >= c => {
            if !close(nb.dist2, brute, 1e-6) && nb.dist2 <= c * (1.0 + 1e-5) {
                return Err(format!(
                    "beyond the cutoff {c}: got {} (nearest {brute})",
                    nb.dist2
                ));
            }
        }
        _ => {
            // Up to ties within rounding (kiddo ranks by its own rounding).
            if !close(nb.dist2, brute, 1e-6) {
                return Err(format!("q {q:?}: {} vs nearest {brute}", nb.dist2));
            }
        }
    }
    Ok(())
}

#[test]
fn point_index_warm_known_answers() {
    let pts = [v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, 2.0, 0.0)];
    let idx = PointIndex::build(&pts).unwrap();
    let q = v(0.9, 0.1, 0.0);
    // A bad hint (far point), a right one, none, and one out of range: all exact.
    for hint in [2, 1, u32::MAX, 7] {
        assert_eq!(
            idx.nearest_warm(q, hint, None),
            idx.nearest(q),
            "hint {hint}"
        );
    }
    // The nearest (d² 0.02) is within the cutoff whatever the hint.
    assert_eq!(idx.nearest_warm(q, 2, Some(0.5)).index, 1);
    // Nothing within 0.01: the hint (farther) stands in; without a usable hint, the
    // nearest point.
    assert_eq!(idx.nearest_warm(q, 2, Some(0.01)).index, 2);
    assert_eq!(idx.nearest_warm(q, u32::MAX, Some(0.01)).index, 1);
    // The hint is the query itself (r² = 0).
    assert_eq!(idx.nearest_warm(pts[2], 2, Some(1.0)).dist2, 0.0);
    assert_eq!(
        idx.nearest_warm(v(f32::NAN, 0.0, 0.0), 0, None).index,
        u32::MAX
    );
    assert!(matches!(
        idx.nearest_batch_warm(&[q, q], &[0], None),
        Err(GeomError::ShapeMismatch(_))
    ));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Warm-started queries equal brute force for any hints (random, stale, none) and
    /// cutoffs, on random and tie-heavy grid clouds.
    #[test]
    fn point_index_warm_matches_brute_force(
        cloud in prop_oneof![
            prop::collection::vec(vec3_in(-1.0, 1.0), 1..400),
            prop::collection::vec(grid_vec3(), 1..400),
        ],
        queries in prop::collection::vec(
            (prop_oneof![vec3_in(-1.5, 1.5), grid_vec3()], any::<u32>()), 1..40),
        cutoff2 in prop_oneof![Just(None), (0.0f32..0.5).prop_map(Some)],
    ) {
        let idx = PointIndex::build(&cloud).unwrap();
        let n = cloud.len() as u32;
        let qs: Vec<Vec3> = queries.iter().map(|(q, _)| *q).collect();
        // Hints: a third out of range ("none"), the rest any index.
        let hints: Vec<u32> = queries
            .iter()
            .map(|(_, h)| if h % 3 == 0 { u32::MAX } else { h % n })
            .collect();
        let batch = idx.nearest_batch_warm(&qs, &hints, cutoff2).unwrap();
        prop_assert_eq!(batch.len(), qs.len());
        for ((q, h), nb) in qs.iter().zip(&hints).zip(&batch) {
            prop_assert_eq!(*nb, idx.nearest_warm(*q, *h, cutoff2));
            if let Err(e) = check_warm(&cloud, *q, *nb, cutoff2) {
                prop_assert!(false, "{}", e);
            }
        }
    }

    /// The optimisation pattern: both the cloud and the queries move a little between
    /// iterations; the previous answers warm-start the next search (cloud re-indexed).
    #[test]
    fn point_index_warm_follows_moving_points(
        cloud in prop::collection::vec(vec3_in(-1.0, 1.0), 20..400),
        qs in prop::collection::vec(vec3_in(-1.2, 1.2), 1..60),
        amp in 0.0f32..0.2,
        cutoff2 in prop_oneof![Just(None), (0.001f32..0.1).prop_map(Some)],
    ) {
        let (mut cloud, mut qs) = (cloud, qs);
        let mut hints = vec![u32::MAX; qs.len()];
        for step in 0..4 {
            let idx = PointIndex::build(&cloud).unwrap();
            let got = idx.nearest_batch_warm(&qs, &hints, cutoff2).unwrap();
            for (q, nb) in qs.iter().zip(&got) {
                if let Err(e) = check_warm(&cloud, *q, *nb, cutoff2) {
                    prop_assert!(false, "step {}: {}", step, e);
                }
            }
            hints = got.iter().map(|nb| nb.index).collect();
            cloud = cloud.iter().enumerate().map(|(i, p)| jitter(*p, i + step * 1000, amp)).collect();
            qs = qs.iter().enumerate().map(|(i, q)| jitter(*q, i + step * 7777, amp)).collect();
        }
    }
}

// ---------------------------------------------------------------- MeshIndex

#[test]
fn mesh_index_rejects_mesh_without_faces() {
    let m = TriMesh::new(vec![Vec3::ZERO, Vec3::X], vec![], None).unwrap();
    assert!(matches!(
        MeshIndex::build(&m),
        Err(GeomError::InvalidMesh(_))
    ));
}

#[test]
fn mesh_index_sphere_known_answers() {
    let sphere = uv_sphere(1.0, 24, 48);
    let idx = MeshIndex::build(&sphere).unwrap();
    assert_eq!(idx.num_faces(), sphere.num_faces());
    // Every vertex is its own closest point.
    for p in sphere.positions() {
        let cp = idx.closest_point(*p);
        assert!(cp.dist2 < 1e-10, "{p:?}: {}", cp.dist2);
    }
    // Rays from far outside toward the centre hit near radius 1, on the near side.
    for i in 0..50 {
        let dir = v(
            (i as f32 * 0.7).cos(),
            (i as f32 * 1.3).sin(),
            (i as f32 * 0.37).cos(),
        )
        .normalize();
        let o = 5.0 * dir;
        let hit = idx
            .raycast(o, -dir, f32::INFINITY)
            .expect("ray toward the centre hits");
        assert!((hit.t - 4.0).abs() < 0.02, "t {}", hit.t);
        assert!((hit.point - (o - hit.t * dir)).length() < 1e-5);
        let tri = sphere.triangle(hit.face as usize);
        assert_valid_bary(hit.bary);
        assert!((reconstruct(hit.bary, tri) - hit.point).length() < 1e-5);
        // From the centre outward: one hit at ~1; nothing beyond t_max = 0.5.
        assert!((idx.raycast(Vec3::ZERO, dir, 10.0).unwrap().t - 1.0).abs() < 0.02);
        assert!(idx.raycast(Vec3::ZERO, dir, 0.5).is_none());
        // Pointing away from the sphere: no hit.
        assert!(idx.raycast(o, dir, f32::INFINITY).is_none());
    }
    // Closest point of a far query lies along its direction, at radius ~1.
    let cp = idx.closest_point(v(0.0, 3.0, 0.1));
    assert!((cp.point.length() - 1.0).abs() < 0.01 && cp.point.y > 0.99);
    // Non-finite input.
    assert_eq!(idx.closest_point(v(f32::NAN, 0.0, 0.0)).face, u32::MAX);
    assert!(idx.raycast(Vec3::ZERO, Vec3::ZERO, 1.0).is_none());
    assert!(
        idx.raycast(v(f32::INFINITY, 0.0, 0.0), Vec3::X, 1.0)
            .is_none()
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// closest_point / closest_points equal brute force over all faces on random soups
    /// (overlapping, intersecting, slivers), with some degenerate triangles mixed in.
    #[test]
    fn closest_point_matches_brute_force_on_soups(
        tris in prop::collection::vec(
            prop_oneof![
                4 => (vec3_in(-1.0, 1.0), vec3_in(-0.3, 0.3), vec3_in(-0.3, 0.3))
                    .prop_map(|(a, db, dc)| [a, a + db, a + dc]),
                1 => (vec3_in(-1.0, 1.0), vec3_in(-0.3, 0.3), 0.0f32..1.0)
                    .prop_map(|(a, d, s)| [a, a + d, a + s * d]), // collinear
            ],
            1..80),
        queries in prop::collection::vec(vec3_in(-2.0, 2.0), 1..40),
    ) {
        // Collinear corners may coincide after rounding; TriMesh rejects only repeated
        // indices, which a soup never has.
        let mesh = soup(&tris);
        let idx = MeshIndex::build(&mesh).unwrap();
        let batch = idx.closest_points(&queries);
        for (q, cp) in queries.iter().zip(&batch) {
            prop_assert_eq!(*cp, idx.closest_point(*q));
            check_closest(&mesh, *q, cp);
        }
    }

    /// The same on connected random height fields (shared vertices and edges: ties).
    #[test]
    fn closest_point_matches_brute_force_on_meshes(
        n in 2usize..12,
        heights in prop::collection::vec(-0.3f32..0.3, 1..64),
        queries in prop::collection::vec(vec3_in(-0.5, 1.5), 1..40),
    ) {
        let mesh = height_field(n, &heights);
        let idx = MeshIndex::build(&mesh).unwrap();
        for q in &queries {
            check_closest(&mesh, *q, &idx.closest_point(*q));
        }
    }

    /// raycast / raycast_batch give the brute-force first hit on random soups and rays.
    #[test]
    fn raycast_matches_brute_force(
        tris in prop::collection::vec(
            (vec3_in(-1.0, 1.0), vec3_in(-0.5, 0.5), vec3_in(-0.5, 0.5))
                .prop_map(|(a, db, dc)| [a, a + db, a + dc]),
            1..80),
        rays in prop::collection::vec((vec3_in(-2.0, 2.0), vec3_in(-1.0, 1.0)), 1..60),
        t_max in prop_oneof![Just(f32::INFINITY), 0.5f32..4.0],
    ) {
        let mesh = soup(&tris);
        let idx = MeshIndex::build(&mesh).unwrap();
        // Aim half the rays at a triangle centroid so that hits are common.
        let rays: Vec<(Vec3, Vec3)> = rays
            .iter()
            .enumerate()
            .map(|(i, &(o, d))| {
                if i % 2 == 0 {
                    let [a, b, c] = tris[i % tris.len()];
                    (o, (a + b + c) / 3.0 - o)
                } else {
                    (o, d)
                }
            })
            .collect();
        let batch = idx.raycast_batch(&rays, t_max);
        for (&(o, d), hit) in rays.iter().zip(&batch) {
            prop_assert_eq!(*hit, idx.raycast(o, d, t_max));
            let brute = brute_raycast(&mesh, o, d, t_max);
            match (hit, brute) {
                (None, None) => {}
                (Some(h), Some((t, _))) => {
                    prop_assert_eq!(h.t, t, "ray {:?} {:?}", o, d);
                    let tri = mesh.triangle(h.face as usize);
                    assert_valid_bary(h.bary);
                    prop_assert!((reconstruct(h.bary, tri) - h.point).length() < 1e-4);
                    prop_assert!((o + h.t * d - h.point).length() < 1e-6);
                }
                (h, b) => prop_assert!(false, "ray {:?} {:?}: index {:?}, brute {:?}", o, d, h, b),
            }
        }
    }
}

// ---------------------------------------------------------------- real FLAME topology

fn load_flame() -> Option<TriMesh> {
    let dir = hc_geom::testdata::flame_dir_or_skip(env!("CARGO_MANIFEST_DIR"), "spatial FLAME")?;
    Some(hc_geom::io::read_obj(dir.join("flame_uv_mod.obj")).unwrap())
}

#[test]
fn flame_closest_points_and_rays_match_brute_force() {
    let Some(mesh) = load_flame() else { return };
    assert_eq!((mesh.num_vertices(), mesh.num_faces()), (5023, 9976));
    let idx = MeshIndex::build(&mesh).unwrap();
    let bb = mesh.bounding_box().unwrap();
    // Queries spread through (and a bit beyond) the head's box.
    let queries: Vec<Vec3> = (0..150)
        .map(|i| {
            let t = v(
                (i as f32 * 0.618).fract(),
                (i as f32 * 0.414).fract(),
                (i as f32 * 0.732).fract(),
            );
            bb.min - 0.1 * bb.size() + 1.2 * bb.size() * t
        })
        .collect();
    for (q, cp) in queries.iter().zip(idx.closest_points(&queries)) {
        check_closest(&mesh, *q, &cp);
    }
    // Rays from outside through the centre of the box.
    let centre = bb.center();
    for q in queries.iter().take(60) {
        let d = centre - *q;
        let hit = idx.raycast(*q, d, f32::INFINITY);
        let brute = brute_raycast(&mesh, *q, d, f32::INFINITY);
        assert_eq!(hit.map(|h| h.t), brute.map(|b| b.0), "ray from {q:?}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Over a sequence of calls in which the cloud and the queries drift (steps of up to
    /// `step`, on random or tied grid clouds), every tracked answer is a nearest point of
    /// the current cloud, as brute force finds; `within` finds every point in its ball.
    #[test]
    fn tracked_nearest_matches_brute_force_while_both_move(
        cloud in prop_oneof![
            prop::collection::vec(vec3_in(-1.0, 1.0), 1..300),
            prop::collection::vec(grid_vec3(), 1..300),
        ],
        queries in prop::collection::vec(prop_oneof![vec3_in(-1.5, 1.5), grid_vec3()], 1..60),
        step in prop_oneof![Just(0.0f32), 1e-4f32..1e-2, 1e-2f32..0.3],
        fixed_cloud in any::<bool>(),
        rebuild_fraction in prop_oneof![Just(0.0f32), Just(0.25), Just(1.0)],
    ) {
        let mut tracked = TrackedNearest::new(&cloud, queries.len())
            .unwrap()
            .with_rebuild_fraction(rebuild_fraction);
        let (mut points, mut qs) = (cloud.clone(), queries.clone());
        for call in 0..6 {
            let nearest = tracked.nearest(&points, &qs).unwrap();
            prop_assert_eq!(nearest.len(), qs.len());
            for (q, &i) in qs.iter().zip(&nearest) {
                let got = (points[i as usize] - *q).length_squared();
                let brute = brute_nearest(&points, *q);
                prop_assert!(close(got, brute, 1e-6), "call {}: {} vs nearest {}", call, got, brute);
            }
            if !fixed_cloud {
                points = points.iter().enumerate().map(|(i, p)| jitter(*p, i + 7 * call, step)).collect();
            }
            qs = qs.iter().enumerate().map(|(i, q)| jitter(*q, 1000 + i + 7 * call, step)).collect();
        }
        let stats = tracked.stats();
        prop_assert_eq!(stats.calls, 6);
        prop_assert_eq!(stats.certified + stats.searched, 6 * queries.len());
        prop_assert!(stats.snapshots <= stats.searched && stats.ball_searches <= stats.searched);
        if fixed_cloud {
            prop_assert_eq!(stats.rebuilds, 1);
        }
        let index = PointIndex::build(&cloud).unwrap();
        let (q, r2) = (queries[0], 0.1f32);
        let mut inside = index.within(q, r2);
        inside.sort_unstable();
        let want: Vec<u32> = (0..cloud.len() as u32)
            .filter(|&i| (cloud[i as usize] - q).length_squared() <= r2)
            .collect();
        for i in &want {
            prop_assert!(inside.binary_search(i).is_ok(), "point {} missing from the ball", i);
        }
    }
}

#[test]
fn tracked_nearest_certifies_small_motions_and_refuses_other_lengths() {
    let cloud: Vec<Vec3> = (0..1000).map(|i| jitter(Vec3::ZERO, i, 1.0)).collect();
    let queries: Vec<Vec3> = (0..500)
        .map(|i| jitter(Vec3::ZERO, 5000 + i, 1.2))
        .collect();
    let mut tracked = TrackedNearest::new(&cloud, queries.len()).unwrap();
    tracked.nearest(&cloud, &queries).unwrap();
    let nudged: Vec<Vec3> = cloud.iter().map(|p| *p + Vec3::splat(1e-6)).collect();
    let again = tracked.nearest(&nudged, &queries).unwrap();
    let cold = PointIndex::build(&nudged).unwrap().nearest_batch(&queries);
    assert!(again.iter().zip(&cold).all(|(a, c)| *a == c.index));
    let stats = tracked.stats();
    // The first call searches everything; a nudge of 1e-6 certifies nearly every answer.
    assert!(stats.snapshots < 510 && stats.certified > 490, "{stats:?}");
    assert_eq!(stats.rebuilds, 1, "{stats:?}");
    assert!(matches!(
        tracked.nearest(&cloud[1..], &queries),
        Err(GeomError::ShapeMismatch(_))
    ));
    assert!(matches!(
        tracked.nearest(&cloud, &queries[1..]),
        Err(GeomError::ShapeMismatch(_))
    ));
    let mut bad = nudged.clone();
    bad[3] = Vec3::NAN;
    assert!(tracked.nearest(&bad, &queries).is_err());
}
