//! Chamfer distance between point clouds from precomputed nearest-neighbour indices.
//!
//! For clouds `X = {x_i}` and `Y = {y_j}` with nearest neighbours `ν(i) = argmin_j ‖x_i − y_j‖`
//! and `μ(j) = argmin_i ‖y_j − x_i‖` (found outside the graph, e.g. by
//! [`crate::spatial`]), the per-point terms are
//!
//! - `d_i = ‖x_i − y_ν(i)‖²` (or `‖·‖` when not squared), likewise `d_j` for `Y → X`;
//! - optionally the normal term `c_i = 1 − |cos(n_i, n_ν(i))|`;
//!
//! and the loss is, per direction, the weighted mean (or sum) over kept points, summed over
//! the directions (Fan et al., "A point set generation network", CVPR 2017; PyTorch3D
//! `chamfer_distance`). With the indices fixed, `∂d_i/∂x_i = 2(x_i − y_ν(i))` and the same
//! flows into `y_ν(i)` — the gradient of `min_j ‖x_i − y_j‖²` away from ties, identical to
//! PyTorch3D's `knn_points` backward.
//!
//! **Pruning** (HeadCraft's Chamfer, `docs/method.md` §2): a pair is kept when
//! `d_i² < max_dist2` and `1 − |cos| < max_normal_deviation`; pruned pairs contribute
//! neither to the sum nor to the count of the mean. Pruning is a hard decision made on the
//! current values (no gradient through the decision).
//!
//! **Batches**: `[B, N, 3]` with per-cloud lengths; padded rows are ignored. The mean is
//! taken per cloud, then over the batch (PyTorch3D `point_reduction="mean"`,
//! `batch_reduction="mean"`); `Sum` sums everything.

use burn::tensor::{Bool, Device, Int, Tensor, TensorData};

use super::Reduction;
use crate::diff::{dtype_like, row_norm2};
use crate::error::{GeomError, Result};
use crate::spatial::{TrackedNearest, TrackingStats};

/// Which directions to compute.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ChamferDirection {
    /// `X → Y` and `Y → X`, summed (symmetric).
    #[default]
    Both,
    /// Only `X → Y` (every `x` to its nearest `y`).
    XToY,
    /// Only `Y → X`.
    YToX,
}

impl ChamferDirection {
    /// Whether `X → Y` is computed.
    pub fn x_to_y(self) -> bool {
        matches!(self, ChamferDirection::Both | ChamferDirection::XToY)
    }
    /// Whether `Y → X` is computed.
    pub fn y_to_x(self) -> bool {
        matches!(self, ChamferDirection::Both | ChamferDirection::YToX)
    }
}

/// Options of [`chamfer_distance`].
#[derive(Clone, Debug)]
pub struct ChamferOptions {
    /// Directions. Default both.
    pub direction: ChamferDirection,
    /// `true` (default): squared distances `‖·‖²`. `false`: `sqrt(‖·‖² + eps²) − eps`
    /// (0 at coincident points, finite gradient there).
    pub squared: bool,
    /// Reduction over points (see the module doc). Default `Mean`.
    pub reduction: Reduction,
    /// Keep a pair only if its *squared* distance is `<` this. `None`: no pruning.
    pub max_dist2: Option<f64>,
    /// Keep a pair only if `1 − |cos(n_x, n_y)| <` this; needs normals on both clouds.
    pub max_normal_deviation: Option<f64>,
    /// Also compute the normal term `1 − |cos|` (needs normals on both clouds).
    pub normal_term: bool,
    /// Regulariser of square roots (non-squared distances, normal lengths). Default `1e-12`.
    pub eps: f64,
}

impl Default for ChamferOptions {
    fn default() -> Self {
        ChamferOptions {
            direction: ChamferDirection::Both,
            squared: true,
            reduction: Reduction::Mean,
            max_dist2: None,
            max_normal_deviation: None,
            normal_term: false,
            eps: 1e-12,
        }
    }
}

impl ChamferOptions {
    /// HeadCraft's stage-1 Chamfer: both directions, squared, mean over kept pairs, pruned
    /// at squared distance `max_dist2` and normal deviation `max_normal_deviation`
    /// (HeadCraft uses 3.0 and 1.0 in its working units).
    pub fn headcraft(max_dist2: f64, max_normal_deviation: f64) -> Self {
        ChamferOptions {
            max_dist2: Some(max_dist2),
            max_normal_deviation: Some(max_normal_deviation),
            ..Default::default()
        }
    }
}

