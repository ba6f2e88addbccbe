//! Two-stage registration on constructed data: a head-sized sphere registered to a bumpy
//! sphere scan of another tessellation. Checks what the stages promise: frozen vertices
//! keep exactly their offsets, stage 2 moves only along the stage-1 normals (scalar mode),
//! each stage lowers the distance to the true surface, and bad inputs are refused.

use glam::Vec3;
use hc_geom::TriMesh;
use hc_geom::mesh::per_vertex_normals;
use hc_geom::mesh::primitives::icosphere;
use hc_geom::metrics::{ReferenceSurface, two_way_error};
use hc_geom::spatial::MeshIndex;
use hc_optim::register::{
    Convergence, DataTerm, NearestSearch, NormalOffsets, Registration, RegistrationConfig, Scan,
    StageConfig, Stages,
};

const RADIUS: f32 = 0.1;

/// The true surface: a sphere of `RADIUS` with a smooth cap bulge (up to 15 mm, "hair")
/// and a fine ripple (0.6 mm), tessellated by a rotated icosphere (so no scan shares the
/// template's vertices).
fn truth(levels: u32) -> TriMesh {
    let q = glam::Quat::from_euler(glam::EulerRot::XYZ, 0.3, 0.5, 0.7);
    icosphere(levels)
        .map_positions(|p| {
            let n = (q * p).normalize();
            let cap = 0.015 * n.z.max(0.0).powi(2);
            let ripple = 0.0006 * (9.0 * n.x).sin() * (9.0 * n.y).cos();
            n * (RADIUS + cap + ripple)
        })
        .unwrap()
}

/// 10,242 vertices: the paper's weights were tuned at ~96K vertices, and its edge term
/// grows relative to the data term on coarse meshes (a smooth field's edge differences
/// scale with the edge length; on 642 vertices stage 1 stalls at a fifth of the bulge).
fn template() -> TriMesh {
    icosphere(5)
        .map_positions(|p| p.normalize() * RADIUS)
        .unwrap()
}

fn config(stages: Stages, data_term: DataTerm, mode: NormalOffsets) -> RegistrationConfig {
    RegistrationConfig {
        stages,
        data_term,
        normal_offsets: mode,
        stage1: StageConfig {
            iterations: 100,
            ..StageConfig::paper_stage1()
        },
        stage2: StageConfig {
            iterations: 60,
            // The paper's 3e-4 is tuned for 1000 iterations; converge in 60 here.
            learning_rate: 3e-3,
            ..StageConfig::paper_stage2()
        },
        ..RegistrationConfig::default()
    }
}

fn mean_error_mm(index: &MeshIndex, template: &TriMesh, offsets: &[Vec3]) -> f64 {
    let pts: Vec<Vec3> = template
        .positions()
        .iter()
        .zip(offsets)
        .map(|(p, d)| *p + *d)
        .collect();
    let hits = index.closest_points(&pts);
    hits.iter().map(|h| (h.dist2 as f64).sqrt()).sum::<f64>() / hits.len() as f64 * 1000.0
}

