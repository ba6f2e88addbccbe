//! Scoring a completion against a ground-truth surface (evaluation only: the truth never
//! enters a route). Distances both ways — accuracy (result vertices → truth surface) and
//! completeness (truth vertices → result surface) — each split into the part of the head
//! the observation saw (an observed point within `seen_distance`) and the part it did not,
//! since only the unseen part tells a completion from a copy of its input.

use glam::Vec3;
use hc_geom::TriMesh;
use hc_geom::metrics::{DistanceStats, point_to_surface_distances};
use hc_geom::spatial::{MeshIndex, PointIndex};
use serde::Serialize;

/// Distances of one region, both ways (`None` where the region holds no vertex).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct TwoWay {
    /// Result vertices → truth surface.
    pub accuracy: Option<DistanceStats>,
    /// Truth vertices → result surface.
    pub completeness: Option<DistanceStats>,
}

/// A result's distances to the truth, seen and unseen regions apart.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct SplitError {
    pub seen: TwoWay,
    pub unseen: TwoWay,
}

/// `[N]`: an observed point lies within `distance` of `points[i]`.
fn near_observation(points: &[Vec3], observed: &PointIndex, distance: f32) -> Vec<bool> {
    observed
        .nearest_batch(points)
        .iter()
        .map(|n| n.dist2 <= distance * distance)
        .collect()
}

fn split_stats(d: &[f64], seen: &[bool]) -> (Option<DistanceStats>, Option<DistanceStats>) {
    let pick = |want: bool| -> Vec<f64> {
        d.iter()
            .zip(seen)
            .filter(|(_, s)| **s == want)
            .map(|(d, _)| *d)
            .collect()
    };
    (
        DistanceStats::of(&pick(true)),
        DistanceStats::of(&pick(false)),
    )
}

/// `result` against `truth`, split by the observation `observed` (see the module
/// documentation). Lengths in the meshes' units.
pub fn seen_unseen_error(
    result: &TriMesh,
    truth: &TriMesh,
    observed: &[Vec3],
    seen_distance: f32,
) -> anyhow::Result<SplitError> {
    if observed.is_empty() {
        anyhow::bail!("no observed points to split the error by");
    }
    let observation = PointIndex::build(observed)?;
    let truth_index = MeshIndex::build(truth)?;
    let result_index = MeshIndex::build(result)?;
    let accuracy = point_to_surface_distances(result.positions(), &truth_index);
    let completeness = point_to_surface_distances(truth.positions(), &result_index);
    let (acc_seen, acc_unseen) = split_stats(
        &accuracy,
        &near_observation(result.positions(), &observation, seen_distance),
    );
    let (comp_seen, comp_unseen) = split_stats(
        &completeness,
        &near_observation(truth.positions(), &observation, seen_distance),
    );
    Ok(SplitError {
        seen: TwoWay {
            accuracy: acc_seen,
            completeness: comp_seen,
        },
        unseen: TwoWay {
            accuracy: acc_unseen,
            completeness: comp_unseen,
        },
    })
}
