//! Random heads, expression sequences, and detailed heads that follow any pose.

use std::path::Path;

use burn::tensor::Device;
use glam::Vec3;
use hc_geom::TriMesh;
use hc_geom::io::read_npy_f64;
use hc_geom::mesh::vertex_one_rings;
use hc_geom::tensor::tensor_to_points;
use hc_geom::uv::UvMap;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use super::DetailConfig;
use super::apply::{apply_map, reassemble_map, smooth_face_half};
use super::dense::DenseTemplate;
use super::frames::{from_local, tangent_frames, to_local};
use super::smooth::{dilate, presmooth, seam_band, seam_jump, smooth_subset};
use crate::error::{OptimError, Result};
use crate::head::{HeadModel, ParamDims};

pub use crate::synth::ParamValues;

/// Per-group statistics random heads are drawn from (HeadCraft's recipe: shape,
/// expression ×3 std and jaw from the statistics of real fits; NeRSemble for FLAME).
/// Coefficients are in the model's units (σ for FLAME and the procedural head).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HeadStatistics {
    pub shape_std: f64,
    pub expression_std: f64,
    /// The recipe's factor on the expression std (3).
    pub expression_factor: f64,
    /// Jaw opening (rotation about x, radians): mean and std, clamped at 0.
    pub jaw_mean: f64,
    pub jaw_std: f64,
    /// Expression coefficients are blendshape weights in [0, 1] (ICT): a random head
    /// activates one to four of them at weights up to `expression_std ·
    /// expression_factor`, instead of drawing every component from a Gaussian.
    #[serde(default)]
    pub blendshapes: bool,
}

impl HeadStatistics {
    /// The distribution `headcraft synth` draws the procedural head from: identity 0.8 σ,
    /// expression 0.2 σ (× 3 = 0.6 σ), jaw 0.1 ± 0.05 rad.
    pub fn procedural() -> HeadStatistics {
        HeadStatistics {
            shape_std: 0.8,
            expression_std: 0.2,
            expression_factor: 3.0,
            jaw_mean: 0.1,
            jaw_std: 0.05,
            blendshapes: false,
        }
    }

    /// The ICT Face Model's: identity N(0, 1) (its modes are unit-variance principal
    /// components), one to four blendshapes at weights up to 0.2 × 3; the jaw opens
    /// through the `jawOpen` blendshape, not a joint.
    pub fn ict() -> HeadStatistics {
        HeadStatistics {
            shape_std: 1.0,
            expression_std: 0.2,
            expression_factor: 3.0,
            jaw_mean: 0.0,
            jaw_std: 0.0,
            blendshapes: true,
        }
    }

    /// The statistics that go with a model's parameter prior.
    pub fn for_prior(prior: &crate::head::ParamPrior) -> HeadStatistics {
        match prior.expression {
            crate::head::ExpressionPrior::Blendshapes => HeadStatistics {
                shape_std: prior.identity_std,
                ..HeadStatistics::ict()
            },
            crate::head::ExpressionPrior::Gaussian { .. } => HeadStatistics::procedural(),
        }
    }
}

fn gauss(rng: &mut StdRng) -> f64 {
    rng.sample(rand_distr::StandardNormal)
}

/// A random head from `stats`, seeded: identity (when `identity`, else the template's),
/// expression and jaw (joint 2's x rotation when the model has ≥ 3 joints); components
/// clamped to ±3 σ of their distribution.
pub fn random_params(
    dims: ParamDims,
    stats: &HeadStatistics,
    identity: bool,
    seed: u64,
) -> ParamValues {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut p = ParamValues::zeros(dims);
    let draw = |rng: &mut StdRng, s: f64| (s * gauss(rng)).clamp(-3.0 * s, 3.0 * s);
    if identity {
        p.shape
            .iter_mut()
            .for_each(|x| *x = draw(&mut rng, stats.shape_std));
    }
    let es = stats.expression_std * stats.expression_factor;
    if stats.blendshapes {
        let n = p.expression.len();
        if n > 0 {
            for _ in 0..rng.random_range(1..=4.min(n)) {
                p.expression[rng.random_range(0..n)] = rng.random_range(0.0..=es.clamp(0.0, 1.0));
            }
        }
    } else {
        p.expression
            .iter_mut()
            .for_each(|x| *x = draw(&mut rng, es));
    }
    if dims.joints >= 3 {
        p.pose[6] = (stats.jaw_mean + draw(&mut rng, stats.jaw_std)).max(0.0);
    }
    p
}

