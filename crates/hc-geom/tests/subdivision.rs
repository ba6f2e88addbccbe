//! Modified Butterfly subdivision: counts, interpolation, topology, UVs, affine reproduction
//! and invariance, convergence, the operator (CPU and burn graph), regions, adaptive mode,
//! argument errors — on constructed meshes and, when present, the FLAME reference data.

use std::path::Path;

use glam::{Mat3, Vec2, Vec3};
use hc_geom::mesh::{Topology, VertexRegions, is_edge_manifold, unique_edges, vertex_one_rings};
use hc_geom::subdiv::{
    MAX_UNIFORM_LEVELS, Subdivision, SubdivisionParams, TensorOperator, butterfly_adaptive,
    butterfly_uniform, subdivide,
};
use hc_geom::{GeomError, TriMesh};
use proptest::prelude::*;

// ---------------------------------------------------------------------------------------
// Constructed meshes
// ---------------------------------------------------------------------------------------

fn octahedron() -> TriMesh {
    let p = vec![Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z];
    let f = vec![
        [0, 2, 4],
        [2, 1, 4],
        [1, 3, 4],
        [3, 0, 4],
        [2, 0, 5],
        [1, 2, 5],
        [3, 1, 5],
        [0, 3, 5],
    ];
    TriMesh::new(p, f, None).unwrap()
}

/// Unit icosahedron (all 12 vertices of valence 5), outward faces.
fn icosahedron() -> TriMesh {
    hc_geom::mesh::primitives::icosahedron()
}

/// Unit cube, two triangles per side, with one UV island per side (a seam on every cube
/// edge: the corner UVs of neighbouring faces differ).
fn cube() -> TriMesh {
    let p: Vec<Vec3> = (0..8)
        .map(|i| Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32))
        .collect();
    // Quads counter-clockwise from outside.
    let quads = [
        [0, 2, 3, 1], // z = 0
        [4, 5, 7, 6], // z = 1
        [0, 1, 5, 4], // y = 0
        [2, 6, 7, 3], // y = 1
        [0, 4, 6, 2], // x = 0
        [1, 3, 7, 5], // x = 1
    ];
    let mut f = Vec::new();
    let mut uv = Vec::new();
    for (s, q) in quads.iter().enumerate() {
        let o = Vec2::new(s as f32 * 0.16, 0.1);
        let c = [
            o,
            o + Vec2::new(0.15, 0.0),
            o + Vec2::new(0.15, 0.15),
            o + Vec2::new(0.0, 0.15),
        ];
        f.push([q[0], q[1], q[2]]);
        uv.push([c[0], c[1], c[2]]);
        f.push([q[0], q[2], q[3]]);
        uv.push([c[0], c[2], c[3]]);
    }
    TriMesh::new(p, f, Some(uv)).unwrap()
}

/// A regular planar grid of `n × n` quads in the plane through `origin` spanned by `u, v`,
/// each quad cut along the same diagonal so interior vertices have valence 6. UV = grid
/// coordinates / n.
fn grid(n: usize, origin: Vec3, u: Vec3, v: Vec3) -> TriMesh {
    let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
    let mut p = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            p.push(origin + u * i as f32 + v * j as f32);
        }
    }
    let uvof = |i: usize, j: usize| Vec2::new(i as f32, j as f32) / n as f32;
    let (mut f, mut uv) = (Vec::new(), Vec::new());
    for j in 0..n {
        for i in 0..n {
            f.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            uv.push([uvof(i, j), uvof(i + 1, j), uvof(i + 1, j + 1)]);
            f.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            uv.push([uvof(i, j), uvof(i + 1, j + 1), uvof(i, j + 1)]);
        }
    }
    TriMesh::new(p, f, Some(uv)).unwrap()
}

fn flat_grid(n: usize) -> TriMesh {
    grid(n, Vec3::ZERO, Vec3::X, Vec3::Y)
}

/// Icosahedron with every vertex projected to the unit sphere after one uniform level, a
/// smooth closed mesh with valence-5 and valence-6 vertices.
fn sphere() -> TriMesh {
    let s = butterfly_uniform(&icosahedron(), 1).unwrap().mesh;
    s.map_positions(|p| p.normalize()).unwrap()
}

fn closed_meshes() -> Vec<(&'static str, TriMesh)> {
    vec![
        ("octahedron", octahedron()),
        ("icosahedron", icosahedron()),
        ("cube", cube()),
    ]
}

fn all_meshes() -> Vec<(&'static str, TriMesh)> {
    let mut m = closed_meshes();
    m.push(("grid", flat_grid(5)));
    let mut open = octahedron().into_parts();
    open.1.remove(0);
    m.push((
        "open octahedron",
        TriMesh::new(open.0, open.1, None).unwrap(),
    ));
    m
}

