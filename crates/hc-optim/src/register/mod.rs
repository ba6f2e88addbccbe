//! Registration of free displacements onto a template (the paper's Sec. 3.1).

mod vector_offsets;

pub use vector_offsets::{LossRecord, VectorOffsetConfig, VectorOffsetFit, fit_vector_offsets};
