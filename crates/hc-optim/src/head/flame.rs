//! FLAME (Li et al., SIGGRAPH Asia 2017) built from the arrays of the official pickle.
//!
//! Array layout (as in `generic_model.pkl` / `flame2020`, exported by
//! `scripts/flame_pkl_to_npz.py`), with V vertices, J = 5 joints, F faces:
//!
//! | key | shape | meaning |
//! | --- | --- | --- |
//! | `v_template` | `[V, 3]` | rest template T |
//! | `shapedirs` | `[V, 3, N]` | identity columns `0..first_expression`, then expression (FLAME 2020: 300 + 100) |
//! | `posedirs` | `[V, 3, 9(J−1)]`, or `[9(J−1), 3V]` / `[3V, 9(J−1)]` | pose correctives P; the 2-D forms are those of exports that pre-flatten it for `torch.matmul` (smplx's `[36, 3V]`); the layout is recognised from which axis is `9(J−1)` (V > 12 makes this unambiguous) |
//! | `J_regressor` | `[J, V]` | dense joint regressor (the pickle's is scipy-sparse; the converter densifies it) |
//! | `weights` | `[V, J]` | skinning weights, rows sum to one |
//! | `kintree_table` | `[2, J]` | row 0 parents (root: −1 or ≥ J), row 1 joint ids 0..J |
//! | `f` | `[F, 3]` | faces |
//! | `lmk_faces_idx`, `lmk_bary_coords` | `[L]`, `[L, 3]` | optional landmark embedding |

use burn::tensor::{Device, Tensor};
use glam::{Vec2, Vec3};
use hc_geom::TriMesh;
use hc_geom::mesh::VertexRegions;
use ndarray::ArrayD;

use super::kintree::KinematicTree;
use super::landmarks::LandmarkEmbedding;
use super::lbs::{LbsData, LbsModel, LbsOutput};
use super::model::{HeadModel, HeadTemplate};
use super::params::{HeadParams, ParamDims};
use crate::error::{OptimError, Result};

/// The arrays of a FLAME model (keys of the pickle / npz; see the module docs).
#[derive(Clone, Debug)]
pub struct FlameArrays {
    pub v_template: ArrayD<f64>,
    pub shapedirs: ArrayD<f64>,
    pub posedirs: ArrayD<f64>,
    pub j_regressor: ArrayD<f64>,
    pub weights: ArrayD<f64>,
    pub kintree_table: ArrayD<i64>,
    pub f: ArrayD<i64>,
    pub lmk_faces_idx: Option<ArrayD<i64>>,
    pub lmk_bary_coords: Option<ArrayD<f64>>,
}

/// How to split and truncate `shapedirs`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FlameConfig {
    /// Column of `shapedirs` where expression components start (300 in FLAME 2020).
    pub first_expression: usize,
    /// Identity components to use (the first ones); `None`: all `first_expression`
    /// (or all columns when `shapedirs` has fewer).
    pub num_shape: Option<usize>,
    /// Expression components to use; `None`: all columns after `first_expression`.
    pub num_expression: Option<usize>,
}

impl Default for FlameConfig {
    fn default() -> Self {
        FlameConfig {
            first_expression: 300,
            num_shape: None,
            num_expression: None,
        }
    }
}

/// FLAME on a device: template, LBS tensors and the optional landmark embedding.
#[derive(Clone, Debug)]
pub struct FlameModel {
    template: HeadTemplate,
    lbs: LbsModel,
    landmarks: Option<LandmarkEmbedding>,
}

/// Shape-checking helpers that name `origin` and the key.
struct Checker<'a> {
    origin: &'a str,
}

impl Checker<'_> {
    fn shape(&self, key: &str, a: &[usize], ok: bool, expected: String) -> Result<()> {
        if ok {
            Ok(())
        } else {
            Err(OptimError::BadShape {
                origin: self.origin.to_string(),
                key: key.to_string(),
                found: a.to_vec(),
                expected,
            })
        }
    }

    fn value(&self, key: &str, reason: String) -> OptimError {
        OptimError::BadValue {
            origin: self.origin.to_string(),
            key: key.to_string(),
            reason,
        }
    }

    fn finite(&self, key: &str, a: &ArrayD<f64>) -> Result<()> {
        match a.iter().position(|x| !x.is_finite()) {
            None => Ok(()),
            Some(i) => Err(self.value(key, format!("non-finite value at flat index {i}"))),
        }
    }
}

fn row_major(a: &ArrayD<f64>) -> Vec<f64> {
    a.iter().copied().collect()
}

