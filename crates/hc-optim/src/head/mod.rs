//! Parametric head models: blendshapes + linear blend skinning as burn graphs.

mod choice;
pub mod flame;
mod flame_npz;
pub mod ict;
pub mod kintree;
pub mod landmark_file;
pub mod landmarks;
pub mod lbs;
pub mod model;
pub mod params;
pub mod prior;
pub mod procedural;
pub mod rotation;

pub use choice::{AnyHeadModel, HeadModelSpec};
pub use flame::{FlameArrays, FlameConfig, FlameModel};
pub use ict::{IctArrays, IctConfig, IctHead, IctModel};
pub use kintree::KinematicTree;
pub use landmark_file::read_landmark_embedding;
pub use landmarks::LandmarkEmbedding;
pub use lbs::{LbsData, LbsModel, LbsOutput};
pub use model::{HeadModel, HeadTemplate};
pub use params::{HeadParams, ParamDims};
pub use prior::{ExpressionPrior, ParamPrior};
pub use procedural::{ProceduralConfig, ProceduralHead, ProceduralModel, SyntheticBasisConfig};
pub use rotation::rodrigues;
