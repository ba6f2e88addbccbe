//! The shape contracts of the flex kernels' entry points, checked in O(1) from the shapes
//! alone before any data is read.
//!
//! Every size the kernels compute from these shapes is computed here once, with checked
//! arithmetic, so that the kernels neither underflow (`H + 2p − k` for an input smaller than
//! the kernel) nor wrap a buffer length in a release build. The kernels' `unsafe` gemms rely on
//! the geometry these functions return; see their `SAFETY` notes.

use burn::tensor::DType;

use crate::error::KernelShapeError;

type Result<T> = std::result::Result<T, KernelShapeError>;

/// Panics with `error`'s message: what a public operation whose signature has no error does
/// on a bad shape, as burn's own operations do.
#[track_caller]
pub(crate) fn or_panic<T>(checked: Result<T>) -> T {
    checked.unwrap_or_else(|error| panic!("{error}"))
}

/// `dims` as `[usize; 4]`, or the rank error naming `argument`.
pub(crate) fn rank4(
    op: &'static str,
    argument: &'static str,
    dims: &[usize],
) -> Result<[usize; 4]> {
    dims.try_into().map_err(|_| KernelShapeError::Rank {
        op,
        argument,
        expected: 4,
        got: dims.to_vec(),
    })
}

/// `Ok` when `got == expected`, else the shape error naming `argument`.
pub(crate) fn same_shape(
    op: &'static str,
    argument: &'static str,
    got: &[usize],
    expected: &[usize],
) -> Result<()> {
    if got == expected {
        return Ok(());
    }
    Err(KernelShapeError::Shape {
        op,
        argument,
        got: got.to_vec(),
        expected: expected.to_vec(),
    })
}

/// `Ok` when `got == expected`, else the dtype error naming `argument`.
pub(crate) fn same_dtype(
    op: &'static str,
    argument: &'static str,
    got: DType,
    expected: DType,
) -> Result<()> {
    if got == expected {
        return Ok(());
    }
    Err(KernelShapeError::DType {
        op,
        argument,
        got,
        expected,
    })
}

/// `a · b · …` (0 when a factor is: an empty tensor may have huge other sizes), or
/// [`KernelShapeError::TooLarge`].
pub(crate) fn product(op: &'static str, factors: &[usize]) -> Result<usize> {
    if factors.contains(&0) {
        return Ok(0);
    }
    factors
        .iter()
        .try_fold(1usize, |acc, &f| acc.checked_mul(f))
        .ok_or(KernelShapeError::TooLarge { op })
}

/// The geometry of a dense 2-D convolution (groups 1, dilation 1, the same stride and padding
/// on both axes) or of its transpose, validated: the input's channels are the weight's, the
/// kernel is at least 1 × 1, the stride at least 1, the output at least 1 × 1, and the
/// element counts of input, weight, output and the im2col columns `I·kh·kw × H_o·W_o` fit
/// `usize`. Only [`ConvGeometry::conv2d`] and [`ConvGeometry::conv_transpose2d`] make one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct ConvGeometry {
    batch: usize,
    in_channels: usize,
    in_size: [usize; 2],
    out_channels: usize,
    kernel: [usize; 2],
    stride: usize,
    padding: usize,
    out_size: [usize; 2],
}

impl ConvGeometry {
    /// `x` `[B, I, H, W]` ⋆ `weight` `[O, I, kh, kw]`, stride `s`, zero padding `p` →
    /// `[B, O, (H + 2p − kh)/s + 1, (W + 2p − kw)/s + 1]`.
    pub(crate) fn conv2d(
        op: &'static str,
        x: &[usize],
        weight: &[usize],
        stride: usize,
        padding: usize,
    ) -> Result<Self> {
        let [b, i, h, w] = rank4(op, "input", x)?;
        let [o, wi, kh, kw] = rank4(op, "weight", weight)?;
        if i != wi {
            return Err(KernelShapeError::Channels {
                op,
                got: i,
                expected: wi,
            });
        }
        Self::check_kernel_and_stride(op, [kh, kw], stride)?;
        let mut out_size = [0; 2];
        for (out, (size, kernel)) in out_size.iter_mut().zip([(h, kh), (w, kw)]) {
            let padded = padding
                .checked_mul(2)
                .and_then(|p2| size.checked_add(p2))
                .ok_or(KernelShapeError::TooLarge { op })?;
            if padded < kernel {
                return Err(KernelShapeError::InputSmallerThanKernel {
                    op,
                    size,
                    padding: 2 * padding,
                    kernel,
                });
            }
            *out = (padded - kernel) / stride + 1;
        }
        Self::new(op, [b, i, h, w], [o, kh, kw], stride, padding, out_size)
    }

