//! The data term of a registration stage: pruned Chamfer or point-to-surface, between the
//! moving template (`[V, 3]`, working units) and the scan.

use burn::tensor::{Int, Tensor};
use glam::Vec3;
use hc_geom::GeomError;
use hc_geom::TriMesh;
use hc_geom::loss::{
    ChamferCloud, ChamferDirection, ChamferOptions, ChamferTarget, ChamferTracking,
    Correspondences, FixedSurface, MovingSurface, Reduction,
};
use hc_geom::tensor::{floats_to_tensor, indices_to_tensor, tensor_to_f64};

use super::config::{DataTerm, NearestSearch};
use super::scan::Scan;

/// The template vertices a scanner can see: the sources of the template → scan direction.
///
/// Parts inside the head (eyeballs, the mouth's inside: over half of ICT's vertices) have
/// no scan surface in front of them to be pulled to. They stay targets of the scan →
/// template direction (a scan point on the eye pairs with the eyeball, not the eyelid), but
/// as sources they add only the costliest searches and, when a pair happens to be kept,
/// weight to the mean: the term is the masked Chamfer of `ChamferCloud::mask` with the
/// unseen vertices masked out, and their searches skipped.
pub(crate) struct SeenVertices {
    /// `[S]` vertex indices, ascending.
    indices: Vec<u32>,
    /// The same on the device, for `select`.
    tensor: Tensor<1, Int>,
}

impl SeenVertices {
    /// The vertices where `unseen` (`[V]`) is false; `None` when that is every vertex.
    /// Errors when no vertex is seen.
    pub(crate) fn new(
        unseen: &[bool],
        device: &burn::tensor::Device,
    ) -> Result<Option<Self>, GeomError> {
        if !unseen.contains(&true) {
            return Ok(None);
        }
        let indices: Vec<u32> = (0..unseen.len() as u32)
            .filter(|&v| !unseen[v as usize])
            .collect();
        if indices.is_empty() {
            return Err(GeomError::InvalidArgument(
                "every template vertex is marked unseen: the data term has no source".into(),
            ));
        }
        let tensor = indices_to_tensor(&indices, device);
        Ok(Some(SeenVertices { indices, tensor }))
    }

    /// The rows of `t` (`[V, C]`) at the seen vertices, `[S, C]`.
    fn rows(&self, t: Tensor<2>) -> Tensor<2> {
        t.select(0, self.tensor.clone())
    }

    /// The seen vertices' entries of `points` (`[V]`), `[S]`.
    fn points(&self, points: &[Vec3]) -> Vec<Vec3> {
        self.indices.iter().map(|&v| points[v as usize]).collect()
    }
}

/// A scan prepared for one term: search structures built once, kept across iterations.
pub(crate) enum DataTarget {
    Chamfer(ChamferTarget),
    PointToSurface {
        scan_surface: FixedSurface,
        scan_points: Vec<Vec3>,
        template: MovingSurface,
    },
}

impl DataTarget {
    /// `scan` in working units; `template` supplies the moving side's topology.
    pub(crate) fn new(
        term: DataTerm,
        scan: &Scan,
        template: &TriMesh,
        device: &burn::tensor::Device,
    ) -> Result<Self, GeomError> {
        match term {
            DataTerm::Chamfer => Ok(DataTarget::Chamfer(ChamferTarget::new(
                &scan.points,
                Some(&scan.normals),
                device,
            )?)),
            DataTerm::PointToSurface => {
                let mesh = scan.mesh.as_ref().ok_or_else(|| {
                    GeomError::InvalidArgument(
                        "the point-to-surface data term needs a scan mesh with faces; \
                         this scan is a point cloud (use the chamfer term)"
                            .into(),
                    )
                })?;
                Ok(DataTarget::PointToSurface {
                    scan_surface: FixedSurface::new(mesh)?,
                    scan_points: scan.points.clone(),
                    template: MovingSurface::new(template, device)?,
                })
            }
        }
    }