/// `Σ_f a · (b × c) / 6`: positive for a closed mesh with outward faces.
fn signed_volume(m: &TriMesh) -> f32 {
    (0..m.num_faces())
        .map(|f| {
            let [a, b, c] = m.triangle(f);
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

fn max_edge_length(m: &TriMesh) -> f32 {
    let p = m.positions();
    unique_edges(m.faces())
        .iter()
        .map(|&[a, b]| p[a as usize].distance(p[b as usize]))
        .fold(0.0, f32::max)
}

fn assert_close(a: &[Vec3], b: &[Vec3], tol: f32, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    let worst = a
        .iter()
        .zip(b)
        .map(|(x, y)| x.distance(*y))
        .fold(0.0, f32::max);
    assert!(worst <= tol, "{what}: worst difference {worst} > {tol}");
}

// ---------------------------------------------------------------------------------------
// FLAME reference data (optional)
// ---------------------------------------------------------------------------------------

/// The FLAME template with its face-corner UVs (OBJ `f v/vt/vn`).
fn load_obj_with_uvs(path: &Path) -> TriMesh {
    hc_geom::io::read_obj(path).unwrap()
}

/// A binary little-endian PLY with `float x, y, z` vertices (nothing else) and
/// `list uchar int` faces, as trimesh writes `sample_flame.ply`.
fn load_binary_ply(path: &Path) -> TriMesh {
    let bytes = std::fs::read(path).unwrap();
    let end = b"end_header\n";
    let h = bytes.windows(end.len()).position(|w| w == end).unwrap() + end.len();
    let header = std::str::from_utf8(&bytes[..h]).unwrap();
    assert!(header.contains("binary_little_endian"));
    let count = |el: &str| -> usize {
        header
            .lines()
            .find_map(|l| l.strip_prefix(&format!("element {el} ")))
            .unwrap()
            .trim()
            .parse()
            .unwrap()
    };
    let (nv, nf) = (count("vertex"), count("face"));
    let f32at = |o: usize| f32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
    let u32at = |o: usize| u32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
    let p: Vec<Vec3> = (0..nv)
        .map(|i| {
            Vec3::new(
                f32at(h + 12 * i),
                f32at(h + 12 * i + 4),
                f32at(h + 12 * i + 8),
            )
        })
        .collect();
    let mut o = h + 12 * nv;
    let mut f = Vec::with_capacity(nf);
    for _ in 0..nf {
        assert_eq!(bytes[o], 3);
        f.push([u32at(o + 1), u32at(o + 5), u32at(o + 9)]);
        o += 13;
    }
    TriMesh::new(p, f, None).unwrap()
}

fn flame_template(test: &str) -> Option<TriMesh> {
    let dir = hc_geom::testdata::flame_dir_or_skip(env!("CARGO_MANIFEST_DIR"), test)?;
    Some(load_obj_with_uvs(&dir.join("flame_uv_mod.obj")))
}

/// `sample_flame.ply` (NPHM scale = 4 × FLAME metres) in working units (× 120 FLAME).
fn flame_sample_working_units(test: &str) -> Option<TriMesh> {
    let dir = hc_geom::testdata::flame_dir_or_skip(env!("CARGO_MANIFEST_DIR"), test)?;
    let m = load_binary_ply(&dir.join("sample_flame.ply"));
    Some(m.map_positions(|p| p * 30.0).unwrap())
}

// ---------------------------------------------------------------------------------------
// Shared checks
// ---------------------------------------------------------------------------------------

/// Level-1 invariants: V + E vertices, 4F faces, input vertices unchanged, topology kept,
/// operator reproduces the positions.
fn check_level_one(name: &str, m: &TriMesh) -> Subdivision {
    let s = butterfly_uniform(m, 1).unwrap();
    let e = unique_edges(m.faces()).len();
    assert_eq!(s.mesh.num_vertices(), m.num_vertices() + e, "{name}: V + E");
    assert_eq!(s.mesh.num_faces(), 4 * m.num_faces(), "{name}: 4F");
    assert_eq!(
        &s.mesh.positions()[..m.num_vertices()],
        m.positions(),
        "{name}: interpolating"
    );
    check_topology_kept(name, m, &s.mesh);
    let again = s.operator.apply(m.positions()).unwrap();
    assert_close(&again, s.mesh.positions(), 1e-5, name);
    s
}

fn check_topology_kept(name: &str, coarse: &TriMesh, fine: &TriMesh) {
    let (a, b) = (
        Topology::of(coarse.num_vertices(), coarse.faces()),
        Topology::of(fine.num_vertices(), fine.faces()),
    );
    assert!(
        b.edge_manifold && b.vertex_manifold,
        "{name}: fine mesh is not manifold"
    );
    assert_eq!(a.is_closed(), b.is_closed(), "{name}: closedness");
    assert_eq!(a.boundary_loops, b.boundary_loops, "{name}: boundary loops");
    assert_eq!(
        a.euler_characteristic, b.euler_characteristic,
        "{name}: Euler characteristic"
    );
}

/// Every corner of every fine face has the UV of its coarse corner (input vertices) or the
/// midpoint of its parent edge's two corner UVs in the same coarse face (new vertices).
/// Only valid for one step (parents index the coarse mesh).
fn check_corner_uv_midpoints(name: &str, coarse: &TriMesh, s: &Subdivision) {
    let cu = coarse.corner_uvs().unwrap();
    let fu = s.mesh.corner_uvs().unwrap();
    let step = &s.operator.steps()[0];
    let first = step.first_new as usize;
    let corner_uv = |cf: usize, v: u32| -> Vec2 {
        let k = coarse.faces()[cf].iter().position(|&x| x == v).unwrap();
        cu[cf][k]
    };
    for (f, face) in s.mesh.faces().iter().enumerate() {
        let cf = s.face_parent[f] as usize;
        for k in 0..3 {
            let v = face[k];
            let expect = if (v as usize) < first {
                corner_uv(cf, v)
            } else {
                let [a, b] = step.parents[v as usize - first];
                (corner_uv(cf, a) + corner_uv(cf, b)) * 0.5
            };
            assert!(
                (fu[f][k] - expect).length() < 1e-7,
                "{name}: face {f} corner {k}: {:?} vs {expect:?}",
                fu[f][k]
            );
        }
    }
}

// ---------------------------------------------------------------------------------------
// Tests on constructed meshes
// ---------------------------------------------------------------------------------------

#[test]
fn level_one_counts_interpolation_and_topology() {
    for (name, m) in all_meshes() {
        check_level_one(name, &m);
    }
}

#[test]
fn levels_compose_counts_and_keep_every_coarser_level() {
    for (name, m) in all_meshes() {
        let mut prev = m.clone();
        for levels in 1..=MAX_UNIFORM_LEVELS {
            let s = butterfly_uniform(&m, levels).unwrap();
            let e = unique_edges(prev.faces()).len();
            assert_eq!(
                s.mesh.num_vertices(),
                prev.num_vertices() + e,
                "{name} L{levels}"
            );
            assert_eq!(s.mesh.num_faces(), 4 * prev.num_faces(), "{name} L{levels}");
            // A level's vertices are the previous level's, unchanged, then the new ones.
            assert_eq!(&s.mesh.positions()[..prev.num_vertices()], prev.positions());
            check_topology_kept(name, &m, &s.mesh);
            let again = s.operator.apply(m.positions()).unwrap();
            assert_close(&again, s.mesh.positions(), 1e-5, name);
            prev = s.mesh;
        }
    }
}

#[test]
fn closed_meshes_keep_outward_orientation() {
    for (name, m) in closed_meshes() {
        let v0 = signed_volume(&m);
        assert!(v0 > 0.0);
        for levels in 1..=3 {
            let v = signed_volume(&butterfly_uniform(&m, levels).unwrap().mesh);
            println!("{name}: level {levels} volume {v:.4} (coarse {v0:.4})");
            assert!(v > 0.0, "{name} level {levels}: signed volume {v}");
        }
    }
}

#[test]
fn new_corner_uvs_are_parent_corner_midpoints_across_seams() {
    check_corner_uv_midpoints("cube", &cube(), &butterfly_uniform(&cube(), 1).unwrap());
    let g = flat_grid(4);
    check_corner_uv_midpoints("grid", &g, &butterfly_uniform(&g, 1).unwrap());
    // Adaptive: only some edges split, 1-, 2- and 3-split faces all occur.
    let warped = g
        .map_positions(|p| Vec3::new(p.x * (1.0 + 0.3 * p.y), p.y, 0.0))
        .unwrap();
    let s = butterfly_adaptive(&warped, 1.3, 1).unwrap();
    assert!(s.mesh.num_vertices() > g.num_vertices());
    assert!(s.mesh.num_faces() < 4 * g.num_faces());
    check_corner_uv_midpoints("adaptive grid", &warped, &s);
    // A cube seam: the two faces on each cube edge give the shared new vertex different UVs.
    let s = butterfly_uniform(&cube(), 1).unwrap();
    let uvs = s.mesh.corner_uvs().unwrap();
    let first = 8u32;
    let mut seen = std::collections::HashMap::<u32, Vec2>::new();
    let mut differing = 0;
    for (f, face) in s.mesh.faces().iter().enumerate() {
        for k in 0..3 {
            if face[k] >= first {
                if let Some(&u) = seen.get(&face[k]) {
                    differing += usize::from((u - uvs[f][k]).length() > 1e-3);
                } else {
                    seen.insert(face[k], uvs[f][k]);
                }
            }
        }
    }
    assert!(differing > 0, "seam UVs were averaged across faces");
}

#[test]
fn planar_mesh_stays_planar() {
    let (u, v) = (Vec3::new(1.0, 0.2, 0.5), Vec3::new(-0.3, 1.0, 0.4));
    let n = u.cross(v).normalize();
    let origin = Vec3::new(0.5, -1.0, 2.0);
    let g = grid(6, origin, u, v);
    let warped = g
        .map_positions(|p| {
            let d = p - origin;
            origin + d + u * (0.1 * (d.dot(v)).sin())
        })
        .unwrap();
    for (name, s) in [
        ("uniform", butterfly_uniform(&g, 3).unwrap()),
        ("uniform warped", butterfly_uniform(&warped, 2).unwrap()),
        (
            "adaptive warped",
            butterfly_adaptive(&warped, 0.9, 3).unwrap(),
        ),
    ] {
        let off = s
            .mesh
            .positions()
            .iter()
            .map(|p| (p - origin).dot(n).abs())
            .fold(0.0, f32::max);
        assert!(off < 1e-5, "{name}: {off} off the plane");
    }
}

#[test]
fn regular_interior_edges_reproduce_linear_functions() {
    let g = flat_grid(6);
    // Level 1 on a regular grid: every interior edge (regular stencil, or the ghost Butterfly
    // next to the boundary) gives exactly the edge midpoint.
    let s = butterfly_uniform(&g, 1).unwrap();
    let (edges, inc) = hc_geom::mesh::edge_faces(g.faces());
    let p = g.positions();
    let first = g.num_vertices();
    for (e, (&[a, b], inc)) in edges.iter().zip(&inc).enumerate() {
        let mid = (p[a as usize] + p[b as usize]) * 0.5;
        let got = s.mesh.positions()[first + e];
        if inc.len() == 2 {
            assert!(
                got.distance(mid) < 1e-6,
                "interior edge {a}-{b}: {got} vs {mid}"
            );
        }
    }
    // A linear field through the operator, two levels: reproduced at every new vertex whose
    // parent edge has two interior valence-6 endpoints — away from the grid's corners, where
    // the boundary 4-point rule sees a bent polygon at level 1, so the level-1 samples there
    // are no longer on the dyadic lattice.
    let s = butterfly_uniform(&g, 2).unwrap();
    let field = |q: Vec3| [2.0 * q.x - 0.5 * q.y + 1.0, -q.x + 3.0 * q.y - 2.0];
    let coarse: Vec<f32> = p.iter().flat_map(|&q| field(q)).collect();
    let fine = s.operator.apply_channels(&coarse, 2).unwrap();
    let lvl1 = butterfly_uniform(&g, 1).unwrap().mesh;
    let rings = vertex_one_rings(lvl1.num_vertices(), lvl1.faces());
    let on_boundary: std::collections::HashSet<u32> = hc_geom::mesh::boundary_loops(lvl1.faces())
        .into_iter()
        .flatten()
        .collect();
    let corners = [
        Vec3::ZERO,
        6.0 * Vec3::X,
        6.0 * Vec3::Y,
        Vec3::new(6.0, 6.0, 0.0),
    ];
    let lp = lvl1.positions();
    let regular = |v: u32| {
        rings[v as usize].len() == 6
            && !on_boundary.contains(&v)
            && corners.iter().all(|c| c.distance(lp[v as usize]) > 2.0)
    };
    let step = &s.operator.steps()[1];
    let mut checked = 0;
    for (k, &[a, b]) in step.parents.iter().enumerate() {
        if regular(a) && regular(b) {
            let i = step.first_new as usize + k;
            let mid = (lp[a as usize] + lp[b as usize]) * 0.5;
            let expect = field(mid);
            let got = [fine[2 * i], fine[2 * i + 1]];
            assert!(
                (got[0] - expect[0]).abs() < 1e-5 && (got[1] - expect[1]).abs() < 1e-5,
                "edge {a}-{b}: {got:?} vs {expect:?}"
            );
            assert!(s.mesh.positions()[i].distance(mid) < 1e-5);
            checked += 1;
        }
    }
    assert!(checked > 100, "only {checked} regular edges");
}

fn mesh_strategy() -> impl Strategy<Value = (Mat3, Vec3)> {
    (
        prop::array::uniform9(-2.0f32..2.0),
        prop::array::uniform3(-5.0f32..5.0),
    )
        .prop_map(|(m, t)| (Mat3::from_cols_array(&m), Vec3::from_array(t)))
        .prop_filter("well-conditioned", |(m, _)| m.determinant().abs() > 0.2)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, failure_persistence: None, ..ProptestConfig::default() })]

    /// Subdivide-then-transform equals transform-then-subdivide for random affine maps
    /// (every stencil's weights sum to one), on a closed irregular mesh and an open one.
    #[test]
    fn uniform_subdivision_commutes_with_affine_maps((a, t) in mesh_strategy()) {
        let map = |p: Vec3| a * p + t;
        let mut open = octahedron().into_parts();
        open.1.remove(3);
        let open = TriMesh::new(open.0, open.1, None).unwrap();
        for m in [icosahedron(), cube(), open, flat_grid(3)] {
            let fine = butterfly_uniform(&m, 2).unwrap().mesh;
            let moved = butterfly_uniform(&m.map_positions(map).unwrap(), 2).unwrap().mesh;
            let expect: Vec<Vec3> = fine.positions().iter().map(|&p| map(p)).collect();
            let worst = moved.positions().iter().zip(&expect).map(|(x, y)| x.distance(*y)).fold(0.0, f32::max);
            prop_assert!(worst < 1e-4 * (1.0 + t.length() + a.abs().to_cols_array().iter().sum::<f32>()), "worst {worst}");
        }
    }
}

