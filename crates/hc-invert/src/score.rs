//! How well a completion predicts what it did not see: the mean squared error over the
//! texels hidden from the fit, for the completion and for the trivial completion (the
//! dataset's mean map) side by side (HeadCraft §4.3 completes partial maps; only the
//! hidden texels tell a completion from a copy of its input).

use serde::{Deserialize, Serialize};

use crate::error::{Result, invalid};

/// The errors on the hidden values of a map.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HiddenError {
    /// Values hidden from the fit that the reference holds (finite).
    pub values: usize,
    /// `Σ_hidden (completed − reference)² / values`.
    pub completed: f64,
    /// The same for the mean map.
    pub mean_map: f64,
}

/// Errors over the values `i` that the fit did not observe (`observed(i)` false) and the
/// `reference` holds (finite): `None` when there is none (every value observed, or the
/// reference is itself partial there). All three slices are `[C·R·R]` in the same units.
pub fn hidden_error(
    completed: &[f64],
    mean_map: &[f64],
    reference: &[f64],
    observed: impl Fn(usize) -> bool,
) -> Result<Option<HiddenError>> {
    if completed.len() != reference.len() || mean_map.len() != reference.len() {
        return invalid(format!(
            "{} completed and {} mean-map values for a reference of {}",
            completed.len(),
            mean_map.len(),
            reference.len()
        ));
    }
    let (mut sc, mut sm, mut n) = (0.0, 0.0, 0usize);
    for (i, &r) in reference.iter().enumerate() {
        if observed(i) || !r.is_finite() {
            continue;
        }
        sc += (completed[i] - r).powi(2);
        sm += (mean_map[i] - r).powi(2);
        n += 1;
    }
    if n == 0 {
        return Ok(None);
    }
    let e = HiddenError {
        values: n,
        completed: sc / n as f64,
        mean_map: sm / n as f64,
    };
    if !(e.completed.is_finite() && e.mean_map.is_finite()) {
        return invalid("the completion or the mean map is not finite on the hidden values");
    }
    Ok(Some(e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_hidden_finite_values_count() {
        let reference = [1.0, 2.0, f64::NAN, 4.0];
        let completed = [1.0, 3.0, 100.0, 4.0];
        let mean = [0.0, 0.0, 0.0, 0.0];
        // Observed: 0 and 3; hidden: 1 (finite) and 2 (NaN in the reference, skipped).
        let e = hidden_error(&completed, &mean, &reference, |i| i == 0 || i == 3)
            .unwrap()
            .unwrap();
        assert_eq!(e.values, 1);
        assert_eq!(e.completed, 1.0);
        assert_eq!(e.mean_map, 4.0);
        assert!(
            hidden_error(&completed, &mean, &reference, |i| i != 2)
                .unwrap()
                .is_none()
        );
        assert!(hidden_error(&completed[..3], &mean, &reference, |_| false).is_err());
    }
}