    /// The unweighted data term `[1]` for the moving vertices `moving` (`[V, 3]`, tracked;
    /// `points` holds the same values on the CPU) with their current unit normals `normals`
    /// (`[V, 3]`, constants; Chamfer pruning). `seen`: the sources of the template → scan
    /// direction ([`SeenVertices`]; `None`: every vertex). `searches`: how the Chamfer
    /// searches carry over from the previous iteration (same loss and gradient either way);
    /// unused by point-to-surface.
    ///
    /// Point-to-surface: `mean_kept d²(v, scan) + mean_kept d²(s, template)` over pairs
    /// with `d² < max_dist2` (each direction's mean over its kept pairs, as the pruned
    /// Chamfer does; a direction with no kept pair contributes 0).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn loss(
        &self,
        moving: Tensor<2>,
        points: &[Vec3],
        normals: Tensor<2>,
        max_dist2: f64,
        max_normal_deviation: f64,
        seen: Option<&SeenVertices>,
        searches: &mut Searches,
    ) -> Result<Tensor<1>, GeomError> {
        match self {
            DataTarget::Chamfer(target) => {
                let options = ChamferOptions::headcraft(max_dist2, max_normal_deviation);
                let Some(seen) = seen else {
                    let cloud = ChamferCloud::single(moving).with_normals(normals);
                    return chamfer_loss(target, &cloud, points, &options, searches);
                };
                // Two calls, one direction each: the seen vertices → scan, and the scan →
                // every vertex; each direction is its own mean, so the sum is the masked
                // two-way Chamfer. Each call keeps only its own direction's searches.
                let forward_cloud = ChamferCloud::single(seen.rows(moving.clone()))
                    .with_normals(seen.rows(normals.clone()));
                let forward_options = ChamferOptions {
                    direction: ChamferDirection::XToY,
                    ..options.clone()
                };
                let backward_cloud = ChamferCloud::single(moving).with_normals(normals);
                let backward_options = ChamferOptions {
                    direction: ChamferDirection::YToX,
                    ..options
                };
                let seen_points = seen.points(points);
                let f = chamfer_loss(
                    target,
                    &forward_cloud,
                    &seen_points,
                    &forward_options,
                    searches,
                )?;
                let b = chamfer_loss(target, &backward_cloud, points, &backward_options, searches)?;
                Ok(f + b)
            }
            DataTarget::PointToSurface {
                scan_surface,
                scan_points,
                template,
            } => {
                let sources = match seen {
                    Some(s) => s.rows(moving.clone()),
                    None => moving.clone(),
                };
                let forward = scan_surface.distances(&sources, None, Reduction::None)?;
                let backward = template.distances(scan_points, &moving, None, Reduction::None)?;
                let a = pruned_mean(forward.distance, max_dist2)?;
                let b = pruned_mean(backward.distance, max_dist2)?;
                Ok(a + b)
            }
        }
    }
}

/// The Chamfer searches of a stage as they carry over between its iterations
/// ([`NearestSearch`]).
pub(crate) enum Searches {
    Cold,
    /// The previous iteration's pairs.
    Warm(Correspondences),
    Tracked(Box<ChamferTracking>),
}

impl Searches {
    /// A stage's searches before its first iteration.
    pub(crate) fn new(kind: NearestSearch) -> Self {
        match kind {
            NearestSearch::Cold => Searches::Cold,
            NearestSearch::Warm => Searches::Warm((None, None)),
            NearestSearch::Tracked => Searches::Tracked(Box::default()),
        }
    }
}

/// The reduced Chamfer of `cloud` (its CPU `points`) against `target`, searched as
/// `searches` says.
fn chamfer_loss(
    target: &ChamferTarget,
    cloud: &ChamferCloud,
    points: &[Vec3],
    options: &ChamferOptions,
    searches: &mut Searches,
) -> Result<Tensor<1>, GeomError> {
    match searches {
        Searches::Cold => target.chamfer_at(cloud, points, options)?,
        Searches::Warm(w) => target.chamfer_warm(cloud, points, options, w)?,
        Searches::Tracked(t) => target.chamfer_tracked(cloud, points, options, t)?,
    }
    .loss
    .ok_or_else(|| GeomError::InvalidArgument("chamfer returned no loss".into()))
}

/// `Σ_i k_i d_i / max(1, Σ_i k_i)` with `k_i = [d_i < max_dist2]` (constants): `d` `[N]`.
fn pruned_mean(d: Tensor<1>, max_dist2: f64) -> Result<Tensor<1>, GeomError> {
    let values = tensor_to_f64(d.clone().detach())?;
    let keep: Vec<f64> = values
        .iter()
        .map(|&v| if v < max_dist2 { 1.0 } else { 0.0 })
        .collect();
    let kept = keep.iter().sum::<f64>().max(1.0);
    let n = keep.len();
    let k = floats_to_tensor(keep, [n], &d.device(), d.dtype());
    Ok((d * k).sum().div_scalar(kept))
}

#[cfg(test)]
mod tests {
    use burn::tensor::{Bool, Tensor, TensorData};
    use glam::Vec3;
    use hc_geom::TriMesh;
    use hc_geom::loss::{ChamferCloud, ChamferOptions};
    use hc_geom::tensor::{points_to_tensor, tensor_to_f64};
    use proptest::prelude::*;

    use super::{DataTarget, Searches, SeenVertices};
    use crate::register::config::{DataTerm, NearestSearch};
    use crate::register::scan::Scan;

    fn cloud(seed: &[(f32, f32, f32)], scale: f32) -> Vec<Vec3> {
        seed.iter()
            .map(|&(x, y, z)| Vec3::new(x, y, z) * scale)
            .collect()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]

