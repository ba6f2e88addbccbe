//! Similarity alignment of corresponding point sets (landmarks → scan) on the CPU.

mod svd3;
mod umeyama;

pub use svd3::{Svd3, svd3};
pub use umeyama::{Similarity, umeyama};