/// `[V, 3, N]` columns `cols` → `[len, V · 3]` row-major.
fn basis_rows(dirs: &ArrayD<f64>, cols: std::ops::Range<usize>) -> Vec<f64> {
    let s = dirs.shape();
    let (nv, n) = (s[0], s[2]);
    let flat = dirs.as_standard_layout();
    let flat = flat.as_slice().unwrap_or(&[]);
    let mut out = Vec::with_capacity(cols.len() * nv * 3);
    for j in cols {
        for vc in 0..nv * 3 {
            out.push(flat[vc * n + j]);
        }
    }
    out
}

impl FlameArrays {
    /// Validate and convert to graph layout: the LBS arrays, the rest mesh and the
    /// landmark embedding. `origin` names the data in errors (the file path for npz).
    pub fn to_lbs(
        &self,
        config: FlameConfig,
        origin: &str,
    ) -> Result<(LbsData, TriMesh, Option<LandmarkEmbedding>)> {
        let c = Checker { origin };
        let vt = self.v_template.shape();
        c.shape(
            "v_template",
            vt,
            vt.len() == 2 && vt[1] == 3 && vt[0] > 0,
            "[V, 3]".into(),
        )?;
        let nv = vt[0];
        let kt = self.kintree_table.shape();
        c.shape(
            "kintree_table",
            kt,
            kt.len() == 2 && kt[0] == 2 && kt[1] > 0,
            "[2, J]".into(),
        )?;
        let nj = kt[1];
        let tree = KinematicTree::from_kintree_table(
            &self.kintree_table.iter().copied().collect::<Vec<_>>(),
            nj,
            origin,
        )?;

        let sd = self.shapedirs.shape();
        c.shape(
            "shapedirs",
            sd,
            sd.len() == 3 && sd[0] == nv && sd[1] == 3,
            format!("[{nv}, 3, N]"),
        )?;
        let n = sd[2];
        let first_expr = config.first_expression.min(n);
        let n_shape = config.num_shape.unwrap_or(first_expr);
        let n_expr = config.num_expression.unwrap_or(n - first_expr);
        if n_shape > first_expr || first_expr + n_expr > n {
            return Err(c.value(
                "shapedirs",
                format!(
                    "{n} components cannot give {n_shape} identity (of the first {first_expr}) and \
                     {n_expr} expression components starting at column {first_expr}"
                ),
            ));
        }

        let np = 9 * (nj - 1);
        let pd = self.posedirs.shape();
        let pose_basis = match pd {
            [a, 3, p] if *a == nv && *p == np => basis_rows(&self.posedirs, 0..np),
            [p, vc] if *p == np && *vc == 3 * nv => row_major(&self.posedirs),
            [vc, p] if *p == np && *vc == 3 * nv => row_major(&self.posedirs.t().to_owned()),
            _ => {
                return Err(OptimError::BadShape {
                    origin: origin.to_string(),
                    key: "posedirs".into(),
                    found: pd.to_vec(),
                    expected: format!("[{nv}, 3, {np}], [{np}, {}] or [{}, {np}]", 3 * nv, 3 * nv),
                });
            }
        };
        let jr = self.j_regressor.shape();
        c.shape("J_regressor", jr, jr == [nj, nv], format!("[{nj}, {nv}]"))?;
        let w = self.weights.shape();
        c.shape("weights", w, w == [nv, nj], format!("[{nv}, {nj}]"))?;
        for (key, a) in [
            ("v_template", &self.v_template),
            ("shapedirs", &self.shapedirs),
            ("posedirs", &self.posedirs),
            ("J_regressor", &self.j_regressor),
            ("weights", &self.weights),
        ] {
            c.finite(key, a)?;
        }
        let weights = row_major(&self.weights);
        if let Some((i, s)) = weights
            .chunks_exact(nj)
            .map(|r| r.iter().sum::<f64>())
            .enumerate()
            .find(|(_, s)| (s - 1.0).abs() > super::lbs::WEIGHT_SUM_TOLERANCE)
        {
            return Err(c.value("weights", format!("row {i} sums to {s}, expected 1")));
        }

        let fs = self.f.shape();
        c.shape("f", fs, fs.len() == 2 && fs[1] == 3, "[F, 3]".into())?;
        let faces = self
            .f
            .iter()
            .map(|&i| u32::try_from(i).ok().filter(|&i| (i as usize) < nv))
            .collect::<Option<Vec<u32>>>()
            .ok_or_else(|| c.value("f", format!("vertex index outside 0..{nv}")))?;
        let faces: Vec<[u32; 3]> = faces.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
        let template = row_major(&self.v_template);
        let positions: Vec<Vec3> = template
            .chunks_exact(3)
            .map(|r| Vec3::new(r[0] as f32, r[1] as f32, r[2] as f32))
            .collect();
        let mesh = TriMesh::new(positions, faces, None)
            .map_err(|e| c.value("f", format!("template mesh: {e}")))?;

        let landmarks = match (&self.lmk_faces_idx, &self.lmk_bary_coords) {
            (None, None) => None,
            (Some(fi), Some(b)) => {
                let (fsh, bsh) = (fi.shape(), b.shape());
                c.shape("lmk_faces_idx", fsh, fsh.len() == 1, "[L]".into())?;
                c.shape(
                    "lmk_bary_coords",
                    bsh,
                    bsh == [fsh[0], 3],
                    format!("[{}, 3]", fsh[0]),
                )?;
                let faces = fi
                    .iter()
                    .map(|&i| u32::try_from(i).ok())
                    .collect::<Option<Vec<u32>>>()
                    .ok_or_else(|| c.value("lmk_faces_idx", "negative face index".into()))?;
                let bary = row_major(b)
                    .chunks_exact(3)
                    .map(|r| [r[0], r[1], r[2]])
                    .collect();
                Some(
                    LandmarkEmbedding::new(faces, bary, mesh.faces())
                        .map_err(|e| c.value("lmk_faces_idx", e.to_string()))?,
                )
            }
            (Some(_), None) => {
                return Err(OptimError::MissingKey {
                    origin: origin.into(),
                    key: "lmk_bary_coords".into(),
                });
            }
            (None, Some(_)) => {
                return Err(OptimError::MissingKey {
                    origin: origin.into(),
                    key: "lmk_faces_idx".into(),
                });
            }
        };

        let data = LbsData {
            template,
            shape_basis: basis_rows(&self.shapedirs, 0..n_shape),
            expression_basis: basis_rows(&self.shapedirs, first_expr..first_expr + n_expr),
            pose_basis,
            joint_regressor: row_major(&self.j_regressor),
            weights,
            tree,
        };
        Ok((data, mesh, landmarks))
    }
}

