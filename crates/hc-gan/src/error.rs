//! Typed errors of the GAN crate: every error from user input names the file or the field.

use std::path::{Path, PathBuf};

/// Errors from configuration, data loading, training and checkpoints.
#[derive(Debug, thiserror::Error)]
pub enum GanError {
    /// A configuration value is out of range or inconsistent with another.
    #[error("invalid configuration: {0}")]
    Config(String),
    /// A tensor argument has the wrong shape.
    #[error("shape mismatch: {0}")]
    Shape(String),
    /// Values handed in (maps, statistics) are unusable: non-finite, wrong length, zero scale.
    #[error("invalid data: {0}")]
    Data(String),
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A file was read but its contents are malformed.
    #[error("{}: {reason}", path.display())]
    Format { path: PathBuf, reason: String },
    /// Training produced a non-finite or exploding loss; the last good checkpoint is kept.
    #[error("training diverged at step {step}: {reason}")]
    Diverged { step: u64, reason: String },
    /// An error from the geometry crate (atomic writes, gradient checks).
    #[error(transparent)]
    Geom(#[from] hc_geom::GeomError),
}

/// Why tensor arguments do not fit a layer kernel's shape contract (`layers::conv`,
/// `layers::depthwise_fir`, `layers::scaled_lrelu`, `layers::act::bias_act`). The public
/// operations panic with this message, as burn's own operations panic on a bad shape; no
/// kernel reads data before its shapes have passed these checks.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KernelShapeError {
    /// A tensor has the wrong number of dimensions.
    #[error("{op}: {argument} must have {expected} dimensions, got shape {got:?}")]
    Rank {
        op: &'static str,
        argument: &'static str,
        expected: usize,
        got: Vec<usize>,
    },
    /// The input's channels are not the weight's input channels (times the groups). Worded as
    /// burn's own check of its convolutions.
    #[error(
        "{op}: Number of channels in input tensor and input channels of convolution must be \
         equal (got: {got}, expected: {expected})"
    )]
    Channels {
        op: &'static str,
        got: usize,
        expected: usize,
    },
    /// A tensor whose whole shape is fixed by the others has another one.
    #[error("{op}: {argument} has shape {got:?}, expected {expected:?}")]
    Shape {
        op: &'static str,
        argument: &'static str,
        got: Vec<usize>,
        expected: Vec<usize>,
    },
    /// Two tensors that must share an element type do not.
    #[error("{op}: {argument} has dtype {got:?}, expected {expected:?}")]
    DType {
        op: &'static str,
        argument: &'static str,
        got: burn::tensor::DType,
        expected: burn::tensor::DType,
    },
    /// A stride of 0.
    #[error("{op}: the stride must be at least 1")]
    Stride { op: &'static str },
    /// A kernel with no taps along an axis.
    #[error("{op}: the kernel must be at least 1 × 1, got {height} × {width}")]
    EmptyKernel {
        op: &'static str,
        height: usize,
        width: usize,
    },
    /// The padded input is smaller than the kernel: there is no output position.
    #[error(
        "{op}: input size {size} with padding {padding} in all is smaller than the kernel {kernel}"
    )]
    InputSmallerThanKernel {
        op: &'static str,
        size: usize,
        padding: usize,
        kernel: usize,
    },
    /// A transposed convolution whose output `(size − 1)·stride + kernel − 2·padding` is empty
    /// or negative.
    #[error(
        "{op}: input size {size}, stride {stride}, kernel {kernel} and padding {padding} leave \
         no output"
    )]
    NoTransposedOutput {
        op: &'static str,
        size: usize,
        stride: usize,
        kernel: usize,
        padding: usize,
    },
    /// A padding the operation's adjoint cannot take (it needs `kernel − 1 − padding ≥ 0`).
    #[error("{op}: padding {padding} must be smaller than the kernel size {kernel}")]
    Padding {
        op: &'static str,
        padding: usize,
        kernel: usize,
    },
    /// The output or a buffer the kernel needs has more elements than `usize` counts.
    #[error("{op}: the output size overflows")]
    TooLarge { op: &'static str },
}

/// Result alias of the GAN crate.
pub type Result<T, E = GanError> = std::result::Result<T, E>;

impl GanError {
    /// An IO error on `path`.
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        GanError::Io {
            path: path.as_ref().to_path_buf(),
            source,
        }
    }

    /// A format error on `path`.
    pub fn format(path: impl AsRef<Path>, reason: impl Into<String>) -> Self {
        GanError::Format {
            path: path.as_ref().to_path_buf(),
            reason: reason.into(),
        }
    }
}