#[test]
fn detail_shrinks_geometrically_on_a_smooth_closed_mesh() {
    let m = sphere();
    let s = butterfly_uniform(&m, 3).unwrap();
    let p = s.mesh.positions();
    let mut details = Vec::new();
    for step in s.operator.steps() {
        let d: Vec<f32> = step
            .parents
            .iter()
            .enumerate()
            .map(|(k, &[a, b])| {
                let mid = (p[a as usize] + p[b as usize]) * 0.5;
                p[step.first_new as usize + k].distance(mid)
            })
            .collect();
        let max = d.iter().copied().fold(0.0, f32::max);
        let mean = d.iter().sum::<f32>() / d.len() as f32;
        details.push((max, mean));
    }
    for l in 1..details.len() {
        let (rmax, rmean) = (
            details[l].0 / details[l - 1].0,
            details[l].1 / details[l - 1].1,
        );
        println!(
            "level {} -> {}: max detail {:.3e} -> {:.3e} (ratio {rmax:.3}), mean ratio {rmean:.3}",
            l,
            l + 1,
            details[l - 1].0,
            details[l].0
        );
        assert!(rmax < 0.5 && rmean < 0.5, "detail ratio {rmax} / {rmean}");
    }
}

#[test]
fn operator_resubdivides_deformed_meshes_and_attributes() {
    for (name, m) in all_meshes() {
        let s = butterfly_uniform(&m, 2).unwrap();
        let deformed = m
            .map_positions(|p| p + Vec3::new((3.0 * p.y).sin(), 0.2 * p.x * p.z, p.x.cos()) * 0.3)
            .unwrap();
        let direct = butterfly_uniform(&deformed, 2).unwrap().mesh;
        let via_op = s.operator.apply(deformed.positions()).unwrap();
        assert_close(&via_op, direct.positions(), 1e-5, name);
        let flat: Vec<f32> = deformed
            .positions()
            .iter()
            .flat_map(|p| p.to_array())
            .collect();
        let ch = s.operator.apply_channels(&flat, 3).unwrap();
        let ch: Vec<Vec3> = ch.chunks_exact(3).map(Vec3::from_slice).collect();
        assert_close(&ch, &via_op, 1e-6, name);
        for i in 0..s.operator.num_fine() {
            let sum: f32 = s.operator.row(i).1.iter().sum();
            assert!((sum - 1.0).abs() < 1e-5, "{name}: row {i} sums to {sum}");
        }
    }
    let s = butterfly_uniform(&octahedron(), 1).unwrap();
    assert!(matches!(
        s.operator.apply(&[Vec3::ZERO; 5]),
        Err(GeomError::ShapeMismatch(_))
    ));
    assert!(s.operator.apply_channels(&[0.0; 12], 3).is_err());
    assert!(s.operator.apply_channels(&[0.0; 13], 2).is_err());
}

