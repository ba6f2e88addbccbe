//! Typed errors of the inversion crate.

/// Errors from inversion inputs, the generator and the geometry it is sampled on.
#[derive(Debug, thiserror::Error)]
pub enum InvertError {
    /// An argument is out of range or inconsistent with the generator.
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// The objective became non-finite.
    #[error("the inversion loss became non-finite at step {step}")]
    NonFinite { step: usize },
    /// An error from the geometry crate (sampler, losses, meshes).
    #[error(transparent)]
    Geom(#[from] hc_geom::GeomError),
    /// An error from the GAN crate (checkpoints, normalisation).
    #[error(transparent)]
    Gan(#[from] hc_gan::GanError),
}

/// Result alias of the inversion crate.
pub type Result<T, E = InvertError> = std::result::Result<T, E>;

pub(crate) fn invalid<T>(msg: impl Into<String>) -> Result<T> {
    Err(InvertError::InvalidArgument(msg.into()))
}