#[test]
fn both_stages_approach_the_true_surface_and_frozen_vertices_stay_put() {
    let t = template();
    let gt = truth(6);
    let scan = Scan::from_mesh(truth(5)).unwrap();
    let v = t.num_vertices();
    // Stage 1 moves the upper half; stage 2 everything but a "pinned" patch at the bottom.
    let free1: Vec<bool> = t.positions().iter().map(|p| p.z > 0.0).collect();
    let free2: Vec<bool> = t.positions().iter().map(|p| p.z > -0.08).collect();
    let device = hc_geom::backend::cpu_autodiff();
    let cfg = config(Stages::Both, DataTerm::Chamfer, NormalOffsets::Scalar);
    let reg = Registration::new(&t, &scan, &free1, &free2, &cfg, &device).unwrap();
    let result = reg.run(|_, _| {}).unwrap();
    let (s1, s2) = (result.stage1.unwrap(), result.stage2.unwrap());
    let index = MeshIndex::build(&gt).unwrap();
    let e0 = mean_error_mm(&index, &t, &vec![Vec3::ZERO; v]);
    let e1 = mean_error_mm(&index, &t, &s1.offsets);
    let e2 = mean_error_mm(&index, &t, &s2.offsets);
    eprintln!("mean error to the true surface: {e0:.3} -> {e1:.3} -> {e2:.3} mm");
    assert!(e1 < 0.6 * e0, "stage 1: {e0} -> {e1}");
    assert!(e2 < e1, "stage 2 must improve on stage 1: {e1} -> {e2}");
    for i in 0..v {
        if !free1[i] {
            assert_eq!(s1.offsets[i], Vec3::ZERO, "stage 1 moved frozen vertex {i}");
        }
        if !free2[i] {
            assert_eq!(
                s2.offsets[i], s1.offsets[i],
                "stage 2 moved frozen vertex {i}"
            );
        }
        if !free1[i] && !free2[i] {
            assert_eq!(result.offsets[i], Vec3::ZERO);
        }
    }
    // Scalar mode: stage 2 adds α·N with N the stage-1 normals.
    let stage1_mesh = t
        .with_positions(
            t.positions()
                .iter()
                .zip(&s1.offsets)
                .map(|(p, d)| *p + *d)
                .collect(),
        )
        .unwrap();
    let normals = per_vertex_normals(&stage1_mesh);
    let worst = (0..v)
        .map(|i| {
            let delta = s2.offsets[i] - s1.offsets[i];
            delta.cross(normals[i]).length() / delta.length().max(1e-12)
        })
        .fold(0.0f32, f32::max);
    assert!(
        worst < 1e-3,
        "stage-2 offsets leave the normals: sin = {worst}"
    );
    for h in [&s1.history, &s2.history] {
        assert!(h.last().unwrap().total < h.first().unwrap().total);
    }
}

#[test]
fn per_axis_mode_and_the_ablations_run_as_documented() {
    let t = template();
    let scan = Scan::from_mesh(truth(5)).unwrap();
    let all = vec![true; t.num_vertices()];
    let device = hc_geom::backend::cpu_autodiff();
    let mut cfg = config(
        Stages::Stage2Only,
        DataTerm::Chamfer,
        NormalOffsets::PerAxis,
    );
    cfg.stage2.iterations = 10;
    let r = Registration::new(&t, &scan, &all, &all, &cfg, &device)
        .unwrap()
        .run(|_, _| {})
        .unwrap();
    assert!(r.stage1.is_none() && r.stage2.is_some());
    // Per-axis offsets are N ⊙ a: not parallel to N in general.
    let normals = per_vertex_normals(&t);
    let off_normal = r
        .offsets
        .iter()
        .zip(&normals)
        .filter(|(d, n)| d.cross(**n).length() > 1e-3 * d.length())
        .count();
    assert!(off_normal > 0);

    cfg.stages = Stages::Stage1Only;
    cfg.stage1.iterations = 5;
    let r = Registration::new(&t, &scan, &all, &all, &cfg, &device)
        .unwrap()
        .run(|_, _| {})
        .unwrap();
    assert!(r.stage1.is_some() && r.stage2.is_none());
    cfg.stages = Stages::WeakStage1;
    assert_eq!(
        cfg.effective_stage1().edge_weight,
        cfg.stage1.edge_weight * cfg.weak_regularisation
    );
}

#[test]
fn point_to_surface_term_lowers_the_error_and_needs_a_scan_mesh() {
    let t = template();
    let gt = truth(6);
    let all = vec![true; t.num_vertices()];
    let device = hc_geom::backend::cpu_autodiff();
    let mut cfg = config(
        Stages::Stage1Only,
        DataTerm::PointToSurface,
        NormalOffsets::Scalar,
    );
    cfg.stage1.iterations = 100;
    let scan = Scan::from_mesh(truth(5)).unwrap();
    let r = Registration::new(&t, &scan, &all, &all, &cfg, &device)
        .unwrap()
        .run(|_, _| {})
        .unwrap();
    let index = MeshIndex::build(&gt).unwrap();
    let e0 = mean_error_mm(&index, &t, &vec![Vec3::ZERO; t.num_vertices()]);
    let e1 = mean_error_mm(&index, &t, &r.offsets);
    assert!(e1 < 0.6 * e0, "{e0} -> {e1}");

    let cloud = Scan::from_points(scan.points.clone(), scan.normals.clone()).unwrap();
    let err = Registration::new(&t, &cloud, &all, &all, &cfg, &device)
        .err()
        .expect("a point cloud cannot serve the point-to-surface term");
    assert!(err.to_string().contains("point-to-surface"), "{err}");
}

