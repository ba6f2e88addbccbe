//! A scan's landmarks matched to points on the head model's surface.
//!
//! A landmark file lists K points `[K, 3]`; rows of NaN mark landmarks the detector
//! missed. Which model point each row corresponds to:
//! - K = the model's L: its own embedding (68 iBUG / Multi-PIE points for FLAME and ICT);
//! - K = 51 on a 68-landmark model: iBUG without the 17 jaw-contour points (rows 17..68);
//! - any K with an explicit embedding (face + barycentrics per landmark, see
//!   [`crate::head::read_landmark_embedding`]).

use std::path::Path;

use glam::Vec3;
use hc_geom::GeomError;
use hc_geom::io::read_npy_f32;

use crate::error::{OptimError, Result};
use crate::head::{HeadModel, LandmarkEmbedding};

/// The iBUG 68-point convention, and its 51 inner points (without the jaw contour 0..17).
pub const IBUG_LANDMARKS: usize = 68;
pub const IBUG_INNER_LANDMARKS: usize = 51;
const IBUG_JAW_CONTOUR: usize = 17;

/// Fewest observed landmarks a similarity can be estimated from.
pub const MIN_OBSERVED_LANDMARKS: usize = 3;

/// Observed scan landmarks and where each lies on the model.
#[derive(Clone, Debug, PartialEq)]
pub struct ScanLandmarks {
    embedding: LandmarkEmbedding,
    points: Vec<Vec3>,
    /// Rows of the landmark file that were observed, in order.
    rows: Vec<usize>,
    given: usize,
}

impl ScanLandmarks {
    /// Match `points` (`None`: not observed) to `model`'s surface, through `embedding`
    /// when given (one entry per point), else by the model's own landmark convention
    /// (see the module docs).
    pub fn for_model(
        model: &dyn HeadModel,
        points: &[Option<Vec3>],
        embedding: Option<LandmarkEmbedding>,
    ) -> Result<Self> {
        let k = points.len();
        let full = match embedding {
            Some(e) if e.len() == k => e,
            Some(e) => {
                return Err(OptimError::InvalidArgument(format!(
                    "{k} landmarks given, but the landmark embedding has {}",
                    e.len()
                )));
            }
            None => {
                let own = model.landmark_embedding().ok_or_else(|| {
                    OptimError::InvalidArgument(
                        "landmarks given, but the model has no landmark embedding (pass one)"
                            .into(),
                    )
                })?;
                let l = own.len();
                if k == l {
                    own.clone()
                } else if k == IBUG_INNER_LANDMARKS && l == IBUG_LANDMARKS {
                    let inner: Vec<usize> = (IBUG_JAW_CONTOUR..IBUG_LANDMARKS).collect();
                    own.subset(&inner)?
                } else {
                    return Err(OptimError::InvalidArgument(format!(
                        "{k} landmarks given; the model has {l}{}; for another convention \
                         pass a landmark embedding",
                        if l == IBUG_LANDMARKS {
                            " (or 51 without the jaw contour)"
                        } else {
                            ""
                        }
                    )));
                }
            }
        };
        let rows: Vec<usize> = (0..k).filter(|&i| points[i].is_some()).collect();
        if rows.len() < MIN_OBSERVED_LANDMARKS {
            return Err(OptimError::InvalidArgument(format!(
                "only {} of {k} landmarks are observed; at least {MIN_OBSERVED_LANDMARKS} are \
                 needed",
                rows.len()
            )));
        }
        Ok(ScanLandmarks {
            embedding: full.subset(&rows)?,
            points: rows.iter().filter_map(|&i| points[i]).collect(),
            rows,
            given: k,
        })
    }

    /// Every landmark of `model`'s own convention observed at `points`.
    pub fn all_of(model: &dyn HeadModel, points: &[Vec3]) -> Result<Self> {
        let points: Vec<Option<Vec3>> = points.iter().copied().map(Some).collect();
        Self::for_model(model, &points, None)
    }

    /// The observed landmarks on the model's surface, in the order of [`Self::points`].
    pub fn embedding(&self) -> &LandmarkEmbedding {
        &self.embedding
    }

    /// The observed scan points.
    pub fn points(&self) -> &[Vec3] {
        &self.points
    }

    /// Rows of the landmark file that were observed.
    pub fn observed_rows(&self) -> &[usize] {
        &self.rows
    }

    /// Rows the landmark file had (observed or not).
    pub fn given(&self) -> usize {
        self.given
    }
}

/// Read scan landmarks: an `.npy` `[K, 3]` of floats (metres, the scan's frame), a row of
/// NaN for each landmark not observed. Infinite values, partly-NaN rows and other shapes
/// are errors.
pub fn read_scan_landmarks(path: impl AsRef<Path>) -> Result<Vec<Option<Vec3>>> {
    let path = path.as_ref();
    let bad = |reason: String| OptimError::Geom(GeomError::format(path, reason));
    let a = read_npy_f32(path)?;
    let shape = a.shape().to_vec();
    if shape.len() != 2 || shape[1] != 3 || shape[0] == 0 {
        return Err(bad(format!(
            "landmarks must be an [K, 3] array with K ≥ 1, got {shape:?}"
        )));
    }
    let v: Vec<f32> = a.iter().copied().collect();
    v.chunks_exact(3)
        .enumerate()
        .map(|(i, c)| match c.iter().filter(|x| x.is_nan()).count() {
            3 => Ok(None),
            0 if c.iter().all(|x| x.is_finite()) => Ok(Some(Vec3::new(c[0], c[1], c[2]))),
            0 => Err(bad(format!("landmark {i} is infinite: {c:?}"))),
            _ => Err(bad(format!(
                "landmark {i} is partly NaN {c:?} (a missing landmark is a row of NaN)"
            ))),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(path: &Path, rows: &[[f32; 3]]) {
        let flat: Vec<f32> = rows.iter().flatten().copied().collect();
        let a = ndarray::ArrayD::from_shape_vec(vec![rows.len(), 3], flat).unwrap();
        hc_geom::io::write_npy(path, &a).unwrap();
    }

    #[test]
    fn nan_rows_are_missing_and_other_non_finite_values_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("l.npy");
        let n = f32::NAN;
        write(&p, &[[1.0, 2.0, 3.0], [n, n, n], [0.0, 0.0, 1.0]]);
        let l = read_scan_landmarks(&p).unwrap();
        assert_eq!(l, vec![Some(Vec3::new(1.0, 2.0, 3.0)), None, Some(Vec3::Z)]);
        for (name, row, needle) in [
            ("inf.npy", [f32::INFINITY, 0.0, 0.0], "infinite"),
            ("part.npy", [n, 0.0, 0.0], "partly NaN"),
        ] {
            let q = dir.path().join(name);
            write(&q, &[[0.0; 3], row]);
            let e = read_scan_landmarks(&q).unwrap_err().to_string();
            assert!(
                e.contains(name) && e.contains("landmark 1") && e.contains(needle),
                "{e}"
            );
        }
        let q = dir.path().join("flat.npy");
        hc_geom::io::write_npy(
            &q,
            &ndarray::ArrayD::from_shape_vec(vec![6], vec![0f32; 6]).unwrap(),
        )
        .unwrap();
        assert!(
            read_scan_landmarks(&q)
                .unwrap_err()
                .to_string()
                .contains("[K, 3]")
        );
    }
}