    /// `x` `[B, I, H, W]` ⋆ᵀ `weight` `[I, O, kh, kw]`, stride `s`, padding `p` →
    /// `[B, O, (H − 1)·s + kh − 2p, (W − 1)·s + kw − 2p]` (no output padding).
    pub(crate) fn conv_transpose2d(
        op: &'static str,
        x: &[usize],
        weight: &[usize],
        stride: usize,
        padding: usize,
    ) -> Result<Self> {
        let [b, i, h, w] = rank4(op, "input", x)?;
        let [wi, o, kh, kw] = rank4(op, "weight", weight)?;
        if i != wi {
            return Err(KernelShapeError::Channels {
                op,
                got: i,
                expected: wi,
            });
        }
        Self::check_kernel_and_stride(op, [kh, kw], stride)?;
        let mut out_size = [0; 2];
        for (out, (size, kernel)) in out_size.iter_mut().zip([(h, kh), (w, kw)]) {
            let too_large = KernelShapeError::TooLarge { op };
            let span = size
                .checked_sub(1)
                .map(|s1| s1.checked_mul(stride).and_then(|v| v.checked_add(kernel)));
            let no_output = KernelShapeError::NoTransposedOutput {
                op,
                size,
                stride,
                kernel,
                padding,
            };
            let span = match span {
                None => return Err(no_output),
                Some(None) => return Err(too_large),
                Some(Some(span)) => span,
            };
            let p2 = padding.checked_mul(2).ok_or(too_large)?;
            if span <= p2 {
                return Err(no_output);
            }
            *out = span - p2;
        }
        Self::new(op, [b, i, h, w], [o, kh, kw], stride, padding, out_size)
    }

    fn check_kernel_and_stride(
        op: &'static str,
        [kh, kw]: [usize; 2],
        stride: usize,
    ) -> Result<()> {
        if kh == 0 || kw == 0 {
            return Err(KernelShapeError::EmptyKernel {
                op,
                height: kh,
                width: kw,
            });
        }
        if stride == 0 {
            return Err(KernelShapeError::Stride { op });
        }
        Ok(())
    }

    fn new(
        op: &'static str,
        [b, i, h, w]: [usize; 4],
        [o, kh, kw]: [usize; 3],
        stride: usize,
        padding: usize,
        out_size: [usize; 2],
    ) -> Result<Self> {
        product(op, &[b, i, h, w])?;
        product(op, &[o, i, kh, kw])?;
        product(op, &[b, o, out_size[0], out_size[1]])?;
        product(op, &[i, kh, kw, out_size[0], out_size[1]])?;
        Ok(ConvGeometry {
            batch: b,
            in_channels: i,
            in_size: [h, w],
            out_channels: o,
            kernel: [kh, kw],
            stride,
            padding,
            out_size,
        })
    }

    /// `[B, I, H, W]`.
    pub(crate) fn input_shape(&self) -> [usize; 4] {
        let [h, w] = self.in_size;
        [self.batch, self.in_channels, h, w]
    }

    /// `[B, O, H_o, W_o]`.
    pub(crate) fn output_shape(&self) -> [usize; 4] {
        let [ho, wo] = self.out_size;
        [self.batch, self.out_channels, ho, wo]
    }

    /// `k` for a `k × k` kernel, `None` for another: the kernels here take square ones only.
    pub(crate) fn square_kernel(&self) -> Option<usize> {
        let [kh, kw] = self.kernel;
        (kh == kw).then_some(kh)
    }

    pub(crate) fn stride(&self) -> usize {
        self.stride
    }

    pub(crate) fn padding(&self) -> usize {
        self.padding
    }
}

/// The geometry of the depthwise filter `x` `[N, C, H, W]` ⋆ `kernel` `[C, 1, K, K]`, stride 1,
/// padding `(p₀, p₁)` on both axes → `[N, C, H + p₀ + p₁ − K + 1, …]`, validated as burn's
/// grouped convolution with `groups = kernel[0]` takes it: the input's channels are
/// `kernel[0] · kernel[1]`, the kernel is at least 1 × 1 and the padded input at least the
/// kernel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct DepthwiseGeometry {
    kernel: [usize; 4],
    padding: [usize; 2],
}

