//! Umeyama similarity alignment and the 3×3 Jacobi SVD.

use glam::{DMat3, DVec3, Mat3, Quat, Vec3};
use hc_optim::align::{svd3, umeyama};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn random_mat(rng: &mut StdRng) -> DMat3 {
    DMat3::from_cols_array(&std::array::from_fn(|_| rng.random_range(-1.0..1.0)))
}

fn check_svd(a: DMat3) {
    let s = svd3(a);
    let recon = s.u * DMat3::from_diagonal(s.sigma) * s.v.transpose();
    let err = (recon - a)
        .to_cols_array()
        .iter()
        .map(|x| x.abs())
        .fold(0.0, f64::max);
    assert!(err < 1e-12, "reconstruction error {err} for {a:?}");
    for m in [s.u, s.v] {
        let e = (m.transpose() * m - DMat3::IDENTITY)
            .to_cols_array()
            .iter()
            .map(|x| x.abs())
            .fold(0.0, f64::max);
        assert!(e < 1e-12, "not orthogonal: {e}");
    }
    assert!(s.sigma.x >= s.sigma.y && s.sigma.y >= s.sigma.z && s.sigma.z >= 0.0);
}

#[test]
fn svd3_reconstructs_random_and_degenerate_matrices() {
    let mut rng = StdRng::seed_from_u64(5);
    for _ in 0..200 {
        check_svd(random_mat(&mut rng));
    }
    // Rank 2, rank 1, zero, a reflection, repeated singular values.
    let u = DVec3::new(1.0, 2.0, -0.5);
    let w = DVec3::new(-0.3, 0.1, 0.9);
    check_svd(DMat3::from_cols(u, w, u + w));
    check_svd(DMat3::from_cols(u, 2.0 * u, -u));
    check_svd(DMat3::ZERO);
    check_svd(DMat3::from_diagonal(DVec3::new(1.0, 1.0, -1.0)));
    check_svd(DMat3::from_diagonal(DVec3::new(2.0, 2.0, 2.0)));
    // Known singular values.
    let s = svd3(DMat3::from_diagonal(DVec3::new(-3.0, 1.0, 2.0)));
    assert!((s.sigma - DVec3::new(3.0, 2.0, 1.0)).abs().max_element() < 1e-14);
}

fn angle_between(a: Mat3, b: Mat3) -> f32 {
    let q = Quat::from_mat3(&(a.transpose() * b));
    q.to_axis_angle()
        .1
        .to_degrees()
        .abs()
        .min(360.0 - q.to_axis_angle().1.to_degrees().abs())
}

#[test]
fn umeyama_recovers_a_known_similarity_under_noise() {
    let mut rng = StdRng::seed_from_u64(11);
    // Gaussian noise, σ = 0.1 mm on a 10 cm landmark spread.
    let noise = rand_distr::Normal::new(0.0f32, 1e-4).unwrap();
    let gauss = |rng: &mut StdRng| -> f32 { rng.sample(noise) };
    for trial in 0..10 {
        let axis = Vec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        )
        .normalize();
        let rot = Mat3::from_quat(Quat::from_axis_angle(axis, rng.random_range(-3.0..3.0)));
        let scale = rng.random_range(0.5f32..4.0);
        let t = Vec3::new(0.3, -0.1, 1.2);
        let src: Vec<Vec3> = (0..68)
            .map(|_| {
                Vec3::new(
                    rng.random_range(-0.05..0.05),
                    rng.random_range(-0.05..0.05),
                    rng.random_range(-0.02..0.02),
                )
            })
            .collect();
        let dst: Vec<Vec3> = src
            .iter()
            .map(|&p| {
                scale * (rot * p) + t + Vec3::new(gauss(&mut rng), gauss(&mut rng), gauss(&mut rng))
            })
            .collect();
        let sim = umeyama(&src, &dst, true).unwrap();
        let ang = angle_between(sim.rotation, rot);
        assert!(ang < 0.1, "trial {trial}: rotation off by {ang}°");
        assert!(
            (sim.scale / scale - 1.0).abs() < 1e-3,
            "trial {trial}: scale {} vs {scale}",
            sim.scale
        );
        assert!((sim.rotation.determinant() - 1.0).abs() < 1e-5);
        let resid = src
            .iter()
            .zip(&dst)
            .map(|(s, d)| (sim.apply(*s) - *d).length())
            .fold(0.0, f32::max);
        assert!(resid < 1e-3, "residual {resid}");
    }
}

#[test]
fn umeyama_rigid_and_exact() {
    let src = [
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 2.0, 0.0),
        Vec3::new(0.0, 0.0, 3.0),
    ];
    let rot = Mat3::from_quat(Quat::from_axis_angle(Vec3::Y, 0.7));
    let dst: Vec<Vec3> = src.iter().map(|&p| rot * p + Vec3::X).collect();
    let sim = umeyama(&src, &dst, false).unwrap();
    assert_eq!(sim.scale, 1.0);
    assert!(angle_between(sim.rotation, rot) < 1e-3);
    assert!((sim.translation - Vec3::X).length() < 1e-5);
}

#[test]
fn umeyama_never_returns_a_reflection() {
    // A mirrored copy: the best orthogonal map is a reflection; Umeyama must return the
    // best rotation instead (det +1).
    let mut rng = StdRng::seed_from_u64(2);
    let src: Vec<Vec3> = (0..30)
        .map(|_| {
            Vec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            )
        })
        .collect();
    let dst: Vec<Vec3> = src.iter().map(|p| Vec3::new(-p.x, p.y, p.z)).collect();
    let sim = umeyama(&src, &dst, true).unwrap();
    assert!((sim.rotation.determinant() - 1.0).abs() < 1e-5);
    assert!(umeyama(&src[..2], &dst[..2], true).is_err());
    assert!(umeyama(&[Vec3::ONE; 4], &dst[..4], true).is_err());
}
