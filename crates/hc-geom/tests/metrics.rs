//! Sanity of the distribution metrics on constructed sets: identical sets, two draws of one
//! distribution, a collapsed generator, disjoint sets; JSD identities; the Chamfer matrix
//! against brute force; normalisation invariances; bad input.

use glam::Vec3;
use hc_geom::TriMesh;
use hc_geom::mesh::primitives::icosphere;
use hc_geom::metrics::{
    CloudNormalization, GridBox, IndexedCloud, MetricOptions, OccupancyGrid, ReferenceSet,
    chamfer_cd, jensen_shannon_divergence, occupancy_jsd, pairwise_chamfer, sample_clouds,
    self_chamfer,
};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// `n` ellipsoids with semi-axes drawn from `[lo, hi]`, seeded.
fn ellipsoids(n: usize, lo: f32, hi: f32, seed: u64) -> Vec<TriMesh> {
    let sphere = icosphere(2);
    let mut rng = StdRng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let s = Vec3::new(
                rng.random_range(lo..hi),
                rng.random_range(lo..hi),
                rng.random_range(lo..hi),
            );
            sphere.map_positions(|p| p * s).unwrap()
        })
        .collect()
}

fn options(points: usize) -> MetricOptions {
    MetricOptions {
        points,
        seed: 7,
        normalization: CloudNormalization::Reference,
        jsd_resolution: 16,
    }
}

#[test]
fn identical_sets_give_zero_mmd_full_coverage_and_zero_jsd() {
    let meshes = ellipsoids(12, 0.6, 1.4, 1);
    let clouds = sample_clouds(&meshes, 400, 3).unwrap();
    let reference = ReferenceSet::from_clouds(clouds.clone(), options(400)).unwrap();
    let m = reference.score_clouds(clouds).unwrap().metrics;
    println!("identical sets: {m:?}");
    assert_eq!(m.mmd, 0.0);
    assert_eq!(m.cov, 1.0);
    assert_eq!(m.jsd, 0.0);
    // Exact copies: each copy's nearest neighbour is its original, so the 1-NN classifier
    // is always wrong (the memorisation signature, below the ideal 50 %).
    assert_eq!(m.nna, 0.0);
}

#[test]
fn two_draws_of_one_distribution_give_nna_near_half_and_shifted_ones_near_one() {
    let opts = options(300);
    let reference = ReferenceSet::from_meshes(&ellipsoids(24, 0.7, 1.3, 10), opts).unwrap();
    let same = reference
        .score_meshes(&ellipsoids(24, 0.7, 1.3, 11))
        .unwrap()
        .metrics;
    let shifted = reference
        .score_meshes(&ellipsoids(24, 1.5, 2.0, 12))
        .unwrap()
        .metrics;
    println!("same distribution: {same:?}\nshifted distribution: {shifted:?}");
    assert!((0.3..=0.7).contains(&same.nna), "{same:?}");
    assert!(shifted.nna > 0.95, "{shifted:?}");
    assert!(shifted.mmd > 5.0 * same.mmd, "{same:?} vs {shifted:?}");
    assert!(shifted.cov < same.cov, "{same:?} vs {shifted:?}");
    assert!(shifted.jsd > same.jsd, "{same:?} vs {shifted:?}");
    assert!(same.cov > 0.4, "{same:?}");
}

#[test]
fn a_collapsed_generator_covers_one_reference() {
    let opts = options(300);
    let meshes = ellipsoids(16, 0.6, 1.4, 20);
    let reference = ReferenceSet::from_meshes(&meshes, opts).unwrap();
    // One sample repeated: every generated cloud has the same nearest reference.
    let one = sample_clouds(&meshes[3..4], 300, 99).unwrap();
    let m = reference
        .score_clouds(vec![one[0].clone(); 16])
        .unwrap()
        .metrics;
    // One mesh repeated but sampled anew each time: still at most a couple of references.
    let resampled = reference
        .score_meshes(&vec![meshes[3].clone(); 16])
        .unwrap()
        .metrics;
    let diverse = reference
        .score_meshes(&ellipsoids(16, 0.6, 1.4, 21))
        .unwrap()
        .metrics;
    println!("collapsed: {m:?}\nresampled: {resampled:?}\ndiverse: {diverse:?}");
    assert_eq!(m.cov, 1.0 / 16.0);
    assert!(resampled.cov <= 2.0 / 16.0, "{resampled:?}");
    assert!(m.nna > 0.75, "{m:?}");
    assert!(diverse.cov >= 4.0 * m.cov, "{diverse:?}");
    assert!(m.mmd > diverse.mmd);
}

