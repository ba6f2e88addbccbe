//! HeadCraft's two-stage registration (Sec. 3.1): vector offsets with strong
//! regularisation on the stage-1 region, then offsets along the stage-1 normals on the
//! stage-2 region. Inputs and outputs in FLAME metres; the stages run in working units
//! ([`RegistrationConfig::working_scale`]) so the paper's weights apply as published.

use std::time::Instant;

use burn::tensor::Device;
use glam::Vec3;
use hc_geom::diff::{FaceIndices, UniformLaplacian};
use hc_geom::mesh::per_vertex_normals;
use hc_geom::{GeomError, TriMesh};
use serde::{Deserialize, Serialize};

use super::config::{NormalOffsets, RegistrationConfig};
use super::convergence::WindowCheck;
use super::data_term::{DataTarget, SeenVertices};
use super::scan::Scan;
use super::stage::{LossRecord, Parametrisation, StageFitter, scaled_tensor};
use super::throughput::StageRun;
use super::unfold::{UnfoldReport, unfold};

/// Which stage a progress report or a result belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Stage {
    One,
    Two,
}

/// A finished stage.
#[derive(Clone, Debug)]
pub struct StageResult {
    /// `[V]` total offsets after the stage (input units).
    pub offsets: Vec<Vec3>,
    /// One record per iteration run.
    pub history: Vec<LossRecord>,
    /// Iterations run, whether the convergence rule stopped the stage, and the time taken.
    pub run: StageRun,
    /// The convergence rule's window checks (empty on the fixed schedule).
    pub checks: Vec<WindowCheck>,
    /// The fold-over repair after the stage (`None` with `unfold_rounds = 0`); `offsets`
    /// are the repaired ones.
    pub unfold: Option<UnfoldReport>,
}

/// A finished registration.
#[derive(Clone, Debug)]
pub struct RegistrationResult {
    pub stage1: Option<StageResult>,
    pub stage2: Option<StageResult>,
    /// `[V]` final offsets (input units; zero where both stages froze the vertex).
    pub offsets: Vec<Vec3>,
    /// The template moved by [`Self::offsets`].
    pub registered: TriMesh,
}

/// A template, a scan and the regions each stage may move, ready to fit.
pub struct Registration {
    config: RegistrationConfig,
    template: TriMesh,
    stage1_free: Vec<bool>,
    stage2_free: Vec<bool>,
    target: DataTarget,
    seen: Option<SeenVertices>,
    faces: FaceIndices,
    laplacian: UniformLaplacian,
    device: Device,
}

impl Registration {
    /// - `template`: the (subdivided, fitted) template, `[V]` vertices, FLAME metres;
    /// - `scan`: the target, FLAME metres;
    /// - `stage1_free`, `stage2_free`: `[V]`, `true` where each stage may move a vertex;
    /// - `device`: any burn device (autodiff is enabled on it here).
    pub fn new(
        template: &TriMesh,
        scan: &Scan,
        stage1_free: &[bool],
        stage2_free: &[bool],
        config: &RegistrationConfig,
        device: &Device,
    ) -> Result<Self, GeomError> {
        let v = template.num_vertices();
        for (name, mask) in [("stage-1", stage1_free), ("stage-2", stage2_free)] {
            if mask.len() != v {
                return Err(GeomError::ShapeMismatch(format!(
                    "the template has {v} vertices but the {name} mask has {}",
                    mask.len()
                )));
            }
        }
        config.validate().map_err(|e| match e {
            crate::error::OptimError::InvalidArgument(r) => GeomError::InvalidArgument(r),
            other => GeomError::InvalidArgument(other.to_string()),
        })?;
        let s = config.working_scale;
        let device = device.clone().autodiff();
        let working_template = template.map_positions(|p| p * s)?;
        let target = DataTarget::new(
            config.data_term,
            &scan.scaled(s)?,
            &working_template,
            &device,
        )?;
        Ok(Registration {
            config: config.clone(),
            template: template.clone(),
            stage1_free: stage1_free.to_vec(),
            stage2_free: stage2_free.to_vec(),
            target,
            seen: None,
            faces: FaceIndices::new(v, template.faces(), &device)?,
            laplacian: UniformLaplacian::new(v, template.faces(), &device)?,
            device,
        })
    }

    /// Mark the template vertices no scanner sees (`[V]`, e.g. the eyeballs and the mouth's
    /// inside): they are no sources of the template → scan direction of the data term
    /// (still targets of scan → template, and still moved where a stage frees them). All
    /// `false` is the paper's term. Errors on a wrong length or when every vertex is unseen.
    pub fn with_unseen(mut self, unseen: &[bool]) -> Result<Self, GeomError> {
        let v = self.template.num_vertices();
        if unseen.len() != v {
            return Err(GeomError::ShapeMismatch(format!(
                "the template has {v} vertices but the unseen mask has {}",
                unseen.len()
            )));
        }
        self.seen = SeenVertices::new(unseen, &self.device)?;
        Ok(self)
    }