#[test]
fn tensor_operator_matches_apply_and_its_gradient_is_the_transpose() {
    use burn::tensor::{DType, Tensor};
    use hc_geom::tensor::{points_to_tensor, tensor_to_f32, tensor_to_points};
    let m = icosahedron()
        .map_positions(|p| p * Vec3::new(1.0, 0.7, 1.3))
        .unwrap();
    let s = butterfly_uniform(&m, 2).unwrap();
    let dev = hc_geom::backend::cpu_autodiff();
    let x = points_to_tensor(m.positions(), &dev, DType::F32).require_grad();
    let y = s.operator.apply_tensor(x.clone()).unwrap();
    assert_eq!(y.dims(), [s.operator.num_fine(), 3]);
    let cpu = s.operator.apply(m.positions()).unwrap();
    assert_close(
        &tensor_to_points(y.clone()).unwrap(),
        &cpu,
        1e-5,
        "apply_tensor",
    );
    // L = Σ r ⊙ y  ⇒  ∂L/∂x = Sᵀ r.
    let r: Vec<Vec3> = (0..s.operator.num_fine())
        .map(|i| Vec3::new((i as f32).sin(), 1.0, (0.3 * i as f32).cos()))
        .collect();
    let rt = points_to_tensor(&r, &dev, DType::F32);
    let grads = (y * rt).sum().backward();
    let g = tensor_to_f32(x.grad(&grads).unwrap()).unwrap();
    let mut expect = vec![Vec3::ZERO; m.num_vertices()];
    for (i, ri) in r.iter().enumerate() {
        let (c, w) = s.operator.row(i);
        for (&c, &w) in c.iter().zip(w) {
            expect[c as usize] += *ri * w;
        }
    }
    let g: Vec<Vec3> = g.chunks_exact(3).map(Vec3::from_slice).collect();
    assert_close(&g, &expect, 1e-4, "gradient");
    // A prepared operator over several channels.
    let op = TensorOperator::new(&s.operator, &dev, DType::F32);
    let two = Tensor::<2>::cat(
        vec![points_to_tensor(m.positions(), &dev, DType::F32).slice([0..m.num_vertices(), 0..2])],
        1,
    );
    let out = tensor_to_f32(op.apply(two).unwrap()).unwrap();
    for (i, p) in cpu.iter().enumerate() {
        assert!((out[2 * i] - p.x).abs() < 1e-5 && (out[2 * i + 1] - p.y).abs() < 1e-5);
    }
    assert!(
        op.apply(points_to_tensor(&[Vec3::ZERO; 3], &dev, DType::F32))
            .is_err()
    );
}

