//! The ICT Face Model's arrays as read from an `.npz` (ICT-FaceKit's own archive or the
//! subset built into this crate), checked for shape and range before anything uses them.
//!
//! Keys (units: centimetres, y up, the face looking along +z):
//!
//! | key | shape | meaning |
//! | --- | --- | --- |
//! | `neutral` | `[V, 3]` | neutral mesh positions |
//! | `face_vertices`, `face_uvs` | `[F, 4]` | polygon corners into `neutral` / `uv` (triangles padded with −1) |
//! | `uv` | `[T, 2]` | UV coordinates, one unit tile per material |
//! | `face_material`, `material_names` | `[F]`, `[M]` | material of each polygon |
//! | `identity_deltas` | `[K, V, 3]` | identity modes (mesh − neutral), coefficients ≈ N(0, 1) |
//! | `expression_deltas`, `expression_names` | `[E, V, 3]`, `[E]` | blendshapes, weights in [0, 1] |
//! | `landmarks68` | `[68]` | vertex of each iBUG-68 landmark |
//! | `rigid_vertices` | `[R]` | ICT's vertex set for rigid alignment (optional) |
//!
//! A delta array may be stored as int16 with a float32 scale per mode under
//! `<key>_scale` (the embedded subset; see `scripts/ict_facekit_embed.py`).

use std::path::Path;

use hc_geom::io::Npz;

use crate::error::{OptimError, Result};

/// The embedded subset (skin, inner mouth and eyes; 50 identity modes; MIT licence, see
/// `data/ict-facekit/` in this crate).
static EMBEDDED: &[u8] = include_bytes!("../../../data/ict-facekit/ict_facekit_embedded.npz");

/// What error messages call the embedded archive.
pub const EMBEDDED_NAME: &str = "built-in ICT Face Model";

/// The arrays of an ICT Face Model, validated: every index in range, every float finite.
#[derive(Clone, Debug)]
pub struct IctArrays {
    /// Where they came from (a path, or [`EMBEDDED_NAME`]), for messages.
    pub origin: String,
    /// `[V · 3]`, centimetres.
    pub neutral: Vec<f32>,
    /// `[F · 4]`, −1 pads a triangle's fourth corner.
    pub face_vertices: Vec<i64>,
    pub face_uvs: Vec<i64>,
    /// `[T · 2]`.
    pub uv: Vec<f32>,
    /// `[F]`, indices into `material_names`.
    pub face_material: Vec<i64>,
    pub material_names: Vec<String>,
    /// `[K · V · 3]`, centimetres.
    pub identity_deltas: Vec<f32>,
    pub num_identity: usize,
    /// `[E · V · 3]`, centimetres.
    pub expression_deltas: Vec<f32>,
    pub expression_names: Vec<String>,
    /// `[68]`, vertex indices.
    pub landmarks68: Vec<u32>,
    /// Vertex indices (may be empty).
    pub rigid_vertices: Vec<u32>,
}

impl IctArrays {
    /// The subset built into this crate.
    pub fn embedded() -> Result<Self> {
        Self::from_npz(Npz::from_bytes(EMBEDDED_NAME, EMBEDDED)?)
    }

