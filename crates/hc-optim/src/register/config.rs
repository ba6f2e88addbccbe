//! Every knob of the two-stage registration, defaulting to the paper and the official code
//! (`docs/method.md` §2–3), serialisable as TOML beside each output.

use serde::{Deserialize, Serialize};

use super::convergence::Convergence;
use crate::error::{OptimError, Result};

/// The most Adam iterations a stage may run (the paper runs 1000): a bound on the work a
/// config file can ask for.
pub const MAX_ITERATIONS: usize = 1_000_000;

/// One Adam stage: its iterations, learning rate, loss weights and pruning thresholds (all
/// in working units, see [`RegistrationConfig::working_scale`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StageConfig {
    /// Adam iterations. Paper: 1000 (both stages).
    pub iterations: usize,
    /// Adam learning rate. Paper: 3e-2 (stage 1), 3e-4 (stage 2).
    pub learning_rate: f64,
    /// Weight of the data term (pruned Chamfer or point-to-surface). Paper: 2000 / 20000.
    pub chamfer_weight: f64,
    /// Weight of HeadCraft's edge term on the offsets. Paper: 200000 / 20000.
    pub edge_weight: f64,
    /// Weight of HeadCraft's uniform Laplacian term on the offsets. Paper: 10000 / 10000.
    pub laplacian_weight: f64,
    /// Pairs with squared distance ≥ this are pruned. Paper: 3.0 / 1.0.
    pub max_dist2: f64,
    /// Pairs with `1 − |cos(n_a, n_b)|` ≥ this are pruned. Paper: 1.0 (only perpendicular
    /// normals are dropped).
    pub max_normal_deviation: f64,
    /// Standard deviation of the initial parameters. Official code: 1e-4.
    pub init_std: f64,
    /// Seed of the initial parameters.
    pub seed: u64,
    /// Stop before `iterations` once the stage has converged by this rule. Absent (the
    /// paper's fixed schedule): run all `iterations`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub convergence: Option<Convergence>,
    /// How the data term's nearest-neighbour searches carry over between iterations (the
    /// same pairs every way). Default: cold in stage 1, whose template moves too far per
    /// iteration for certificates to hold; tracked in stage 2, where nearly all do.
    pub search: NearestSearch,
}

impl StageConfig {
    /// The paper's stage 1: vector offsets, strong regularisation.
    pub fn paper_stage1() -> Self {
        StageConfig {
            iterations: 1000,
            learning_rate: 3e-2,
            chamfer_weight: 2000.0,
            edge_weight: 200_000.0,
            laplacian_weight: 10_000.0,
            max_dist2: 3.0,
            max_normal_deviation: 1.0,
            init_std: 1e-4,
            seed: 0,
            convergence: None,
            search: NearestSearch::Cold,
        }
    }

    /// The paper's stage 2: offsets along the stage-1 normals, fine detail.
    pub fn paper_stage2() -> Self {
        StageConfig {
            iterations: 1000,
            learning_rate: 3e-4,
            chamfer_weight: 20_000.0,
            edge_weight: 20_000.0,
            laplacian_weight: 10_000.0,
            max_dist2: 1.0,
            max_normal_deviation: 1.0,
            init_std: 1e-4,
            seed: 1,
            convergence: None,
            search: NearestSearch::Tracked,
        }
    }
}

impl StageConfig {
    /// Finite positive learning rate, finite non-negative weights, thresholds and initial
    /// spread: anything else makes every step NaN or prunes nothing meaningfully; and a
    /// valid [`Convergence`] rule when there is one.
    pub fn validate(&self) -> Result<()> {
        if self.iterations > MAX_ITERATIONS {
            return Err(OptimError::InvalidArgument(format!(
                "iterations must be at most {MAX_ITERATIONS}, got {}",
                self.iterations
            )));
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return Err(OptimError::InvalidArgument(format!(
                "learning_rate must be finite and positive, got {}",
                self.learning_rate
            )));
        }
        let fields = [
            ("chamfer_weight", self.chamfer_weight),
            ("edge_weight", self.edge_weight),
            ("laplacian_weight", self.laplacian_weight),
            ("max_dist2", self.max_dist2),
            ("max_normal_deviation", self.max_normal_deviation),
            ("init_std", self.init_std),
        ];
        for (name, v) in fields {
            if !(v.is_finite() && v >= 0.0) {
                return Err(OptimError::InvalidArgument(format!(
                    "{name} must be finite and non-negative, got {v}"
                )));
            }
        }
        if let Some(rule) = &self.convergence {
            rule.validate()?;
        }
        Ok(())
    }
}

impl Default for StageConfig {
    fn default() -> Self {
        StageConfig::paper_stage1()
    }
}

/// How stage 2 parametrises its offsets along the stage-1 normals `N`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NormalOffsets {
    /// The paper: `D₂ = D₁ + N ⊙ α` with one scalar `α` per vertex.
    Scalar,
    /// The official code's quirk: a 3-vector `a` per vertex, `D₂ = D₁ + N ⊙ a` elementwise
    /// (for parity with released registrations).
    PerAxis,
}

