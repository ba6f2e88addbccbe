//! Sanity of the distribution metrics on constructed sets: identical sets, two draws of one
//! distribution, a collapsed generator, disjoint sets; JSD identities; the Chamfer matrix
//! against brute force; normalisation invariances; bad input. The reference-set bootstrap:
//! the identity resample reproduces the plain metrics, copies of one shape count as that
//! shape (COV) and never neighbour each other (1-NNA), histograms add up (JSD), and
//! percentile intervals match numpy's definition.

use glam::Vec3;
use hc_geom::TriMesh;
use hc_geom::mesh::primitives::icosphere;
use hc_geom::metrics::bootstrap::{
    resampled_coverage, resampled_occupancy, select_columns, select_reference,
};
use hc_geom::metrics::{
    CloudNormalization, DistanceMatrix, GridBox, IndexedCloud, Interval, MetricOptions,
    OccupancyGrid, ReferenceSet, chamfer_cd, coverage, jensen_shannon_divergence,
    minimum_matching_distance, occupancy_jsd, one_nn_accuracy, pairwise_chamfer, resample_indices,
    sample_clouds, self_chamfer,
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

fn bootstrap_reference(meshes: &[TriMesh]) -> ReferenceSet {
    let options = MetricOptions {
        points: 400,
        seed: 3,
        normalization: CloudNormalization::Reference,
        jsd_resolution: 16,
    };
    ReferenceSet::from_meshes(meshes, options).unwrap()
}

fn matrix(rows: usize, cols: usize, data: &[f64]) -> DistanceMatrix {
    assert_eq!(data.len(), rows * cols);
    DistanceMatrix {
        rows,
        cols,
        data: data.to_vec(),
    }
}

#[test]
fn the_identity_resample_gives_the_plain_metrics() {
    let reference = bootstrap_reference(&ellipsoids(6, 0.8, 1.2, 1));
    let generated = reference
        .measure_meshes(&ellipsoids(5, 0.7, 1.3, 2))
        .unwrap();
    let plain = reference.metrics(&generated).unwrap();
    let identity: Vec<usize> = (0..6).collect();
    let resampled = reference.resampled_metrics(&generated, &identity).unwrap();
    assert_eq!(plain.mmd, resampled.mmd);
    assert_eq!(plain.cov, resampled.cov);
    assert_eq!(plain.nna, resampled.nna);
    assert!((plain.jsd - resampled.jsd).abs() < 1e-12);
    // And the plain metrics are what `score_meshes` reports.
    let score = reference.score_meshes(&ellipsoids(5, 0.7, 1.3, 2)).unwrap();
    assert_eq!(score.metrics.mmd, plain.mmd);
    assert_eq!(score.metrics.cov, plain.cov);
}

#[test]
fn copies_count_as_their_shape_for_mmd_and_cov() {
    // Two generated shapes; reference shapes 0, 1, 2. Generated 0 is nearest to 0,
    // generated 1 nearest to 2 (1 is nobody's nearest).
    let gen_ref = matrix(2, 3, &[0.1, 0.5, 0.9, 0.8, 0.6, 0.2]);
    assert_eq!(coverage(&gen_ref).unwrap(), 2.0 / 3.0);
    // Resample [0, 0, 1]: shape 2 is absent, so generated 1's nearest becomes 1; every
    // entry is covered, copies of 0 included.
    assert_eq!(resampled_coverage(&gen_ref, &[0, 0, 1]).unwrap(), 1.0);
    // Resample [1, 1, 2]: generated 0 now picks 1, generated 1 picks 2: all covered.
    assert_eq!(resampled_coverage(&gen_ref, &[1, 1, 2]).unwrap(), 1.0);
    // Resample [0, 1, 1]: generated 0 → 0, generated 1 → 1 (0.6 < 0.8): all covered.
    assert_eq!(resampled_coverage(&gen_ref, &[0, 1, 1]).unwrap(), 1.0);
    // Resample [0, 0, 2]: 0 and 2 covered, three entries → 1.
    assert_eq!(resampled_coverage(&gen_ref, &[0, 0, 2]).unwrap(), 1.0);
    // Only generated 0 and the resample [1, 1, 2] minus generated 1: one shape → 1 of 3
    // entries when 2 is the pick of the only generated shape.
    let one = matrix(1, 3, &[0.1, 0.5, 0.2]);
    assert_eq!(resampled_coverage(&one, &[1, 2, 2]).unwrap(), 2.0 / 3.0);
    assert_eq!(resampled_coverage(&one, &[1, 1, 2]).unwrap(), 1.0 / 3.0);
    // MMD averages column minima over the entries, copies weighted by their count.
    let cols = select_columns(&gen_ref, &[0, 0, 2]).unwrap();
    let mmd = minimum_matching_distance(&cols).unwrap();
    assert!((mmd - (0.1 + 0.1 + 0.2) / 3.0).abs() < 1e-15);
}

#[test]
fn copies_are_not_each_others_leave_one_out_neighbour() {
    // Reference shapes 0 and 1 far apart; generated shape close to 0.
    let ref_ref = matrix(2, 2, &[0.0, 1.0, 1.0, 0.0]);
    let gen_ref = matrix(1, 2, &[0.1, 0.9]);
    let gen_gen = matrix(1, 1, &[0.0]);
    let reference = select_reference(&ref_ref, &[0, 0, 1]).unwrap();
    assert_eq!(reference.get(0, 1), f64::INFINITY);
    assert_eq!(reference.get(0, 2), 1.0);
    let columns = select_columns(&gen_ref, &[0, 0, 1]).unwrap();
    // Generated: its only own-set neighbour is none (∞) > 0.1 → misclassified.
    // Each copy of 0: own set (not its copy) at 1.0 > generated's 0.1 → misclassified.
    // Shape 1: own set at 1.0 > generated's 0.9 → misclassified. Accuracy 0.
    assert_eq!(
        one_nn_accuracy(&gen_gen, &reference, &columns).unwrap(),
        0.0
    );
    // Were the copies allowed to neighbour each other at 0, both would count as correct.
    let naive = matrix(3, 3, &[0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0]);
    assert_eq!(one_nn_accuracy(&gen_gen, &naive, &columns).unwrap(), 0.5);
}

#[test]
fn resampled_histograms_sum_the_copies() {
    let grid = GridBox::unit(4).unwrap();
    let a = OccupancyGrid::from_clouds(&[vec![Vec3::splat(-0.9), Vec3::splat(0.9)]], &grid);
    let b = OccupancyGrid::from_clouds(&[vec![Vec3::splat(0.9)]], &grid);
    let sum = resampled_occupancy(&[a.clone(), b.clone()], &[0, 1, 1]).unwrap();
    assert_eq!(sum.total, 4);
    let v_hi = grid.voxel(Vec3::splat(0.9)).unwrap();
    let v_lo = grid.voxel(Vec3::splat(-0.9)).unwrap();
    assert_eq!(sum.counts[&v_hi], 3);
    assert_eq!(sum.counts[&v_lo], 1);
    assert!(resampled_occupancy(&[a, b], &[2]).is_err());
}

#[test]
fn resamples_are_seeded_and_in_range() {
    let a = resample_indices(50, &mut StdRng::seed_from_u64(9));
    let b = resample_indices(50, &mut StdRng::seed_from_u64(9));
    assert_eq!(a, b);
    assert_eq!(a.len(), 50);
    assert!(a.iter().all(|&i| i < 50));
    // With replacement: 50 draws from 50 almost surely repeat one (P(no repeat) = 50!/50⁵⁰).
    let mut sorted = a.clone();
    sorted.sort();
    sorted.dedup();
    assert!(sorted.len() < 50);
}

#[test]
fn percentile_intervals_follow_numpys_linear_quantiles() {
    let samples: Vec<f64> = (1..=100).rev().map(f64::from).collect();
    let i = Interval::percentile(&samples, 0.9).unwrap();
    // numpy.percentile(range(1, 101), [5, 95]) = [5.95, 95.05].
    assert!((i.lo - 5.95).abs() < 1e-12, "{}", i.lo);
    assert!((i.hi - 95.05).abs() < 1e-12, "{}", i.hi);
    assert!((i.mean - 50.5).abs() < 1e-12);
    // numpy.std(range(1, 101), ddof=1) = 29.011491975882016.
    assert!((i.std - 29.011491975882016).abs() < 1e-9);
    let zero_free = Interval::percentile(&[0.5, 1.0, 2.0], 0.5).unwrap();
    assert!(zero_free.excludes_zero());
    assert!(
        !Interval::percentile(&[-1.0, 1.0], 0.9)
            .unwrap()
            .excludes_zero()
    );
    // [5.95, 95.05] and [0.75, 1.5] are apart; [40, 60] lies inside the first.
    assert!(!i.overlaps(&zero_free) && !zero_free.overlaps(&i));
    let inside = Interval::percentile(&[40.0, 60.0], 0.99).unwrap();
    assert!(i.overlaps(&inside) && inside.overlaps(&i));
    assert!(Interval::percentile(&[], 0.9).is_err());
    assert!(Interval::percentile(&[1.0, f64::NAN], 0.9).is_err());
    assert!(Interval::percentile(&[1.0], 1.0).is_err());
}

#[test]
fn bad_resamples_are_rejected() {
    let gen_ref = matrix(1, 2, &[0.1, 0.2]);
    assert!(select_columns(&gen_ref, &[]).is_err());
    assert!(select_columns(&gen_ref, &[2]).is_err());
    assert!(resampled_coverage(&gen_ref, &[5]).is_err());
    assert!(select_reference(&gen_ref, &[0]).is_err());
}