#[test]
fn mismatched_masks_and_bad_scans_are_refused() {
    let t = template();
    let scan = Scan::from_mesh(truth(3)).unwrap();
    let device = hc_geom::backend::cpu_autodiff();
    let cfg = RegistrationConfig::default();
    let short = vec![true; 3];
    let all = vec![true; t.num_vertices()];
    assert!(Registration::new(&t, &scan, &short, &all, &cfg, &device).is_err());
    assert!(Registration::new(&t, &scan, &all, &short, &cfg, &device).is_err());
    assert!(Scan::from_points(vec![], vec![]).is_err());
    assert!(Scan::from_points(vec![Vec3::new(f32::NAN, 0.0, 0.0)], vec![Vec3::Z]).is_err());
    assert!(Scan::from_points(vec![Vec3::ZERO], vec![]).is_err());
    let bad_scale = RegistrationConfig {
        working_scale: 0.0,
        ..RegistrationConfig::default()
    };
    assert!(Registration::new(&t, &scan, &all, &all, &bad_scale, &device).is_err());
}

#[test]
fn the_config_round_trips_through_toml_with_paper_defaults() {
    let cfg = RegistrationConfig::default();
    assert_eq!(cfg.stage1.learning_rate, 3e-2);
    assert_eq!(cfg.stage2.learning_rate, 3e-4);
    assert_eq!(cfg.stage1.max_dist2, 3.0);
    assert_eq!(cfg.stage2.max_dist2, 1.0);
    assert_eq!(
        (
            cfg.stage2.chamfer_weight,
            cfg.stage2.edge_weight,
            cfg.stage2.laplacian_weight
        ),
        (20_000.0, 20_000.0, 10_000.0)
    );
    let text = toml::to_string(&cfg).unwrap();
    let back: RegistrationConfig = toml::from_str(&text).unwrap();
    assert_eq!(back, cfg);
    assert!(toml::from_str::<RegistrationConfig>("no_such_field = 1").is_err());
}

#[test]
fn configs_with_non_finite_or_negative_numbers_are_refused_naming_the_field() {
    assert!(RegistrationConfig::default().validate().is_ok());
    type Spoil = fn(&mut RegistrationConfig);
    let bad: [(&str, Spoil); 6] = [
        ("working_scale", |c| c.working_scale = f32::NAN),
        // A bound on the work a config file can ask for.
        ("stage2: iterations", |c| c.stage2.iterations = usize::MAX),
        ("weak_regularisation", |c| c.weak_regularisation = -1.0),
        ("stage1: learning_rate", |c| c.stage1.learning_rate = 0.0),
        ("stage2: edge_weight", |c| {
            c.stage2.edge_weight = f64::INFINITY
        }),
        ("stage1: init_std", |c| c.stage1.init_std = -1e-4),
    ];
    for (field, spoil) in bad {
        let mut c = RegistrationConfig::default();
        spoil(&mut c);
        let e = c.validate().expect_err(field).to_string();
        assert!(e.contains(field), "{field}: {e}");
    }
}

/// Warm-started and tracked nearest-neighbour searches (options) change nothing: every
/// loss term and the offsets after each iteration of both stages equal those of cold
/// searches, bitwise, with pairs pruned by distance (a tight `max_dist2`, so the search
/// cut-off is exercised) and normals.
#[test]
fn warm_and_tracked_searches_give_the_cold_iterations_exactly() {
    let t = template();
    let scan = Scan::from_mesh(truth(5)).unwrap();
    let all = vec![true; t.num_vertices()];
    let device = hc_geom::backend::cpu_autodiff();
    let mut cfg = config(Stages::Both, DataTerm::Chamfer, NormalOffsets::Scalar);
    // ~ (6 mm)² in working units: the bulge's pairs start pruned and enter as it grows.
    cfg.stage1.max_dist2 = 0.5;
    let reg = Registration::new(&t, &scan, &all, &all, &cfg, &device).unwrap();
    for search in [NearestSearch::Warm, NearestSearch::Tracked] {
        let mut other = reg.stage1().unwrap().with_search(search);
        let mut cold = reg.stage1().unwrap().with_search(NearestSearch::Cold);
        for i in 0..12 {
            let (a, b) = (other.step().unwrap(), cold.step().unwrap());
            assert_eq!(a, b, "{search:?}, stage 1 iteration {i}");
            assert_eq!(
                other.offsets().unwrap(),
                cold.offsets().unwrap(),
                "{search:?}, stage 1 iteration {i}"
            );
        }
        let start = cold.offsets().unwrap();
        let mut other = reg.stage2(&start).unwrap().with_search(search);
        let mut cold = reg.stage2(&start).unwrap().with_search(NearestSearch::Cold);
        for i in 0..8 {
            let (a, b) = (other.step().unwrap(), cold.step().unwrap());
            assert_eq!(a, b, "{search:?}, stage 2 iteration {i}");
            assert_eq!(
                other.offsets().unwrap(),
                cold.offsets().unwrap(),
                "{search:?}, stage 2 iteration {i}"
            );
        }
    }
}