/// One side of a Chamfer pair: a batch of clouds with optional lengths, normals, weights
/// and mask.
#[derive(Clone, Debug)]
pub struct ChamferCloud {
    /// `[B, N, 3]` points (padded when lengths differ).
    pub points: Tensor<3>,
    /// Valid points per cloud, `[B]` (each `≤ N`); `None`: all `N`.
    pub lengths: Option<Vec<usize>>,
    /// `[B, N, 3]` normals (any length; normalised inside), for pruning and the normal term.
    pub normals: Option<Tensor<3>>,
    /// `[B, N]` per-point weights (multiply the terms of this side's direction).
    pub weights: Option<Tensor<2>>,
    /// `[B, N]`, `true` = use the point as a source of this side's direction. Masked
    /// points contribute nothing and get zero gradient from that direction (they can still
    /// be the nearest neighbour of the other side's points).
    pub mask: Option<Tensor<2, Bool>>,
}

impl ChamferCloud {
    /// A single cloud `[N, 3]` (a batch of one).
    pub fn single(points: Tensor<2>) -> Self {
        Self::batch(points.unsqueeze_dim(0), None)
    }

    /// A batch `[B, N, 3]` with optional per-cloud lengths `[B]`.
    pub fn batch(points: Tensor<3>, lengths: Option<Vec<usize>>) -> Self {
        ChamferCloud {
            points,
            lengths,
            normals: None,
            weights: None,
            mask: None,
        }
    }

    /// With normals `[N, 3]` (single) — see [`Self::with_batch_normals`] for batches.
    pub fn with_normals(mut self, normals: Tensor<2>) -> Self {
        self.normals = Some(normals.unsqueeze_dim(0));
        self
    }

    /// With normals `[B, N, 3]`.
    pub fn with_batch_normals(mut self, normals: Tensor<3>) -> Self {
        self.normals = Some(normals);
        self
    }

    /// With per-point weights `[N]` (single cloud).
    pub fn with_weights(mut self, weights: Tensor<1>) -> Self {
        self.weights = Some(weights.unsqueeze_dim(0));
        self
    }

    /// With a per-point mask `[N]` (single cloud), `true` = use.
    pub fn with_mask(mut self, mask: Tensor<1, Bool>) -> Self {
        self.mask = Some(mask.unsqueeze_dim(0));
        self
    }

    fn dims(&self) -> [usize; 3] {
        self.points.dims()
    }

    fn validate(&self, what: &str) -> Result<()> {
        let [b, n, c] = self.dims();
        if c != 3 {
            return Err(GeomError::ShapeMismatch(format!(
                "{what} points must be [B, N, 3], got [{b}, {n}, {c}]"
            )));
        }
        if let Some(l) = &self.lengths {
            if l.len() != b {
                return Err(GeomError::ShapeMismatch(format!(
                    "{what} has {b} clouds but {} lengths",
                    l.len()
                )));
            }
            if let Some(bad) = l.iter().find(|&&k| k > n) {
                return Err(GeomError::InvalidArgument(format!(
                    "{what} length {bad} exceeds the padded size {n}"
                )));
            }
        }
        if let Some(nr) = &self.normals
            && nr.dims() != [b, n, 3]
        {
            return Err(GeomError::ShapeMismatch(format!(
                "{what} normals are {:?}, points [{b}, {n}, 3]",
                nr.dims()
            )));
        }
        if let Some(w) = &self.weights
            && w.dims() != [b, n]
        {
            return Err(GeomError::ShapeMismatch(format!(
                "{what} weights are {:?}, expected [{b}, {n}]",
                w.dims()
            )));
        }
        if let Some(m) = &self.mask
            && m.dims() != [b, n]
        {
            return Err(GeomError::ShapeMismatch(format!(
                "{what} mask is {:?}, expected [{b}, {n}]",
                m.dims()
            )));
        }
        Ok(())
    }

