//! # hc-optim
//!
//! Head models and registration. A head model ([`head::HeadModel`]) maps identity β,
//! expression ψ, pose θ and a translation to vertices of a fixed template as a burn graph
//! ([`head::lbs`]); [`head::flame`] loads FLAME from an `.npz` export of the official
//! pickle (see `scripts/flame_pkl_to_npz.py`). [`align`] holds CPU-side similarity
//! alignment (Umeyama) used to initialise fits from landmarks. [`register`] fits free
//! displacements to scans (the paper's Sec. 3.1). [`head::procedural`] is the built-in
//! head model, [`synth`] makes synthetic scans with known ground truth, and [`fit`] fits a
//! head model to a scan (landmark similarity, then Adam on landmarks and a robust
//! point-to-surface term).

pub mod align;
pub mod detail;
pub mod error;
pub mod fit;
pub mod head;
pub mod register;
pub mod synth;

pub use error::{OptimError, Result};