/// A convergence rule against the fixed schedule on the same budget (400 + 200
/// iterations), on a 2,562-vertex sphere: it stops earlier, and its final mean distances
/// both ways (registration → truth, truth → registration) stay within 0.1 mm of the fixed
/// schedule's (which end near 0.2 mm; the cap bulge alone averages 2.5 mm over the sphere).
#[test]
fn the_converged_schedule_stops_earlier_at_the_fixed_schedules_error() {
    let t = icosphere(4)
        .map_positions(|p| p.normalize() * RADIUS)
        .unwrap();
    let gt = ReferenceSurface::new(truth(6)).unwrap();
    let scan = Scan::from_mesh(truth(5)).unwrap();
    let all = vec![true; t.num_vertices()];
    let device = hc_geom::backend::cpu_autodiff();
    let mut fixed = config(Stages::Both, DataTerm::Chamfer, NormalOffsets::Scalar);
    fixed.stage1.iterations = 400;
    fixed.stage2.iterations = 200;
    // Looser than the defaults, which are set for the paper's 1000-iteration stages.
    let rule = Convergence {
        window: 50,
        rel_tol: 0.05,
        offset_tol: 0.1,
        min_iterations: 50,
    };
    let mut converged = fixed.clone();
    converged.stage1.convergence = Some(rule.clone());
    converged.stage2.convergence = Some(rule);
    let mut runs = Vec::new();
    for cfg in [&fixed, &converged] {
        let r = Registration::new(&t, &scan, &all, &all, cfg, &device)
            .unwrap()
            .run(|_, _| {})
            .unwrap();
        let e = two_way_error(&r.registered, &gt).unwrap().scaled(1000.0);
        let (s1, s2) = (r.stage1.unwrap(), r.stage2.unwrap());
        eprintln!(
            "stage 1 {} its ({:.1} ms/it), stage 2 {} its: {:.4} / {:.4} mm; checks {:?}",
            s1.run.iterations,
            s1.run.ms_per_iteration,
            s2.run.iterations,
            e.accuracy.mean,
            e.completeness.mean,
            s1.checks
                .iter()
                .chain(&s2.checks)
                .map(|c| (c.iteration, c.rel_change, c.max_offset_change))
                .collect::<Vec<_>>()
        );
        assert_eq!(s1.run.iterations, s1.history.len());
        assert_eq!(s2.run.iterations, s2.history.len());
        runs.push((s1.run, s2.run, e));
    }
    let (f1, f2, fe) = &runs[0];
    let (c1, c2, ce) = &runs[1];
    assert!(!f1.converged && !f2.converged);
    assert_eq!((f1.iterations, f2.iterations), (400, 200));
    assert!(c1.converged && c1.iterations < 400, "{c1:?}");
    assert!(c2.iterations <= 200, "{c2:?}");
    let tolerance = 0.1;
    for (name, fixed, conv) in [
        ("registration → truth", fe.accuracy.mean, ce.accuracy.mean),
        (
            "truth → registration",
            fe.completeness.mean,
            ce.completeness.mean,
        ),
    ] {
        assert!(
            conv < fixed + tolerance,
            "{name}: converged {conv:.4} mm vs fixed {fixed:.4} mm"
        );
    }
}

