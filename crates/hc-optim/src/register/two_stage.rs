//! HeadCraft's two-stage registration (Sec. 3.1): vector offsets with strong
//! regularisation on the stage-1 region, then offsets along the stage-1 normals on the
//! stage-2 region. Inputs and outputs in FLAME metres; the stages run in working units
//! ([`RegistrationConfig::working_scale`]) so the paper's weights apply as published.

use std::time::Instant;

use burn::tensor::Device;
use glam::Vec3;
use hc_geom::diff::{FaceIndices, UniformLaplacian};
use hc_geom::mesh::per_vertex_normals;
use hc_geom::subdiv::SubdivisionOperator;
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
    /// `[V]` the vertices no scanner sees ([`Self::with_unseen`]).
    unseen: Vec<bool>,
    seen: Option<SeenVertices>,
    faces: FaceIndices,
    laplacian: UniformLaplacian,
    device: Device,
    /// Stage 1 on a coarser level of the template's subdivision
    /// ([`Self::with_coarse_stage1`]).
    coarse_stage1: Option<Box<CoarseStage1>>,
}

/// Stage 1 of a coarse-to-fine registration: a registration of the coarser level, and the
/// Butterfly operator that prolongates its offsets to the template.
struct CoarseStage1 {
    registration: Registration,
    prolongation: SubdivisionOperator,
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
            unseen: vec![false; v],
            seen: None,
            faces: FaceIndices::new(v, template.faces(), &device)?,
            laplacian: UniformLaplacian::new(v, template.faces(), &device)?,
            device,
            coarse_stage1: None,
        })
    }

    /// Run stage 1 coarse-to-fine: on `coarse` (`[V_c]` vertices, FLAME metres), a coarser
    /// level of the subdivision that made the template, whose vertices are the template's
    /// first `V_c` (the levels nest); then prolongate its offsets to the template by
    /// `prolongation` (`[V, V_c]`, the Butterfly passes from `coarse` to the template), keep
    /// them zero where stage 1 freezes a vertex, and go on with stage 2 on the template.
    ///
    /// Stage 1's offsets are smooth (its regularisers weigh 100× the data term), so a
    /// coarser mesh represents them up to the interpolation error of Butterfly, while each
    /// iteration costs about the ratio of the vertex counts less. The coarse level's masks
    /// are the template's on its first `V_c` vertices (a vertex of a nested level keeps its
    /// regions). Not in the paper, whose stage 1 runs on the dense template. Errors when
    /// the sizes disagree or `coarse` is not the template's prefix.
    pub fn with_coarse_stage1(
        mut self,
        coarse: &TriMesh,
        prolongation: SubdivisionOperator,
        scan: &Scan,
    ) -> Result<Self, GeomError> {
        let (v, vc) = (self.template.num_vertices(), coarse.num_vertices());
        if prolongation.num_fine() != v || prolongation.num_coarse() != vc {
            return Err(GeomError::ShapeMismatch(format!(
                "the prolongation maps {} to {} vertices, but stage 1's level has {vc} and \
                 the template {v}",
                prolongation.num_coarse(),
                prolongation.num_fine()
            )));
        }
        let prefix = self.template.positions()[..vc.min(v)].iter();
        let scale = coarse
            .positions()
            .iter()
            .chain(self.template.positions())
            .fold(0.0f32, |m, p| m.max(p.abs().max_element()));
        let tolerance = 1e-6 * scale.max(f32::MIN_POSITIVE);
        if let Some(i) = coarse
            .positions()
            .iter()
            .zip(prefix)
            .position(|(a, b)| a.distance(*b) > tolerance)
        {
            return Err(GeomError::InvalidArgument(format!(
                "stage 1's level is not nested in the template: its vertex {i} is not the \
                 template's"
            )));
        }
        let registration = Registration::new(
            coarse,
            scan,
            &self.stage1_free[..vc],
            &self.stage2_free[..vc],
            &coarse_level_config(&self.config, vc as f64 / v as f64),
            &self.device,
        )?
        .with_unseen(&self.unseen[..vc])?;
        self.coarse_stage1 = Some(Box::new(CoarseStage1 {
            registration,
            prolongation,
        }));
        Ok(self)
    }

    /// Vertices stage 1 optimises: the template's, or its coarser level's.
    pub fn stage1_vertices(&self) -> usize {
        match &self.coarse_stage1 {
            Some(c) => c.registration.template.num_vertices(),
            None => self.template.num_vertices(),
        }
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
        self.unseen = unseen.to_vec();
        if let Some(mut coarse) = self.coarse_stage1.take() {
            let vc = coarse.registration.template.num_vertices();
            coarse.registration = coarse.registration.with_unseen(&unseen[..vc])?;
            self.coarse_stage1 = Some(coarse);
        }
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
        let zero = vec![Vec3::ZERO; v];
        let stage1 = match (one, &self.coarse_stage1) {
            (false, _) => None,
            (true, None) => {
                let (offsets, run) = drive(self.stage1()?, Stage::One, &mut progress)?;
                Some(self.repaired(&zero, offsets, run)?)
            }
            (true, Some(coarse)) => {
                let (coarse_offsets, run) =
                    drive(coarse.registration.stage1()?, Stage::One, &mut progress)?;
                let mut offsets = coarse.prolongation.apply(&coarse_offsets)?;
                for (d, free) in offsets.iter_mut().zip(&self.stage1_free) {
                    if !free {
                        *d = Vec3::ZERO;
                    }
                }
                Some(self.repaired(&zero, offsets, run)?)
            }
        };
        let after1 = stage1.as_ref().map_or(zero, |r| r.offsets.clone());
        let stage2 = if two {
            let (offsets, run) = drive(self.stage2(&after1)?, Stage::Two, &mut progress)?;
            Some(self.repaired(&after1, offsets, run)?)
        } else {
            None
        };
        let offsets = stage2
            .as_ref()
            .or(stage1.as_ref())
            .map_or_else(|| vec![Vec3::ZERO; v], |r| r.offsets.clone());
        let registered = self.template.displaced(&offsets)?;
        Ok(RegistrationResult {
            stage1,
            stage2,
            offsets,
            registered,
        })
    }

    /// A stage's result with its fold-overs repaired (`unfold_rounds > 0`): the stage moved
    /// the template from `start` to `offsets` (both `[V]`).
    fn repaired(
        &self,
        start: &[Vec3],
        offsets: Vec<Vec3>,
        (history, run, checks): StageRecords,
    ) -> Result<StageResult, GeomError> {
        let rounds = self.config.unfold_rounds;
        let (offsets, unfold) = if rounds > 0 {
            let (repaired, report) = unfold(&self.template, start, &offsets, rounds)?;
            (repaired, Some(report))
        } else {
            (offsets, None)
        };
        Ok(StageResult {
            offsets,
            history,
            run,
            checks,
            unfold,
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

/// `config` for stage 1 on a level with `ratio` = `V_c / V` of the template's vertices:
/// the regularisers reweighted so that they measure the same smooth offset field as on the
/// template. With edge length `h` (`h² ∝ 1 / V` on a closed surface), the edge term's mean
/// `‖D_j − D_i‖²` grows as `h²` and the Laplacian term `‖L D‖_F / V` (the umbrella
/// operator `≈ h² ΔD` per vertex) as `h² / √V`, i.e. `V^{-3/2}`: their weights scale by
/// `ratio` and `ratio^{3/2}`. The data term, a mean over pairs, is left as it is.
fn coarse_level_config(config: &RegistrationConfig, ratio: f64) -> RegistrationConfig {
    let mut c = config.clone();
    c.stage1.edge_weight *= ratio;
    c.stage1.laplacian_weight *= ratio.powf(1.5);
    c
}

/// A finished stage's iteration records, iterations run and convergence checks.
type StageRecords = (Vec<LossRecord>, StageRun, Vec<WindowCheck>);

/// Run `fitter` to its end, reporting every iteration; its offsets (`[V]` of its template,
/// input units) and records.
fn drive(
    mut fitter: StageFitter<'_>,
    stage: Stage,
    progress: &mut dyn FnMut(Stage, &LossRecord),
) -> Result<(Vec<Vec3>, StageRecords), GeomError> {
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
    )
    .on_vertices(fitter.vertices());
    Ok((fitter.offsets()?, (history, run, fitter.checks().to_vec())))
}
