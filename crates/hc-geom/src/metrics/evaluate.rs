//! Scoring generated sets against one reference set: MMD, COV, 1-NNA and JSD together.

use glam::Vec3;
use rayon::prelude::*;

use super::bootstrap::resampled_metrics;
use super::chamfer_matrix::{DistanceMatrix, IndexedCloud, pairwise_chamfer, self_chamfer};
use super::cloud::{
    CloudNormalization, SphereFrame, normalize_clouds, reference_frame, sample_clouds,
};
use super::coverage::{coverage, minimum_matching_distance, one_nn_accuracy};
use super::jsd::{GridBox, OccupancyGrid, jensen_shannon_divergence};
use crate::error::{GeomError, Result};
use crate::mesh::TriMesh;

/// Offset between the reference's sampling seed and a generated set's: a mesh present in
/// both sets is sampled at different points, as two independent scans of it would be.
const GENERATED_SEED_OFFSET: u64 = 0x5EED_0000_0001;

/// How clouds are sampled, placed and binned.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MetricOptions {
    /// Points sampled per mesh (HeadCraft: 10,000; PointFlow used 2,048 on ShapeNet).
    pub points: usize,
    /// Seed of the reference clouds (mesh `i`: `seed + i`); generated sets use
    /// `seed + 0x5EED00000001 + i`.
    pub seed: u64,
    /// Frame of the comparison (default: the reference set's unit sphere).
    pub normalization: CloudNormalization,
    /// Voxels per side of the JSD occupancy grid (HeadCraft: 512). The grid is the cube
    /// `[-1, 1]³` after normalisation, or the reference's bounding cube grown by 10 % in
    /// [`CloudNormalization::Metres`].
    pub jsd_resolution: u32,
}

impl Default for MetricOptions {
    fn default() -> Self {
        MetricOptions {
            points: 10_000,
            seed: 0,
            normalization: CloudNormalization::Reference,
            jsd_resolution: 512,
        }
    }
}

/// The four numbers of a Table-1 row, as fractions (`cov`, `nna` in `[0, 1]`), `mmd` in the
/// squared units of the normalised frame, `jsd` in bits.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SetMetrics {
    /// MMD-CD (lower is better).
    pub mmd: f64,
    /// COV-CD (higher is better).
    pub cov: f64,
    /// 1-NNA-CD (0.5 is best).
    pub nna: f64,
    /// JSD of occupancy grids (lower is better).
    pub jsd: f64,
}

/// A generated set's metrics and its Chamfer distances to the reference
/// (`|S_g| × |S_r|`), from which nearest-reference figures are drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct SetScore {
    pub metrics: SetMetrics,
    pub gen_ref: DistanceMatrix,
}

/// A reference set prepared once (normalised clouds, their k-d trees, their pairwise
/// Chamfer matrix, frame, grid and occupancy histograms) and scored against any number of
/// generated sets.
#[derive(Debug)]
pub struct ReferenceSet {
    options: MetricOptions,
    frame: Option<SphereFrame>,
    grid: GridBox,
    clouds: Vec<Vec<Vec3>>,
    indexed: Vec<IndexedCloud>,
    ref_ref: DistanceMatrix,
    /// One histogram per cloud (a bootstrap resample sums its entries').
    occupancy: Vec<OccupancyGrid>,
    /// All clouds' histogram.
    occupancy_all: OccupancyGrid,
}

/// A generated set measured against a [`ReferenceSet`]: its Chamfer distances to the
/// reference (`|S_g| × |S_r|`) and to itself (`|S_g|²`) and its occupancy histogram, from
/// which the metrics on the whole reference or on any resample of it follow.
#[derive(Clone, Debug)]
pub struct GeneratedSet {
    pub gen_ref: DistanceMatrix,
    pub gen_gen: DistanceMatrix,
    pub occupancy: OccupancyGrid,
}

fn index_all(clouds: &[Vec<Vec3>]) -> Result<Vec<IndexedCloud>> {
    clouds
        .par_iter()
        .enumerate()
        .map(|(i, c)| {
            IndexedCloud::new(c).map_err(|e| GeomError::InvalidArgument(format!("cloud {i}: {e}")))
        })
        .collect()
}

impl ReferenceSet {
    /// From reference meshes: `options.points` samples each (seed `options.seed + i`).
    /// Errors: fewer than 2 meshes, or a mesh that cannot be sampled.
    pub fn from_meshes(meshes: &[TriMesh], options: MetricOptions) -> Result<Self> {
        let clouds = sample_clouds(meshes, options.points, options.seed)?;
        ReferenceSet::from_clouds(clouds, options)
    }