/// The data term of both stages.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DataTerm {
    /// HeadCraft's pruned bidirectional squared Chamfer between template vertices and scan
    /// points (depends on the scan's tessellation density).
    Chamfer,
    /// Bidirectional squared point-to-surface distance: template vertices to the scan
    /// surface and scan points to the moving template surface, pruned by distance only.
    /// Independent of the scan's tessellation; needs a scan mesh with faces.
    PointToSurface,
}

/// How the Chamfer term's nearest-neighbour searches go from one iteration to the next.
/// Every choice finds the same pairs (up to ties between equidistant points), so the loss,
/// its gradient and the registration are the same; only the time differs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NearestSearch {
    /// Every iteration searches from scratch: the scan's k-d tree (built once) for the
    /// template's vertices, a k-d tree rebuilt over the moved template for the scan's
    /// points.
    Cold,
    /// As cold, each query first trying its previous pair (`ChamferTarget::chamfer_warm`):
    /// pays off only for queries beyond the pruning distance.
    Warm,
    /// Pairs certified from the previous searches while both sides move little, searched
    /// only where the certificate fails, the template's tree rebuilt only when too many
    /// fail (`ChamferTarget::chamfer_tracked`, `hc_geom::spatial::TrackedNearest`).
    Tracked,
}

/// Which stages run: the full method or one of the paper's Fig. 5 ablations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stages {
    /// Stage 1 then stage 2 (the paper).
    Both,
    /// Fig. 5 (a): vector offsets only ("too smooth").
    Stage1Only,
    /// Fig. 5 (b): offsets along the template normals only ("spikes").
    Stage2Only,
    /// Fig. 5 (c): both stages, stage 1 with its edge and Laplacian weights multiplied by
    /// [`RegistrationConfig::weak_regularisation`].
    WeakStage1,
}

/// The two-stage registration's configuration (the paper's defaults).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RegistrationConfig {
    /// Working units per input unit: 120 for FLAME metres (NPHM ×30), the space the
    /// paper's weights and thresholds were tuned in. Inputs and outputs stay in FLAME
    /// metres; the fit scales internally.
    pub working_scale: f32,
    /// Which stages run.
    pub stages: Stages,
    /// Factor on stage 1's edge and Laplacian weights for [`Stages::WeakStage1`].
    /// The paper gives no value ("smaller λ"); default 0.01.
    pub weak_regularisation: f64,
    /// The data term.
    pub data_term: DataTerm,
    /// Stage 2's parametrisation.
    pub normal_offsets: NormalOffsets,
    pub stage1: StageConfig,
    pub stage2: StageConfig,
    /// After each stage, undo the faces it turned over ([`super::unfold`]): at most this many
    /// halvings of the stage's offset at their corners, then the stage's start there. Not in
    /// the paper; `0` turns it off (the paper's result).
    pub unfold_rounds: usize,
}

/// Most halving rounds of the fold-over repair.
pub const MAX_UNFOLD_ROUNDS: usize = 64;

impl RegistrationConfig {
    /// A finite positive working scale and weak-regularisation factor, and valid stages
    /// ([`StageConfig::validate`]); errors name the stage.
    pub fn validate(&self) -> Result<()> {
        if !(self.working_scale.is_finite() && self.working_scale > 0.0) {
            return Err(OptimError::InvalidArgument(format!(
                "working_scale must be finite and positive, got {}",
                self.working_scale
            )));
        }
        if !(self.weak_regularisation.is_finite() && self.weak_regularisation >= 0.0) {
            return Err(OptimError::InvalidArgument(format!(
                "weak_regularisation must be finite and non-negative, got {}",
                self.weak_regularisation
            )));
        }
        if self.unfold_rounds > MAX_UNFOLD_ROUNDS {
            return Err(OptimError::InvalidArgument(format!(
                "unfold_rounds must be at most {MAX_UNFOLD_ROUNDS}, got {}",
                self.unfold_rounds
            )));
        }
        for (name, stage) in [("stage1", &self.stage1), ("stage2", &self.stage2)] {
            stage.validate().map_err(|e| match e {
                OptimError::InvalidArgument(r) => {
                    OptimError::InvalidArgument(format!("{name}: {r}"))
                }
                other => other,
            })?;
        }
        Ok(())
    }
}

impl Default for RegistrationConfig {
    fn default() -> Self {
        RegistrationConfig {
            working_scale: 120.0,
            stages: Stages::Both,
            weak_regularisation: 0.01,
            data_term: DataTerm::Chamfer,
            normal_offsets: NormalOffsets::Scalar,
            stage1: StageConfig::paper_stage1(),
            stage2: StageConfig::paper_stage2(),
            unfold_rounds: 8,
        }
    }
}

impl RegistrationConfig {
    /// The stage-1 settings in effect (weakened for [`Stages::WeakStage1`]).
    pub fn effective_stage1(&self) -> StageConfig {
        let mut s = self.stage1.clone();
        if self.stages == Stages::WeakStage1 {
            s.edge_weight *= self.weak_regularisation;
            s.laplacian_weight *= self.weak_regularisation;
        }
        s
    }

    /// Whether stage 1 / stage 2 run.
    pub fn runs(&self) -> (bool, bool) {
        match self.stages {
            Stages::Both | Stages::WeakStage1 => (true, true),
            Stages::Stage1Only => (true, false),
            Stages::Stage2Only => (false, true),
        }
    }
}