    /// `[B, N]` float: 1 on valid (unpadded, unmasked) points times the weights.
    fn source_weights(&self) -> Tensor<2> {
        let [b, n, _] = self.dims();
        let p = &self.points;
        let mut w = match &self.lengths {
            Some(l) => {
                let v: Vec<f64> = (0..b)
                    .flat_map(|bi| (0..n).map(move |i| f64::from(u8::from(i < l[bi]))))
                    .collect();
                crate::tensor::floats_to_tensor(v, [b, n], &p.device(), p.dtype())
            }
            None => Tensor::ones([b, n], (&p.device(), p.dtype())),
        };
        if let Some(m) = &self.mask {
            w = w.clone().mask_where(m.clone().bool_not(), w.zeros_like());
        }
        if let Some(ws) = &self.weights {
            w = w * dtype_like(ws.clone(), p);
        }
        w
    }
}

/// The per-point terms of one direction.
#[derive(Clone, Debug)]
pub struct ChamferSide {
    /// `[B, N]` distances to the nearest neighbour (squared or not), before weighting.
    pub distance: Tensor<2>,
    /// `[B, N]` normal terms `1 − |cos|`, when requested.
    pub normal: Option<Tensor<2>>,
    /// `[B, N]` effective weights: the point's weight × validity × mask × kept-by-pruning.
    pub weight: Tensor<2>,
}

/// What [`chamfer_distance`] returns.
#[derive(Clone, Debug)]
pub struct ChamferOutput {
    /// `[1]`: the reduced distance, summed over the computed directions (`None` for
    /// `Reduction::None`; then read the sides).
    pub loss: Option<Tensor<1>>,
    /// `[1]`: the reduced normal term, when requested and reduced.
    pub loss_normals: Option<Tensor<1>>,
    /// Per-point terms of `X → Y`, when computed.
    pub x_to_y: Option<ChamferSide>,
    /// Per-point terms of `Y → X`, when computed.
    pub y_to_x: Option<ChamferSide>,
}

/// Chamfer distance between `x` and `y` given nearest-neighbour indices.
///
/// - `x`: `[B, N, 3]` cloud (with optional lengths / normals / weights / mask), `y`: `[B, M, 3]`.
/// - `nn_x`: `[B, N]` int, for every `x` point the index (within its cloud, `< M_b`) of its
///   nearest `y` point; needed when `X → Y` is computed. Padded rows must hold a valid
///   index (e.g. 0). `nn_y`: `[B, M]`, likewise for `Y → X`.
///
/// Returns the reduced loss and the per-point terms (see [`ChamferOutput`]); the module doc
/// has the maths. Errors on inconsistent shapes, out-of-range indices, or pruning by
/// normals without normals.
pub fn chamfer_distance(
    x: &ChamferCloud,
    y: &ChamferCloud,
    nn_x: Option<&Tensor<2, Int>>,
    nn_y: Option<&Tensor<2, Int>>,
    options: &ChamferOptions,
) -> Result<ChamferOutput> {
    chamfer_distance_impl(x, y, nn_x, nn_y, options, true)
}

/// [`chamfer_distance`]; `check_indices: false` skips the index range check (two
/// reductions and a read-back per direction) for indices that come from our own search.
fn chamfer_distance_impl(
    x: &ChamferCloud,
    y: &ChamferCloud,
    nn_x: Option<&Tensor<2, Int>>,
    nn_y: Option<&Tensor<2, Int>>,
    options: &ChamferOptions,
    check_indices: bool,
) -> Result<ChamferOutput> {
    x.validate("chamfer x")?;
    y.validate("chamfer y")?;
    let [bx, _, _] = x.dims();
    let [by, _, _] = y.dims();
    if bx != by {
        return Err(GeomError::ShapeMismatch(format!(
            "chamfer x has {bx} clouds, y has {by}"
        )));
    }
    let needs_normals = options.normal_term || options.max_normal_deviation.is_some();
    if needs_normals && (x.normals.is_none() || y.normals.is_none()) {
        return Err(GeomError::InvalidArgument(
            "chamfer normal term / normal pruning needs normals on both clouds".into(),
        ));
    }
    let side = |src: &ChamferCloud, dst: &ChamferCloud, nn: Option<&Tensor<2, Int>>, name: &str| {
        let nn = nn.ok_or_else(|| {
            GeomError::InvalidArgument(format!(
                "chamfer {name} needs its nearest-neighbour indices"
            ))
        })?;
        one_direction(src, dst, nn, options, name, check_indices)
    };
    let x_to_y = if options.direction.x_to_y() {
        Some(side(x, y, nn_x, "x → y")?)
    } else {
        None
    };
    let y_to_x = if options.direction.y_to_x() {
        Some(side(y, x, nn_y, "y → x")?)
    } else {
        None
    };
    let sides: Vec<&ChamferSide> = x_to_y.iter().chain(y_to_x.iter()).collect();
    let sum_over = |get: &dyn Fn(&ChamferSide) -> Option<Tensor<2>>| -> Option<Tensor<1>> {
        sides
            .iter()
            .filter_map(|s| get(s).map(|v| reduce_side(v, s.weight.clone(), options.reduction)))
            .reduce(|a, b| a + b)
    };
    let (loss, loss_normals) = if options.reduction == Reduction::None {
        (None, None)
    } else {
        (
            sum_over(&|s| Some(s.distance.clone())),
            if options.normal_term {
                sum_over(&|s| s.normal.clone())
            } else {
                None
            },
        )
    };
    Ok(ChamferOutput {
        loss,
        loss_normals,
        x_to_y,
        y_to_x,
    })
}