#[test]
fn regions_grow_only_along_edges_inside_them() {
    let m = octahedron();
    let s = butterfly_uniform(&m, 2).unwrap();
    let regions = VertexRegions::new(
        [
            ("top face".to_string(), vec![0, 2, 4]),
            ("all".to_string(), (0..6).collect()),
            ("pair".to_string(), vec![0, 1]), // not an edge: nothing new joins
        ],
        6,
    )
    .unwrap();
    let fine = s.operator.carry_regions(&regions).unwrap();
    // Face (0, 2, 4) refined twice: 15 vertices (a triangle of side 4).
    assert_eq!(fine.get("top face").unwrap().len(), 15);
    assert_eq!(fine.get("all").unwrap().len(), s.mesh.num_vertices());
    assert_eq!(fine.get("pair").unwrap(), &[0, 1]);
    let bad = VertexRegions::new([("x".to_string(), vec![7])], 8).unwrap();
    assert!(matches!(
        s.operator.carry_regions(&bad),
        Err(GeomError::ShapeMismatch(_))
    ));
}

#[test]
fn adaptive_with_a_tiny_threshold_is_uniform_and_a_huge_one_is_identity() {
    for (name, m) in all_meshes() {
        let a = butterfly_adaptive(&m, 1e-6, 2).unwrap();
        let u = butterfly_uniform(&m, 2).unwrap();
        assert_eq!(a.mesh.faces(), u.mesh.faces(), "{name}");
        assert_eq!(a.mesh.positions(), u.mesh.positions(), "{name}");
        let id = butterfly_adaptive(&m, 1e6, 3).unwrap();
        assert_eq!(id.mesh, m, "{name}");
        assert_eq!(id.operator.num_fine(), m.num_vertices());
        assert!(id.operator.steps().is_empty());
    }
}