impl DepthwiseGeometry {
    pub(crate) fn new(
        op: &'static str,
        x: &[usize],
        kernel: &[usize],
        pad_begin: usize,
        pad_end: usize,
    ) -> Result<Self> {
        let [n, c, h, w] = rank4(op, "input", x)?;
        let [groups, per_group, kh, kw] = rank4(op, "kernel", kernel)?;
        let expected = product(op, &[groups, per_group])?;
        if c != expected {
            return Err(KernelShapeError::Channels {
                op,
                got: c,
                expected,
            });
        }
        if kh == 0 || kw == 0 {
            return Err(KernelShapeError::EmptyKernel {
                op,
                height: kh,
                width: kw,
            });
        }
        let padding = pad_begin
            .checked_add(pad_end)
            .ok_or(KernelShapeError::TooLarge { op })?;
        let mut out = [0; 2];
        for (o, (size, k)) in out.iter_mut().zip([(h, kh), (w, kw)]) {
            let padded = size
                .checked_add(padding)
                .ok_or(KernelShapeError::TooLarge { op })?;
            if padded < k {
                return Err(KernelShapeError::InputSmallerThanKernel {
                    op,
                    size,
                    padding,
                    kernel: k,
                });
            }
            *o = padded - k + 1;
        }
        product(op, &[n, c, out[0], out[1]])?;
        Ok(DepthwiseGeometry {
            kernel: [groups, per_group, kh, kw],
            padding: [pad_begin, pad_end],
        })
    }

    /// `K` when the kernel is `[C, 1, K, K]` and both paddings are below `K` — what the
    /// depthwise operation's own adjoint (padding `K − 1 − p`) takes; `None` for any other
    /// kernel burn's grouped convolution takes.
    pub(crate) fn own_adjoint_kernel(&self) -> Option<usize> {
        let [_, per_group, kh, kw] = self.kernel;
        let [p0, p1] = self.padding;
        (per_group == 1 && kh == kw && p0 < kh && p1 < kh).then_some(kh)
    }

