//! Wavefront OBJ: positions (`v`), texture coordinates (`vt`), normals (`vn`) and
//! triangles (`f v`, `f v/vt`, `f v//vn`, `f v/vt/vn`).
//!
//! Parsed by hand rather than with `tobj`: tobj re-indexes vertices per object in
//! first-use order (FLAME's vertex order is the file order and every registration depends
//! on it), drops vertices no face uses (point clouds), and fills a missing `vt` with the
//! previous one (partial UVs must be an error). OBJ indices are global, so `o`/`g` groups
//! concatenate by construction. Reference: Wavefront OBJ spec, appendix B1 of the
//! Advanced Visualizer manual.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

use glam::{Vec2, Vec3};

use super::PointCloud;
use crate::error::{GeomError, Result};
use crate::mesh::TriMesh;

/// One face corner: 0-based position index and optional 0-based `vt` index.
type Corner = (u32, Option<u32>);

/// Everything an OBJ file says that we use, indices already 0-based and resolved.
struct ObjData {
    positions: Vec<Vec3>,
    texcoords: Vec<Vec2>,
    normals: Vec<Vec3>,
    faces: Vec<[Corner; 3]>,
}

/// Read a triangle mesh: `[V]` positions in file order, `[F]` triangles, and face-corner
/// UVs `[F][3]` when every face has `v/vt` corners.
///
/// Errors (all naming `path`): unreadable file, malformed numbers, zero / out-of-range
/// indices, faces with other than 3 corners (not triangulated silently), some faces with
/// UVs and some without, no vertices or no faces, non-finite coordinates.
pub fn read_obj(path: impl AsRef<Path>) -> Result<TriMesh> {
    let path = path.as_ref();
    let data = parse_obj(path)?;
    if data.positions.is_empty() {
        return Err(GeomError::format(path, "OBJ has no vertices (`v` lines)"));
    }
    if data.faces.is_empty() {
        return Err(GeomError::format(path, "OBJ has no faces (`f` lines)"));
    }
    let with_uv = data.faces.iter().filter(|f| f[0].1.is_some()).count();
    let corner_uvs = if with_uv == 0 {
        None
    } else if with_uv < data.faces.len() {
        let missing = data
            .faces
            .iter()
            .position(|f| f[0].1.is_none())
            .unwrap_or(0);
        return Err(GeomError::format(
            path,
            format!(
                "partial UVs: {with_uv} of {} faces have `vt` indices, face {missing} has none",
                data.faces.len()
            ),
        ));
    } else {
        let mut uvs = Vec::with_capacity(data.faces.len());
        for (fi, f) in data.faces.iter().enumerate() {
            let mut tri = [Vec2::ZERO; 3];
            for (k, &(_, t)) in f.iter().enumerate() {
                let t = t.unwrap_or(0) as usize;
                tri[k] = *data.texcoords.get(t).ok_or_else(|| {
                    GeomError::format(
                        path,
                        format!(
                            "face {fi} references vt {} but there are only {} `vt` lines",
                            t + 1,
                            data.texcoords.len()
                        ),
                    )
                })?;
            }
            uvs.push(tri);
        }
        Some(uvs)
    };
    let faces = data
        .faces
        .iter()
        .map(|f| [f[0].0, f[1].0, f[2].0])
        .collect();
    TriMesh::new(data.positions, faces, corner_uvs).map_err(|e| e.in_file(path))
}

/// Read the vertices of an OBJ as a point set (faces optional and ignored). Normals are
/// returned when the file has exactly one `vn` per `v` (as point-cloud exporters write).
pub fn read_obj_points(path: impl AsRef<Path>) -> Result<PointCloud> {
    let path = path.as_ref();
    let data = parse_obj(path)?;
    if data.positions.is_empty() {
        return Err(GeomError::format(path, "OBJ has no vertices (`v` lines)"));
    }
    let normals = (data.normals.len() == data.positions.len()).then_some(data.normals);
    PointCloud::new(data.positions, normals).map_err(|e| e.in_file(path))
}

