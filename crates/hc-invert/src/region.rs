//! Region transfer between heads (HeadCraft Fig. 8, right): fit latents to two heads' maps,
//! then take one region (e.g. the scalp) from the first completed map and the rest from the
//! second; the result is applied to the source template like any generated map.

use burn::tensor::Device;
use hc_gan::Generator;

use crate::error::{Result, invalid};
use crate::project::{MapTarget, ProjectConfig, Projection, project};

/// `m ⊙ a + (1 − m) ⊙ b` per texel. `a`, `b`: `[C·H·W]`; `region`: `[H·W]` in [0, 1]
/// (1 = take `a`), shared by all channels, or `[C·H·W]`, one weight per value (e.g. a UV
/// mask split into the training layout's halves).
pub fn blend_regions(a: &[f64], b: &[f64], region: &[f64]) -> Result<Vec<f64>> {
    let hw = region.len();
    if hw == 0 || a.len() != b.len() || !a.len().is_multiple_of(hw) {
        return invalid(format!(
            "maps of {} and {} values do not fit a region mask of {hw} texels",
            a.len(),
            b.len()
        ));
    }
    Ok(a.iter()
        .zip(b)
        .enumerate()
        .map(|(i, (x, y))| {
            let m = region[i % hw];
            m * x + (1.0 - m) * y
        })
        .collect())
}

/// The two fits and the blended map.
#[derive(Clone, Debug)]
pub struct RegionTransfer {
    pub region_source: Projection,
    pub rest_source: Projection,
    /// `[C·R·R]` (normalised units): `region` from `region_source`, the rest from
    /// `rest_source`.
    pub map: Vec<f64>,
}

/// Fit `region_from` and `rest_from` (see [`MapTarget`]) and blend the completed maps with
/// `region` (`[R·R]` or `[C·R·R]`, see [`blend_regions`]; e.g. the scalp).
pub fn transfer_region(
    generator: &Generator,
    region_from: MapTarget,
    rest_from: MapTarget,
    region: &[f64],
    config: &ProjectConfig,
    device: &Device,
) -> Result<RegionTransfer> {
    let a = project(generator, region_from, config, device)?;
    let b = project(generator, rest_from, config, device)?;
    let map = blend_regions(&a.map, &b.map, region)?;
    Ok(RegionTransfer {
        region_source: a,
        rest_source: b,
        map,
    })
}
