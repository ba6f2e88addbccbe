//! The built-in procedural head: watertight, free of self-intersections, regions and UVs
//! as documented, plausible identity/expression variation, FLAME-compatible rig.

use burn::tensor::{Device, Tensor};
use glam::Vec3;
use hc_geom::TriMesh;
use hc_geom::mesh::Topology;
use hc_geom::spatial::self_intersections;
use hc_geom::tensor::tensor_to_f64;
use hc_optim::head::procedural::shape::{NUM_EXPRESSION, NUM_IDENTITY};
use hc_optim::head::{
    HeadModel, HeadParams, HeadTemplate, ProceduralConfig, ProceduralHead, ProceduralModel,
    SyntheticBasisConfig,
};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn device() -> Device {
    Device::flex()
}

fn verts(model: &ProceduralModel, p: &HeadParams) -> Vec<Vec3> {
    let v = tensor_to_f64(model.vertices(p).unwrap()).unwrap();
    v.chunks_exact(3)
        .map(|c| Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32))
        .collect()
}

/// Signed volume of the closed component made of `faces` (divergence theorem).
fn signed_volume(mesh: &TriMesh, faces: std::ops::Range<usize>) -> f64 {
    faces
        .map(|f| {
            let [a, b, c] = mesh.triangle(f).map(|p| p.as_dvec3());
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

#[test]
fn default_head_is_watertight_oriented_and_free_of_self_intersections() {
    let head = ProceduralHead::build(ProceduralConfig::default()).unwrap();
    let mesh = &head.template.mesh;
    eprintln!(
        "procedural head: {} vertices, {} faces ({} skin)",
        mesh.num_vertices(),
        mesh.num_faces(),
        head.skin_faces
    );
    assert_eq!(mesh.num_vertices(), 5126);
    assert_eq!(mesh.num_faces(), 10240);
    let t = Topology::of(mesh.num_vertices(), mesh.faces());
    assert!(t.is_closed() && t.is_manifold(), "{t:?}");
    // Skin and two eyeballs: three spheres.
    assert_eq!(t.euler_characteristic, 6);
    assert_eq!(t.isolated_vertices, 0);
    let pairs = self_intersections(mesh).unwrap();
    assert!(
        pairs.is_empty(),
        "{} intersecting face pairs, e.g. {:?}",
        pairs.len(),
        &pairs[..pairs.len().min(5)]
    );
    // Outward orientation: every component encloses positive volume.
    let eye = (mesh.num_faces() - head.skin_faces) / 2;
    let skin_vol = signed_volume(mesh, 0..head.skin_faces);
    let eye_vol = signed_volume(mesh, head.skin_faces..head.skin_faces + eye);
    eprintln!(
        "skin volume {:.4} l, eyeball {:.3} ml",
        skin_vol * 1e3,
        eye_vol * 1e6
    );
    assert!(
        skin_vol > 2.0e-3 && skin_vol < 8.0e-3,
        "skin volume {skin_vol} m³"
    );
    assert!(eye_vol > 0.0);
    // FLAME scale: ~0.31 m from crown to the neck's end, ~0.2 m wide with the ears.
    let bb = mesh.bounding_box().unwrap();
    let s = bb.size();
    eprintln!("bounding box {:?} .. {:?}", bb.min, bb.max);
    assert!(
        (0.26..0.36).contains(&s.y) && (0.15..0.24).contains(&s.x) && (0.17..0.26).contains(&s.z)
    );
}

#[test]
fn regions_partition_the_head_as_documented() {
    let head = ProceduralHead::build(ProceduralConfig::default()).unwrap();
    let nv = head.template.mesh.num_vertices();
    let r = &head.template.regions;
    let primary = [
        "scalp",
        "face",
        "left_ear",
        "right_ear",
        "neck",
        "left_eyeball",
        "right_eyeball",
    ];
    let mut count = vec![0u8; nv];
    for name in primary {
        let idx = r.require(name).unwrap();
        assert!(!idx.is_empty(), "{name} is empty");
        for &i in idx {
            count[i as usize] += 1;
        }
    }
    assert!(
        count.iter().all(|&c| c == 1),
        "primary regions must partition the vertices"
    );
    let face = r.mask(&["face"], nv).unwrap();
    for sub in [
        "lips",
        "mouth",
        "nose",
        "forehead",
        "eye_region",
        "inner_mouth",
    ] {
        let idx = r.require(sub).unwrap();
        assert!(!idx.is_empty(), "{sub} is empty");
        assert!(
            idx.iter().all(|&i| face[i as usize]),
            "{sub} must lie in the face"
        );
    }
    let neck = r.mask(&["neck"], nv).unwrap();
    assert!(
        r.require("boundary")
            .unwrap()
            .iter()
            .all(|&i| neck[i as usize])
    );
    let p = head.template.mesh.positions();
    // Left is +x, as in FLAME.
    let mean_x = |name: &str| {
        let idx = r.require(name).unwrap();
        idx.iter().map(|&i| p[i as usize].x).sum::<f32>() / idx.len() as f32
    };
    assert!(mean_x("left_ear") > 0.06 && mean_x("right_ear") < -0.06);
    assert!(mean_x("left_eyeball") > 0.02 && mean_x("right_eyeball") < -0.02);
    for name in primary {
        eprintln!("region {name}: {} vertices", r.require(name).unwrap().len());
    }
}

#[test]
fn uv_layout_has_face_left_scalp_right_and_no_straddling_triangle() {
    let head = ProceduralHead::build(ProceduralConfig::default()).unwrap();
    let mesh = &head.template.mesh;
    let uvs = mesh.corner_uvs().unwrap();
    let nv = mesh.num_vertices();
    let face = head.template.regions.mask(&["face"], nv).unwrap();
    let scalp = head.template.regions.mask(&["scalp", "neck"], nv).unwrap();
    let (mut left_face, mut n_face, mut right_scalp, mut n_scalp) = (0, 0, 0, 0);
    for (f, c) in mesh.faces().iter().zip(uvs) {
        assert!(
            c.iter()
                .all(|uv| (0.0..=1.0).contains(&uv.x) && (0.0..=1.0).contains(&uv.y))
        );
        let left = c.iter().filter(|uv| uv.x < 0.5).count();
        assert!(
            left == 0 || left == 3,
            "triangle {f:?} straddles u = 0.5: {c:?}"
        );
        if f.iter().all(|&v| face[v as usize]) {
            n_face += 1;
            left_face += usize::from(left == 3);
        }
        if f.iter().all(|&v| scalp[v as usize]) {
            n_scalp += 1;
            right_scalp += usize::from(left == 0);
        }
    }
    assert_eq!(
        left_face, n_face,
        "every face-region triangle is in the left half"
    );
    assert_eq!(
        right_scalp, n_scalp,
        "every scalp/neck triangle is in the right half"
    );
    // Outward faces stay counter-clockwise in both skin charts (a handful may fold where
    // the ears stick out of the scalp chart's projection).
    let flipped = uvs[..head.skin_faces]
        .iter()
        .filter(|c| (c[1] - c[0]).perp_dot(c[2] - c[0]) <= 0.0)
        .count();
    eprintln!(
        "UV: {flipped} of {} skin triangles flipped",
        head.skin_faces
    );
    assert!(
        flipped * 100 < head.skin_faces,
        "{flipped} flipped UV triangles"
    );
}

#[test]
fn build_is_deterministic() {
    let a = ProceduralHead::build(ProceduralConfig::coarse()).unwrap();
    let b = ProceduralHead::build(ProceduralConfig::coarse()).unwrap();
    assert_eq!(a.template.mesh, b.template.mesh);
    assert_eq!(a.lbs.shape_basis, b.lbs.shape_basis);
    assert_eq!(a.landmarks, b.landmarks);
}

#[test]
fn bad_configs_are_errors() {
    for cfg in [
        ProceduralConfig {
            rings: 3,
            ..Default::default()
        },
        ProceduralConfig {
            segments: 9,
            ..Default::default()
        },
        ProceduralConfig {
            num_shape: NUM_IDENTITY + 1,
            ..Default::default()
        },
        ProceduralConfig {
            eyeball_level: 9,
            ..Default::default()
        },
    ] {
        let e = ProceduralHead::build(cfg).unwrap_err().to_string();
        assert!(e.contains("invalid argument"), "{e}");
    }
}

fn gauss(rng: &mut StdRng) -> f32 {
    rng.sample(rand_distr::StandardNormal)
}

#[test]
fn identity_and_expression_vary_plausibly() {
    let dev = device();
    let model = ProceduralModel::new(ProceduralConfig::default(), &dev).unwrap();
    let dims = model.dims();
    assert_eq!(
        (dims.shape, dims.expression, dims.joints),
        (NUM_IDENTITY, NUM_EXPRESSION, 5)
    );
    let rest = model.template().mesh.positions().to_vec();
    let zero = HeadParams::zeros(1, dims, &dev);
    let v0 = verts(&model, &zero);
    for (a, b) in v0.iter().zip(&rest) {
        assert!((*a - *b).length() < 1e-6);
    }
    let mut rng = StdRng::seed_from_u64(4);
    for trial in 0..6 {
        let beta: Vec<f32> = (0..dims.shape).map(|_| gauss(&mut rng)).collect();
        let mut p = zero.clone();
        p.shape = Tensor::<1>::from_floats(beta.as_slice(), &dev).reshape([1, dims.shape]);
        let v = verts(&model, &p);
        let rms = (v
            .iter()
            .zip(&rest)
            .map(|(a, b)| (*a - *b).length_squared())
            .sum::<f32>()
            / v.len() as f32)
            .sqrt();
        eprintln!(
            "identity trial {trial}: RMS displacement {:.2} mm",
            rms * 1e3
        );
        assert!((0.001..0.015).contains(&rms), "RMS {rms}");
        // A 1σ identity stays free of self-intersections, eyeballs included (the skin
        // stays a cylindrical graph; the eyeballs keep a 4 mm gap to their sockets).
        let mesh = model.template().mesh.with_positions(v).unwrap();
        let pairs = self_intersections(&mesh).unwrap();
        assert!(pairs.is_empty(), "trial {trial}: {pairs:?}");
    }
    let nv = rest.len();
    let face = model.template().regions.mask(&["face"], nv).unwrap();
    for e in 0..dims.expression {
        let mut p = zero.clone();
        let mut psi = vec![0.0f32; dims.expression];
        psi[e] = 1.0;
        p.expression = Tensor::<1>::from_floats(psi.as_slice(), &dev).reshape([1, dims.expression]);
        let v = verts(&model, &p);
        let (mut max_face, mut max_other) = (0.0f32, 0.0f32);
        for (i, (a, b)) in v.iter().zip(&rest).enumerate() {
            let d = (*a - *b).length();
            if face[i] {
                max_face = max_face.max(d)
            } else {
                max_other = max_other.max(d)
            }
        }
        assert!(
            (0.002..0.012).contains(&max_face),
            "expression {e}: {max_face}"
        );
        assert!(
            max_other < 0.6 * max_face,
            "expression {e} leaks off the face: {max_other}"
        );
    }
}

#[test]
fn jaw_opens_the_mouth_and_leaves_the_scalp_exactly_fixed() {
    let dev = device();
    let model = ProceduralModel::new(ProceduralConfig::coarse(), &dev).unwrap();
    let mut p = HeadParams::zeros(1, model.dims(), &dev);
    let mut pose = [0.0f32; 15];
    pose[6] = 0.25;
    p.pose = Tensor::<1>::from_floats(pose, &dev).reshape([1, 15]);
    let v = verts(&model, &p);
    let rest = model.template().mesh.positions();
    let r = &model.template().regions;
    for &i in r.require("scalp").unwrap() {
        assert_eq!(v[i as usize], rest[i as usize], "scalp vertex {i} moved");
    }
    // Lower lip moves down, upper lip does not.
    let lm = |ps: &HeadParams| tensor_to_f64(model.landmarks(ps).unwrap()).unwrap();
    let (a, b) = (lm(&HeadParams::zeros(1, model.dims(), &dev)), lm(&p));
    let dy = |l: usize| b[3 * l + 1] - a[3 * l + 1];
    assert!(dy(57) < -0.005, "lower lip moved {}", dy(57));
    assert!(
        dy(51).abs() < 0.3 * dy(57).abs(),
        "upper lip moved {}",
        dy(51)
    );
    assert!(dy(8) < -0.01, "chin moved {}", dy(8));
}

#[test]
fn joints_are_regressed_exactly_and_landmarks_are_symmetric() {
    let dev = device();
    let model = ProceduralModel::new(ProceduralConfig::default(), &dev).unwrap();
    let out = model
        .forward(&HeadParams::zeros(1, model.dims(), &dev))
        .unwrap();
    let j = tensor_to_f64(out.joints).unwrap();
    let expect = hc_optim::head::procedural::rig::joint_positions(&[0.0; NUM_IDENTITY]);
    for (k, e) in expect.iter().enumerate() {
        let d = ((j[3 * k] - e.x).powi(2)
            + (j[3 * k + 1] - e.y).powi(2)
            + (j[3 * k + 2] - e.z).powi(2))
        .sqrt();
        assert!(d < 1e-6, "joint {k} off by {d}");
    }
    let l = tensor_to_f64(
        model
            .landmarks(&HeadParams::zeros(1, model.dims(), &dev))
            .unwrap(),
    )
    .unwrap();
    assert_eq!(l.len(), 68 * 3);
    // iBUG mirror pairs: jaw ends, eye outer corners, mouth corners.
    for (a, b) in [(0, 16), (36, 45), (48, 54), (17, 26)] {
        assert!((l[3 * a] + l[3 * b]).abs() < 2e-3, "{a}/{b} not mirrored");
        assert!(
            (l[3 * a + 1] - l[3 * b + 1]).abs() < 2e-3,
            "{a}/{b} heights differ"
        );
        assert!(
            l[3 * a] < 0.0,
            "landmark {a} must be on the subject's right"
        );
    }
    // Nose tip in front of the eyes, chin below the mouth.
    assert!(l[3 * 30 + 2] > l[3 * 36 + 2] + 0.01);
    assert!(l[3 * 8 + 1] < l[3 * 57 + 1] - 0.01);
}

#[test]
fn synthetic_basis_on_any_template() {
    let dev = device();
    let sphere = hc_geom::mesh::primitives::icosphere(3)
        .map_positions(|p| p * 0.1)
        .unwrap();
    let mut templates = vec![("icosphere", sphere)];
    if let Some(dir) = hc_geom::testdata::flame_dir_or_skip(
        env!("CARGO_MANIFEST_DIR"),
        "synthetic_basis_on_any_template (FLAME part)",
    ) {
        templates.push((
            "FLAME",
            hc_geom::io::read_obj(dir.join("flame_uv_mod.obj")).unwrap(),
        ));
    }
    for (name, mesh) in templates {
        let cfg = SyntheticBasisConfig::default();
        let model = ProceduralModel::on_template(
            HeadTemplate {
                mesh: mesh.clone(),
                regions: Default::default(),
            },
            &cfg,
            &dev,
        )
        .unwrap();
        let dims = model.dims();
        assert_eq!((dims.shape, dims.expression, dims.joints), (10, 6, 1));
        let zero = HeadParams::zeros(1, dims, &dev);
        let v = verts(&model, &zero);
        for (a, b) in v.iter().zip(mesh.positions()) {
            assert!((*a - *b).length() < 1e-6);
        }
        let mut p = zero.clone();
        p.shape = Tensor::<1>::from_floats([1.0f32; 10], &dev).reshape([1, 10]);
        let moved = verts(&model, &p);
        let diag = mesh.bounding_box().unwrap().size().length();
        let max = moved
            .iter()
            .zip(&v)
            .map(|(a, b)| (*a - *b).length())
            .fold(0.0, f32::max);
        eprintln!(
            "{name}: max identity displacement {:.2}% of the diagonal",
            100.0 * max / diag
        );
        assert!(max > 0.005 * diag && max < 0.2 * diag);
        assert_eq!(model.landmarks(&zero).unwrap().dims(), [1, 68, 3]);
    }
}
