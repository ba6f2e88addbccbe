//! Differentiable geometry losses, one file per loss.