#[test]
fn adaptive_refines_long_edges_without_t_junctions() {
    // A mesh with very uneven edge lengths: the cube stretched along x, plus a warped grid.
    let long_cube = cube()
        .map_positions(|p| p * Vec3::new(4.0, 1.0, 0.5))
        .unwrap();
    let g = flat_grid(6)
        .map_positions(|p| Vec3::new(p.x * p.x * 0.3, p.y, 0.1 * p.x))
        .unwrap();
    for (name, m, thr) in [("long cube", long_cube, 0.8), ("warped grid", g, 0.7)] {
        let s = butterfly_adaptive(&m, thr, 3).unwrap();
        let t = Topology::of(s.mesh.num_vertices(), s.mesh.faces());
        assert!(
            is_edge_manifold(s.mesh.faces()),
            "{name}: not edge-manifold"
        );
        let (_, inc) = hc_geom::mesh::edge_faces(s.mesh.faces());
        assert!(inc.iter().all(|f| (1..=2).contains(&f.len())));
        check_topology_kept(name, &m, &s.mesh);
        assert!(t.isolated_vertices == 0);
        assert_eq!(&s.mesh.positions()[..m.num_vertices()], m.positions());
        let again = s.operator.apply(m.positions()).unwrap();
        assert_close(&again, s.mesh.positions(), 1e-5, name);
        let (before, after) = (max_edge_length(&m), max_edge_length(&s.mesh));
        println!(
            "{name}: {} -> {} vertices, max edge {before:.3} -> {after:.3} (threshold {thr})",
            m.num_vertices(),
            s.mesh.num_vertices()
        );
        assert!(
            after < before
                && s.mesh.num_vertices() < butterfly_uniform(&m, 3).unwrap().mesh.num_vertices()
        );
    }
}