/// Per-cloud weighted mean then batch mean (`Mean`), or the weighted total (`Sum`).
fn reduce_side(values: Tensor<2>, weight: Tensor<2>, reduction: Reduction) -> Tensor<1> {
    let [b, _] = values.dims();
    let weighted = values * weight.clone();
    match reduction {
        Reduction::Sum | Reduction::None => weighted.sum(),
        Reduction::Mean => {
            let per_cloud = weighted.sum_dim(1) / weight.sum_dim(1).clamp_min(1e-30);
            per_cloud.sum().div_scalar(b.max(1) as f64)
        }
    }
}

fn one_direction(
    src: &ChamferCloud,
    dst: &ChamferCloud,
    nn: &Tensor<2, Int>,
    options: &ChamferOptions,
    name: &str,
    check_indices: bool,
) -> Result<ChamferSide> {
    let [b, n, _] = src.dims();
    let [_, m, _] = dst.dims();
    if nn.dims() != [b, n] {
        return Err(GeomError::ShapeMismatch(format!(
            "chamfer {name} indices are {:?}, expected [{b}, {n}]",
            nn.dims()
        )));
    }
    if check_indices {
        check_index_range(nn, m, name)?;
    }
    let flat = flat_indices(nn, m, &src.points.device());
    let gather =
        |t: &Tensor<3>| -> Tensor<2> { t.clone().reshape([b * m, 3]).select(0, flat.clone()) };
    let p = src.points.clone().reshape([b * n, 3]);
    let q = dtype_like(gather(&dst.points), &p);
    let d2 = row_norm2(p.clone() - q); // [B·N, 1]
    let distance = if options.squared {
        d2.clone()
    } else {
        let e = options.eps;
        d2.clone().add_scalar(e * e).sqrt().sub_scalar(e)
    };
    let mut weight = src.source_weights().reshape([b * n, 1]);
    if let Some(t) = options.max_dist2 {
        let keep = d2.clone().detach().lower_elem(t);
        weight = weight
            .clone()
            .mask_where(keep.bool_not(), weight.zeros_like());
    }
    let mut normal = None;
    if let (Some(ns), Some(nd)) = (&src.normals, &dst.normals) {
        let a = ns.clone().reshape([b * n, 3]);
        let c = dtype_like(gather(nd), &a);
        let e2 = options.eps * options.eps;
        let denom =
            (row_norm2(a.clone()).add_scalar(e2) * row_norm2(c.clone()).add_scalar(e2)).sqrt();
        let dev = ((a * c).sum_dim(1) / denom).abs().neg().add_scalar(1.0);
        if let Some(t) = options.max_normal_deviation {
            let keep = dev.clone().detach().lower_elem(t);
            weight = weight
                .clone()
                .mask_where(keep.bool_not(), weight.zeros_like());
        }
        if options.normal_term {
            normal = Some(dev.reshape([b, n]));
        }
    }
    Ok(ChamferSide {
        distance: distance.reshape([b, n]),
        normal,
        weight: weight.reshape([b, n]),
    })
}

/// `[B, N]` per-cloud indices into `[B, M]` rows → flat `[B·N]` indices into `[B·M]` rows.
fn flat_indices(nn: &Tensor<2, Int>, m: usize, device: &Device) -> Tensor<1, Int> {
    let [b, n] = nn.dims();
    if b == 1 {
        return nn.clone().reshape([n]);
    }
    let offsets: Vec<i64> = (0..b as i64).map(|i| i * m as i64).collect();
    let offsets = Tensor::<1, Int>::from_data(TensorData::new(offsets, [b]), device);
    (nn.clone() + offsets.unsqueeze_dim(1)).reshape([b * n])
}

