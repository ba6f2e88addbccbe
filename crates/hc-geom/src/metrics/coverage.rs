//! MMD, COV and 1-NNA from Chamfer matrices (PointFlow, Yang et al. 2019, §5, "Metrics").

use std::collections::HashSet;

use super::chamfer_matrix::DistanceMatrix;
use crate::error::{GeomError, Result};

fn check_nonempty(m: &DistanceMatrix, what: &str) -> Result<()> {
    if m.rows == 0 || m.cols == 0 {
        return Err(GeomError::InvalidArgument(format!(
            "{what}: a {}×{} distance matrix has no pairs",
            m.rows, m.cols
        )));
    }
    Ok(())
}

/// Minimum matching distance `MMD(S_g, S_r) = 1/|S_r| Σ_{Y∈S_r} min_{X∈S_g} CD(X, Y)`, from
/// `gen_ref` (`|S_g| × |S_r|`, entry `(i, j)` = `CD(Xᵢ, Yⱼ)`). How close the generated set
/// comes to each reference shape (fidelity; lower is better).
pub fn minimum_matching_distance(gen_ref: &DistanceMatrix) -> Result<f64> {
    check_nonempty(gen_ref, "MMD")?;
    let total: f64 = (0..gen_ref.cols)
        .map(|j| {
            (0..gen_ref.rows)
                .map(|i| gen_ref.get(i, j))
                .fold(f64::INFINITY, f64::min)
        })
        .sum();
    Ok(total / gen_ref.cols as f64)
}

/// Coverage `COV(S_g, S_r) = |{argmin_{Y∈S_r} CD(X, Y) : X ∈ S_g}| / |S_r|` in `[0, 1]`:
/// the fraction of reference shapes that are the nearest neighbour of some generated one
/// (diversity; higher is better; a collapsed generator covers `1/|S_r|`). Ties go to the
/// first reference.
pub fn coverage(gen_ref: &DistanceMatrix) -> Result<f64> {
    check_nonempty(gen_ref, "COV")?;
    let nearest = gen_ref.row_argmin().unwrap_or_default();
    let covered: HashSet<usize> = nearest.into_iter().collect();
    Ok(covered.len() as f64 / gen_ref.cols as f64)
}

/// 1-nearest-neighbour accuracy in `[0, 1]`: every cloud of `S_g ∪ S_r` is classified by the
/// label (generated or reference) of its nearest other cloud (leave-one-out, by CD), and
/// the accuracy of that classifier is returned. 0.5 is ideal (the sets are
/// indistinguishable); 1 means they are fully separated. Exact copies of reference shapes
/// drive it *below* 0.5 (each copy's nearest neighbour is its original), a memorisation
/// signal. Ties prefer the cloud's own set (as a stable sort over `[own set, other set]`
/// would), so an exact tie never counts against a method.
///
/// `gen_gen` is `|S_g| × |S_g|`, `ref_ref` is `|S_r| × |S_r|` (diagonals ignored), `gen_ref`
/// is `|S_g| × |S_r|`. Errors: shapes that disagree, or a union of fewer than 2 clouds.
pub fn one_nn_accuracy(
    gen_gen: &DistanceMatrix,
    ref_ref: &DistanceMatrix,
    gen_ref: &DistanceMatrix,
) -> Result<f64> {
    let (g, r) = (gen_ref.rows, gen_ref.cols);
    if (gen_gen.rows, gen_gen.cols) != (g, g) || (ref_ref.rows, ref_ref.cols) != (r, r) {
        return Err(GeomError::ShapeMismatch(format!(
            "1-NNA: gen–gen {}×{}, ref–ref {}×{} and gen–ref {g}×{r} disagree",
            gen_gen.rows, gen_gen.cols, ref_ref.rows, ref_ref.cols
        )));
    }
    if g + r < 2 || g == 0 || r == 0 {
        return Err(GeomError::InvalidArgument(format!(
            "1-NNA needs clouds in both sets, got {g} generated and {r} reference"
        )));
    }
    // min over the own set without the cloud itself, vs min over the other set.
    let own_min = |m: &DistanceMatrix, i: usize| {
        (0..m.cols)
            .filter(|&j| j != i)
            .map(|j| m.get(i, j))
            .fold(f64::INFINITY, f64::min)
    };
    let mut correct = 0usize;
    for i in 0..g {
        let other = gen_ref.row(i).iter().copied().fold(f64::INFINITY, f64::min);
        correct += usize::from(own_min(gen_gen, i) <= other);
    }
    for j in 0..r {
        let other = (0..g)
            .map(|i| gen_ref.get(i, j))
            .fold(f64::INFINITY, f64::min);
        correct += usize::from(own_min(ref_ref, j) <= other);
    }
    Ok(correct as f64 / (g + r) as f64)
}