#[test]
fn bad_arguments_and_non_manifold_inputs_are_typed_errors() {
    let m = octahedron();
    for levels in [0, MAX_UNIFORM_LEVELS + 1] {
        assert!(matches!(
            butterfly_uniform(&m, levels),
            Err(GeomError::InvalidArgument(_))
        ));
    }
    for thr in [0.0, -1.0, f32::NAN, f32::INFINITY] {
        assert!(matches!(
            butterfly_adaptive(&m, thr, 3),
            Err(GeomError::InvalidArgument(_))
        ));
    }
    assert!(matches!(
        butterfly_adaptive(&m, 0.2, 0),
        Err(GeomError::InvalidArgument(_))
    ));
    let p = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z, -Vec3::Y];
    let fin = TriMesh::new(p.clone(), vec![[0, 1, 2], [1, 0, 3], [0, 1, 4]], None).unwrap();
    let err = butterfly_uniform(&fin, 1).unwrap_err();
    assert!(
        matches!(&err, GeomError::InvalidMesh(r) if r.contains("non-manifold edge (0, 1)")),
        "{err}"
    );
    let mut flipped = octahedron().into_parts();
    flipped.1[0] = [0, 4, 2];
    let flipped = TriMesh::new(flipped.0, flipped.1, None).unwrap();
    assert!(matches!(
        butterfly_uniform(&flipped, 1),
        Err(GeomError::InvalidMesh(_))
    ));
    let bow_tie = TriMesh::new(p, vec![[0, 1, 2], [0, 3, 4]], None).unwrap();
    assert!(matches!(
        butterfly_adaptive(&bow_tie, 0.1, 1),
        Err(GeomError::InvalidMesh(_))
    ));
    // The config entry point dispatches both modes.
    let u = subdivide(&m, &SubdivisionParams::Uniform { levels: 1 }).unwrap();
    assert_eq!(u.mesh.num_vertices(), 18);
    assert_eq!(SubdivisionParams::default(), SubdivisionParams::HEADCRAFT);
}

// ---------------------------------------------------------------------------------------
// FLAME reference data
// ---------------------------------------------------------------------------------------

#[test]
fn flame_template_uniform_levels() {
    let Some(m) = flame_template("flame_template_uniform_levels") else {
        return;
    };
    assert_eq!((m.num_vertices(), m.num_faces()), (5023, 9976));
    let s = check_level_one("FLAME", &m);
    check_corner_uv_midpoints("FLAME", &m, &s);
    let s2 = butterfly_uniform(&m, 2).unwrap();
    let e1 = unique_edges(s.mesh.faces()).len();
    assert_eq!(s2.mesh.num_vertices(), s.mesh.num_vertices() + e1);
    assert_eq!(s2.mesh.num_faces(), 16 * m.num_faces());
    check_topology_kept("FLAME L2", &m, &s2.mesh);
    let again = s2.operator.apply(m.positions()).unwrap();
    // FLAME metres: 1e-6 is a micrometre.
    assert_close(&again, s2.mesh.positions(), 1e-6, "FLAME L2 operator");
    println!(
        "FLAME level 2: {} vertices, {} faces, operator nnz {} ({:.1} per row)",
        s2.mesh.num_vertices(),
        s2.mesh.num_faces(),
        s2.operator.nnz(),
        s2.operator.nnz() as f64 / s2.operator.num_fine() as f64
    );
}