        /// With some vertices unseen, the data term and its gradient equal the two-way
        /// Chamfer with those vertices masked out as sources (`ChamferCloud::mask`), cold,
        /// warm and tracked; with none unseen it is the plain term.
        #[test]
        fn unseen_vertices_are_the_masked_chamfer(
            template in prop::collection::vec((-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0), 4..40),
            scan in prop::collection::vec((-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0), 4..40),
            unseen_bits in prop::collection::vec(any::<bool>(), 40),
            max_dist2 in prop_oneof![Just(f64::INFINITY), 0.2f64..2.0],
        ) {
            let device = hc_geom::backend::cpu_autodiff();
            let v = template.len();
            let points = cloud(&template, 1.0);
            let normals: Vec<Vec3> = points.iter().map(|p| p.normalize_or(Vec3::Z)).collect();
            let scan_points = cloud(&scan, 1.1);
            let scan_normals: Vec<Vec3> =
                scan_points.iter().map(|p| p.normalize_or(Vec3::Z)).collect();
            let scan = Scan::from_points(scan_points, scan_normals).unwrap();
            let empty = TriMesh::new(points.clone(), Vec::new(), None).unwrap();
            let target = DataTarget::new(DataTerm::Chamfer, &scan, &empty, &device).unwrap();
            let mut unseen: Vec<bool> = unseen_bits[..v].to_vec();
            unseen[0] = false; // at least one source
            let seen = SeenVertices::new(&unseen, &device).unwrap();
            let n = points_to_tensor(&normals, &device, burn::tensor::DType::F32);
            let run = |seen: Option<&SeenVertices>, searches: &mut Searches| {
                let x = points_to_tensor(&points, &device, burn::tensor::DType::F32).require_grad();
                let loss = target
                    .loss(x.clone(), &points, n.clone(), max_dist2, 1.0, seen, searches)
                    .unwrap();
                let grads = loss.backward();
                let g = tensor_to_f64(x.grad(&grads).unwrap()).unwrap();
                (tensor_to_f64(loss.detach()).unwrap()[0], g)
            };
            // The reference: one two-way call with the unseen vertices masked.
            let DataTarget::Chamfer(chamfer) = &target else { unreachable!() };
            let x = points_to_tensor(&points, &device, burn::tensor::DType::F32).require_grad();
            let mask = Tensor::<1, Bool>::from_data(
                TensorData::new(unseen.iter().map(|u| !u).collect::<Vec<bool>>(), [v]),
                &device,
            );
            let masked = ChamferCloud::single(x.clone()).with_normals(n.clone()).with_mask(mask);
            let options = ChamferOptions::headcraft(max_dist2, 1.0);
            let loss = chamfer.chamfer_at(&masked, &points, &options).unwrap().loss.unwrap();
            let grads = loss.backward();
            let want_g = tensor_to_f64(x.grad(&grads).unwrap()).unwrap();
            let want = tensor_to_f64(loss.detach()).unwrap()[0];

            let mut warm = Searches::new(NearestSearch::Warm);
            let mut tracked = Searches::new(NearestSearch::Tracked);
            let cold = run(seen.as_ref(), &mut Searches::new(NearestSearch::Cold));
            let first = run(seen.as_ref(), &mut warm);
            let second = run(seen.as_ref(), &mut warm);
            let first_tracked = run(seen.as_ref(), &mut tracked);
            let second_tracked = run(seen.as_ref(), &mut tracked);
            for (got, g) in [cold, first, second, first_tracked, second_tracked] {
                prop_assert!((got - want).abs() <= 1e-5 * want.abs().max(1e-6), "{got} vs {want}");
                for (a, b) in g.iter().zip(&want_g) {
                    prop_assert!((a - b).abs() <= 1e-5 * b.abs().max(1e-3), "{a} vs {b}");
                }
            }
            let Searches::Warm(warm) = warm else { unreachable!() };
            prop_assert!(warm.0.as_ref().is_some_and(|f| f.len() == seen.as_ref().map_or(v, |s| s.indices.len())));
            prop_assert!(warm.1.as_ref().is_some_and(|b| b.len() == scan.points.len()));
            let Searches::Tracked(tracked) = tracked else { unreachable!() };
            let [forward, backward] = tracked.stats();
            // Nothing moved between the two calls: the second call's answers certify, but
            // for near-ties (which always search).
            let sources = seen.as_ref().map_or(v, |s| s.indices.len());
            for (stats, n) in [(forward, sources), (backward, scan.points.len())] {
                prop_assert!(stats.is_some_and(|s| s.calls == 2
                    && s.certified + s.searched == 2 * n
                    && s.certified >= n / 2), "{stats:?} for {n} queries");
            }
            if seen.is_none() {
                prop_assert!(!unseen.contains(&true));
            }
        }
    }

    #[test]
    fn every_vertex_unseen_is_refused() {
        let device = hc_geom::backend::cpu_autodiff();
        assert!(SeenVertices::new(&[true, true], &device).is_err());
        assert!(
            SeenVertices::new(&[false, false], &device)
                .unwrap()
                .is_none()
        );
    }
}
