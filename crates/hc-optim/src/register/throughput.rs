//! What a finished stage cost: the iterations it actually ran and the time they took.

use std::time::Duration;

use serde::{Deserialize, Serialize};

/// A stage's iterations and wall time (measured around its Adam iterations only: the
/// fitter's set-up and the final read-back of the offsets are not included).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StageRun {
    /// Iterations run.
    pub iterations: usize,
    /// Iterations the stage was allowed ([`crate::register::StageConfig::iterations`]).
    pub budget: usize,
    /// Whether the stage's convergence rule stopped it (`false` on the fixed schedule).
    pub converged: bool,
    /// Wall time of the iterations, seconds.
    pub seconds: f64,
    /// `seconds / iterations` in milliseconds (0 when no iteration ran).
    pub ms_per_iteration: f64,
    /// Vertices the stage optimised: the template's, or a coarser level's when stage 1
    /// runs coarse-to-fine (0: not recorded).
    #[serde(default)]
    pub vertices: usize,
}

impl StageRun {
    pub fn new(iterations: usize, budget: usize, converged: bool, elapsed: Duration) -> Self {
        let seconds = elapsed.as_secs_f64();
        let ms_per_iteration = if iterations == 0 {
            0.0
        } else {
            1000.0 * seconds / iterations as f64
        };
        StageRun {
            iterations,
            budget,
            converged,
            seconds,
            ms_per_iteration,
            vertices: 0,
        }
    }

    /// The same run, recorded as one over `vertices` vertices.
    pub fn on_vertices(self, vertices: usize) -> Self {
        StageRun { vertices, ..self }
    }
}