/// Write `mesh` as OBJ: `v x y z` per vertex and `f a b c` per face, or, with UVs, the
/// deduplicated (bitwise) UVs as `vt u v` and faces as `f a/ta b/tb c/tc`. Floats use
/// Rust's shortest round-trip formatting, so [`read_obj`] returns an equal mesh. Atomic.
pub fn write_obj(path: impl AsRef<Path>, mesh: &TriMesh) -> Result<()> {
    let mut s = String::with_capacity(64 * (mesh.num_vertices() + mesh.num_faces()));
    s.push_str("# hc-geom OBJ\n");
    for p in mesh.positions() {
        let _ = writeln!(s, "v {} {} {}", p.x, p.y, p.z);
    }
    match mesh.corner_uvs() {
        None => {
            for f in mesh.faces() {
                let _ = writeln!(s, "f {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1);
            }
        }
        Some(uvs) => {
            let (unique, index) = dedup_uvs(uvs);
            for uv in &unique {
                let _ = writeln!(s, "vt {} {}", uv.x, uv.y);
            }
            for (f, t) in mesh.faces().iter().zip(index.chunks_exact(3)) {
                let _ = writeln!(
                    s,
                    "f {}/{} {}/{} {}/{}",
                    f[0] + 1,
                    t[0] + 1,
                    f[1] + 1,
                    t[1] + 1,
                    f[2] + 1,
                    t[2] + 1
                );
            }
        }
    }
    super::write_atomic(path, s.as_bytes())
}

/// Write a point set as OBJ `v` lines (and `vn` lines when it has normals). Atomic.
pub fn write_obj_points(path: impl AsRef<Path>, cloud: &PointCloud) -> Result<()> {
    let mut s = String::with_capacity(64 * cloud.points.len());
    s.push_str("# hc-geom OBJ point set\n");
    for p in &cloud.points {
        let _ = writeln!(s, "v {} {} {}", p.x, p.y, p.z);
    }
    for n in cloud.normals.iter().flatten() {
        let _ = writeln!(s, "vn {} {} {}", n.x, n.y, n.z);
    }
    super::write_atomic(path, s.as_bytes())
}

/// Unique UVs (compared bitwise, so the round trip is exact) in first-use order, and the
/// index of every face corner into them, `[3F]`.
fn dedup_uvs(uvs: &[[Vec2; 3]]) -> (Vec<Vec2>, Vec<u32>) {
    let mut map: HashMap<(u32, u32), u32> = HashMap::new();
    let mut unique = Vec::new();
    let mut index = Vec::with_capacity(3 * uvs.len());
    for uv in uvs.iter().flatten() {
        let key = (uv.x.to_bits(), uv.y.to_bits());
        let i = *map.entry(key).or_insert_with(|| {
            unique.push(*uv);
            (unique.len() - 1) as u32
        });
        index.push(i);
    }
    (unique, index)
}

fn parse_obj(path: &Path) -> Result<ObjData> {
    let bytes = std::fs::read(path).map_err(|e| GeomError::io(path, e))?;
    // Names and comments may be Latin-1; only the numeric lines matter.
    let text = String::from_utf8_lossy(&bytes);
    let mut data = ObjData {
        positions: Vec::new(),
        texcoords: Vec::new(),
        normals: Vec::new(),
        faces: Vec::new(),
    };
    for (ln, line) in text.lines().enumerate() {
        let line_no = ln + 1;
        let mut words = line.split_whitespace();
        let err = |what: String| GeomError::format(path, format!("line {line_no}: {what}"));
        match words.next() {
            Some("v") => {
                // Extra components (`w`, or vertex colours) are ignored.
                let [x, y, z] = parse_floats::<3>(&mut words, 3)
                    .map_err(|w| err(format!("bad vertex `{line}`: {w}")))?;
                data.positions.push(Vec3::new(x, y, z));
            }
            Some("vt") => {
                // `vt u [v [w]]`: v defaults to 0, w is ignored.
                let [u, v] = parse_floats::<2>(&mut words, 1)
                    .map_err(|w| err(format!("bad texture coordinate `{line}`: {w}")))?;
                data.texcoords.push(Vec2::new(u, v));
            }
            Some("vn") => {
                let [x, y, z] = parse_floats::<3>(&mut words, 3)
                    .map_err(|w| err(format!("bad normal `{line}`: {w}")))?;
                data.normals.push(Vec3::new(x, y, z));
            }
            Some("f") => {
                let fi = data.faces.len();
                let corners = words
                    .map(|w| parse_corner(w, &data))
                    .collect::<std::result::Result<Vec<_>, String>>()
                    .map_err(|w| err(format!("face {fi}: {w}")))?;
                let face: [Corner; 3] = corners.as_slice().try_into().map_err(|_| {
                    err(format!(
                        "face {fi} has {} vertices; only triangles are supported \
                         (triangulate the mesh first)",
                        corners.len()
                    ))
                })?;
                if face.iter().any(|c| c.1.is_some()) != face.iter().all(|c| c.1.is_some()) {
                    return Err(err(format!("face {fi} has `vt` on some corners only")));
                }
                data.faces.push(face);
            }
            // o, g, s, usemtl, mtllib, l, p, comments, unknown statements: not geometry we use.
            _ => {}
        }
    }
    Ok(data)
}

/// Parse up to `N` floats, at least `min` of them; missing trailing ones are 0.
fn parse_floats<const N: usize>(
    words: &mut std::str::SplitWhitespace<'_>,
    min: usize,
) -> std::result::Result<[f32; N], String> {
    let mut out = [0.0f32; N];
    for (k, slot) in out.iter_mut().enumerate() {
        match words.next() {
            Some(w) => *slot = w.parse().map_err(|_| format!("`{w}` is not a number"))?,
            None if k >= min => break,
            None => return Err(format!("expected {min} numbers, found {k}")),
        }
    }
    Ok(out)
}

/// Parse one face corner `v`, `v/vt`, `v//vn` or `v/vt/vn` into 0-based indices.
fn parse_corner(word: &str, data: &ObjData) -> std::result::Result<Corner, String> {
    let mut parts = word.split('/');
    let v = parts.next().unwrap_or("");
    let vt = parts.next().filter(|s| !s.is_empty());
    let vn = parts.next().filter(|s| !s.is_empty());
    if parts.next().is_some() {
        return Err(format!("corner `{word}` has more than three indices"));
    }
    let v = resolve_index(v, data.positions.len(), "v")?;
    let vt = vt
        .map(|t| resolve_index(t, data.texcoords.len(), "vt"))
        .transpose()?;
    if let Some(n) = vn {
        resolve_index(n, data.normals.len(), "vn")?;
    }
    Ok((v, vt))
}

/// OBJ index to 0-based: `i > 0` is 1-based, `i < 0` counts back from the last element
/// defined so far, 0 is invalid. Positive indices are bounds-checked later (against the
/// whole file); negative ones must land on an element already defined.
fn resolve_index(word: &str, defined: usize, kind: &str) -> std::result::Result<u32, String> {
    let i: i64 = word
        .parse()
        .map_err(|_| format!("`{word}` is not a {kind} index"))?;
    let zero_based = match i {
        0 => {
            return Err(format!(
                "{kind} index 0 is invalid (OBJ indices start at 1)"
            ));
        }
        i if i > 0 => i - 1,
        i => {
            let r = defined as i64 + i;
            if r < 0 {
                return Err(format!(
                    "relative {kind} index {i} points before the first of {defined} defined"
                ));
            }
            r
        }
    };
    u32::try_from(zero_based).map_err(|_| format!("{kind} index {i} is out of range"))
}