/// `[frames][num_expression]` expression coefficients, generated as the paper animates
/// its samples: a random subset of the first `min(10, E)` components (each kept with
/// probability ½, at least one) swings through `±amplitude` (2) with a random sign,
/// `ψ_k(t) = s_k · amplitude · sin(2π t / frames)`: neutral, one extreme, the other, back.
pub fn expression_sequence(
    num_expression: usize,
    frames: usize,
    amplitude: f64,
    seed: u64,
) -> Vec<Vec<f64>> {
    let mut rng = StdRng::seed_from_u64(seed);
    let k = num_expression.min(10);
    let mut signs: Vec<f64> = (0..k)
        .map(|_| {
            if rng.random::<bool>() {
                if rng.random::<bool>() { 1.0 } else { -1.0 }
            } else {
                0.0
            }
        })
        .collect();
    if k > 0 && signs.iter().all(|s| *s == 0.0) {
        signs[rng.random_range(0..k)] = 1.0;
    }
    (0..frames)
        .map(|t| {
            let a = amplitude * (std::f64::consts::TAU * t as f64 / frames.max(1) as f64).sin();
            let mut e = vec![0.0; num_expression];
            e[..k].iter_mut().zip(&signs).for_each(|(x, s)| *x = s * a);
            e
        })
        .collect()
}

/// The blendshape pairs a [`blendshape_sequence`] plays, in order: a smile, the jaw
/// opening, a blink (ARKit names, as ICT's).
pub const PERFORMANCE: [(&str, &[&str]); 3] = [
    ("smile", &["mouthSmile_L", "mouthSmile_R"]),
    ("jaw open", &["jawOpen"]),
    ("blink", &["eyeBlink_L", "eyeBlink_R"]),
];

/// `[frames][names.len()]` weights of a short performance on named blendshapes: each act
/// of [`PERFORMANCE`] whose blendshapes the model has rises and falls in its own third of
/// the sequence, `w(t) = peak · sin²(π (t + ½) / T_act)` for frame t of an act of
/// T_act frames.
/// `None` when the model has none of them (then use [`expression_sequence`]).
pub fn blendshape_sequence(names: &[String], frames: usize, peak: f64) -> Option<Vec<Vec<f64>>> {
    let acts: Vec<Vec<usize>> = PERFORMANCE
        .iter()
        .map(|(_, shapes)| {
            shapes
                .iter()
                .filter_map(|s| names.iter().position(|n| n == s))
                .collect::<Vec<usize>>()
        })
        .filter(|a| !a.is_empty())
        .collect();
    if acts.is_empty() {
        return None;
    }
    let peak = peak.clamp(0.0, 1.0);
    Some(
        (0..frames)
            .map(|t| {
                let mut w = vec![0.0; names.len()];
                // Which act frame t is in, and where in it (frames sampled at their
                // midpoints, so even one frame per act shows the act at its peak).
                let act = (t * acts.len() / frames.max(1)).min(acts.len() - 1);
                let start = act * frames / acts.len();
                let end = ((act + 1) * frames / acts.len()).max(start + 1);
                let phase = (t - start) as f64 / (end - start) as f64 + 0.5 / (end - start) as f64;
                let v = peak * (std::f64::consts::PI * phase).sin().powi(2);
                for &i in &acts[act] {
                    w[i] = v;
                }
                w
            })
            .collect(),
    )
}

/// An expression sequence from a `.npy` file `[T, K]` (K ≤ `num_expression`; missing
/// components are 0). Errors name the file.
pub fn read_expression_sequence(path: &Path, num_expression: usize) -> Result<Vec<Vec<f64>>> {
    let a = read_npy_f64(path)?;
    let bad = |reason: String| OptimError::BadValue {
        origin: path.display().to_string(),
        key: "expressions".into(),
        reason,
    };
    let shape = a.shape().to_vec();
    if shape.len() != 2 || shape[0] == 0 || shape[1] > num_expression {
        return Err(bad(format!(
            "shape {shape:?}; expected [frames > 0, K ≤ {num_expression}]"
        )));
    }
    let flat: Vec<f64> = a.iter().copied().collect();
    if flat.iter().any(|x| !x.is_finite()) {
        return Err(bad("non-finite coefficient".into()));
    }
    Ok(flat
        .chunks(shape[1])
        .map(|row| {
            let mut e = vec![0.0; num_expression];
            e[..row.len()].copy_from_slice(row);
            e
        })
        .collect())
}

/// Vertices `[V]` of a head model at one set of parameters.
pub fn model_vertices(
    model: &dyn HeadModel,
    params: &ParamValues,
    device: &Device,
) -> Result<Vec<Vec3>> {
    let v = model.vertices(&params.to_params(device))?;
    let [_, n, _] = v.dims();
    Ok(tensor_to_points(v.reshape([n, 3]))?)
}

