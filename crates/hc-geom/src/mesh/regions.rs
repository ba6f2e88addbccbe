//! Named vertex regions (scalp, face, ears, …), as in FLAME's `FLAME_masks.pkl`.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{GeomError, Result};

/// Named sets of vertex indices. Region names are sorted; indices within a region are
/// sorted and unique.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct VertexRegions {
    regions: BTreeMap<String, Vec<u32>>,
}

impl VertexRegions {
    /// Build from `(name, indices)` pairs, checking every index against `num_vertices`.
    pub fn new(
        regions: impl IntoIterator<Item = (String, Vec<u32>)>,
        num_vertices: usize,
    ) -> Result<Self> {
        let mut out = BTreeMap::new();
        for (name, mut idx) in regions {
            if let Some(&bad) = idx.iter().find(|&&i| i as usize >= num_vertices) {
                return Err(GeomError::InvalidArgument(format!(
                    "region `{name}` has vertex {bad}, but the mesh has {num_vertices} vertices"
                )));
            }
            idx.sort_unstable();
            idx.dedup();
            out.insert(name, idx);
        }
        Ok(VertexRegions { regions: out })
    }

    /// Read a JSON object `{name: [vertex indices]}` (like `flame_regions.json`).
    pub fn load_json(path: impl AsRef<Path>, num_vertices: usize) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| GeomError::io(path, e))?;
        let raw: BTreeMap<String, Vec<i64>> = serde_json::from_str(&text)
            .map_err(|e| GeomError::format(path, format!("not a {{name: [indices]}} object: {e}")))?;
        let mut regions = Vec::with_capacity(raw.len());
        for (name, idx) in raw {
            let idx = idx
                .into_iter()
                .map(|i| {
                    u32::try_from(i).map_err(|_| {
                        GeomError::format(path, format!("region `{name}` has invalid index {i}"))
                    })
                })
                .collect::<Result<Vec<u32>>>()?;
            regions.push((name, idx));
        }
        VertexRegions::new(regions, num_vertices).map_err(|e| e.in_file(path))
    }

    /// Write as a JSON object.
    pub fn save_json(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        let text = serde_json::to_string(&self.regions)
            .map_err(|e| GeomError::format(path, e.to_string()))?;
        crate::io::write_atomic(path, text.as_bytes())
    }

    /// The indices of region `name`, if present.
    pub fn get(&self, name: &str) -> Option<&[u32]> {
        self.regions.get(name).map(Vec::as_slice)
    }

    /// The indices of region `name`, or an error listing the known names.
    pub fn require(&self, name: &str) -> Result<&[u32]> {
        self.get(name).ok_or_else(|| {
            GeomError::InvalidArgument(format!(
                "no region `{name}`; known regions: {}",
                self.names().collect::<Vec<_>>().join(", ")
            ))
        })
    }

    /// Region names, sorted.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.regions.keys().map(String::as_str)
    }

    /// Iterate over `(name, indices)`.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &[u32])> {
        self.regions.iter().map(|(k, v)| (k.as_str(), v.as_slice()))
    }

    /// Insert or replace a region (indices are sorted and deduplicated).
    pub fn insert(&mut self, name: impl Into<String>, mut indices: Vec<u32>) {
        indices.sort_unstable();
        indices.dedup();
        self.regions.insert(name.into(), indices);
    }

    /// A boolean mask `[num_vertices]` of the union of the named regions.
    pub fn mask(&self, names: &[&str], num_vertices: usize) -> Result<Vec<bool>> {
        let mut mask = vec![false; num_vertices];
        for name in names {
            for &i in self.require(name)? {
                if let Some(m) = mask.get_mut(i as usize) {
                    *m = true;
                } else {
                    return Err(GeomError::ShapeMismatch(format!(
                        "region `{name}` has vertex {i}, mask has {num_vertices} vertices"
                    )));
                }
            }
        }
        Ok(mask)
    }

    /// Number of regions.
    pub fn len(&self) -> usize {
        self.regions.len()
    }

    /// No regions.
    pub fn is_empty(&self) -> bool {
        self.regions.is_empty()
    }
}
