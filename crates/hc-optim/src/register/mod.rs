//! Registration of free displacements onto a template (the paper's Sec. 3.1): stage 1
//! vector offsets, stage 2 offsets along the stage-1 normals, each an Adam fit of a data
//! term plus HeadCraft's edge and Laplacian regularisers.

mod config;
mod convergence;
mod data_term;
mod scan;
mod stage;
mod throughput;
mod two_stage;
pub mod unfold;

pub use config::{DataTerm, NearestSearch, NormalOffsets, RegistrationConfig, StageConfig, Stages};
pub use convergence::{Convergence, ConvergenceMonitor, WindowCheck};
pub use scan::Scan;
pub use stage::{LossRecord, StageFitter};
pub use throughput::StageRun;
pub use two_stage::{Registration, RegistrationResult, Stage, StageResult};
pub use unfold::{UnfoldReport, flipped_faces};