/// How the seam smoothing changed the map's jump across seams.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeamStats {
    /// Vertices smoothed (seam band after dilation).
    pub band_vertices: usize,
    /// Largest offset difference across an edge at a seam vertex, before and after.
    pub jump_before: f32,
    pub jump_after: f32,
    /// Largest move of the template itself on the band (positions smoothed, as the
    /// official code does; 0 when only offsets are smoothed).
    pub template_moved: f32,
}

/// A detailed head: a pre-smoothed dense template, the map's offsets on it (post-processed)
/// and those offsets in the template's tangent frames, so any pose carries them.
#[derive(Clone, Debug)]
pub struct DetailedHead {
    pub dense: DenseTemplate,
    pub config: DetailConfig,
    rings: Vec<Vec<u32>>,
    /// `[V']` the pre-smoothed dense template the map was applied to.
    pub neutral: Vec<Vec3>,
    /// `[V']` the detailed head at that pose.
    pub detailed: Vec<Vec3>,
    /// `[V']` `detailed − neutral` in the neutral's tangent frames.
    pub local: Vec<Vec3>,
    pub seam: SeamStats,
    /// Regions the pre-smoothing asked for that the template lacks.
    pub missing_regions: Vec<String>,
}

impl DetailedHead {
    /// Apply `map` (`[3, R, R]` offsets or a `[6, S, S]` training sample, times `scale`
    /// into the mesh's units) to the dense template of a head with coarse vertices
    /// `coarse` (`[V]`, the template's topology), post-processed as `config` says:
    /// pre-smoothing of the dense template, face-half smoothing of the map, sampling at
    /// the dense UVs, seam smoothing.
    pub fn new(
        dense: DenseTemplate,
        coarse: &[Vec3],
        map: &UvMap,
        scale: f32,
        config: &DetailConfig,
    ) -> Result<DetailedHead> {
        let faces = dense.mesh.faces().to_vec();
        let n = dense.mesh.num_vertices();
        let rings = vertex_one_rings(n, &faces);
        let raw = dense.derive(coarse, config.derivation)?;
        let (neutral, missing_regions) =
            presmooth(&raw, &faces, &dense.regions, &config.presmooth)?;
        let res = config
            .map_resolution
            .unwrap_or(map.width() * if map.channels() == 6 { 2 } else { 1 });
        let mut map = reassemble_map(map, res)?;
        if config.smooth_face {
            map = smooth_face_half(&map)?;
        }
        let applied = apply_map(&neutral, &faces, &dense.layout, &map, scale)?;
        let seam =
            hc_geom::uv::seam_vertices(n, &faces, &dense.layout, hc_geom::uv::SEAM_TOLERANCE)?;
        let offsets =
            |p: &[Vec3]| -> Vec<Vec3> { p.iter().zip(&neutral).map(|(a, b)| *a - *b).collect() };
        let jump_before = seam_jump(&offsets(&applied), &rings, &seam);
        let band = dilate(
            &seam_band(n, &faces, &dense.layout)?,
            &rings,
            config.seam_rings,
        );
        // The seam jump after smoothing is measured on the map's part alone: against the
        // template smoothed the same way when the positions are smoothed (the smoothing is
        // linear, so that difference is the smoothed offsets).
        let it = config.seam_iterations;
        let (detailed, jump_after, template_moved) = if it == 0 {
            let j = seam_jump(&offsets(&applied), &rings, &seam);
            (applied, j, 0.0)
        } else if config.seam_smooth_offsets {
            let d = smooth_subset(&offsets(&applied), &rings, &band, 1.0, it)?;
            let j = seam_jump(&d, &rings, &seam);
            (
                neutral.iter().zip(&d).map(|(p, d)| *p + *d).collect(),
                j,
                0.0,
            )
        } else {
            let smoothed = smooth_subset(&applied, &rings, &band, 1.0, it)?;
            let base = smooth_subset(&neutral, &rings, &band, 1.0, it)?;
            let d: Vec<Vec3> = smoothed.iter().zip(&base).map(|(a, b)| *a - *b).collect();
            let moved = base
                .iter()
                .zip(&neutral)
                .map(|(a, b)| (*a - *b).length())
                .fold(0.0, f32::max);
            (smoothed, seam_jump(&d, &rings, &seam), moved)
        };
        let frames = tangent_frames(&neutral, &faces, &rings)?;
        let local = to_local(&frames, &offsets(&detailed));
        Ok(DetailedHead {
            dense,
            config: config.clone(),
            rings,
            neutral,
            detailed,
            local,
            seam: SeamStats {
                band_vertices: band.iter().filter(|b| **b).count(),
                jump_before,
                jump_after,
                template_moved,
            },
            missing_regions,
        })
    }

