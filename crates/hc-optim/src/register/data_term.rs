//! The data term of a registration stage: pruned Chamfer or point-to-surface, between the
//! moving template (`[V, 3]`, working units) and the scan.

use burn::tensor::Tensor;
use glam::Vec3;
use hc_geom::GeomError;
use hc_geom::TriMesh;
use hc_geom::loss::{
    ChamferCloud, ChamferOptions, ChamferTarget, Correspondences, FixedSurface, MovingSurface,
    Reduction,
};
use hc_geom::tensor::{floats_to_tensor, tensor_to_f64};

use super::config::DataTerm;
use super::scan::Scan;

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
    /// (`[V, 3]`, constants; Chamfer pruning). `warm`: the Chamfer correspondences of the
    /// previous iteration (`(None, None)` at the start), replaced by this iteration's —
    /// they warm-start the exact searches ([`ChamferTarget::chamfer_warm`], same loss and
    /// gradient); `None` searches cold. Unused by point-to-surface.
    ///
    /// Point-to-surface: `mean_kept d²(v, scan) + mean_kept d²(s, template)` over pairs
    /// with `d² < max_dist2` (each direction's mean over its kept pairs, as the pruned
    /// Chamfer does; a direction with no kept pair contributes 0).
    pub(crate) fn loss(
        &self,
        moving: Tensor<2>,
        points: &[Vec3],
        normals: Tensor<2>,
        max_dist2: f64,
        max_normal_deviation: f64,
        warm: Option<&mut Correspondences>,
    ) -> Result<Tensor<1>, GeomError> {
        match self {
            DataTarget::Chamfer(target) => {
                let cloud = ChamferCloud::single(moving).with_normals(normals);
                let options = ChamferOptions::headcraft(max_dist2, max_normal_deviation);
                match warm {
                    Some(w) => target.chamfer_warm(&cloud, points, &options, w)?,
                    None => target.chamfer_at(&cloud, points, &options)?,
                }
                .loss
                .ok_or_else(|| GeomError::InvalidArgument("chamfer returned no loss".into()))
            }
            DataTarget::PointToSurface {
                scan_surface,
                scan_points,
                template,
            } => {
                let forward = scan_surface.distances(&moving, None, Reduction::None)?;
                let backward = template.distances(scan_points, &moving, None, Reduction::None)?;
                let a = pruned_mean(forward.distance, max_dist2)?;
                let b = pruned_mean(backward.distance, max_dist2)?;
                Ok(a + b)
            }
        }
    }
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
