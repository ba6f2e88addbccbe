//! The training map nearest to a sample by L2 over the scalp half (HeadCraft Fig. 4: a
//! memorisation check).

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use hc_gan::dataset::list_maps;
use hc_gan::latent::nearest_by_l2;
use hc_geom::uv::{UvMap, WORKING_UNITS, read_map};

use super::Nearest;

/// A folder of training maps as the training dataset reads them (working units), each in
/// the 6-channel training layout so that offset maps and training samples compare alike.
pub struct TrainingMaps {
    files: Vec<PathBuf>,
    data: Vec<Vec<f64>>,
}

impl TrainingMaps {
    /// The maps of `dir` (`.npy` / 16-bit `.png`). Errors: no maps, a bad map (naming it).
    pub fn read(dir: &Path) -> anyhow::Result<Self> {
        let files = list_maps(dir)?;
        if files.is_empty() {
            bail!("{}: no maps (.npy or .png) to compare with", dir.display());
        }
        let data = files
            .iter()
            .map(|f| -> anyhow::Result<Vec<f64>> {
                let m = read_map(f, WORKING_UNITS)?;
                Ok(six_channels(&m)
                    .with_context(|| format!("{}", f.display()))?
                    .to_f64())
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        Ok(TrainingMaps { files, data })
    }

    /// The map nearest to `map` by L2 over the scalp: channels 3..6 of a 6-channel
    /// training sample (its right half); a 3-channel map is split into halves first.
    /// `working` turns the map's values into working units, the training maps' units.
    pub fn nearest(&self, map: &UvMap, working: f32) -> anyhow::Result<Nearest> {
        let six = six_channels(map)?;
        let q: Vec<f64> = six
            .data()
            .iter()
            .map(|&v| f64::from(v) * f64::from(working))
            .collect();
        let hw = six.height() * six.width();
        let (i, d) = nearest_by_l2(&q, &self.data, hw, 3..6).with_context(|| {
            format!("comparing with the maps beside {}", self.files[0].display())
        })?;
        Ok(Nearest {
            file: self.files[i].clone(),
            distance: d,
        })
    }
}

/// A map in the 6-channel training layout: as is, or a 3-channel map split into halves.
fn six_channels(map: &UvMap) -> anyhow::Result<UvMap> {
    Ok(match map.channels() {
        6 => map.clone(),
        _ => hc_geom::uv::split_halves(map)?,
    })
}
