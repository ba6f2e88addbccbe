//! Detailed heads from UV maps on the coarse procedural head: a zero map gives the
//! (pre-smoothed) template, a registration's own map reproduces it, seam smoothing removes
//! the seam jump, and animated displacements follow rigid motions exactly.

use glam::{Mat3, Quat, Vec3};
use hc_geom::subdiv::SubdivisionParams;
use hc_geom::uv::{BakeOptions, UvLayout, UvMap, bake_offset_map};
use hc_optim::detail::smooth::presmooth;
use hc_optim::detail::{DenseTemplate, Derivation, DetailConfig, DetailedHead};
use hc_optim::head::{ProceduralConfig, ProceduralHead};

fn dense_head() -> (ProceduralHead, DenseTemplate) {
    let head = ProceduralHead::build(ProceduralConfig::coarse()).unwrap();
    let mesh = &head.template.mesh;
    let layout = UvLayout::from_mesh(mesh).unwrap();
    let dense = DenseTemplate::build(
        mesh,
        &layout,
        &head.template.regions,
        &SubdivisionParams::Uniform { levels: 1 },
        120.0,
    )
    .unwrap();
    (head, dense)
}

fn max_err(a: &[Vec3], b: &[Vec3]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0, f32::max)
}

#[test]
fn a_zero_map_returns_the_presmoothed_template() {
    let (head, dense) = dense_head();
    let coarse = head.template.mesh.positions().to_vec();
    let config = DetailConfig::default();
    let zero = UvMap::zeros(6, 16, 16).unwrap();
    let d = DetailedHead::new(dense.clone(), &coarse, &zero, 1.0 / 120.0, &config).unwrap();
    assert!(d.missing_regions.is_empty(), "{:?}", d.missing_regions);
    let (smoothed, _) = presmooth(
        dense.mesh.positions(),
        dense.mesh.faces(),
        &dense.regions,
        &config.presmooth,
    )
    .unwrap();
    let err = max_err(&d.neutral, &smoothed);
    assert!(err < 1e-6, "{err}");
    // The zero map adds nothing, but the official seam smoothing moves template positions
    // on the band; with offsets-only seam smoothing the template comes back exactly.
    let off = DetailConfig {
        seam_smooth_offsets: true,
        ..config.clone()
    };
    let d = DetailedHead::new(dense.clone(), &coarse, &zero, 1.0, &off).unwrap();
    assert_eq!(max_err(&d.detailed, &d.neutral), 0.0);
    assert!(max_err(&d.detailed, &smoothed) < 1e-6);
    // Pre-smoothing moved the template (it is not a no-op).
    let moved = max_err(&smoothed, dense.mesh.positions());
    assert!(moved > 1e-4, "{moved}");
}

#[test]
fn a_registrations_own_map_reproduces_it() {
    let (head, dense) = dense_head();
    let coarse = head.template.mesh.positions().to_vec();
    // A smooth "registration": the dense template plus a displacement field (≤ 8 mm).
    let registered: Vec<Vec3> = dense
        .mesh
        .positions()
        .iter()
        .map(|p| {
            *p + 0.008
                * Vec3::new(
                    (20.0 * p.y).sin(),
                    (15.0 * p.x).cos() * 0.5,
                    (10.0 * p.z + 5.0 * p.y).sin(),
                )
        })
        .collect();
    let reg = dense.mesh.with_positions(registered.clone()).unwrap();
    let baked = bake_offset_map(
        &dense.mesh,
        &reg,
        &dense.layout,
        &BakeOptions::square(512, 8),
    )
    .unwrap();
    let raw = DetailConfig::raw(SubdivisionParams::Uniform { levels: 1 });
    let d = DetailedHead::new(dense.clone(), &coarse, &baked.map, 1.0, &raw).unwrap();
    // The eyeballs' UVs overlap in the layout (reported by the bake); compare the skin.
    let skin = head
        .template
        .regions
        .mask(&["left_eyeball", "right_eyeball"], coarse.len())
        .unwrap();
    let eye = dense
        .operator
        .carry_regions(&head.template.regions)
        .unwrap()
        .mask(
            &["left_eyeball", "right_eyeball"],
            dense.mesh.num_vertices(),
        )
        .unwrap();
    assert!(skin.iter().any(|e| *e));
    let errs: Vec<f32> = d
        .detailed
        .iter()
        .zip(&registered)
        .zip(&eye)
        .filter(|(_, e)| !**e)
        .map(|((a, b), _)| (*a - *b).length())
        .collect();
    let max = errs.iter().copied().fold(0.0, f32::max);
    let mean = errs.iter().sum::<f32>() / errs.len() as f32;
    println!(
        "reproduction at 512²: mean {:.4} mm, max {:.4} mm over {} skin vertices",
        1e3 * mean,
        1e3 * max,
        errs.len()
    );
    assert!(mean < 2e-5, "mean {mean}");
    assert!(max < 5e-4, "max {max}");
}

