//! Landmark embeddings from files: where each of K landmarks lies on a head model's
//! surface, as a face index and barycentric coordinates (FLAME's static embedding
//! `lmk_faces_idx` / `lmk_bary_coords`). Lets a scan's landmarks follow any convention.
//!
//! Formats:
//! - `.npz` with `lmk_faces_idx` `[K]` (any integer dtype) and `lmk_bary_coords` `[K, 3]`;
//! - `.json`: `{"faces": [f, …], "barycentrics": [[b0, b1, b2], …]}` (the `.npz` key names
//!   are accepted too).

use std::path::Path;

use hc_geom::GeomError;
use hc_geom::io::Npz;
use serde::Deserialize;

use super::landmarks::LandmarkEmbedding;
use crate::error::{OptimError, Result};

/// Most landmarks an embedding file may hold (an allocation bound for hostile files).
pub const MAX_LANDMARKS: usize = 100_000;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct EmbeddingJson {
    #[serde(alias = "lmk_faces_idx")]
    faces: Vec<i64>,
    #[serde(alias = "lmk_bary_coords")]
    barycentrics: Vec<[f64; 3]>,
}

/// Read a landmark embedding (`.npz` or `.json`, see the module docs) on a mesh with faces
/// `mesh_faces`. Every face index must exist and every barycentric be finite.
pub fn read_landmark_embedding(
    path: impl AsRef<Path>,
    mesh_faces: &[[u32; 3]],
) -> Result<LandmarkEmbedding> {
    let path = path.as_ref();
    let bad = |reason: String| OptimError::Geom(GeomError::format(path, reason));
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let (faces, barycentrics) = match ext.as_deref() {
        Some("npz") => {
            let mut npz = Npz::open(path)?;
            let f = npz.i64("lmk_faces_idx")?;
            let b = npz.f64("lmk_bary_coords")?;
            if f.ndim() != 1 {
                return Err(bad(format!(
                    "array `lmk_faces_idx` has shape {:?}, expected [K]",
                    f.shape()
                )));
            }
            if b.shape() != [f.len(), 3] {
                return Err(bad(format!(
                    "array `lmk_bary_coords` has shape {:?}, expected [{}, 3]",
                    b.shape(),
                    f.len()
                )));
            }
            let b: Vec<f64> = b.iter().copied().collect();
            (
                f.iter().copied().collect::<Vec<i64>>(),
                b.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
            )
        }
        Some("json") => {
            let len = std::fs::metadata(path)
                .map_err(|e| GeomError::io(path, e))?
                .len();
            // 64 bytes per landmark is ample for any JSON spelling of one.
            if len > (MAX_LANDMARKS * 64) as u64 {
                return Err(bad(format!(
                    "{len} bytes is too large for a landmark embedding"
                )));
            }
            let text = std::fs::read_to_string(path).map_err(|e| GeomError::io(path, e))?;
            let e: EmbeddingJson = serde_json::from_str(&text)
                .map_err(|e| bad(format!("not a landmark embedding: {e}")))?;
            if e.faces.len() != e.barycentrics.len() {
                return Err(bad(format!(
                    "{} faces but {} barycentric triples",
                    e.faces.len(),
                    e.barycentrics.len()
                )));
            }
            (e.faces, e.barycentrics)
        }
        _ => {
            return Err(bad(
                "a landmark embedding is an .npz (lmk_faces_idx, lmk_bary_coords) or a .json"
                    .into(),
            ));
        }
    };
    if faces.is_empty() || faces.len() > MAX_LANDMARKS {
        return Err(bad(format!(
            "{} landmarks; an embedding holds 1 to {MAX_LANDMARKS}",
            faces.len()
        )));
    }
    let faces = faces
        .iter()
        .enumerate()
        .map(|(l, &f)| {
            u32::try_from(f)
                .ok()
                .filter(|&f| (f as usize) < mesh_faces.len())
                .ok_or_else(|| {
                    bad(format!(
                        "landmark {l} is on face {f}, but the model has {} faces",
                        mesh_faces.len()
                    ))
                })
        })
        .collect::<Result<Vec<u32>>>()?;
    LandmarkEmbedding::new(faces, barycentrics, mesh_faces).map_err(|e| bad(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    const FACES: [[u32; 3]; 2] = [[0, 1, 2], [1, 3, 2]];

    fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn json_and_npz_embeddings_read_the_same_landmarks() {
        let dir = tempfile::tempdir().unwrap();
        let json = write(
            dir.path(),
            "e.json",
            r#"{"faces": [1, 0], "barycentrics": [[0.2, 0.3, 0.5], [1, 0, 0]]}"#,
        );
        let from_json = read_landmark_embedding(&json, &FACES).unwrap();
        let npz = dir.path().join("e.npz");
        hc_geom::io::write_npz(
            &npz,
            &[
                (
                    "lmk_faces_idx",
                    hc_geom::io::NpzValue::I64(
                        ndarray::ArrayD::from_shape_vec(vec![2], vec![1i64, 0]).unwrap(),
                    ),
                ),
                (
                    "lmk_bary_coords",
                    hc_geom::io::NpzValue::F64(
                        ndarray::ArrayD::from_shape_vec(
                            vec![2, 3],
                            vec![0.2, 0.3, 0.5, 1.0, 0.0, 0.0],
                        )
                        .unwrap(),
                    ),
                ),
            ],
        )
        .unwrap();
        let from_npz = read_landmark_embedding(&npz, &FACES).unwrap();
        assert_eq!(from_json, from_npz);
        assert_eq!(from_json.faces(), &[1, 0]);
        let p = [
            glam::Vec3::ZERO,
            glam::Vec3::X,
            glam::Vec3::Y,
            glam::Vec3::new(1.0, 1.0, 0.0),
        ];
        let l = from_json.points_on(&p).unwrap();
        // Face 1 = (1, 3, 2): 0.2·X + 0.3·(1,1,0) + 0.5·Y.
        assert!((l[0] - glam::Vec3::new(0.5, 0.8, 0.0)).length() < 1e-6);
        assert_eq!(l[1], glam::Vec3::ZERO);
    }

    #[test]
    fn malformed_embeddings_are_one_line_errors_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        for (name, text, needle) in [
            (
                "range.json",
                r#"{"faces": [2], "barycentrics": [[1,0,0]]}"#,
                "face 2",
            ),
            (
                "neg.json",
                r#"{"faces": [-1], "barycentrics": [[1,0,0]]}"#,
                "face -1",
            ),
            (
                "count.json",
                r#"{"faces": [0, 1], "barycentrics": [[1,0,0]]}"#,
                "2 faces but 1",
            ),
            (
                "empty.json",
                r#"{"faces": [], "barycentrics": []}"#,
                "0 landmarks",
            ),
            ("junk.json", "{", "not a landmark embedding"),
            (
                "extra.json",
                r#"{"faces": [0], "barycentrics": [[1,0,0]], "x": 1}"#,
                "unknown field",
            ),
            (
                "pair.json",
                r#"{"faces": [0], "barycentrics": [[1,0]]}"#,
                "not a landmark",
            ),
            ("e.txt", "", ".npz"),
        ] {
            let p = write(dir.path(), name, text);
            let e = read_landmark_embedding(&p, &FACES).unwrap_err().to_string();
            assert!(e.contains(name) && e.contains(needle), "{name}: {e}");
            assert!(!e.contains('\n'), "{e}");
        }
        let p = write(
            dir.path(),
            "nan.json",
            r#"{"faces": [0], "barycentrics": [[1,0,0]]}"#,
        );
        assert!(read_landmark_embedding(&p, &FACES).is_ok());
    }
}