    /// [`Self::own_adjoint_kernel`], or the error saying which part of the contract failed.
    pub(crate) fn require_own_adjoint(&self, op: &'static str) -> Result<usize> {
        let [c, per_group, kh, kw] = self.kernel;
        if per_group != 1 || kh != kw {
            return Err(KernelShapeError::Shape {
                op,
                argument: "kernel",
                got: self.kernel.to_vec(),
                expected: vec![c, 1, kh, kh],
            });
        }
        let padding = self.padding[0].max(self.padding[1]);
        if padding >= kh {
            return Err(KernelShapeError::Padding {
                op,
                padding,
                kernel: kh,
            });
        }
        Ok(kh)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const OP: &str = "test";

    #[test]
    fn convolution_geometry_rejects_every_kind_of_bad_shape() {
        let conv = |x: &[usize], w: &[usize], s, p| ConvGeometry::conv2d(OP, x, w, s, p);
        let ok = conv(&[2, 3, 8, 6], &[4, 3, 3, 3], 2, 1).unwrap();
        assert_eq!(ok.output_shape(), [2, 4, 4, 3]);
        assert_eq!(ok.square_kernel(), Some(3));
        // A non-square kernel is a valid convolution (burn's operation takes it).
        let tall = conv(&[2, 3, 8, 6], &[4, 3, 3, 1], 1, 0).unwrap();
        assert_eq!(
            (tall.output_shape(), tall.square_kernel()),
            ([2, 4, 6, 6], None)
        );
        assert!(matches!(
            conv(&[2, 3, 8], &[4, 3, 3, 3], 1, 0),
            Err(KernelShapeError::Rank {
                argument: "input",
                ..
            })
        ));
        assert!(matches!(
            conv(&[2, 3, 8, 8], &[4, 3, 3, 3, 1], 1, 0),
            Err(KernelShapeError::Rank {
                argument: "weight",
                ..
            })
        ));
        assert_eq!(
            conv(&[2, 3, 8, 8], &[4, 2, 3, 3], 1, 0),
            Err(KernelShapeError::Channels {
                op: OP,
                got: 3,
                expected: 2
            })
        );
        assert_eq!(
            conv(&[2, 3, 8, 8], &[4, 3, 3, 3], 0, 1),
            Err(KernelShapeError::Stride { op: OP })
        );
        assert!(matches!(
            conv(&[2, 3, 8, 8], &[4, 3, 0, 3], 1, 0),
            Err(KernelShapeError::EmptyKernel {
                height: 0,
                width: 3,
                ..
            })
        ));
        assert!(matches!(
            conv(&[2, 3, 2, 8], &[4, 3, 3, 3], 1, 0),
            Err(KernelShapeError::InputSmallerThanKernel {
                size: 2,
                kernel: 3,
                ..
            })
        ));
        assert!(matches!(
            conv(&[2, 3, 8, 1], &[4, 3, 5, 5], 1, 1),
            Err(KernelShapeError::InputSmallerThanKernel {
                size: 1,
                kernel: 5,
                ..
            })
        ));
        // The padded input just fits: one output row.
        assert_eq!(
            conv(&[1, 1, 1, 1], &[1, 1, 3, 3], 1, 1)
                .unwrap()
                .output_shape(),
            [1, 1, 1, 1]
        );
        assert_eq!(
            conv(&[1, 1, 8, 8], &[1, 1, 3, 3], 1, usize::MAX / 2 + 1),
            Err(KernelShapeError::TooLarge { op: OP })
        );
        assert_eq!(
            conv(&[1 << 40, 1 << 40, 1, 1], &[1, 1 << 40, 1, 1], 1, 0),
            Err(KernelShapeError::TooLarge { op: OP })
        );
    }

    #[test]
    fn transposed_geometry_rejects_every_kind_of_bad_shape() {
        let convt = |x: &[usize], w: &[usize], s, p| ConvGeometry::conv_transpose2d(OP, x, w, s, p);
        let ok = convt(&[2, 3, 8, 6], &[3, 4, 3, 3], 2, 1).unwrap();
        assert_eq!(ok.output_shape(), [2, 4, 15, 11]);
        assert_eq!(
            convt(&[2, 3, 8, 8], &[4, 3, 3, 3], 1, 0),
            Err(KernelShapeError::Channels {
                op: OP,
                got: 3,
                expected: 4
            })
        );
        assert_eq!(
            convt(&[2, 3, 8, 8], &[3, 4, 3, 3], 0, 0),
            Err(KernelShapeError::Stride { op: OP })
        );
        assert!(matches!(
            convt(&[2, 3, 8, 8], &[3, 4, 3, 0], 1, 0),
            Err(KernelShapeError::EmptyKernel { .. })
        ));
        assert!(matches!(
            convt(&[2, 3, 0, 8], &[3, 4, 3, 3], 1, 0),
            Err(KernelShapeError::NoTransposedOutput { size: 0, .. })
        ));
        // (1 − 1)·1 + 3 − 2·2 < 1.
        assert!(matches!(
            convt(&[2, 3, 1, 8], &[3, 4, 3, 3], 1, 2),
            Err(KernelShapeError::NoTransposedOutput {
                size: 1,
                padding: 2,
                ..
            })
        ));
        assert!(matches!(
            convt(&[2, 3, 8, 8], &[3, 4, 3], 1, 0),
            Err(KernelShapeError::Rank { .. })
        ));
    }

    #[test]
    fn depthwise_geometry_rejects_every_kind_of_bad_shape() {
        let dw = |x: &[usize], k: &[usize], p0, p1| DepthwiseGeometry::new(OP, x, k, p0, p1);
        assert_eq!(
            dw(&[2, 3, 8, 8], &[3, 1, 4, 4], 2, 1)
                .unwrap()
                .own_adjoint_kernel(),
            Some(4)
        );
        // Valid for burn's grouped convolution, but not the operation's own adjoint.
        for (kernel, p) in [([3, 1, 4, 2], 0), ([1, 3, 4, 4], 0), ([3, 1, 4, 4], 4)] {
            let g = dw(&[2, 3, 8, 8], &kernel, p, 0).unwrap();
            assert_eq!(g.own_adjoint_kernel(), None);
            assert!(g.require_own_adjoint(OP).is_err());
        }
        assert_eq!(
            dw(&[2, 3, 8, 8], &[2, 1, 4, 4], 1, 1),
            Err(KernelShapeError::Channels {
                op: OP,
                got: 3,
                expected: 2
            })
        );
        assert!(matches!(
            dw(&[2, 3, 8, 8], &[3, 1, 0, 0], 0, 0),
            Err(KernelShapeError::EmptyKernel { .. })
        ));
        assert!(matches!(
            dw(&[2, 3, 2, 8], &[3, 1, 4, 4], 1, 0),
            Err(KernelShapeError::InputSmallerThanKernel {
                size: 2,
                padding: 1,
                kernel: 4,
                ..
            })
        ));
        assert!(matches!(
            dw(&[3, 8, 8], &[3, 1, 4, 4], 0, 0),
            Err(KernelShapeError::Rank { .. })
        ));
        assert_eq!(
            dw(&[1, 1, 8, 8], &[1, 1, 4, 4], usize::MAX, 1),
            Err(KernelShapeError::TooLarge { op: OP })
        );
    }
}