    /// `[V']` the detailed head on a coarse mesh `coarse` (`[V]`) of the same topology:
    /// its dense template (derived and pre-smoothed as at construction) plus the offsets
    /// carried by that template's tangent frames, `x_i = x̄_i + F_i l_i`.
    pub fn pose(&self, coarse: &[Vec3]) -> Result<Vec<Vec3>> {
        let faces = self.dense.mesh.faces();
        let raw = self.dense.derive(coarse, self.config.derivation)?;
        let (base, _) = presmooth(&raw, faces, &self.dense.regions, &self.config.presmooth)?;
        let frames = tangent_frames(&base, faces, &self.rings)?;
        let d = from_local(&frames, &self.local);
        Ok(base.iter().zip(&d).map(|(p, d)| *p + *d).collect())
    }

    /// A mesh of the dense topology with `positions`.
    pub fn mesh(&self, positions: Vec<Vec3>) -> Result<TriMesh> {
        Ok(self.dense.mesh.with_positions(positions)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_sequence_swings_a_subset_of_the_first_ten_through_two() {
        let s = expression_sequence(12, 8, 2.0, 3);
        assert_eq!(s.len(), 8);
        assert!(s[0].iter().all(|x| *x == 0.0));
        let peak = &s[2];
        assert!(peak.iter().any(|x| (x.abs() - 2.0).abs() < 1e-9));
        assert!(
            peak.iter()
                .all(|x| *x == 0.0 || (x.abs() - 2.0).abs() < 1e-9)
        );
        assert!(peak[10..].iter().all(|x| *x == 0.0));
        assert_eq!(s, expression_sequence(12, 8, 2.0, 3));
    }

    #[test]
    fn the_performance_smiles_opens_the_jaw_and_blinks_in_turn() {
        let names: Vec<String> = [
            "eyeBlink_L",
            "eyeBlink_R",
            "jawOpen",
            "mouthSmile_L",
            "mouthSmile_R",
            "noseSneer_L",
        ]
        .map(String::from)
        .to_vec();
        let s = blendshape_sequence(&names, 30, 0.8).unwrap();
        assert_eq!(s.len(), 30);
        assert!(
            s.iter()
                .all(|w| w.len() == 6 && w.iter().all(|x| (0.0..=0.8 + 1e-12).contains(x)))
        );
        // Frames 0–9 smile, 10–19 open the jaw, 20–29 blink, each peaking mid-act; the
        // sneer never moves.
        let peak_of =
            |range: std::ops::Range<usize>, i: usize| range.map(|t| s[t][i]).fold(0.0, f64::max);
        assert!(peak_of(0..10, 3) > 0.78 && peak_of(0..10, 4) > 0.78 && peak_of(0..10, 2) == 0.0);
        assert!(
            peak_of(10..20, 2) > 0.78 && peak_of(10..20, 0) == 0.0 && peak_of(10..20, 3) == 0.0
        );
        assert!(peak_of(20..30, 0) > 0.78 && peak_of(20..30, 1) > 0.78);
        assert!(s.iter().all(|w| w[5] == 0.0));
        assert!(s[0][3] < 0.05 && s[9][3] < 0.05);
        // One frame per act still moves the head.
        let short = blendshape_sequence(&names, 3, 0.8).unwrap();
        assert!((short[0][3] - 0.8).abs() < 1e-9 && (short[1][2] - 0.8).abs() < 1e-9);
        assert!(blendshape_sequence(&["other".to_string()], 10, 1.0).is_none());
    }

    #[test]
    fn blendshape_heads_have_a_few_weights_in_the_unit_range() {
        let dims = ParamDims {
            shape: 4,
            expression: 53,
            joints: 1,
        };
        let st = HeadStatistics::ict();
        for seed in 0..20 {
            let p = random_params(dims, &st, true, seed);
            let active = p.expression.iter().filter(|x| **x != 0.0).count();
            assert!(active <= 4, "{active} blendshapes active");
            assert!(p.expression.iter().all(|x| (0.0..=0.6).contains(x)));
        }
    }

    #[test]
    fn random_heads_are_seeded_and_keep_the_template_identity_unless_asked() {
        let dims = ParamDims {
            shape: 4,
            expression: 3,
            joints: 5,
        };
        let st = HeadStatistics::procedural();
        let a = random_params(dims, &st, false, 1);
        assert!(a.shape.iter().all(|x| *x == 0.0));
        assert!(a.expression.iter().any(|x| *x != 0.0));
        let b = random_params(dims, &st, true, 1);
        assert!(b.shape.iter().any(|x| *x != 0.0));
        assert_eq!(b, random_params(dims, &st, true, 1));
        assert!(b.pose[6] >= 0.0);
    }
}
