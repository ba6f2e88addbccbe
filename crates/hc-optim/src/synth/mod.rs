//! Synthetic scans with known ground truth.
//!
//! A sample is: head-model parameters (identity, expression, pose, translation) → the
//! coarse head → Butterfly-subdivided dense head → plus a known displacement field (hair,
//! beard, fine detail; [`displacement`]) along its normals → scanned by a virtual
//! multi-view depth scanner ([`scanner`]: a different triangulation, depth noise, holes,
//! outliers). Everything that produced the scan is kept beside it: parameters, the dense
//! displaced surface, the displacement field, every scan vertex's noise-free position and
//! outlier flag, and the landmarks a detector would report (with noise).

pub mod depth_frames;
pub mod displacement;
pub mod scanner;

use std::path::Path;

use burn::tensor::{Device, Tensor};
use glam::Vec3;
use hc_geom::io::{PlyEncoding, write_atomic, write_npy, write_ply, write_png};
use hc_geom::mesh::per_vertex_normals;
use hc_geom::render::{OrthoView, render_shaded_views};
use hc_geom::subdiv::{Subdivision, butterfly_uniform};
use hc_geom::tensor::tensor_to_f64;
use hc_geom::{GeomError, TriMesh};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

pub use depth_frames::{DEPTH_VIEWS, depth_view, write_depth_frames};
pub use displacement::{DetailSpec, HairStyle, displacement_heights};
pub use scanner::{Scan, ScannerConfig, scan_surface};

use crate::align::{Similarity, umeyama};
use crate::error::{OptimError, Result};
use crate::head::{
    ExpressionPrior, HeadModel, HeadParams, ParamDims, ParamPrior, ProceduralConfig, ProceduralHead,
};

/// Head-model parameters as plain vectors (one head).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParamValues {
    pub shape: Vec<f64>,
    pub expression: Vec<f64>,
    pub pose: Vec<f64>,
    pub translation: Vec<f64>,
}

impl ParamValues {
    /// All zeros for a model of `dims`.
    pub fn zeros(dims: ParamDims) -> Self {
        ParamValues {
            shape: vec![0.0; dims.shape],
            expression: vec![0.0; dims.expression],
            pose: vec![0.0; 3 * dims.joints],
            translation: vec![0.0; 3],
        }
    }

    /// As batch-1 tensors on `device` (its default float dtype).
    pub fn to_params(&self, device: &Device) -> HeadParams {
        let dtype = hc_geom::backend::default_float_dtype(device);
        let t =
            |v: &[f64]| hc_geom::tensor::floats_to_tensor(v.to_vec(), [1, v.len()], device, dtype);
        HeadParams {
            shape: t(&self.shape),
            expression: t(&self.expression),
            pose: t(&self.pose),
            translation: t(&self.translation),
        }
    }

    /// Read back batch row 0 of `params`.
    pub fn from_params(params: &HeadParams) -> Result<Self> {
        let row = |t: &Tensor<2>| -> Result<Vec<f64>> {
            let w = t.dims()[1];
            Ok(tensor_to_f64(t.clone().narrow(0, 0, 1))?[..w].to_vec())
        };
        Ok(ParamValues {
            shape: row(&params.shape)?,
            expression: row(&params.expression)?,
            pose: row(&params.pose)?,
            translation: row(&params.translation)?,
        })
    }
}

/// One subject × expression to synthesise.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SubjectSpec {
    pub params: ParamValues,
    pub detail: DetailSpec,
}

fn gauss(rng: &mut StdRng) -> f64 {
    rng.sample(StandardNormal)
}

/// Random identity coefficients from `prior`: β ~ N(0, σ²) with σ = `prior.identity_std`,
/// clamped to ±2.5σ (no caricatures), seeded.
pub fn random_identity(dims: ParamDims, prior: &ParamPrior, seed: u64) -> Vec<f64> {
    let mut rng = StdRng::seed_from_u64(seed);
    let s = prior.identity_std;
    (0..dims.shape)
        .map(|_| (s * gauss(&mut rng)).clamp(-2.5 * s, 2.5 * s))
        .collect()
}

/// Blendshapes active in one random expression: at most this many.
const MAX_ACTIVE_BLENDSHAPES: usize = 4;