fn check_index_range(nn: &Tensor<2, Int>, m: usize, name: &str) -> Result<()> {
    if nn.dims()[1] == 0 {
        return Ok(());
    }
    let read = |t: Tensor<1, Int>| {
        t.try_into_scalar::<i64>().map_err(|e| {
            GeomError::InvalidArgument(format!("chamfer {name} index readback failed: {e:?}"))
        })
    };
    let lo = read(nn.clone().min())?;
    let hi = read(nn.clone().max())?;
    if lo < 0 || hi >= m as i64 {
        return Err(GeomError::InvalidArgument(format!(
            "chamfer {name} indices span [{lo}, {hi}] but the other cloud has {m} points"
        )));
    }
    Ok(())
}

/// Nearest-neighbour indices of the two directions: (`X → Y` `[N]`, `Y → X` `[M]`), each
/// present when its direction is computed.
pub type Correspondences = (Option<Vec<u32>>, Option<Vec<u32>>);

/// A fixed Chamfer target (the scan): its k-d tree is built once and kept between calls;
/// the moving side is re-indexed on every call (its points change each step).
pub struct ChamferTarget {
    index: crate::spatial::PointIndex,
    cloud: ChamferCloud,
}

impl ChamferTarget {
    /// Index `points` (`[M]`) with optional `normals` (`[M]`) and upload them to `device`
    /// in its default float dtype.
    pub fn new(
        points: &[glam::Vec3],
        normals: Option<&[glam::Vec3]>,
        device: &Device,
    ) -> Result<Self> {
        let dtype = crate::backend::default_float_dtype(device);
        let index = crate::spatial::PointIndex::build(points)?;
        let mut cloud =
            ChamferCloud::single(crate::tensor::points_to_tensor(points, device, dtype));
        if let Some(n) = normals {
            if n.len() != points.len() {
                return Err(GeomError::ShapeMismatch(format!(
                    "chamfer target has {} points but {} normals",
                    points.len(),
                    n.len()
                )));
            }
            cloud = cloud.with_normals(crate::tensor::points_to_tensor(n, device, dtype));
        }
        Ok(ChamferTarget { index, cloud })
    }

    /// `M`.
    pub fn len(&self) -> usize {
        self.index.len()
    }

    /// Whether the target is empty (never: building refuses empty clouds).
    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    /// The target as a [`ChamferCloud`] (`[1, M, 3]`).
    pub fn cloud(&self) -> &ChamferCloud {
        &self.cloud
    }

    /// Nearest-neighbour indices for the requested directions: for every `moving` point its
    /// nearest target point (`X → Y`, through the kept index) and for every target point its
    /// nearest moving point (`Y → X`, through an index built on `moving` now). Both searches
    /// run in parallel.
    pub fn correspondences(
        &self,
        moving: &[glam::Vec3],
        direction: ChamferDirection,
    ) -> Result<Correspondences> {
        let forward = || {
            direction.x_to_y().then(|| {
                self.index
                    .nearest_batch(moving)
                    .into_iter()
                    .map(|n| n.index)
                    .collect::<Vec<u32>>()
            })
        };
        let backward = || -> Result<Option<Vec<u32>>> {
            if !direction.y_to_x() {
                return Ok(None);
            }
            let moving_index = crate::spatial::PointIndex::build(moving)?;
            Ok(Some(
                moving_index
                    .nearest_batch(self.index.points())
                    .into_iter()
                    .map(|n| n.index)
                    .collect(),
            ))
        };
        let (f, b) = rayon::join(forward, backward);
        Ok((f, b?))
    }

