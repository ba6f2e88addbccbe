//! Completion from a partial observation on hc-invert's trained fixture (16², 3 channels,
//! trained on smooth blobs whose offsets all point along `k = (1, ½, −¾)`): the fixture's
//! maps are laid on a plane perpendicular to `k` (a height field, which a registration can
//! recover), one half of the displaced plane is observed as points, and both routes must
//! complete the unseen half better than the mean map does. Also: the observed region and
//! its border, and an observation that misses the head.

use std::path::Path;

use burn::tensor::Device;
use glam::{Vec2, Vec3};
use hc_gan::checkpoint;
use hc_gan::dataset::Normalization;
use hc_gan::rng::{normal_tensor, to_f64_vec};
use hc_gan::{Generator, NoiseMode};
use hc_geom::TriMesh;
use hc_geom::mesh::VertexRegions;
use hc_geom::mesh::primitives::grid_plane;
use hc_geom::subdiv::SubdivisionParams;
use hc_geom::uv::UvLayout;
use hc_invert::{PointTerm, PointsConfig, ProjectConfig};
use hc_optim::detail::{DenseTemplate, DetailConfig};
use hc_optim::register::RegistrationConfig;
use headcraft::pipeline::complete::{
    CompletionModel, PaperOptions, RegionOptions, SplitError, complete_paper, complete_points,
    observed_region, seen_unseen_error,
};
use rand::SeedableRng;
use rand::rngs::StdRng;

const RES: usize = 16;
/// Map units per template unit: the blobs' unit peak is a 0.1-unit bump on the unit plane.
const MAP_SCALE: f64 = 10.0;

fn device() -> Device {
    hc_geom::backend::cpu_autodiff()
}

fn fixture(d: &Device) -> (Generator, Normalization) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/hc-invert/tests/data/blobs16");
    let g = checkpoint::load_generator(&dir, d).unwrap().0;
    let norm = Normalization::load(&dir.join("normalization.json")).unwrap();
    (g, norm)
}

/// The unit square `[0, 1]²` of UV space laid on the plane through the origin spanned by
/// `e1, e2 ⊥ k` (`e1 × e2 = k̂`, so the blobs push along the faces' normals): an `n × n`
/// grid whose corner UVs are its plane coordinates.
fn plane(n: u32) -> (TriMesh, UvLayout) {
    let k = Vec3::new(1.0, 0.5, -0.75).normalize();
    let e1 = Vec3::Y.cross(k).normalize();
    let e2 = k.cross(e1);
    let flat = grid_plane(n, 1.0);
    let uv = |p: Vec3| Vec2::new(p.x, p.y);
    let corners: Vec<[Vec2; 3]> = flat
        .faces()
        .iter()
        .map(|f| f.map(|v| uv(flat.positions()[v as usize])))
        .collect();
    let mesh = flat.map_positions(|p| p.x * e1 + p.y * e2).unwrap();
    (mesh, UvLayout::new(corners).unwrap())
}

struct Scene {
    dense: DenseTemplate,
    coarse: Vec<Vec3>,
    detail: DetailConfig,
}

fn scene() -> Scene {
    let (coarse, layout) = plane(9);
    let subdivision = SubdivisionParams::Uniform { levels: 2 };
    let dense = DenseTemplate::build(
        &coarse,
        &layout,
        &VertexRegions::default(),
        &subdivision,
        1.0,
    )
    .unwrap();
    Scene {
        coarse: coarse.positions().to_vec(),
        dense,
        detail: DetailConfig::raw(subdivision),
    }
}

fn model<'a>(s: &'a Scene, g: &'a Generator, norm: &'a Normalization) -> CompletionModel<'a> {
    CompletionModel {
        generator: g,
        norm,
        channels: 3,
        resolution: RES,
        dense: &s.dense,
        coarse: &s.coarse,
        map_scale: MAP_SCALE,
        detail: &s.detail,
    }
}

/// Raw maps `[n][3·R·R]` the generator makes from seeded latents (constant noise).
fn generated(
    g: &Generator,
    norm: &Normalization,
    n: usize,
    seed: u64,
    d: &Device,
) -> Vec<Vec<f64>> {
    let z = normal_tensor(&mut StdRng::seed_from_u64(seed), [n, g.z_dim()], d);
    let ws = g.mapping.forward_ws(z, 1.0, None);
    let img = g
        .synthesis
        .forward(ws, NoiseMode::Const, &mut StdRng::seed_from_u64(0));
    to_f64_vec(img)
        .unwrap()
        .chunks(3 * RES * RES)
        .map(|c| {
            let mut m = c.to_vec();
            norm.denormalize(&mut m, RES * RES).unwrap();
            m
        })
        .collect()
}