    fn base(&self, offsets: Option<&[Vec3]>) -> burn::tensor::Tensor<2> {
        let dtype = hc_geom::backend::default_float_dtype(&self.device);
        let points: Vec<Vec3> = match offsets {
            Some(d) => self
                .template
                .positions()
                .iter()
                .zip(d)
                .map(|(p, d)| *p + *d)
                .collect(),
            None => self.template.positions().to_vec(),
        };
        scaled_tensor(&points, self.config.working_scale, &self.device, dtype)
    }

    /// Stage 1 from zero offsets (with the weakened weights of the Fig. 5 (c) ablation).
    pub fn stage1(&self) -> Result<StageFitter<'_>, GeomError> {
        StageFitter::new(
            &self.config.effective_stage1(),
            &self.target,
            self.seen.as_ref(),
            &self.faces,
            &self.laplacian,
            &self.template,
            self.base(None),
            &self.stage1_free,
            Parametrisation::Vector,
            self.config.working_scale,
        )
    }

    /// Stage 2 from the stage-1 offsets `start` (`[V]`, input units; zeros for the
    /// stage-2-only ablation): offsets along the area-weighted normals of `template + start`,
    /// which stay fixed during the stage.
    pub fn stage2(&self, start: &[Vec3]) -> Result<StageFitter<'_>, GeomError> {
        let v = self.template.num_vertices();
        if start.len() != v {
            return Err(GeomError::ShapeMismatch(format!(
                "stage 2 starts from {} offsets for a template of {v} vertices",
                start.len()
            )));
        }
        let dtype = hc_geom::backend::default_float_dtype(&self.device);
        let surface = self.template.with_positions(
            self.template
                .positions()
                .iter()
                .zip(start)
                .map(|(p, d)| *p + *d)
                .collect(),
        )?;
        let normals = scaled_tensor(&per_vertex_normals(&surface), 1.0, &self.device, dtype);
        let s = self.config.working_scale;
        StageFitter::new(
            &self.config.stage2,
            &self.target,
            self.seen.as_ref(),
            &self.faces,
            &self.laplacian,
            &self.template,
            self.base(None),
            &self.stage2_free,
            Parametrisation::AlongNormals {
                start: scaled_tensor(start, s, &self.device, dtype),
                normals,
                mode: self.config.normal_offsets,
            },
            s,
        )
    }

    /// Run the configured stages, each for its iterations or until its convergence rule
    /// fires; `progress(stage, record)` after every iteration.
    pub fn run(
        &self,
        mut progress: impl FnMut(Stage, &LossRecord),
    ) -> Result<RegistrationResult, GeomError> {
        let (one, two) = self.config.runs();
        let v = self.template.num_vertices();
        let mut offsets = vec![Vec3::ZERO; v];
        let rounds = self.config.unfold_rounds;
        let run_stage = |mut fitter: StageFitter<'_>,
                         stage: Stage,
                         start_offsets: &[Vec3],
                         progress: &mut dyn FnMut(Stage, &LossRecord)|
         -> Result<StageResult, GeomError> {
            let mut history = Vec::with_capacity(fitter.iterations());
            let start = Instant::now();
            while !fitter.finished() {
                let record = fitter.step()?;
                progress(stage, &record);
                history.push(record);
            }
            let run = StageRun::new(
                history.len(),
                fitter.iterations(),
                fitter.converged(),
                start.elapsed(),
            );
            let mut offsets = fitter.offsets()?;
            let unfold = if rounds > 0 {
                let (repaired, report) = unfold(&self.template, start_offsets, &offsets, rounds)?;
                offsets = repaired;
                Some(report)
            } else {
                None
            };
            Ok(StageResult {
                offsets,
                history,
                run,
                checks: fitter.checks().to_vec(),
                unfold,
            })
        };
        let stage1 = if one {
            let r = run_stage(self.stage1()?, Stage::One, &offsets, &mut progress)?;
            offsets = r.offsets.clone();
            Some(r)
        } else {
            None
        };
        let stage2 = if two {
            let r = run_stage(self.stage2(&offsets)?, Stage::Two, &offsets, &mut progress)?;
            offsets = r.offsets.clone();
            Some(r)
        } else {
            None
        };
        let registered = self.template.displaced(&offsets)?;
        Ok(RegistrationResult {
            stage1,
            stage2,
            offsets,
            registered,
        })
    }

    /// The configuration in effect.
    pub fn config(&self) -> &RegistrationConfig {
        &self.config
    }

    /// Whether stage 2 learns one scalar per vertex (the paper) or three (the code).
    pub fn normal_offsets(&self) -> NormalOffsets {
        self.config.normal_offsets
    }
}