    /// [`Self::correspondences`] warm-started from the previous call's answer `previous`
    /// (see [`crate::spatial::PointIndex::nearest_batch_warm`]): a point whose previous
    /// neighbour is now beyond `cutoff2` searches only within `cutoff2`. `previous` directions that are absent or of the wrong
    /// length are searched cold. `cutoff2`: pairs at squared distance `≥ cutoff2` may get
    /// any neighbour farther than `cutoff2` instead of the nearest (for a Chamfer pruned
    /// at `cutoff2`, which drops them anyway); `None`: every neighbour is the nearest.
    pub fn correspondences_warm(
        &self,
        moving: &[glam::Vec3],
        direction: ChamferDirection,
        previous: &Correspondences,
        cutoff2: Option<f32>,
    ) -> Result<Correspondences> {
        let hints = |prev: &Option<Vec<u32>>, len: usize| -> Vec<u32> {
            match prev {
                Some(p) if p.len() == len => p.clone(),
                _ => vec![u32::MAX; len],
            }
        };
        let indices = |nbs: Vec<crate::spatial::Neighbor>| -> Vec<u32> {
            nbs.into_iter().map(|n| n.index).collect()
        };
        let forward = || -> Result<Option<Vec<u32>>> {
            if !direction.x_to_y() {
                return Ok(None);
            }
            let h = hints(&previous.0, moving.len());
            Ok(Some(indices(
                self.index.nearest_batch_warm(moving, &h, cutoff2)?,
            )))
        };
        let backward = || -> Result<Option<Vec<u32>>> {
            if !direction.y_to_x() {
                return Ok(None);
            }
            let moving_index = crate::spatial::PointIndex::build(moving)?;
            let scan = self.index.points();
            let h = hints(&previous.1, scan.len());
            Ok(Some(indices(
                moving_index.nearest_batch_warm(scan, &h, cutoff2)?,
            )))
        };
        let (f, b) = rayon::join(forward, backward);
        Ok((f?, b?))
    }

    /// [`Self::correspondences`] tracked across the iterations of an optimisation
    /// ([`TrackedNearest`]): the same nearest neighbours (up to ties), most of them
    /// certified from the previous searches instead of searched again. `tracking` starts
    /// empty and is reused call after call; a direction whose sizes changed starts over.
    pub fn correspondences_tracked(
        &self,
        moving: &[glam::Vec3],
        direction: ChamferDirection,
        tracking: &mut ChamferTracking,
    ) -> Result<Correspondences> {
        let scan = self.index.points();
        let forward = || -> Result<Option<Vec<u32>>> {
            if !direction.x_to_y() {
                return Ok(None);
            }
            let tracker = tracker_for(&mut tracking.forward, scan, moving.len())?;
            Ok(Some(tracker.nearest(scan, moving)?))
        };
        let backward = || -> Result<Option<Vec<u32>>> {
            if !direction.y_to_x() {
                return Ok(None);
            }
            let tracker = tracker_for(&mut tracking.backward, moving, scan.len())?;
            Ok(Some(tracker.nearest(moving, scan)?))
        };
        let (f, b) = rayon::join(forward, backward);
        Ok((f?, b?))
    }

    /// [`Self::chamfer_at`] with the searches of [`Self::correspondences_tracked`]: the same
    /// loss and gradient (up to nearest-neighbour ties).
    pub fn chamfer_tracked(
        &self,
        x: &ChamferCloud,
        moving: &[glam::Vec3],
        options: &ChamferOptions,
        tracking: &mut ChamferTracking,
    ) -> Result<ChamferOutput> {
        check_single_moving(x, moving)?;
        let (fwd, bwd) = self.correspondences_tracked(moving, options.direction, tracking)?;
        self.chamfer_with(x, fwd.as_deref(), bwd.as_deref(), options)
    }

    /// [`Self::chamfer_at`] warm-started across the iterations of an optimisation: `warm`
    /// holds the previous call's correspondences (start with `(None, None)`) and receives
    /// this call's (a one-way call replaces only its direction's). When `options.max_dist2` prunes, the searches are cut off there too
    /// (see [`Self::correspondences_warm`]).
    ///
    /// The reduced `loss` and `loss_normals` and their gradients are exactly those of
    /// [`Self::chamfer_at`] (up to nearest-neighbour ties): a pair at squared distance
    /// `≥ max_dist2` has weight 0 whichever far point it is paired with. Only the
    /// per-point terms of such pruned pairs (weight 0) in [`ChamferOutput`]'s sides may
    /// differ.
    pub fn chamfer_warm(
        &self,
        x: &ChamferCloud,
        moving: &[glam::Vec3],
        options: &ChamferOptions,
        warm: &mut Correspondences,
    ) -> Result<ChamferOutput> {
        check_single_moving(x, moving)?;
        let cutoff2 = options.max_dist2.map(|t| t as f32);
        let (fwd, bwd) = self.correspondences_warm(moving, options.direction, warm, cutoff2)?;
        let out = self.chamfer_with(x, fwd.as_deref(), bwd.as_deref(), options);
        // A one-way call leaves the other direction's pairs for the call that uses them.
        if fwd.is_some() {
            warm.0 = fwd;
        }
        if bwd.is_some() {
            warm.1 = bwd;
        }
        out
    }

