//! Completion of a head from a partial observation (HeadCraft §4.3, Fig. 7): observed
//! points (a back-projected depth frame, a sparse cloud) and a coarse head fitted to them
//! become a full detailed head through the trained generator, by one of two routes.
//!
//! * [`Route::Paper`], the paper's: choose the template region the points cover
//!   ([`region`]), register the dense template to the points with only that region free
//!   (its border ring held), bake the partial offset map with its coverage mask (the
//!   texels of faces whose corners are all free), project the masked map with the
//!   stylegan2-ada projector (`hc_invert::project`), and apply the completed map to the
//!   fitted head (`hc_optim::detail`).
//! * [`Route::Points`]: fit the latent straight to the points through one graph
//!   (`hc_invert::points`), then apply its map the same way.
//!
//! Nothing here sees a ground truth: inputs are the observation, the fitted head and the
//! run.

pub mod evaluate;
mod observation;
pub mod region;
mod run;
pub mod views;

use burn::tensor::Device;
use glam::Vec3;
use hc_gan::Generator;
use hc_gan::dataset::Normalization;
use hc_gan::rng::tensor_from_f64;
use hc_geom::TriMesh;
use hc_geom::uv::{BakeOptions, UvMap, bake_offset_map, bake_vertex_values};
use hc_invert::{
    MapLayout, MapTarget, PointsConfig, ProjectConfig, UvTemplate, invert_points, project,
};
use hc_optim::detail::{DenseTemplate, DetailConfig, DetailedHead};
use hc_optim::register::{Registration, RegistrationConfig, Scan};
use serde::{Deserialize, Serialize};

use super::run_format::{mask_per_value, to_run_format};
pub use evaluate::{SplitError, TwoWay, seen_unseen_error};
pub use observation::{Observation, read_observation};
pub use region::{ObservedRegion, RegionOptions, erode, observed_region};
pub use run::{CompleteOptions, CompleteSummary, TruthScores, complete};
pub use views::observation_mesh;

/// Which completion route runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Route {
    /// Partial registration → partial map + mask → projector.
    Paper,
    /// Latent fitted to the points through the generator and the template.
    Points,
}

/// The trained generator and how its maps sit on the fitted head.
pub struct CompletionModel<'a> {
    pub generator: &'a Generator,
    pub norm: &'a Normalization,
    /// `[C, R, R]` of the run's maps.
    pub channels: usize,
    pub resolution: usize,
    /// The dense template of the fitted coarse head, its layout the run's UV layout.
    pub dense: &'a DenseTemplate,
    /// The fitted coarse head's vertices (the dense template's topology).
    pub coarse: &'a [Vec3],
    /// Map units per template unit (120 working units per FLAME metre for the paper's
    /// training samples).
    pub map_scale: f64,
    /// How a map becomes a detailed head.
    pub detail: &'a DetailConfig,
}

/// Settings of the paper's route.
#[derive(Clone, Debug)]
pub struct PaperOptions {
    pub region: RegionOptions,
    pub registration: RegistrationConfig,
    pub project: ProjectConfig,
}

/// A completed head.
#[derive(Clone, Debug)]
pub struct Completion {
    pub route: Route,
    /// The completed map in the run's format `[C·R·R]` (data units).
    pub map: Vec<f64>,
    /// The detailed head (dense topology).
    pub mesh: TriMesh,
    /// Paper route: the observed region, the partial map (NaN where unobserved) and its
    /// mask (`[C·R·R]` 0/1), the registered dense template.
    pub region: Option<ObservedRegion>,
    pub partial_map: Option<Vec<f64>>,
    pub registered: Option<TriMesh>,
    /// The final objective value of the latent fit.
    pub final_loss: f64,
}