#[test]
fn jsd_is_symmetric_bounded_and_one_for_disjoint_supports() {
    let grid = GridBox::unit(32).unwrap();
    let mut rng = StdRng::seed_from_u64(5);
    let cloud = |rng: &mut StdRng, c: Vec3| -> Vec<Vec3> {
        (0..500)
            .map(|_| {
                c + Vec3::new(
                    rng.random_range(-0.3..0.3),
                    rng.random_range(-0.3..0.3),
                    rng.random_range(-0.3..0.3),
                )
            })
            .collect()
    };
    let a = vec![cloud(&mut rng, Vec3::ZERO), cloud(&mut rng, Vec3::X * 0.2)];
    let b = vec![cloud(&mut rng, Vec3::Y * 0.1)];
    let far = vec![cloud(&mut rng, Vec3::splat(0.65))];
    let ab = occupancy_jsd(&a, &b, &grid).unwrap();
    let ba = occupancy_jsd(&b, &a, &grid).unwrap();
    assert!((ab - ba).abs() < 1e-12, "{ab} vs {ba}");
    assert!(ab > 0.0 && ab < 1.0, "{ab}");
    assert_eq!(occupancy_jsd(&a, &a, &grid).unwrap(), 0.0);
    let disjoint = occupancy_jsd(&a, &far, &grid).unwrap();
    assert!((disjoint - 1.0).abs() < 1e-12, "{disjoint}");
    // Histograms are normalised: repeating a set does not change its distribution.
    let twice: Vec<Vec<Vec3>> = a.iter().chain(&a).cloned().collect();
    assert!(occupancy_jsd(&a, &twice, &grid).unwrap() < 1e-12);
    // 512³ stays sparse: only occupied voxels are stored.
    let fine = GridBox::unit(512).unwrap();
    let occ = OccupancyGrid::from_clouds(&a, &fine);
    assert_eq!(occ.total, 1000);
    assert!(occ.counts.len() <= 1000);
    let empty = OccupancyGrid::default();
    assert!(jensen_shannon_divergence(&occ, &empty).is_err());
}

#[test]
fn points_outside_the_grid_go_to_the_boundary_voxel() {
    let grid = GridBox::unit(4).unwrap();
    assert_eq!(grid.voxel(Vec3::splat(5.0)), grid.voxel(Vec3::splat(0.99)));
    assert_eq!(grid.voxel(Vec3::splat(-5.0)), Some(0));
    assert_eq!(grid.voxel(Vec3::NAN), None);
    assert!(GridBox::unit(0).is_err());
}

fn brute_cd(x: &[Vec3], y: &[Vec3]) -> f64 {
    let one = |a: &[Vec3], b: &[Vec3]| {
        a.iter()
            .map(|p| {
                b.iter()
                    .map(|q| (*p - *q).length_squared())
                    .fold(f32::INFINITY, f32::min) as f64
            })
            .sum::<f64>()
            / a.len() as f64
    };
    one(x, y) + one(y, x)
}

#[test]
fn pairwise_chamfer_matches_brute_force_and_is_symmetric() {
    let clouds = sample_clouds(&ellipsoids(5, 0.5, 1.5, 30), 200, 1).unwrap();
    let extra = sample_clouds(&ellipsoids(3, 0.5, 1.5, 31), 150, 2).unwrap();
    let a: Vec<IndexedCloud> = clouds
        .iter()
        .map(|c| IndexedCloud::new(c).unwrap())
        .collect();
    let b: Vec<IndexedCloud> = extra
        .iter()
        .map(|c| IndexedCloud::new(c).unwrap())
        .collect();
    let ab = pairwise_chamfer(&a, &b).unwrap();
    assert_eq!((ab.rows, ab.cols), (5, 3));
    for i in 0..5 {
        for j in 0..3 {
            let want = brute_cd(&clouds[i], &extra[j]);
            assert!(
                (ab.get(i, j) - want).abs() <= 1e-9 * want.max(1e-12),
                "{i} {j}"
            );
        }
    }
    let aa = self_chamfer(&a).unwrap();
    for i in 0..5 {
        assert_eq!(aa.get(i, i), 0.0);
        for j in 0..5 {
            assert_eq!(aa.get(i, j), aa.get(j, i));
            if i != j {
                assert_eq!(aa.get(i, j), chamfer_cd(&a[i], &a[j]));
            }
        }
    }
    assert_eq!(ab.transpose().get(2, 4), ab.get(4, 2));
    assert!(pairwise_chamfer(&a, &[]).is_err());
    assert!(self_chamfer(&[]).is_err());
}