    /// ICT-FaceKit's arrays from `path`: an `.npz`, or a folder holding `ict_facekit.npz`.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let file = if path.is_dir() {
            let inside = path.join("ict_facekit.npz");
            if !inside.is_file() {
                return Err(OptimError::InvalidArgument(format!(
                    "{}: no ict_facekit.npz in this folder (make one with ICT-FaceKit's \
                     convert.py, or pass the .npz)",
                    path.display()
                )));
            }
            inside
        } else {
            path.to_path_buf()
        };
        Self::from_npz(Npz::open(&file)?)
    }

    fn from_npz(mut npz: Npz) -> Result<Self> {
        let origin = npz.path().display().to_string();
        let bad_shape = |key: &str, found: &[usize], expected: &str| OptimError::BadShape {
            origin: origin.clone(),
            key: key.into(),
            found: found.to_vec(),
            expected: expected.into(),
        };
        let bad_value = |key: &str, reason: String| OptimError::BadValue {
            origin: origin.clone(),
            key: key.into(),
            reason,
        };
        let missing = |npz: &Npz, key: &str| -> Result<()> {
            if npz.names().iter().any(|n| n == key) {
                Ok(())
            } else {
                Err(OptimError::MissingKey {
                    origin: origin.clone(),
                    key: key.into(),
                })
            }
        };
        for key in [
            "neutral",
            "face_vertices",
            "face_uvs",
            "uv",
            "face_material",
            "material_names",
            "identity_deltas",
            "expression_deltas",
            "expression_names",
            "landmarks68",
        ] {
            missing(&npz, key)?;
        }

        let neutral = npz.f32("neutral")?;
        let nv = match neutral.shape() {
            [v, 3] if *v > 0 => *v,
            s => return Err(bad_shape("neutral", s, "[V, 3] with V > 0")),
        };
        let neutral: Vec<f32> = neutral.iter().copied().collect();
        if neutral.iter().any(|x| !x.is_finite()) {
            return Err(bad_value("neutral", "non-finite coordinates".into()));
        }
        let uv = npz.f32("uv")?;
        let nt = match uv.shape() {
            [t, 2] => *t,
            s => return Err(bad_shape("uv", s, "[T, 2]")),
        };
        let uv: Vec<f32> = uv.iter().copied().collect();
        if uv.iter().any(|x| !x.is_finite()) {
            return Err(bad_value("uv", "non-finite coordinates".into()));
        }

        let corners = |npz: &mut Npz, key: &str, bound: usize| -> Result<(usize, Vec<i64>)> {
            let a = npz.i64(key)?;
            let nf = match a.shape() {
                [f, 4] if *f > 0 => *f,
                s => return Err(bad_shape(key, s, "[F, 4] with F > 0")),
            };
            let v: Vec<i64> = a.iter().copied().collect();
            for (f, c) in v.chunks_exact(4).enumerate() {
                if c[..3].iter().any(|&i| i < 0 || i as usize >= bound)
                    || c[3] < -1
                    || c[3] >= bound as i64
                {
                    return Err(bad_value(
                        key,
                        format!("polygon {f} has corners {c:?}, expected 3 or 4 indices < {bound}"),
                    ));
                }
            }
            Ok((nf, v))
        };
        let (nf, face_vertices) = corners(&mut npz, "face_vertices", nv)?;
        let (nf_uv, face_uvs) = corners(&mut npz, "face_uvs", nt)?;
        if nf_uv != nf {
            return Err(bad_shape("face_uvs", &[nf_uv, 4], &format!("[{nf}, 4]")));
        }
        for (f, (a, b)) in face_vertices
            .chunks_exact(4)
            .zip(face_uvs.chunks_exact(4))
            .enumerate()
        {
            if (a[3] < 0) != (b[3] < 0) {
                return Err(bad_value(
                    "face_uvs",
                    format!("polygon {f} has a different corner count than in face_vertices"),
                ));
            }
        }
        let material_names = npz.strings("material_names")?;
        let face_material = npz.i64("face_material")?;
        if face_material.shape() != [nf] {
            return Err(bad_shape(
                "face_material",
                face_material.shape(),
                &format!("[{nf}]"),
            ));
        }
        let face_material: Vec<i64> = face_material.iter().copied().collect();
        if let Some(m) = face_material
            .iter()
            .find(|&&m| m < 0 || m as usize >= material_names.len())
        {
            return Err(bad_value(
                "face_material",
                format!("material {m} but {} material names", material_names.len()),
            ));
        }

        let (identity_deltas, num_identity) = deltas(&mut npz, "identity_deltas", nv, &origin)?;
        let (expression_deltas, num_expression) =
            deltas(&mut npz, "expression_deltas", nv, &origin)?;
        let expression_names = npz.strings("expression_names")?;
        if expression_names.len() != num_expression {
            return Err(bad_shape(
                "expression_names",
                &[expression_names.len()],
                &format!("[{num_expression}] (one per blendshape)"),
            ));
        }
        let vertex_list = |npz: &mut Npz, key: &str| -> Result<Vec<u32>> {
            let a = npz.i64(key)?;
            if a.ndim() != 1 {
                return Err(bad_shape(key, a.shape(), "[N]"));
            }
            a.iter()
                .map(|&i| {
                    u32::try_from(i)
                        .ok()
                        .filter(|&i| (i as usize) < nv)
                        .ok_or_else(|| bad_value(key, format!("vertex {i} out of 0..{nv}")))
                })
                .collect()
        };
        let landmarks68 = vertex_list(&mut npz, "landmarks68")?;
        if landmarks68.len() != 68 {
            return Err(bad_shape("landmarks68", &[landmarks68.len()], "[68]"));
        }
        let rigid_vertices = if npz.names().iter().any(|n| n == "rigid_vertices") {
            vertex_list(&mut npz, "rigid_vertices")?
        } else {
            Vec::new()
        };
        Ok(IctArrays {
            origin,
            neutral,
            face_vertices,
            face_uvs,
            uv,
            face_material,
            material_names,
            identity_deltas,
            num_identity,
            expression_deltas,
            expression_names,
            landmarks68,
            rigid_vertices,
        })
    }

    /// Number of vertices V.
    pub fn num_vertices(&self) -> usize {
        self.neutral.len() / 3
    }

    /// The material index called `name`, if there is one.
    pub fn material(&self, name: &str) -> Option<i64> {
        self.material_names
            .iter()
            .position(|n| n == name)
            .map(|m| m as i64)
    }
}

/// A `[K, V, 3]` delta array as f32 centimetres: float, or int16 times `<key>_scale[k]`.
fn deltas(npz: &mut Npz, key: &str, nv: usize, origin: &str) -> Result<(Vec<f32>, usize)> {
    let scale_key = format!("{key}_scale");
    let quantised = npz.names().iter().any(|n| *n == scale_key);
    let (shape, mut values): (Vec<usize>, Vec<f32>) = if quantised {
        let a = npz.i64(key)?;
        (a.shape().to_vec(), a.iter().map(|&q| q as f32).collect())
    } else {
        let a = npz.f32(key)?;
        (a.shape().to_vec(), a.iter().copied().collect())
    };
    let k = match shape.as_slice() {
        [k, v, 3] if *v == nv => *k,
        s => {
            return Err(OptimError::BadShape {
                origin: origin.into(),
                key: key.into(),
                found: s.to_vec(),
                expected: format!("[K, {nv}, 3]"),
            });
        }
    };
    if quantised {
        let scale = npz.f32(&scale_key)?;
        if scale.shape() != [k] || scale.iter().any(|s| !s.is_finite()) {
            return Err(OptimError::BadValue {
                origin: origin.into(),
                key: scale_key,
                reason: format!("expected {k} finite scales, got shape {:?}", scale.shape()),
            });
        }
        let per_mode = 3 * nv;
        for (mode, s) in values.chunks_exact_mut(per_mode.max(1)).zip(scale.iter()) {
            mode.iter_mut().for_each(|x| *x *= s);
        }
    } else if values.iter().any(|x| !x.is_finite()) {
        return Err(OptimError::BadValue {
            origin: origin.into(),
            key: key.into(),
            reason: "non-finite values".into(),
        });
    }
    Ok((values, k))
}