impl CompletionModel<'_> {
    fn layout(&self) -> MapLayout {
        MapLayout::for_channels(self.channels)
    }

    /// The dense fitted head the maps are registered against and sampled on.
    pub fn dense_head(&self) -> anyhow::Result<TriMesh> {
        let positions = self.dense.derive(self.coarse, self.detail.derivation)?;
        Ok(self.dense.mesh.with_positions(positions)?)
    }

    /// Check the run's maps fit a template: 3 channels (an offset map over the UV square)
    /// or 6 (the training layout's two halves).
    fn check_channels(&self) -> anyhow::Result<()> {
        if self.channels != 3 && self.channels != 6 {
            anyhow::bail!(
                "the run's maps have {} channels: a head takes 3 (or 6 in the training layout)",
                self.channels
            );
        }
        Ok(())
    }

    /// The UV square's bake size for the run's maps: `R × R` (3 channels) or `R × 2R`
    /// (6 channels: the halves side by side).
    fn bake_options(&self) -> BakeOptions {
        let r = self.resolution;
        BakeOptions {
            width: if self.layout() == MapLayout::Halves {
                2 * r
            } else {
                r
            },
            height: r,
            padding: 0,
        }
    }

    /// A `[c, R, W]` map over the UV square in the run's format `[C, R, R]`.
    fn to_run_format(&self, square: &UvMap) -> anyhow::Result<UvMap> {
        to_run_format(square, self.channels)
    }

    /// The detailed head of a raw map `[C·R·R]` (data units) on the fitted head.
    pub fn detailed_head(&self, map: &[f64]) -> anyhow::Result<TriMesh> {
        let r = self.resolution;
        let m = UvMap::from_f64(self.channels, r, r, map)?;
        let head = DetailedHead::new(
            self.dense.clone(),
            self.coarse,
            &m,
            (1.0 / self.map_scale) as f32,
            self.detail,
        )?;
        Ok(head.mesh(head.detailed.clone())?)
    }

    /// The partial map of a registration (`registered − dense head` × map scale, the run's
    /// format, NaN where unobserved) and its mask (`[C·R·R]`, 1 on texels whose face has
    /// all three corners free).
    pub fn partial_map(
        &self,
        dense_head: &TriMesh,
        registered: &TriMesh,
        free: &[bool],
    ) -> anyhow::Result<(Vec<f64>, Vec<f64>)> {
        let options = self.bake_options();
        let layout = &self.dense.layout;
        let baked = bake_offset_map(dense_head, registered, layout, &options)?;
        let indicator: Vec<f32> = free.iter().map(|&f| f32::from(u8::from(f))).collect();
        let seen = bake_vertex_values(
            dense_head.num_vertices(),
            dense_head.faces(),
            layout,
            &indicator,
            1,
            &options,
        )?;
        // A texel is observed when its face's corners are all free (indicator 1 there).
        let observed: Vec<f32> = seen
            .map
            .data()
            .iter()
            .zip(&seen.covered)
            .map(|(&v, &c)| f32::from(u8::from(c && v > 1.0 - 1e-4)))
            .collect();
        let (h, w) = (options.height, options.width);
        let values = self.to_run_format(&baked.map.scaled(self.map_scale as f32))?;
        let mask = mask_per_value(&UvMap::new(1, h, w, observed)?, self.channels)?;
        let partial = values
            .to_f64()
            .iter()
            .zip(&mask)
            .map(|(&v, &m)| if m > 0.5 { v } else { f64::NAN })
            .collect();
        Ok((partial, mask))
    }
}

/// The paper's route: partial registration, partial map, projector, detail.
pub fn complete_paper(
    model: &CompletionModel,
    points: &[Vec3],
    normals: &[Vec3],
    options: &PaperOptions,
    device: &Device,
) -> anyhow::Result<Completion> {
    model.check_channels()?;
    let dense_head = model.dense_head()?;
    let region = observed_region(&dense_head, points, &options.region)?;
    let scan = Scan::from_points(points.to_vec(), normals.to_vec())?;
    let registration = Registration::new(
        &dense_head,
        &scan,
        &region.free,
        &region.free,
        &options.registration,
        device,
    )?;
    let registered = registration.run(|_, _| {})?.registered;
    let (partial, mask) = model.partial_map(&dense_head, &registered, &region.free)?;
    if !mask.iter().any(|&m| m > 0.5) {
        anyhow::bail!(
            "the observed region covers no texel of the {}² map: too few free vertices",
            model.resolution
        );
    }
    let (c, r) = (model.channels, model.resolution);
    let hw = r * r;
    let mut normed: Vec<f64> = partial
        .iter()
        .map(|v| if v.is_finite() { *v } else { 0.0 })
        .collect();
    model.norm.normalize(&mut normed, hw)?;
    let target = MapTarget::new(
        tensor_from_f64(normed, [1, c, r, r], device),
        Some(tensor_from_f64(mask.clone(), [1, c, r, r], device)),
    )?;
    let p = project(model.generator, target, &options.project, device)?;
    let mut map = p.map.clone();
    model.norm.denormalize(&mut map, hw)?;
    let mesh = model.detailed_head(&map)?;
    Ok(Completion {
        route: Route::Paper,
        map,
        mesh,
        region: Some(region),
        partial_map: Some(partial),
        registered: Some(registered),
        final_loss: p.history.last().map_or(f64::NAN, |s| s.total),
    })
}

/// The 3D route: the latent fitted to the points through the generator and the dense
/// fitted head (`hc_invert::invert_points`), its map applied as the paper's route does.
pub fn complete_points(
    model: &CompletionModel,
    points: &[Vec3],
    config: &PointsConfig,
    device: &Device,
) -> anyhow::Result<Completion> {
    model.check_channels()?;
    if (config.map_scale - model.map_scale).abs() > 1e-12 * model.map_scale.abs() {
        anyhow::bail!(
            "the points fit's map scale {} differs from the model's {}",
            config.map_scale,
            model.map_scale
        );
    }
    let dense_head = model.dense_head()?;
    let template = UvTemplate::new(&dense_head, &model.dense.layout, device)?;
    let fit = invert_points(
        model.generator,
        model.norm,
        model.layout(),
        &template,
        points,
        config,
        device,
    )?;
    let [uc, h, w] = fit.map_dims;
    let square = UvMap::from_f64(uc, h, w, &fit.map)?;
    let map = model.to_run_format(&square)?.to_f64();
    let mesh = model.detailed_head(&map)?;
    Ok(Completion {
        route: Route::Points,
        map,
        mesh,
        region: None,
        partial_map: None,
        registered: None,
        final_loss: fit.history.last().map_or(f64::NAN, |s| s.total),
    })
}