/// Plane coordinate `u` (UV) of a point of the scene.
fn plane_u(p: Vec3) -> f32 {
    let k = Vec3::new(1.0, 0.5, -0.75).normalize();
    p.dot(Vec3::Y.cross(k).normalize())
}

fn mse(a: &[f64], b: &[f64], keep: impl Fn(usize) -> bool) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for i in 0..a.len() {
        if keep(i) {
            s += (a[i] - b[i]).powi(2);
            n += 1;
        }
    }
    s / n.max(1) as f64
}

/// Texel column `< R/2`: the half of the UV square the observation covers (`u < ½`).
fn seen_half(i: usize) -> bool {
    i % RES < RES / 2
}

#[test]
fn the_observed_region_is_what_the_points_cover_and_its_border_is_held() {
    let s = scene();
    let head = s.dense.mesh.clone();
    // Points on the left half of the plane, with a hole the closing must fill.
    let points: Vec<Vec3> = head
        .positions()
        .iter()
        .copied()
        .filter(|p| plane_u(*p) < 0.5)
        .filter(|p| (*p - head.positions()[0]).length() > 0.06)
        .collect();
    let options = RegionOptions {
        max_distance: 0.01,
        close_rings: 3,
        border_rings: 1,
    };
    let r = observed_region(&head, &points, &options).unwrap();
    let n = head.num_vertices();
    for v in 0..n {
        let u = plane_u(head.positions()[v]);
        assert_eq!(r.free[v] || r.border[v], r.covered[v], "vertex {v}");
        assert!(!(r.free[v] && r.border[v]), "vertex {v} free and held");
        if u > 0.51 {
            assert!(!r.covered[v], "vertex {v} at u = {u} is not observed");
        }
    }
    // The hole (within 0.06 of vertex 0, away from the region's edge) is closed.
    let corner = head.positions()[0];
    let hole: Vec<usize> = (0..n)
        .filter(|&v| (head.positions()[v] - corner).length() < 0.03)
        .collect();
    assert!(!hole.is_empty() && hole.iter().all(|&v| r.covered[v]));
    // The border: the covered vertices next to the first uncovered column (u ≈ 0.53).
    let rings = hc_geom::mesh::vertex_one_rings(n, head.faces());
    for v in 0..n {
        let touches = rings[v].iter().any(|&w| !r.covered[w as usize]);
        assert_eq!(r.border[v], r.covered[v] && touches, "vertex {v}");
    }
    assert!(r.free.iter().any(|f| *f));
    // Points that miss the head: a one-line reason.
    let far: Vec<Vec3> = points.iter().map(|p| *p + Vec3::splat(5.0)).collect();
    let e = observed_region(&head, &far, &options)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("covers no template vertex") && !e.contains('\n'),
        "{e}"
    );
    assert!(observed_region(&head, &[], &options).is_err());
}