/// Random expression parameters for a model of `dims`: ψ from `prior` (Gaussian
/// components: N(0, σ²) clamped to ±2; blendshapes: one to four of them at weights in
/// [0.2, 0.9], the rest 0), a jaw opening in [0, 0.2] rad for a model with a jaw joint, a
/// small head rotation (≤ ~6°) and translation (≤ 1 cm). Joint order as FLAME: global,
/// neck, jaw, eyes (a one-joint model gets only the global rotation).
pub fn random_expression(
    dims: ParamDims,
    prior: &ParamPrior,
    seed: u64,
    neutral: bool,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut pose = vec![0.0; 3 * dims.joints];
    for p in pose.iter_mut().take(3) {
        *p = 0.1 * rng.random_range(-1.0..1.0);
    }
    let translation = (0..3).map(|_| rng.random_range(-0.01..0.01)).collect();
    if neutral {
        return (vec![0.0; dims.expression], pose, translation);
    }
    if dims.joints >= 3 {
        pose[6] = rng.random_range(0.0..0.2);
    }
    let psi = match prior.expression {
        ExpressionPrior::Gaussian { std } => (0..dims.expression)
            .map(|_| (std * gauss(&mut rng)).clamp(-2.0, 2.0))
            .collect(),
        ExpressionPrior::Blendshapes => {
            let mut psi = vec![0.0; dims.expression];
            if dims.expression > 0 {
                let active = rng.random_range(1..=MAX_ACTIVE_BLENDSHAPES.min(dims.expression));
                for _ in 0..active {
                    psi[rng.random_range(0..dims.expression)] = rng.random_range(0.2..0.9);
                }
            }
            psi
        }
    };
    (psi, pose, translation)
}

/// Settings of [`Synthesizer`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SynthConfig {
    /// Butterfly levels from the coarse head to the dense ground truth (uniform).
    pub dense_levels: u32,
    pub scanner: ScannerConfig,
    /// Standard deviation of the reported landmarks' error (a detector's), metres.
    pub landmark_noise: f32,
}

impl Default for SynthConfig {
    fn default() -> Self {
        SynthConfig {
            dense_levels: 2,
            scanner: ScannerConfig::default(),
            landmark_noise: 0.001,
        }
    }
}

/// A synthetic scan and everything that produced it.
#[derive(Clone, Debug)]
pub struct SyntheticScan {
    pub spec: SubjectSpec,
    /// The posed coarse head (what a FLAME fit should find).
    pub coarse: TriMesh,
    /// The posed dense head before displacement.
    pub dense: TriMesh,
    /// The scanned surface: `dense` + `displacement`.
    pub displaced: TriMesh,
    /// `[V_dense]` vector displacements (height × normal).
    pub displacement: Vec<Vec3>,
    pub scan: Scan,
    /// `[L]` landmarks on the coarse head, and as reported (with detector noise).
    pub landmarks_true: Vec<Vec3>,
    pub landmarks: Vec<Vec3>,
}

/// Makes synthetic scans from one head model: the dense topology and the rest-space
/// displacement coordinates are computed once.
pub struct Synthesizer<'a, M: HeadModel> {
    model: &'a M,
    device: Device,
    /// `None` for `dense_levels = 0` (the coarse head is the dense one).
    subdivision: Option<Subdivision>,
    /// The dense template's rest positions in the frame the displacement fields are
    /// written in (the procedural head's).
    detail_frame: Vec<Vec3>,
    /// Metres of the displacement fields' frame per metre of the model's.
    detail_scale: f32,
    /// Dense vertices that take no displacement (eyes, inner mouth).
    frozen: Vec<bool>,
    config: SynthConfig,
}

/// Regions that never carry hair or skin detail.
const UNDISPLACED_REGIONS: [&str; 3] = crate::head::model::HIDDEN_REGIONS;

/// The similarity that takes `model`'s rest landmarks onto the procedural head's, so
/// displacement fields written on the procedural head land on the same features of any
/// head model (identity for a model without landmarks).
fn detail_frame<M: HeadModel>(model: &M, device: &Device) -> Result<Similarity> {
    let identity = Similarity {
        rotation: glam::Mat3::IDENTITY,
        scale: 1.0,
        translation: Vec3::ZERO,
    };
    let Some(embedding) = model.landmark_embedding() else {
        return Ok(identity);
    };
    let reference = ProceduralHead::build(ProceduralConfig::coarse())?;
    if embedding.len() != reference.landmarks.len() {
        return Ok(identity);
    }
    let rest =
        |m: &dyn Fn(&HeadParams) -> Result<Tensor<3>>, dims: ParamDims| -> Result<Vec<Vec3>> {
            let v = tensor_to_f64(m(&HeadParams::zeros(1, dims, device))?)?;
            Ok(v.chunks_exact(3)
                .map(|c| Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32))
                .collect())
        };
    let src = rest(&|p| model.landmarks(p), model.dims())?;
    let mesh = &reference.template.mesh;
    let dst: Vec<Vec3> = reference
        .landmarks
        .faces()
        .iter()
        .zip(reference.landmarks.barycentrics())
        .map(|(&f, b)| {
            let t = mesh.faces()[f as usize];
            (0..3)
                .map(|c| mesh.positions()[t[c] as usize] * b[c] as f32)
                .sum()
        })
        .collect();
    umeyama(&src, &dst, true)
}