impl FlameModel {
    /// Build from in-memory arrays (validated; errors name "FLAME arrays" and the key).
    pub fn from_arrays(arrays: FlameArrays, config: FlameConfig, device: &Device) -> Result<Self> {
        Self::from_arrays_named(&arrays, config, "FLAME arrays", device)
    }

    pub(crate) fn from_arrays_named(
        arrays: &FlameArrays,
        config: FlameConfig,
        origin: &str,
        device: &Device,
    ) -> Result<Self> {
        let (data, mesh, landmarks) = arrays.to_lbs(config, origin)?;
        Ok(FlameModel {
            template: HeadTemplate {
                mesh,
                regions: VertexRegions::default(),
            },
            lbs: LbsModel::new(data, device)?,
            landmarks,
        })
    }

    /// Attach face-corner UVs `[F][3]` (e.g. from `flame_uv_mod.obj`; the pickle has none).
    pub fn with_corner_uvs(mut self, uvs: Vec<[Vec2; 3]>) -> Result<Self> {
        self.template.mesh = self.template.mesh.with_corner_uvs(Some(uvs))?;
        Ok(self)
    }

    /// Attach named vertex regions (e.g. `flame_regions.json`).
    pub fn with_regions(mut self, regions: VertexRegions) -> Self {
        self.template.regions = regions;
        self
    }

    /// Replace the landmark embedding.
    pub fn with_landmarks(mut self, landmarks: LandmarkEmbedding) -> Self {
        self.landmarks = Some(landmarks);
        self
    }

    /// The LBS graph.
    pub fn lbs(&self) -> &LbsModel {
        &self.lbs
    }

    /// Vertices and posed joints.
    pub fn forward(&self, params: &HeadParams) -> Result<LbsOutput> {
        self.lbs.forward(params)
    }
}

impl HeadModel for FlameModel {
    fn template(&self) -> &HeadTemplate {
        &self.template
    }

    fn dims(&self) -> ParamDims {
        self.lbs.dims()
    }

    fn vertices(&self, params: &HeadParams) -> Result<Tensor<3>> {
        Ok(self.lbs.forward(params)?.vertices)
    }

    fn landmark_embedding(&self) -> Option<&LandmarkEmbedding> {
        self.landmarks.as_ref()
    }
}
