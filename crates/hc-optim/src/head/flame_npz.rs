//! Loading FLAME from an `.npz` export of the official pickle (see
//! `scripts/flame_pkl_to_npz.py` and the key table in [`super::flame`]). A thin layer over
//! [`FlameArrays`]: float arrays may be stored as float32 or float64, integer arrays as
//! any integer dtype (`kintree_table` from the uint32 pickle keeps its 4294967295 root).

use std::path::Path;

use burn::tensor::Device;
use hc_geom::io::Npz;
use ndarray::ArrayD;

use super::flame::{FlameArrays, FlameConfig, FlameModel};
use crate::error::{OptimError, Result};

struct Reader {
    npz: Npz,
    origin: String,
}

impl Reader {
    fn has(&self, key: &str) -> bool {
        self.npz.names().iter().any(|n| n == key)
    }

    fn require(&self, key: &str) -> Result<()> {
        if self.has(key) {
            Ok(())
        } else {
            Err(OptimError::MissingKey {
                origin: self.origin.clone(),
                key: key.to_string(),
            })
        }
    }

    fn f64(&mut self, key: &str) -> Result<ArrayD<f64>> {
        self.require(key)?;
        Ok(self.npz.f64(key)?)
    }

    fn i64(&mut self, key: &str) -> Result<ArrayD<i64>> {
        self.require(key)?;
        Ok(self.npz.i64(key)?)
    }
}

impl FlameArrays {
    /// Read the FLAME arrays from an `.npz` (keys in [`super::flame`]).
    pub fn read_npz(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let mut r = Reader {
            npz: Npz::open(path)?,
            origin: path.display().to_string(),
        };
        let landmarks = r.has("lmk_faces_idx") || r.has("lmk_bary_coords");
        Ok(FlameArrays {
            v_template: r.f64("v_template")?,
            shapedirs: r.f64("shapedirs")?,
            posedirs: r.f64("posedirs")?,
            j_regressor: r.f64("J_regressor")?,
            weights: r.f64("weights")?,
            kintree_table: r.i64("kintree_table")?,
            f: r.i64("f")?,
            lmk_faces_idx: if landmarks {
                Some(r.i64("lmk_faces_idx")?)
            } else {
                None
            },
            lmk_bary_coords: if landmarks {
                Some(r.f64("lmk_bary_coords")?)
            } else {
                None
            },
        })
    }
}

impl FlameModel {
    /// Load FLAME from an `.npz` onto `device`; errors name the file and the key.
    pub fn load_npz(path: impl AsRef<Path>, config: FlameConfig, device: &Device) -> Result<Self> {
        let path = path.as_ref();
        let arrays = FlameArrays::read_npz(path)?;
        FlameModel::from_arrays_named(&arrays, config, &path.display().to_string(), device)
    }
}