/// Four generated truths, the half `u < ½` observed (≈ 1,500 surface samples). Measured
/// (unseen half, mean accuracy + mean completeness, template units; paper / points / mean
/// map): 7.2e-2 / 6.9e-2 / 8.5e-2, 2.2e-2 / 4.4e-3 / 2.2e-2, 5.9e-2 / 1.6e-2 / 7.9e-2,
/// 3.3e-2 / 1.5e-2 / 4.3e-2; sums 0.186 / 0.104 / 0.229. The partial registration halves
/// the seen-region distance of the bare plane or better on three truths (0.60 on one). The
/// 3D route beats the mean map on every truth; the paper's route on the sum (it ties on
/// truth 1, where the registration under-fits a tall bump at the region's border).
#[test]
fn both_routes_complete_the_unseen_half_better_than_the_mean_map() {
    let d = device();
    let (g, norm) = fixture(&d);
    let s = scene();
    let m = model(&s, &g, &norm);
    let pool = generated(&g, &norm, 256, 11, &d);
    let n = 3 * RES * RES;
    let mean: Vec<f64> = (0..n)
        .map(|i| pool.iter().map(|m| m[i]).sum::<f64>() / pool.len() as f64)
        .collect();
    let truths = generated(&g, &norm, 4, 4242, &d);
    let mut sums = [0.0; 3];
    for (t, truth) in truths.iter().enumerate() {
        let surface = m.detailed_head(truth).unwrap();
        let samples = hc_geom::sampling::sample_surface(&surface, 3000, 7 + t as u64).unwrap();
        // The observation: the half `u < ½` of the displaced plane (sample positions are on
        // the displaced surface; their plane coordinate is read before displacement).
        let rest = m.dense_head().unwrap();
        let (mut points, mut normals) = (Vec::new(), Vec::new());
        for (k, p) in samples.points.iter().enumerate() {
            let f = rest.faces()[samples.face_ids[k] as usize];
            let b = samples.bary[k];
            let at: Vec3 = (0..3).map(|c| rest.positions()[f[c] as usize] * b[c]).sum();
            if plane_u(at) < 0.5 {
                points.push(*p);
                normals.push(samples.normals[k]);
            }
        }
        let mut registration = RegistrationConfig {
            working_scale: 6.0,
            ..RegistrationConfig::default()
        };
        registration.stage1.iterations = 500;
        registration.stage2.iterations = 200;
        registration.stage1.max_dist2 = 25.0;
        let paper = complete_paper(
            &m,
            &points,
            &normals,
            &PaperOptions {
                region: RegionOptions {
                    max_distance: 0.2,
                    close_rings: 2,
                    border_rings: 1,
                },
                registration,
                project: ProjectConfig {
                    steps: 150,
                    w_avg_samples: 2000,
                    ..ProjectConfig::default()
                },
            },
            &d,
        )
        .unwrap();
        let partial = paper.partial_map.as_ref().unwrap();
        let observed = |i: usize| partial[i].is_finite();
        let seen = (0..n).filter(|&i| observed(i)).count();
        assert!(seen > n / 8, "only {seen} of {n} values observed");
        assert!(
            (0..n).all(|i| !observed(i) || seen_half(i) || i % RES == RES / 2),
            "values beyond the observed half are marked observed"
        );
        let points_fit = complete_points(
            &m,
            &points,
            &PointsConfig {
                steps: 150,
                map_scale: MAP_SCALE,
                w_avg_samples: 2000,
                term: PointTerm::PointToSurface,
                ..PointsConfig::default()
            },
            &d,
        )
        .unwrap();
        // Surface distances both ways, the unseen part (no observed point within 0.03).
        let split = |mesh: &TriMesh| seen_unseen_error(mesh, &surface, &points, 0.03).unwrap();
        let unseen =
            |e: &SplitError| e.unseen.accuracy.unwrap().mean + e.unseen.completeness.unwrap().mean;
        let with_mean = m.detailed_head(&mean).unwrap();
        let (e_paper, e_points, e_mean) = (
            unseen(&split(&paper.mesh)),
            unseen(&split(&points_fit.mesh)),
            unseen(&split(&with_mean)),
        );
        // The partial registration fits what it saw better than the bare plane does.
        let (reg_seen, bare_seen) = (
            split(paper.registered.as_ref().unwrap())
                .seen
                .completeness
                .unwrap()
                .mean,
            split(&rest).seen.completeness.unwrap().mean,
        );
        eprintln!(
            "truth {t}: seen: registered {reg_seen:.3e} (bare {bare_seen:.3e}); unseen \
             accuracy + completeness: paper {e_paper:.3e}, points {e_points:.3e}, mean map \
             {e_mean:.3e}; unseen texels: paper {:.3e}, points {:.3e}, mean map {:.3e}",
            mse(&paper.map, truth, |i| !seen_half(i)),
            mse(&points_fit.map, truth, |i| !seen_half(i)),
            mse(&mean, truth, |i| !seen_half(i)),
        );
        assert!(reg_seen < 0.7 * bare_seen, "{reg_seen} vs bare {bare_seen}");
        assert!(
            e_points < e_mean,
            "points route {e_points} vs mean map {e_mean}"
        );
        sums[0] += e_paper;
        sums[1] += e_points;
        sums[2] += e_mean;
        assert_eq!(paper.mesh.num_vertices(), s.dense.mesh.num_vertices());
    }
    eprintln!(
        "unseen half over the truths: paper {:.3e}, points {:.3e}, mean map {:.3e}",
        sums[0], sums[1], sums[2]
    );
    assert!(
        sums[0] < sums[2],
        "paper route {} vs mean map {}",
        sums[0],
        sums[2]
    );
    assert!(
        sums[1] < 0.7 * sums[2],
        "points route {} vs mean map {}",
        sums[1],
        sums[2]
    );
}
