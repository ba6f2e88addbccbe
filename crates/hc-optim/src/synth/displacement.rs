//! Known displacement fields of the kind HeadCraft registers: hair volumes of several
//! styles on the scalp, beards, and fine facial detail.
//!
//! Each field is a height `h(p)` (metres, along the outward normal of the posed dense
//! surface) evaluated at the *rest* position of every dense vertex in the procedural
//! head's frame (FLAME-like: y up, z forward, eyes at y ≈ 0.056), so it is attached to the
//! topology and follows the head when it is posed. All fields are smooth except where
//! noted; randomness (pattern phases) is seeded.

use glam::{DVec3, Vec3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::head::procedural::shape::{OFFSET, kernel, q2, smoothstep};

/// Hair styles.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HairStyle {
    Bald,
    /// ~6 mm of volume over the scalp.
    Short,
    /// ~15 mm over the scalp and ~22 mm hanging over the back of the neck.
    Long,
    /// Short hair with a bun (~35 mm) at the back of the crown.
    Bun,
    /// ~16 mm with curly ridges of ±6 mm.
    Curly,
}

impl HairStyle {
    /// All styles, in a fixed order (datasets cycle through them).
    pub const ALL: [HairStyle; 5] = [
        HairStyle::Short,
        HairStyle::Long,
        HairStyle::Bun,
        HairStyle::Curly,
        HairStyle::Bald,
    ];
}

/// What to put on a head.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DetailSpec {
    pub hair: HairStyle,
    /// Beard amount in [0, 1] (1: ~6 mm on the chin and jaw, with a moustache).
    pub beard: f64,
    /// Scale of the fine facial detail (forehead wrinkles 0.4 mm, pores 0.15 mm at 1).
    pub fine_detail: f64,
    /// Seed of the pattern phases.
    pub seed: u64,
}

/// A band-limited pseudo-noise in [−1, 1]: the mean of sinusoids with seeded directions
/// and phases at spatial frequency `freq` (rad/m).
struct Noise {
    waves: Vec<(DVec3, f64)>,
}

impl Noise {
    fn new(rng: &mut StdRng, freq: f64, count: usize) -> Noise {
        let waves = (0..count)
            .map(|_| {
                let d = DVec3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                )
                .normalize_or(DVec3::X);
                (
                    d * freq * rng.random_range(0.8..1.25),
                    rng.random_range(0.0..std::f64::consts::TAU),
                )
            })
            .collect();
        Noise { waves }
    }

    fn at(&self, p: DVec3) -> f64 {
        self.waves
            .iter()
            .map(|(k, ph)| (k.dot(p) + ph).sin())
            .sum::<f64>()
            / self.waves.len().max(1) as f64
    }
}

/// Scalp mask in [0, 1] at a local point: above a hairline that runs from the forehead
/// (y = 0.055) to the nape (y = −0.07), away from the ears.
pub fn scalp_mask(l: DVec3) -> f64 {
    let phi = l.x.atan2(l.z);
    let c = phi.cos();
    let hairline = 0.055 * 0.5 * (1.0 + c) - 0.07 * 0.5 * (1.0 - c);
    let z_side = l.z;
    let ear = kernel(q2(z_side, l.y, -0.012, -0.014, 0.026, 0.042))
        * smoothstep(0.5, 0.8, phi.sin().abs());
    smoothstep(hairline - 0.004, hairline + 0.016, l.y) * (1.0 - ear.min(1.0))
}

/// Heights `[V]` (metres, along the outward normal) at rest positions `rest` `[V]`
/// (model coordinates of the procedural head).
pub fn displacement_heights(rest: &[Vec3], spec: &DetailSpec) -> Vec<f32> {
    let mut rng = StdRng::seed_from_u64(spec.seed);
    let coarse = Noise::new(&mut rng, 120.0, 6);
    let fine = Noise::new(&mut rng, 600.0, 8);
    let pores = Noise::new(&mut rng, 2500.0, 8);
    let bun_dir = DVec3::new(rng.random_range(-0.15..0.15), 0.55, -0.83).normalize();
    rest.iter()
        .map(|p| {
            let l = p.as_dvec3() - OFFSET;
            let dir = l.normalize_or_zero();
            let m = scalp_mask(l);
            let phi = l.x.atan2(l.z);
            let hair = match spec.hair {
                HairStyle::Bald => 0.0,
                HairStyle::Short => m * 0.006 * (1.0 + 0.2 * coarse.at(l)),
                HairStyle::Long => {
                    let back = smoothstep(0.3, -0.3, phi.cos());
                    let hang =
                        0.022 * back * smoothstep(-0.17, -0.1, l.y) * smoothstep(0.02, -0.04, l.y);
                    m * 0.015 * (1.0 + 0.15 * coarse.at(l) + 0.1 * fine.at(l)) + hang
                }
                HairStyle::Bun => {
                    let bun = 0.035 * kernel((dir - bun_dir).length_squared() / 0.12);
                    m * (0.005 * (1.0 + 0.2 * coarse.at(l)) + bun)
                }
                HairStyle::Curly => {
                    let ridges = (l.x * 260.0).sin() * (l.y * 260.0).sin() * (l.z * 260.0).sin();
                    m * (0.016 + 0.006 * ridges + 0.002 * fine.at(l))
                }
            };
            let front = smoothstep(0.3, 0.6, phi.cos());
            let lips = kernel(q2(l.x, l.y, 0.0, -0.045, 0.03, 0.011))
                .max(kernel(q2(l.x, l.y, 0.0, -0.058, 0.026, 0.011)));
            let chin = smoothstep(-0.052, -0.066, l.y) * smoothstep(-0.13, -0.105, l.y);
            let moustache = kernel(q2(l.x, l.y, 0.0, -0.037, 0.03, 0.007));
            let beard = spec.beard
                * front
                * (1.0 - lips)
                * (chin + moustache).min(1.0)
                * 0.006
                * (1.0 + 0.3 * fine.at(l));
            let face = smoothstep(0.2, 0.5, phi.cos()) * (1.0 - m);
            let wrinkles =
                0.0004 * (700.0 * l.y).sin() * kernel(q2(l.x, l.y, 0.0, 0.05, 0.05, 0.014));
            let detail = spec.fine_detail * face * (wrinkles + 0.00015 * pores.at(l));
            (hair + beard + detail) as f32
        })
        .collect()
}
