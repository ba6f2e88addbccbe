//! Latent inversion.
