//! Distribution metrics between sets of point clouds, as PointFlow (Yang et al. 2019,
//! "PointFlow: 3D point cloud generation with continuous normalizing flows", §5) defines
//! them and HeadCraft's Table 1 reports them: MMD-CD, COV-CD, 1-NNA-CD and the JSD of
//! occupancy grids.
//!
//! * [`cloud`]: clouds sampled from meshes (seeded, in parallel) and their
//!   [`CloudNormalization`] (metres, the reference set's unit sphere, or each cloud's own).
//! * [`chamfer_matrix`]: `CD(X, Y)` on k-d trees built once per cloud, every pair of two
//!   sets in parallel (rayon).
//! * [`coverage`]: MMD, COV and 1-NNA from Chamfer matrices.
//! * [`jsd`]: sparse (hash-map) occupancy grids and their Jensen–Shannon divergence.
//! * [`surface_error`]: one result surface against a reference: accuracy (result →
//!   reference), completeness (reference → result) and normal angles; scan → result
//!   distances over the covered region when there is no reference.
//! * [`bootstrap`]: the same metrics on resamples of the reference set, and percentile
//!   intervals of them.
//! * [`evaluate`]: a [`ReferenceSet`] built once (its clouds, indices and self-distances)
//!   that scores any number of generated sets.

pub mod bootstrap;
pub mod chamfer_matrix;
pub mod cloud;
pub mod coverage;
pub mod evaluate;
pub mod jsd;
pub mod surface_error;

pub use bootstrap::{Interval, resample_indices, resampled_metrics};
pub use chamfer_matrix::{
    DistanceMatrix, IndexedCloud, chamfer_cd, pairwise_chamfer, self_chamfer,
};
pub use cloud::{
    CloudNormalization, SphereFrame, normalize_clouds, reference_frame, sample_clouds,
};
pub use coverage::{coverage, minimum_matching_distance, one_nn_accuracy};
pub use evaluate::{GeneratedSet, MetricOptions, ReferenceSet, SetMetrics, SetScore};
pub use jsd::{GridBox, OccupancyGrid, jensen_shannon_divergence, occupancy_jsd};
pub use surface_error::{
    CoveredDistance, DistanceStats, ReferenceSurface, TwoWayError, covered_scan_distance,
    point_to_surface_distances, two_way_error,
};