impl<'a, M: HeadModel> Synthesizer<'a, M> {
    /// Prepare for `model` evaluated on `device` (a plain CPU device is enough).
    pub fn new(model: &'a M, device: &Device, config: SynthConfig) -> Result<Self> {
        if config.dense_levels > 3 {
            return Err(OptimError::InvalidArgument(format!(
                "dense levels must be 0..=3, got {}",
                config.dense_levels
            )));
        }
        if !(config.landmark_noise.is_finite() && config.landmark_noise >= 0.0) {
            return Err(OptimError::InvalidArgument(
                "landmark noise must be ≥ 0".into(),
            ));
        }
        let subdivision = match config.dense_levels {
            0 => None,
            levels => Some(butterfly_uniform(&model.template().mesh, levels)?),
        };
        let regions = match &subdivision {
            Some(sub) => sub.operator.carry_regions(&model.template().regions)?,
            None => model.template().regions.clone(),
        };
        let dense_rest = subdivision
            .as_ref()
            .map_or(&model.template().mesh, |s| &s.mesh)
            .positions();
        let mut frozen = vec![false; dense_rest.len()];
        for name in UNDISPLACED_REGIONS {
            for &v in regions.get(name).unwrap_or(&[]) {
                frozen[v as usize] = true;
            }
        }
        let frame = detail_frame(model, device)?;
        let detail_frame = dense_rest.iter().map(|p| frame.apply(*p)).collect();
        Ok(Synthesizer {
            model,
            device: device.clone(),
            subdivision,
            detail_frame,
            detail_scale: frame.scale,
            frozen,
            config,
        })
    }

    /// The dense template (zero parameters).
    pub fn dense_template(&self) -> &TriMesh {
        self.subdivision
            .as_ref()
            .map_or(&self.model.template().mesh, |s| &s.mesh)
    }

    /// Synthesise one scan; `seed` drives the scanner and the landmark noise.
    pub fn synthesize(&self, spec: &SubjectSpec, seed: u64) -> Result<SyntheticScan> {
        let params = spec.params.to_params(&self.device);
        let coarse_v = tensor_to_f64(self.model.vertices(&params)?)?;
        let coarse_pts: Vec<Vec3> = coarse_v
            .chunks_exact(3)
            .map(|c| Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32))
            .collect();
        let coarse = self
            .model
            .template()
            .mesh
            .with_positions(coarse_pts.clone())?;
        let dense = match &self.subdivision {
            Some(sub) => sub.mesh.with_positions(sub.operator.apply(&coarse_pts)?)?,
            None => coarse.clone(),
        };
        let mut heights = displacement_heights(&self.detail_frame, &spec.detail);
        for (h, frozen) in heights.iter_mut().zip(&self.frozen) {
            *h = if *frozen { 0.0 } else { *h / self.detail_scale };
        }
        let normals = per_vertex_normals(&dense);
        let displacement: Vec<Vec3> = heights.iter().zip(&normals).map(|(h, n)| *n * *h).collect();
        let displaced = dense.with_positions(
            dense
                .positions()
                .iter()
                .zip(&displacement)
                .map(|(p, d)| *p + *d)
                .collect(),
        )?;
        let scanner = ScannerConfig {
            seed,
            ..self.config.scanner.clone()
        };
        let scan = scan_surface(&displaced, &scanner)?;
        let landmarks_true = match self.model.landmark_embedding() {
            Some(_) => tensor_to_f64(self.model.landmarks(&params)?)?
                .chunks_exact(3)
                .map(|c| Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32))
                .collect(),
            None => Vec::new(),
        };
        let mut rng = StdRng::seed_from_u64(seed ^ 0x1A4D_3A4B);
        let s = self.config.landmark_noise as f64;
        let landmarks = landmarks_true
            .iter()
            .map(|p: &Vec3| {
                *p + Vec3::new(
                    (s * gauss(&mut rng)) as f32,
                    (s * gauss(&mut rng)) as f32,
                    (s * gauss(&mut rng)) as f32,
                )
            })
            .collect();
        Ok(SyntheticScan {
            spec: spec.clone(),
            coarse,
            dense,
            displaced,
            displacement,
            scan,
            landmarks_true,
            landmarks,
        })
    }
}