#[test]
fn seam_smoothing_removes_the_seam_jump() {
    let (head, dense) = dense_head();
    let coarse = head.template.mesh.positions().to_vec();
    // Different constants on the face and scalp halves: a 10 mm step across the seam.
    let (h, w) = (64, 64);
    let mut data = vec![0.0f32; 3 * h * w];
    for y in 0..h {
        for x in 0..w {
            data[(2 * h + y) * w + x] = if x < w / 2 { 0.01 } else { 0.0 };
        }
    }
    let map = UvMap::new(3, h, w, data).unwrap();
    let config = DetailConfig {
        presmooth: vec![],
        smooth_face: false,
        seam_smooth_offsets: true,
        ..DetailConfig::default()
    };
    let d = DetailedHead::new(dense.clone(), &coarse, &map, 1.0, &config).unwrap();
    // The official mode smooths positions: the map's part of it is the same smoothing of
    // the offsets (linear), and the template itself moves on the band.
    let official = DetailConfig {
        seam_smooth_offsets: false,
        ..config.clone()
    };
    let p = DetailedHead::new(dense, &coarse, &map, 1.0, &official).unwrap();
    assert!(
        (p.seam.jump_after - d.seam.jump_after).abs() < 1e-6,
        "{:?} {:?}",
        p.seam,
        d.seam
    );
    assert!(p.seam.template_moved > 0.0 && d.seam.template_moved == 0.0);
    println!(
        "seam jump: before {:.3} mm, after {:.3} mm ({} band vertices)",
        1e3 * d.seam.jump_before,
        1e3 * d.seam.jump_after,
        d.seam.band_vertices
    );
    assert!(d.seam.jump_before > 4e-3, "{:?}", d.seam);
    assert!(
        d.seam.jump_after < 0.35 * d.seam.jump_before,
        "{:?}",
        d.seam
    );
}

#[test]
fn animated_displacements_move_with_a_rigid_motion() {
    let (head, dense) = dense_head();
    let coarse = head.template.mesh.positions().to_vec();
    let (h, w) = (32, 32);
    let data: Vec<f32> = (0..3 * h * w)
        .map(|i| 0.004 * ((i % w) as f32 * 0.7).sin() * ((i / w) as f32 * 0.3).cos())
        .collect();
    let map = UvMap::new(3, h, w, data).unwrap();
    for derivation in [Derivation::Subdivision, Derivation::Barycentric] {
        let config = DetailConfig {
            derivation,
            ..DetailConfig::default()
        };
        let d = DetailedHead::new(dense.clone(), &coarse, &map, 1.0, &config).unwrap();
        // The neutral pose gives the detailed head back.
        let rest = d.pose(&coarse).unwrap();
        let e0 = max_err(&rest, &d.detailed);
        assert!(e0 < 1e-6, "{derivation:?}: {e0}");
        let r = Mat3::from_quat(Quat::from_euler(glam::EulerRot::XYZ, 0.4, -1.1, 0.7));
        let t = Vec3::new(0.1, -0.05, 0.2);
        let moved: Vec<Vec3> = coarse.iter().map(|p| r * *p + t).collect();
        let posed = d.pose(&moved).unwrap();
        let expected: Vec<Vec3> = rest.iter().map(|p| r * *p + t).collect();
        let err = max_err(&posed, &expected);
        // World-space offsets would not rotate: the frames must carry them.
        let naive: Vec<Vec3> = posed
            .iter()
            .zip(&d.detailed)
            .zip(&d.neutral)
            .map(|((_, x), n)| r * *n + t + (*x - *n))
            .collect();
        let naive_err = max_err(&naive, &expected);
        println!(
            "{derivation:?}: equivariance error {err:.2e} m (world-space offsets: {naive_err:.2e} m)"
        );
        assert!(err < 2e-6, "{derivation:?}: {err}");
        assert!(naive_err > 1e-3);
    }
}