    /// [`chamfer_distance`] of `x` against the target with the given indices.
    fn chamfer_with(
        &self,
        x: &ChamferCloud,
        fwd: Option<&[u32]>,
        bwd: Option<&[u32]>,
        options: &ChamferOptions,
    ) -> Result<ChamferOutput> {
        let device = x.points.device();
        let to_tensor = |v: &[u32]| -> Tensor<2, Int> {
            crate::tensor::indices_to_tensor(v, &device).reshape([1, v.len()])
        };
        let fwd = fwd.map(to_tensor);
        let bwd = bwd.map(to_tensor);
        // The indices come from the searches over these very clouds: in range.
        chamfer_distance_impl(x, &self.cloud, fwd.as_ref(), bwd.as_ref(), options, false)
    }

    /// Chamfer distance between a single moving cloud `x` (`[1, N, 3]`, e.g.
    /// [`ChamferCloud::single`], with optional normals / weights / mask) and this target:
    /// reads `x` back, searches (see [`Self::correspondences`]), then builds the graph of
    /// [`chamfer_distance`]. Errors if `x` is a batch or normals are needed but missing.
    pub fn chamfer(&self, x: &ChamferCloud, options: &ChamferOptions) -> Result<ChamferOutput> {
        let [b, n, _] = x.dims();
        if b != 1 || x.lengths.is_some() {
            return Err(GeomError::InvalidArgument(format!(
                "a chamfer target takes one unpadded moving cloud, got a batch of {b}"
            )));
        }
        let moving = crate::tensor::tensor_to_points(x.points.clone().reshape([n, 3]))?;
        self.chamfer_at(x, &moving, options)
    }

    /// [`Self::chamfer`] when the caller already holds `x`'s points on the CPU (`moving`,
    /// `[N]`, equal to `x.points`): skips the read-back.
    pub fn chamfer_at(
        &self,
        x: &ChamferCloud,
        moving: &[glam::Vec3],
        options: &ChamferOptions,
    ) -> Result<ChamferOutput> {
        check_single_moving(x, moving)?;
        let (fwd, bwd) = self.correspondences(moving, options.direction)?;
        self.chamfer_with(x, fwd.as_deref(), bwd.as_deref(), options)
    }
}

/// The nearest-neighbour searches of [`ChamferTarget::chamfer_tracked`] kept across calls:
/// moving → target (a fixed cloud, moving queries) and target → moving (fixed queries, a
/// moving cloud).
#[derive(Default)]
pub struct ChamferTracking {
    forward: Option<TrackedNearest>,
    backward: Option<TrackedNearest>,
}

impl ChamferTracking {
    /// What each direction's searches did so far (`None`: not searched yet).
    pub fn stats(&self) -> [Option<TrackingStats>; 2] {
        [&self.forward, &self.backward].map(|t| t.as_ref().map(TrackedNearest::stats))
    }
}

/// `slot`'s tracker of `queries` queries against `points`, new when it has other sizes.
fn tracker_for<'t>(
    slot: &'t mut Option<TrackedNearest>,
    points: &[glam::Vec3],
    queries: usize,
) -> Result<&'t mut TrackedNearest> {
    let fits = slot
        .as_ref()
        .is_some_and(|t| t.num_points() == points.len() && t.num_queries() == queries);
    if !fits {
        *slot = Some(TrackedNearest::new(points, queries)?);
    }
    slot.as_mut()
        .ok_or_else(|| GeomError::InvalidArgument("no nearest-neighbour tracker".into()))
}

/// `x` is one unpadded cloud (`[1, N, 3]`) and `moving` holds its `N` points on the CPU.
fn check_single_moving(x: &ChamferCloud, moving: &[glam::Vec3]) -> Result<()> {
    let [b, n, _] = x.dims();
    if b != 1 || x.lengths.is_some() || moving.len() != n {
        return Err(GeomError::InvalidArgument(format!(
            "a chamfer target takes one unpadded moving cloud and its {n} points, got a \
             batch of {b} and {} points",
            moving.len()
        )));
    }
    Ok(())
}