#[test]
fn reference_normalisation_ignores_a_similarity_of_everything() {
    let refs = ellipsoids(8, 0.6, 1.4, 40);
    let gens = ellipsoids(8, 0.6, 1.4, 41);
    let moved = |ms: &[TriMesh]| -> Vec<TriMesh> {
        ms.iter()
            .map(|m| {
                m.map_positions(|p| p * 0.25 + Vec3::new(1.0, -2.0, 0.5))
                    .unwrap()
            })
            .collect()
    };
    let opts = options(300);
    let a = ReferenceSet::from_meshes(&refs, opts)
        .unwrap()
        .score_meshes(&gens)
        .unwrap()
        .metrics;
    let b = ReferenceSet::from_meshes(&moved(&refs), opts)
        .unwrap()
        .score_meshes(&moved(&gens))
        .unwrap()
        .metrics;
    assert!((a.mmd - b.mmd).abs() <= 1e-4 * a.mmd, "{a:?} {b:?}");
    assert_eq!((a.cov, a.nna), (b.cov, b.nna));
    // In metres the same move scales MMD by 0.25².
    let metres = MetricOptions {
        normalization: CloudNormalization::Metres,
        ..opts
    };
    let c = ReferenceSet::from_meshes(&refs, metres)
        .unwrap()
        .score_meshes(&gens)
        .unwrap()
        .metrics;
    let d = ReferenceSet::from_meshes(&moved(&refs), metres)
        .unwrap()
        .score_meshes(&moved(&gens))
        .unwrap()
        .metrics;
    assert!(
        (d.mmd - c.mmd * 0.0625).abs() <= 1e-4 * c.mmd,
        "{c:?} {d:?}"
    );
    // Per-cloud normalisation removes each cloud's own scale: scaled copies score as copies.
    let per = MetricOptions {
        normalization: CloudNormalization::PerCloud,
        ..opts
    };
    let clouds = sample_clouds(&refs, 300, 9).unwrap();
    let scaled: Vec<Vec<Vec3>> = clouds
        .iter()
        .enumerate()
        .map(|(i, c)| c.iter().map(|p| *p * (1.0 + i as f32)).collect())
        .collect();
    let e = ReferenceSet::from_clouds(clouds, per)
        .unwrap()
        .score_clouds(scaled)
        .unwrap()
        .metrics;
    assert!(e.mmd < 1e-10 && e.cov == 1.0, "{e:?}");
}

#[test]
fn sampling_is_seeded_and_bad_sets_are_rejected() {
    let meshes = ellipsoids(3, 0.8, 1.2, 50);
    assert_eq!(
        sample_clouds(&meshes, 50, 4).unwrap(),
        sample_clouds(&meshes, 50, 4).unwrap()
    );
    assert!(sample_clouds(&meshes, 0, 4).is_err());
    let clouds = sample_clouds(&meshes, 50, 4).unwrap();
    assert!(ReferenceSet::from_clouds(clouds[..1].to_vec(), options(50)).is_err());
    let mut bad = clouds.clone();
    bad[1][3] = Vec3::NAN;
    let err = ReferenceSet::from_clouds(bad.clone(), options(50)).unwrap_err();
    assert!(err.to_string().contains("cloud 1"), "{err}");
    let reference = ReferenceSet::from_clouds(clouds, options(50)).unwrap();
    assert!(reference.score_clouds(Vec::new()).is_err());
    assert!(reference.score_clouds(bad).is_err());
}
