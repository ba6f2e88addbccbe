//! Naming a head model on a command line or in a run record, and holding whichever one
//! was named behind one type.
//!
//! | spec | model |
//! | --- | --- |
//! | `ict` (the default) | the ICT Face Model subset built into this crate |
//! | `ict-facekit:PATH` | the full ICT Face Model (an `.npz`, or a folder holding `ict_facekit.npz`) |
//! | `procedural`, `procedural-coarse` | the data-free procedural head (5,126 / 1,094 vertices) |
//! | `flame:PATH` | FLAME from an `.npz` export of its pickle (any linear/LBS model with those keys) |

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

use super::flame::{FlameConfig, FlameModel};
use super::ict::{IctConfig, IctModel};
use super::landmarks::LandmarkEmbedding;
use super::model::{HeadModel, HeadTemplate};
use super::params::{HeadParams, ParamDims};
use super::prior::ParamPrior;
use super::procedural::{ProceduralConfig, ProceduralModel};
use crate::error::{OptimError, Result};

/// Which head model to use.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum HeadModelSpec {
    /// The built-in ICT Face Model subset.
    Ict,
    /// An ICT Face Model on disk.
    IctFaceKit(PathBuf),
    /// The procedural head; `coarse` for the 1,094-vertex variant.
    Procedural { coarse: bool },
    /// FLAME (or a model with FLAME's keys) from an `.npz`.
    Flame(PathBuf),
}

impl Default for HeadModelSpec {
    fn default() -> Self {
        HeadModelSpec::Ict
    }
}

impl FromStr for HeadModelSpec {
    type Err = OptimError;

    fn from_str(s: &str) -> Result<Self> {
        let path = |p: &str, what: &str| {
            if p.is_empty() {
                Err(OptimError::InvalidArgument(format!(
                    "head model `{s}`: give the {what} path after the colon"
                )))
            } else {
                Ok(PathBuf::from(p))
            }
        };
        Ok(match s.trim() {
            "ict" | "ict-facekit" => HeadModelSpec::Ict,
            "procedural" => HeadModelSpec::Procedural { coarse: false },
            "procedural-coarse" => HeadModelSpec::Procedural { coarse: true },
            other => match other.split_once(':') {
                Some(("ict-facekit", p)) => HeadModelSpec::IctFaceKit(path(p, "ICT-FaceKit")?),
                Some(("flame", p)) => HeadModelSpec::Flame(path(p, "FLAME .npz")?),
                _ => {
                    return Err(OptimError::InvalidArgument(format!(
                        "unknown head model `{s}` (expected ict, ict-facekit:PATH, procedural, \
                         procedural-coarse or flame:PATH)"
                    )));
                }
            },
        })
    }
}

impl fmt::Display for HeadModelSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            HeadModelSpec::Ict => write!(f, "ict"),
            HeadModelSpec::IctFaceKit(p) => write!(f, "ict-facekit:{}", p.display()),
            HeadModelSpec::Procedural { coarse: false } => write!(f, "procedural"),
            HeadModelSpec::Procedural { coarse: true } => write!(f, "procedural-coarse"),
            HeadModelSpec::Flame(p) => write!(f, "flame:{}", p.display()),
        }
    }
}

impl TryFrom<String> for HeadModelSpec {
    type Error = OptimError;
    fn try_from(s: String) -> Result<Self> {
        s.parse()
    }
}

impl From<HeadModelSpec> for String {
    fn from(s: HeadModelSpec) -> String {
        s.to_string()
    }
}

impl HeadModelSpec {
    /// Load the model on `device`.
    pub fn load(&self, device: &Device) -> Result<AnyHeadModel> {
        Ok(match self {
            HeadModelSpec::Ict => {
                AnyHeadModel::Ict(IctModel::embedded(IctConfig::default(), device)?)
            }
            HeadModelSpec::IctFaceKit(p) => {
                AnyHeadModel::Ict(IctModel::load(p, IctConfig::default(), device)?)
            }
            HeadModelSpec::Procedural { coarse } => {
                let config = if *coarse {
                    ProceduralConfig::coarse()
                } else {
                    ProceduralConfig::default()
                };
                AnyHeadModel::Procedural(ProceduralModel::new(config, device)?)
            }
            HeadModelSpec::Flame(p) => {
                AnyHeadModel::Flame(FlameModel::load_npz(p, FlameConfig::default(), device)?)
            }
        })
    }
}

/// One of the head models, behind one type.
#[derive(Clone, Debug)]
pub enum AnyHeadModel {
    Ict(IctModel),
    Procedural(ProceduralModel),
    Flame(FlameModel),
}

impl AnyHeadModel {
    fn inner(&self) -> &dyn HeadModel {
        match self {
            AnyHeadModel::Ict(m) => m,
            AnyHeadModel::Procedural(m) => m,
            AnyHeadModel::Flame(m) => m,
        }
    }
}

impl HeadModel for AnyHeadModel {
    fn template(&self) -> &HeadTemplate {
        self.inner().template()
    }

    fn dims(&self) -> ParamDims {
        self.inner().dims()
    }

    fn vertices(&self, params: &HeadParams) -> Result<Tensor<3>> {
        self.inner().vertices(params)
    }

    fn landmark_embedding(&self) -> Option<&LandmarkEmbedding> {
        self.inner().landmark_embedding()
    }

    fn prior(&self) -> ParamPrior {
        self.inner().prior()
    }

    fn expression_names(&self) -> Vec<String> {
        self.inner().expression_names()
    }
}