    /// From reference clouds (`[M][n]`, in the shared frame). Errors: fewer than 2 clouds
    /// (1-NNA needs a leave-one-out neighbour), an empty or non-finite cloud.
    pub fn from_clouds(mut clouds: Vec<Vec<Vec3>>, options: MetricOptions) -> Result<Self> {
        if clouds.len() < 2 {
            return Err(GeomError::InvalidArgument(format!(
                "a reference set needs at least 2 clouds, got {}",
                clouds.len()
            )));
        }
        if let Some(i) = clouds
            .iter()
            .position(|c| c.is_empty() || c.iter().any(|p| !p.is_finite()))
        {
            return Err(GeomError::InvalidArgument(format!(
                "reference cloud {i} is empty or has a non-finite point"
            )));
        }
        let frame = reference_frame(&clouds, options.normalization)?;
        normalize_clouds(&mut clouds, options.normalization, frame)?;
        let grid = match options.normalization {
            CloudNormalization::Metres => {
                GridBox::enclosing(clouds.iter().flatten(), 0.1, options.jsd_resolution)?
            }
            CloudNormalization::Reference | CloudNormalization::PerCloud => {
                GridBox::unit(options.jsd_resolution)?
            }
        };
        let indexed = index_all(&clouds)?;
        let ref_ref = self_chamfer(&indexed)?;
        let occupancy: Vec<OccupancyGrid> = clouds
            .iter()
            .map(|c| OccupancyGrid::from_clouds(std::slice::from_ref(c), &grid))
            .collect();
        let mut occupancy_all = OccupancyGrid::default();
        occupancy.iter().for_each(|g| occupancy_all.add(g));
        Ok(ReferenceSet {
            options,
            frame,
            grid,
            clouds,
            indexed,
            ref_ref,
            occupancy,
            occupancy_all,
        })
    }

    /// Number of reference clouds.
    pub fn len(&self) -> usize {
        self.clouds.len()
    }

    /// Always false (a reference set has at least 2 clouds).
    pub fn is_empty(&self) -> bool {
        self.clouds.is_empty()
    }

    /// The options it was built with.
    pub fn options(&self) -> &MetricOptions {
        &self.options
    }

    /// The shared frame ([`CloudNormalization::Reference`] only).
    pub fn frame(&self) -> Option<SphereFrame> {
        self.frame
    }

    /// The JSD grid.
    pub fn grid(&self) -> &GridBox {
        &self.grid
    }

    /// The reference's own Chamfer matrix, `|S_r| × |S_r|`.
    pub fn ref_ref(&self) -> &DistanceMatrix {
        &self.ref_ref
    }

    /// Score generated meshes: `options.points` samples each (seed
    /// `options.seed + 0x5EED00000001 + i`). Errors: no meshes, one that cannot be sampled.
    pub fn score_meshes(&self, meshes: &[TriMesh]) -> Result<SetScore> {
        let generated = self.measure_meshes(meshes)?;
        Ok(SetScore {
            metrics: self.metrics(&generated)?,
            gen_ref: generated.gen_ref,
        })
    }

    /// Score generated clouds (`[M][n]`, M ≥ 1, in the same frame the reference came in).
    pub fn score_clouds(&self, clouds: Vec<Vec<Vec3>>) -> Result<SetScore> {
        let generated = self.measure_clouds(clouds)?;
        Ok(SetScore {
            metrics: self.metrics(&generated)?,
            gen_ref: generated.gen_ref,
        })
    }

    /// Generated meshes measured against the reference, sampled as [`Self::score_meshes`]
    /// samples them.
    pub fn measure_meshes(&self, meshes: &[TriMesh]) -> Result<GeneratedSet> {
        let seed = self.options.seed.wrapping_add(GENERATED_SEED_OFFSET);
        self.measure_clouds(sample_clouds(meshes, self.options.points, seed)?)
    }

    /// Generated clouds (`[M][n]`, M ≥ 1, in the frame the reference came in) measured
    /// against the reference: normalised, indexed, their Chamfer matrices and histogram.
    pub fn measure_clouds(&self, mut clouds: Vec<Vec<Vec3>>) -> Result<GeneratedSet> {
        if clouds.is_empty() {
            return Err(GeomError::InvalidArgument(
                "a generated set needs at least one cloud".into(),
            ));
        }
        normalize_clouds(&mut clouds, self.options.normalization, self.frame)?;
        let indexed = index_all(&clouds)?;
        Ok(GeneratedSet {
            gen_ref: pairwise_chamfer(&indexed, &self.indexed)?,
            gen_gen: self_chamfer(&indexed)?,
            occupancy: OccupancyGrid::from_clouds(&clouds, &self.grid),
        })
    }

    /// The four metrics of `generated` against the whole reference.
    pub fn metrics(&self, generated: &GeneratedSet) -> Result<SetMetrics> {
        let g = generated;
        Ok(SetMetrics {
            mmd: minimum_matching_distance(&g.gen_ref)?,
            cov: coverage(&g.gen_ref)?,
            nna: one_nn_accuracy(&g.gen_gen, &self.ref_ref, &g.gen_ref)?,
            jsd: jensen_shannon_divergence(&g.occupancy, &self.occupancy_all)?,
        })
    }

    /// The four metrics of `generated` against one resample of the reference (indices
    /// into it, drawn with replacement: [`super::bootstrap`]).
    pub fn resampled_metrics(
        &self,
        generated: &GeneratedSet,
        resample: &[usize],
    ) -> Result<SetMetrics> {
        resampled_metrics(
            &generated.gen_ref,
            &generated.gen_gen,
            &self.ref_ref,
            &generated.occupancy,
            &self.occupancy,
            resample,
        )
    }
}
