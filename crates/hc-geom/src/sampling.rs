//! Area-weighted surface sampling.