/// A stage's convergence rule round-trips through TOML, is absent from the paper's
/// defaults, and a bad one is refused naming the stage and the field.
#[test]
fn convergence_rules_round_trip_and_bad_ones_name_stage_and_field() {
    assert!(RegistrationConfig::default().stage1.convergence.is_none());
    let mut cfg = RegistrationConfig::default();
    cfg.stage2.convergence = Some(Convergence::default());
    let text = toml::to_string(&cfg).unwrap();
    assert!(text.contains("[stage2.convergence]"), "{text}");
    assert_eq!(toml::from_str::<RegistrationConfig>(&text).unwrap(), cfg);
    cfg.stage2.convergence.as_mut().unwrap().window = 0;
    let e = cfg.validate().unwrap_err().to_string();
    assert!(e.contains("stage2: convergence.window"), "{e}");
}

/// Coarse-to-fine against the paper's schedule on the same budget: stage 1 on an icosphere
/// of 2,562 vertices, prolongated by one Butterfly level to the 10,242-vertex template,
/// then stage 2 there. Stage 1 reports the coarse level's vertices, keeps its frozen
/// vertices exactly unmoved, and the final mean distances both ways stay within 0.1 mm of
/// those of stage 1 on the template itself.
#[test]
fn coarse_to_fine_stage1_reaches_the_fixed_schedules_error() {
    let coarse = icosphere(4)
        .map_positions(|p| p.normalize() * RADIUS)
        .unwrap();
    let sub = hc_geom::subdiv::butterfly_uniform(&coarse, 1).unwrap();
    let t = sub.mesh.clone();
    let gt = ReferenceSurface::new(truth(6)).unwrap();
    let scan = Scan::from_mesh(truth(5)).unwrap();
    let free1: Vec<bool> = t.positions().iter().map(|p| p.z > -0.3 * RADIUS).collect();
    let all = vec![true; t.num_vertices()];
    let device = hc_geom::backend::cpu_autodiff();
    let cfg = config(Stages::Both, DataTerm::Chamfer, NormalOffsets::Scalar);
    let fixed = Registration::new(&t, &scan, &free1, &all, &cfg, &device).unwrap();
    assert_eq!(fixed.stage1_vertices(), t.num_vertices());
    let staged = Registration::new(&t, &scan, &free1, &all, &cfg, &device)
        .unwrap()
        .with_coarse_stage1(&coarse, sub.operator.clone(), &scan)
        .unwrap();
    assert_eq!(staged.stage1_vertices(), coarse.num_vertices());
    let mut errors = Vec::new();
    for reg in [&fixed, &staged] {
        let r = reg.run(|_, _| {}).unwrap();
        let s1 = r.stage1.as_ref().unwrap();
        assert_eq!(s1.run.vertices, reg.stage1_vertices());
        assert_eq!(r.stage2.as_ref().unwrap().run.vertices, t.num_vertices());
        for (d, free) in s1.offsets.iter().zip(&free1) {
            if !free {
                assert_eq!(*d, Vec3::ZERO);
            }
        }
        let e = two_way_error(&r.registered, &gt).unwrap().scaled(1000.0);
        eprintln!(
            "stage 1 on {} vertices ({:.1} ms/it): {:.4} / {:.4} mm",
            s1.run.vertices, s1.run.ms_per_iteration, e.accuracy.mean, e.completeness.mean
        );
        errors.push(e);
    }
    let (f, c) = (&errors[0], &errors[1]);
    assert!(f.accuracy.mean < 1.0, "the fixed schedule fits: {f:?}");
    for (name, fixed, staged) in [
        ("registration → truth", f.accuracy.mean, c.accuracy.mean),
        (
            "truth → registration",
            f.completeness.mean,
            c.completeness.mean,
        ),
    ] {
        assert!(
            staged < fixed + 0.1,
            "{name}: coarse-to-fine {staged:.4} mm vs fixed {fixed:.4} mm"
        );
    }
    // A level that is not the template's prefix, or of the wrong size, is refused.
    let moved = coarse.map_positions(|p| p * 1.01).unwrap();
    assert!(
        Registration::new(&t, &scan, &free1, &all, &cfg, &device)
            .unwrap()
            .with_coarse_stage1(&moved, sub.operator.clone(), &scan)
            .is_err()
    );
    let other = icosphere(3)
        .map_positions(|p| p.normalize() * RADIUS)
        .unwrap();
    assert!(
        Registration::new(&t, &scan, &free1, &all, &cfg, &device)
            .unwrap()
            .with_coarse_stage1(&other, sub.operator, &scan)
            .is_err()
    );
}