/// What `ground_truth.json` holds.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GroundTruthRecord {
    pub subject: String,
    pub expression: String,
    pub spec: SubjectSpec,
    pub scanner: ScannerConfig,
    pub landmark_noise: f32,
    pub dense_levels: u32,
    pub scan_vertices: usize,
    pub scan_faces: usize,
    pub scan_outliers: usize,
    pub dense_vertices: usize,
    pub max_displacement_m: f32,
    /// The files beside it.
    pub files: Vec<String>,
}

fn points_array(p: &[Vec3]) -> Result<ndarray::ArrayD<f32>> {
    ndarray::ArrayD::from_shape_vec(
        vec![p.len(), 3],
        p.iter().flat_map(|v| v.to_array()).collect(),
    )
    .map_err(|e| OptimError::InvalidArgument(format!("array shape: {e}")))
}

impl SyntheticScan {
    /// Write the sample into `dir` in the NPHM layout's leaf folder: `scan.ply`,
    /// `gt_flame.ply` (the ground-truth coarse head: the layout's `flame.ply`, the coarse
    /// head registration starts from, is a fit to the scan, made by the caller), `gt_dense.ply` (the displaced dense
    /// surface), `gt_displacement.npy` `[V_dense, 3]`, `scan_clean.npy` `[V_scan, 3]`,
    /// `scan_outlier.npy` `[V_scan]` (u8), `landmarks.npy` `[L, 3]` (reported, noisy),
    /// `landmarks_true.npy`, `ground_truth.json`, `preview.png` (front and side views
    /// of the scan), and a frontal and a side depth frame of the ground-truth surface
    /// (`depth_{front,side}.png` + `camera_{front,side}.json`, [`depth_frames`]). Every
    /// file is written atomically.
    pub fn write(
        &self,
        dir: &Path,
        subject: &str,
        expression: &str,
        config: &SynthConfig,
    ) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| GeomError::io(dir, e))?;
        write_ply(
            dir.join("scan.ply"),
            &self.scan.mesh,
            PlyEncoding::BinaryLittleEndian,
        )?;
        write_ply(
            dir.join("gt_flame.ply"),
            &self.coarse,
            PlyEncoding::BinaryLittleEndian,
        )?;
        write_ply(
            dir.join("gt_dense.ply"),
            &self.displaced,
            PlyEncoding::BinaryLittleEndian,
        )?;
        write_npy(
            dir.join("gt_displacement.npy"),
            &points_array(&self.displacement)?,
        )?;
        write_npy(dir.join("scan_clean.npy"), &points_array(&self.scan.clean)?)?;
        let flags = ndarray::ArrayD::from_shape_vec(
            vec![self.scan.outlier.len()],
            self.scan.outlier.iter().map(|&o| u8::from(o)).collect(),
        )
        .map_err(|e| OptimError::InvalidArgument(format!("array shape: {e}")))?;
        write_npy(dir.join("scan_outlier.npy"), &flags)?;
        write_npy(dir.join("landmarks.npy"), &points_array(&self.landmarks)?)?;
        write_npy(
            dir.join("landmarks_true.npy"),
            &points_array(&self.landmarks_true)?,
        )?;
        let preview = render_shaded_views(
            &self.scan.mesh,
            &[
                OrthoView::looking(-Vec3::Z, 256),
                OrthoView::looking(-Vec3::X, 256),
            ],
        )?;
        write_png(dir.join("preview.png"), &preview)?;
        let depth_files = write_depth_frames(dir, &self.displaced)?;
        let record = GroundTruthRecord {
            subject: subject.to_string(),
            expression: expression.to_string(),
            spec: self.spec.clone(),
            scanner: config.scanner.clone(),
            landmark_noise: config.landmark_noise,
            dense_levels: config.dense_levels,
            scan_vertices: self.scan.mesh.num_vertices(),
            scan_faces: self.scan.mesh.num_faces(),
            scan_outliers: self.scan.outlier.iter().filter(|&&o| o).count(),
            dense_vertices: self.dense.num_vertices(),
            max_displacement_m: self
                .displacement
                .iter()
                .map(|d| d.length())
                .fold(0.0, f32::max),
            files: [
                "scan.ply",
                "gt_flame.ply",
                "gt_dense.ply",
                "gt_displacement.npy",
                "scan_clean.npy",
                "scan_outlier.npy",
                "landmarks.npy",
                "landmarks_true.npy",
                "preview.png",
            ]
            .map(String::from)
            .into_iter()
            .chain(depth_files)
            .collect(),
        };
        let json = serde_json::to_string_pretty(&record)
            .map_err(|e| OptimError::InvalidArgument(format!("ground truth record: {e}")))?;
        write_atomic(dir.join("ground_truth.json"), json.as_bytes())?;
        Ok(())
    }
}