#[test]
fn flame_sample_adaptive_matches_the_headcraft_vertex_count() {
    let Some(m) = flame_sample_working_units("flame_sample_adaptive") else {
        return;
    };
    let s = subdivide(&m, &SubdivisionParams::HEADCRAFT).unwrap();
    let n = s.mesh.num_vertices();
    let (before, after) = (max_edge_length(&m), max_edge_length(&s.mesh));
    println!(
        "FLAME sample adaptive (3 iterations, 0.2 working units): {n} vertices \
         (HeadCraft: 96161, {:+.2}%), {} faces; max edge {before:.3} -> {after:.3}",
        100.0 * (n as f64 / 96161.0 - 1.0),
        s.mesh.num_faces()
    );
    assert!((n as f64 - 96161.0).abs() < 0.1 * 96161.0, "{n} vertices");
    assert!(is_edge_manifold(s.mesh.faces()));
    check_topology_kept("FLAME adaptive", &m, &s.mesh);
    assert_eq!(&s.mesh.positions()[..m.num_vertices()], m.positions());
    let again = s.operator.apply(m.positions()).unwrap();
    assert_close(&again, s.mesh.positions(), 1e-4, "FLAME adaptive operator");
}

#[test]
fn flame_regions_carry_through_the_adaptive_subdivision() {
    let Some(dir) =
        hc_geom::testdata::flame_dir_or_skip(env!("CARGO_MANIFEST_DIR"), "flame_regions")
    else {
        return;
    };
    let m = load_binary_ply(&dir.join("sample_flame.ply"))
        .map_positions(|p| p * 30.0)
        .unwrap();
    let regions =
        VertexRegions::load_json(dir.join("flame_regions.json"), m.num_vertices()).unwrap();
    let s = subdivide(&m, &SubdivisionParams::HEADCRAFT).unwrap();
    let fine = s.operator.carry_regions(&regions).unwrap();
    // Reference: the documented rule (a new vertex joins when both endpoints of its edge
    // are members) evaluated directly, step by step, on plain masks.
    for (name, coarse_idx) in regions.iter() {
        let mut member = vec![false; s.mesh.num_vertices()];
        for &i in coarse_idx {
            member[i as usize] = true;
        }
        for step in s.operator.steps() {
            for (k, &[a, b]) in step.parents.iter().enumerate() {
                member[step.first_new as usize + k] = member[a as usize] && member[b as usize];
            }
        }
        let expect: Vec<u32> = (0..member.len() as u32)
            .filter(|&i| member[i as usize])
            .collect();
        let got = fine.get(name).unwrap();
        assert_eq!(got, &expect[..], "{name}");
        assert_eq!(
            &got[..coarse_idx.len()],
            coarse_idx,
            "{name}: coarse members kept"
        );
        if coarse_idx.len() > 100 {
            assert!(got.len() > coarse_idx.len(), "{name} did not grow");
        }
    }
    println!(
        "FLAME regions after adaptive subdivision: {}",
        fine.iter()
            .map(|(n, i)| format!("{n} {}", i.len()))
            .collect::<Vec<_>>()
            .join(", ")
    );
}

/// A subdivision cut `fewer` passes before its end nests: the tail run on the head's mesh
/// reproduces the whole subdivision's faces and positions, the head's vertices come first,
/// and the tail's operator prolongates the head's positions to the whole mesh's.
#[test]
fn flame_sample_adaptive_split_nests() {
    let Some(m) = flame_sample_working_units("flame_sample_adaptive_split") else {
        return;
    };
    let params = SubdivisionParams::HEADCRAFT;
    let whole = subdivide(&m, &params).unwrap();
    for fewer in 1..params.passes() {
        let (head, tail) = params.split(fewer).unwrap();
        assert_eq!(head.passes() + tail.passes(), params.passes());
        let coarse = subdivide(&m, &head).unwrap();
        let fine = subdivide(&coarse.mesh, &tail).unwrap();
        assert_eq!(fine.mesh.faces(), whole.mesh.faces(), "cut {fewer}: faces");
        assert_close(
            fine.mesh.positions(),
            whole.mesh.positions(),
            1e-5,
            "nested positions",
        );
        let n = coarse.mesh.num_vertices();
        assert!(n < whole.mesh.num_vertices());
        assert_eq!(&fine.mesh.positions()[..n], coarse.mesh.positions());
        let prolongated = fine.operator.apply(coarse.mesh.positions()).unwrap();
        assert_close(&prolongated, whole.mesh.positions(), 1e-4, "prolongation");
    }
    for fewer in [0, params.passes()] {
        assert!(matches!(
            params.split(fewer),
            Err(GeomError::InvalidArgument(_))
        ));
    }
    let uniform = SubdivisionParams::Uniform { levels: 2 };
    let (head, tail) = uniform.split(1).unwrap();
    assert_eq!(
        (head, tail),
        (
            SubdivisionParams::Uniform { levels: 1 },
            SubdivisionParams::Uniform { levels: 1 }
        )
    );
}
