//! # hc-invert
//!
//! Latent inversion of the HeadCraft StyleGAN2 generator ([`hc_gan`]):
//!
//! - [`project`]: the stylegan2-ada projector in UV space — W or W+ from `w_avg`, optional
//!   noise optimisation with its regulariser ([`noise`]), Adam with the learning-rate ramp
//!   and latent-noise annealing ([`schedule`]), masked L1/L2 on observed texels; completes
//!   partial maps;
//! - [`points`]: inversion straight against a partial 3D point cloud through one graph
//!   (generator → de-normalisation → training layout → UV sampler at a dense template
//!   ([`template`]) → one-directional Chamfer or point-to-surface), with a W prior and,
//!   optionally, the noise maps optimised as in the projector;
//! - [`region`]: region transfer between two fitted heads (HeadCraft Fig. 8, right);
//! - [`score`]: the error on the values hidden from a fit, against the mean map's.
//!
//! The generator runs with explicit noise maps through
//! `hc_gan::synthesis::SynthesisNetwork::forward_with_noise`; [`layout`] holds the graph
//! versions of the map-format conversions. Library code takes a `&Device` (autodiff).

pub mod error;
pub mod layout;
pub mod noise;
pub mod points;
pub mod project;
pub mod region;
pub mod schedule;
pub mod score;
pub mod template;

pub use error::{InvertError, Result};
pub use layout::MapLayout;
pub use points::{PointTerm, PointsConfig, PointsFit, PointsInverter, invert_points};
pub use project::{LatentSpace, MapLoss, MapTarget, ProjectConfig, Projection, Projector, project};
pub use region::{RegionTransfer, blend_regions, transfer_region};
pub use schedule::Schedule;
pub use score::{HiddenError, hidden_error};
pub use template::UvTemplate;
