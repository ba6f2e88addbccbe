//! Which part of the template an observation covers (HeadCraft §4.3: the partial
//! registration moves only the template region the observed points cover).
//!
//! A template vertex is *hit* when it is the nearest template vertex of an observed point
//! lying within `max_distance` of it: each point marks the part of the head below it, however
//! far detail (hair) lifts the scan off the fitted head, up to that cap (points beyond it
//! are not the head). The hit set, closed morphologically on the mesh's one-ring graph
//! (`close_rings` rings of dilation, then as many of erosion, so the gaps between sparse
//! samples do not punch holes into it), is the *covered* region. Its *border* (the vertices within `border_rings`
//! rings of an uncovered vertex) is held fixed, so the registered region joins the
//! unregistered rest of the head without a step; the *free* vertices (covered, not border)
//! are the ones the registration may move, and the texels their faces cover are the
//! observed part of the partial map.

use anyhow::bail;
use glam::Vec3;
use hc_geom::TriMesh;
use hc_geom::mesh::vertex_one_rings;
use hc_geom::spatial::PointIndex;
use hc_optim::detail::dilate;
use serde::{Deserialize, Serialize};

/// How the observed region is chosen (lengths in template units).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RegionOptions {
    /// An observed point marks its nearest template vertex when it lies within this
    /// distance of it.
    pub max_distance: f32,
    /// Rings of morphological closing of the covered set.
    pub close_rings: usize,
    /// Rings of the region's border held fixed.
    pub border_rings: usize,
}

impl Default for RegionOptions {
    /// 5 cm (FLAME metres: hair stands that far off a bald head), two rings of closing,
    /// one border ring.
    fn default() -> Self {
        RegionOptions {
            max_distance: 0.05,
            close_rings: 2,
            border_rings: 1,
        }
    }
}

/// The observed region of a template, `[V]` flags each.
#[derive(Clone, Debug, PartialEq)]
pub struct ObservedRegion {
    /// Covered after closing.
    pub covered: Vec<bool>,
    /// Covered vertices held fixed: within `border_rings` of an uncovered one.
    pub border: Vec<bool>,
    /// Covered and not border: what the registration moves.
    pub free: Vec<bool>,
}

impl ObservedRegion {
    /// Fraction of the template's vertices that are free.
    pub fn free_fraction(&self) -> f64 {
        self.free.iter().filter(|f| **f).count() as f64 / self.free.len().max(1) as f64
    }
}

/// `mask` shrunk by `k` rings: the complement of the dilated complement.
pub fn erode(mask: &[bool], rings: &[Vec<u32>], k: usize) -> Vec<bool> {
    let inverse: Vec<bool> = mask.iter().map(|m| !m).collect();
    dilate(&inverse, rings, k).iter().map(|m| !m).collect()
}

/// The region of `template` that `points` cover (see the module documentation). Refused
/// when the options are out of range, or when no vertex is left free: the observation
/// does not overlap the head (a camera that sees something else, a wrong pose or units).
pub fn observed_region(
    template: &TriMesh,
    points: &[Vec3],
    options: &RegionOptions,
) -> anyhow::Result<ObservedRegion> {
    if !(options.max_distance.is_finite() && options.max_distance > 0.0) {
        bail!(
            "the coverage distance must be positive, got {}",
            options.max_distance
        );
    }
    if points.is_empty() {
        bail!("the observation has no points");
    }
    let index = PointIndex::build(template.positions())?;
    let d2 = options.max_distance * options.max_distance;
    let nearest = index.nearest_batch(points);
    let mut near = vec![false; template.num_vertices()];
    for n in nearest.iter().filter(|n| n.dist2 <= d2) {
        near[n.index as usize] = true;
    }
    let rings = vertex_one_rings(template.num_vertices(), template.faces());
    let closed = erode(
        &dilate(&near, &rings, options.close_rings),
        &rings,
        options.close_rings,
    );
    // Closing never drops a covered vertex (dilation then erosion is extensive).
    let covered: Vec<bool> = closed.iter().zip(&near).map(|(c, n)| *c || *n).collect();
    let inner = erode(&covered, &rings, options.border_rings);
    let border: Vec<bool> = covered.iter().zip(&inner).map(|(c, i)| *c && !i).collect();
    let free = inner;
    if !free.iter().any(|f| *f) {
        bail!(
            "the observation covers no template vertex within {} (of {} points, the \
             nearest lies {:.4} from the head): does the camera see the head, in the \
             template's units and frame?",
            options.max_distance,
            points.len(),
            nearest
                .iter()
                .map(|n| n.dist2.sqrt())
                .fold(f32::INFINITY, f32::min)
        );
    }
    Ok(ObservedRegion {
        covered,
        border,
        free,
    })
}
