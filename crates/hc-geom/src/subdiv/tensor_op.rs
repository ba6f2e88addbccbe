//! The subdivision operator as a differentiable burn graph.
//!
//! `x' = S x` with `S` sparse is, entry by entry, `x'[row_n] += w_n · x[col_n]`: one
//! `select` of the coarse rows by the entries' columns, a broadcast multiply by the weights,
//! and one `select_assign(.., IndexingUpdateOp::Add)` into the fine rows. Both are
//! differentiable (their backward passes are the transposed scatter/gather), so a deforming
//! coarse mesh can be subdivided inside the autodiff graph with gradient `Sᵀ ∂L/∂x'`.

use burn::tensor::{DType, Device, IndexingUpdateOp, Int, Tensor, TensorData};

use super::operator::SubdivisionOperator;
use crate::error::{GeomError, Result};
use crate::tensor::floats_to_tensor;

/// [`SubdivisionOperator`] uploaded to a device once, for repeated graph-side application
/// (e.g. every step of a registration).
#[derive(Clone, Debug)]
pub struct TensorOperator {
    num_coarse: usize,
    num_fine: usize,
    /// `[nnz]` fine row of every entry.
    rows: Tensor<1, Int>,
    /// `[nnz]` coarse row of every entry.
    cols: Tensor<1, Int>,
    /// `[nnz, 1]` weights.
    weights: Tensor<2>,
}

impl TensorOperator {
    /// Upload `op` to `device`, weights in float dtype `dtype` (the dtype of the tensors it
    /// will be applied to).
    pub fn new(op: &SubdivisionOperator, device: &Device, dtype: DType) -> Self {
        let (rows, cols, weights) = op.triplets();
        let nnz = cols.len();
        let to_int = |v: &[u32]| {
            let flat: Vec<i64> = v.iter().map(|&i| i64::from(i)).collect();
            Tensor::<1, Int>::from_data(TensorData::new(flat, [nnz]), device)
        };
        TensorOperator {
            num_coarse: op.num_coarse(),
            num_fine: op.num_fine(),
            rows: to_int(&rows),
            cols: to_int(cols),
            weights: floats_to_tensor(
                weights.iter().map(|&w| f64::from(w)).collect(),
                [nnz, 1],
                device,
                dtype,
            ),
        }
    }

    /// `[V, C]` coarse values → `[V', C]` fine values, differentiably.
    pub fn apply(&self, coarse: Tensor<2>) -> Result<Tensor<2>> {
        let [n, c] = coarse.dims();
        if n != self.num_coarse {
            return Err(GeomError::ShapeMismatch(format!(
                "apply_tensor: operator maps {} coarse vertices, tensor has {n} rows",
                self.num_coarse
            )));
        }
        let contrib = coarse.clone().select(0, self.cols.clone()) * self.weights.clone();
        let fine = Tensor::<2>::zeros([self.num_fine, c], (&coarse.device(), coarse.dtype()));
        Ok(fine.select_assign(0, self.rows.clone(), contrib, IndexingUpdateOp::Add))
    }
}

impl SubdivisionOperator {
    /// `[V, 3]` (or `[V, C]`) coarse tensor → `[V', C]` fine tensor as a differentiable graph
    /// on the tensor's device. Uploads the operator on every call; build a
    /// [`TensorOperator`] once when applying it repeatedly.
    pub fn apply_tensor(&self, coarse: Tensor<2>) -> Result<Tensor<2>> {
        self.check_len(coarse.dims()[0], "apply_tensor")?;
        TensorOperator::new(self, &coarse.device(), coarse.dtype()).apply(coarse)
    }
}
