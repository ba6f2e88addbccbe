//! Stanford PLY (ascii, binary little- and big-endian) through `ply-rs-bw`.
//!
//! Vertices: `x y z` of any scalar type (float/double in practice). Faces: a
//! `vertex_indices` (or `vertex_index`) list of any integer type, and optionally a
//! per-face `texcoord` list of 6 floats `u0 v0 u1 v1 u2 v2` (as MeshLab writes) giving
//! face-corner UVs. Reference: Greg Turk, "The PLY Polygon File Format" (1994).

use std::io::BufReader;
use std::path::Path;

use glam::{Vec2, Vec3};
use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{
    Addable, DefaultElement, ElementDef, Encoding, Header, Ply, Property, PropertyDef,
    PropertyType, ScalarType,
};
use ply_rs_bw::writer::Writer;

use super::{MeshSoup, PointCloud};
use crate::error::{GeomError, Result};
use crate::mesh::TriMesh;

/// How [`write_ply`] encodes the payload.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlyEncoding {
    Ascii,
    BinaryLittleEndian,
    BinaryBigEndian,
}

impl From<PlyEncoding> for Encoding {
    fn from(e: PlyEncoding) -> Encoding {
        match e {
            PlyEncoding::Ascii => Encoding::Ascii,
            PlyEncoding::BinaryLittleEndian => Encoding::BinaryLittleEndian,
            PlyEncoding::BinaryBigEndian => Encoding::BinaryBigEndian,
        }
    }
}

type Element = DefaultElement;

/// Read a triangle mesh: `[V]` positions, `[F]` triangles, face-corner UVs `[F][3]` when
/// the faces carry a `texcoord` list.
///
/// Errors (naming `path`): unreadable or truncated file, bad header, missing `vertex` /
/// `face` elements or `x y z` / index properties, faces with other than 3 vertices,
/// negative or out-of-range indices, `texcoord` lists not of length 6, no vertices or no
/// faces, non-finite coordinates.
pub fn read_ply(path: impl AsRef<Path>) -> Result<TriMesh> {
    let path = path.as_ref();
    let soup = read_ply_soup(path)?;
    TriMesh::new(soup.positions, soup.faces, soup.corner_uvs).map_err(|e| e.in_file(path))
}

/// [`read_ply`] without the mesh invariants: faces may repeat a vertex or index past the
/// vertices, coordinates may be non-finite (what scan preparation takes and repairs or
/// refuses). The file's own errors are those of [`read_ply`].
pub fn read_ply_soup(path: impl AsRef<Path>) -> Result<MeshSoup> {
    let path = path.as_ref();
    let ply = parse_ply(path)?;
    let positions = read_vertices(path, &ply)?;
    let fmt = |r: String| GeomError::format(path, r);
    let faces_el = ply
        .payload
        .get("face")
        .filter(|f| !f.is_empty())
        .ok_or_else(|| fmt("PLY has no faces (no `face` element, or it is empty)".into()))?;
    let mut faces = Vec::with_capacity(faces_el.len());
    let has_uv = faces_el.first().is_some_and(|f| f.contains_key("texcoord"));
    let mut uvs = Vec::with_capacity(if has_uv { faces_el.len() } else { 0 });
    for (fi, face) in faces_el.iter().enumerate() {
        let list = face
            .get("vertex_indices")
            .or_else(|| face.get("vertex_index"))
            .ok_or_else(|| fmt(format!("face {fi} has no `vertex_indices` list")))?;
        let idx = int_list(list).ok_or_else(|| {
            fmt(format!(
                "face {fi}: `vertex_indices` is not a list of integers"
            ))
        })?;
        if idx.len() != 3 {
            return Err(fmt(format!(
                "face {fi} has {} vertices; only triangles are supported \
                 (triangulate the mesh first)",
                idx.len()
            )));
        }
        let mut tri = [0u32; 3];
        for (k, &i) in idx.iter().enumerate() {
            tri[k] = u32::try_from(i).map_err(|_| {
                let what = if i < 0 {
                    "a negative"
                } else {
                    "an out-of-range"
                };
                fmt(format!("face {fi} has {what} vertex index {i}"))
            })?;
        }
        faces.push(tri);
        if has_uv {
            let t = face
                .get("texcoord")
                .and_then(float_list)
                .ok_or_else(|| fmt(format!("face {fi}: `texcoord` is not a list of floats")))?;
            if t.len() != 6 {
                return Err(fmt(format!(
                    "face {fi}: `texcoord` has {} values, expected 6 (u v per corner)",
                    t.len()
                )));
            }
            uvs.push([
                Vec2::new(t[0], t[1]),
                Vec2::new(t[2], t[3]),
                Vec2::new(t[4], t[5]),
            ]);
        }
    }
    Ok(MeshSoup {
        positions,
        faces,
        corner_uvs: has_uv.then_some(uvs),
    })
}

/// Read the `vertex` element of a PLY as a point set (faces optional and ignored);
/// normals from `nx ny nz` when all three are present.
pub fn read_ply_points(path: impl AsRef<Path>) -> Result<PointCloud> {
    let path = path.as_ref();
    let ply = parse_ply(path)?;
    let points = read_vertices(path, &ply)?;
    let verts = ply.payload.get("vertex").map_or(&[][..], |v| v.as_slice());
    let names = ["nx", "ny", "nz"];
    // Which properties exist is a header fact: every vertex has the same ones.
    let present = match verts.first() {
        Some(v) => names.iter().filter(|n| v.contains_key(**n)).count(),
        None => 0,
    };
    let normals = match present {
        0 => None,
        3 => Some(
            verts
                .iter()
                .enumerate()
                .map(|(i, v)| scalar_vec3(v, names).map_err(|r| vertex_err(path, i, r)))
                .collect::<Result<Vec<_>>>()?,
        ),
        _ => {
            return Err(GeomError::format(
                path,
                "vertex normals need all of nx, ny, nz; only some are present",
            ));
        }
    };
    PointCloud::new(points, normals).map_err(|e| e.in_file(path))
}

/// Write `mesh` as PLY in `encoding`: float `x y z`, `list uchar int vertex_indices`, and
/// with UVs `list uchar float texcoord` (6 per face). ASCII floats use Rust's shortest
/// round-trip formatting, so [`read_ply`] returns an equal mesh in every encoding. Atomic.
pub fn write_ply(path: impl AsRef<Path>, mesh: &TriMesh, encoding: PlyEncoding) -> Result<()> {
    let path = path.as_ref();
    let mut ply = Ply::<Element>::new();
    ply.header.encoding = encoding.into();
    ply.header.comments.push("hc-geom".into());
    let float = || PropertyType::Scalar(ScalarType::Float);
    add_element(
        &mut ply.header,
        "vertex",
        mesh.num_vertices(),
        &[("x", float()), ("y", float()), ("z", float())],
    );
    let mut face_props = vec![(
        "vertex_indices",
        PropertyType::List(ScalarType::UChar, ScalarType::Int),
    )];
    if mesh.corner_uvs().is_some() {
        face_props.push((
            "texcoord",
            PropertyType::List(ScalarType::UChar, ScalarType::Float),
        ));
    }
    add_element(&mut ply.header, "face", mesh.num_faces(), &face_props);

    ply.payload
        .insert("vertex".into(), vertex_elements(mesh.positions(), None));
    let mut faces = Vec::with_capacity(mesh.num_faces());
    for (fi, f) in mesh.faces().iter().enumerate() {
        let mut e = Element::new();
        let idx = f
            .iter()
            .map(|&i| i32::try_from(i))
            .collect::<std::result::Result<Vec<_>, _>>()
            .map_err(|_| GeomError::InvalidArgument(format!("face {fi}: index exceeds i32")))?;
        e.insert("vertex_indices".into(), Property::ListInt(idx));
        if let Some(uvs) = mesh.corner_uvs() {
            let t = uvs[fi].iter().flat_map(|uv| [uv.x, uv.y]).collect();
            e.insert("texcoord".into(), Property::ListFloat(t));
        }
        faces.push(e);
    }
    ply.payload.insert("face".into(), faces);
    write_ply_data(path, &mut ply)
}

/// Write a point set as binary little-endian PLY (`x y z`, and `nx ny nz` with normals).
/// Atomic.
pub fn write_ply_points(path: impl AsRef<Path>, cloud: &PointCloud) -> Result<()> {
    let path = path.as_ref();
    let mut ply = Ply::<Element>::new();
    ply.header.encoding = Encoding::BinaryLittleEndian;
    ply.header.comments.push("hc-geom point set".into());
    let float = || PropertyType::Scalar(ScalarType::Float);
    let mut props = vec![("x", float()), ("y", float()), ("z", float())];
    if cloud.normals.is_some() {
        props.extend([("nx", float()), ("ny", float()), ("nz", float())]);
    }
    add_element(&mut ply.header, "vertex", cloud.points.len(), &props);
    ply.payload.insert(
        "vertex".into(),
        vertex_elements(&cloud.points, cloud.normals.as_deref()),
    );
    write_ply_data(path, &mut ply)
}

fn add_element(header: &mut Header, name: &str, count: usize, props: &[(&str, PropertyType)]) {
    let mut el = ElementDef::new(name.into());
    el.count = count;
    for (p, t) in props {
        el.properties.add(PropertyDef::new((*p).into(), t.clone()));
    }
    header.elements.add(el);
}

fn vertex_elements(points: &[Vec3], normals: Option<&[Vec3]>) -> Vec<Element> {
    points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let mut e = Element::new();
            for (k, v) in ["x", "y", "z"].into_iter().zip(p.to_array()) {
                e.insert(k.into(), Property::Float(v));
            }
            if let Some(n) = normals.and_then(|n| n.get(i)) {
                for (k, v) in ["nx", "ny", "nz"].into_iter().zip(n.to_array()) {
                    e.insert(k.into(), Property::Float(v));
                }
            }
            e
        })
        .collect()
}

fn write_ply_data(path: &Path, ply: &mut Ply<Element>) -> Result<()> {
    let mut buf = Vec::new();
    Writer::<Element>::new()
        .write_ply(&mut buf, ply)
        .map_err(|e| GeomError::io(path, e))?;
    super::write_atomic(path, &buf)
}

/// Parse header and payload, rejecting headers the parser would spin on.
fn parse_ply(path: &Path) -> Result<Ply<Element>> {
    let file = std::fs::File::open(path).map_err(|e| GeomError::io(path, e))?;
    let file_len = file.metadata().map(|m| m.len()).unwrap_or(u64::MAX);
    let parser = Parser::<Element>::new();
    let mut reader = Reader::new(BufReader::new(file));
    let header = parser
        .read_header(&mut reader)
        .map_err(|e| GeomError::format(path, format!("bad PLY header: {e}")))?;
    for el in header.elements.values() {
        // An element without properties reads zero bytes per item: a corrupted count
        // would make the parser push billions of empty elements instead of hitting EOF.
        if el.count > 0 && el.properties.is_empty() {
            return Err(GeomError::format(
                path,
                format!(
                    "element `{}` has {} items but no properties",
                    el.name, el.count
                ),
            ));
        }
        // Every item takes at least one byte (binary) or two (ascii: a digit and a newline).
        if el.count as u64 > file_len {
            return Err(GeomError::format(
                path,
                format!(
                    "element `{}` claims {} items but the file has only {file_len} bytes",
                    el.name, el.count
                ),
            ));
        }
    }
    let payload = parser
        .read_payload(&mut reader, &header)
        .map_err(|e| GeomError::format(path, format!("bad or truncated PLY data: {e}")))?;
    Ok(Ply { header, payload })
}

fn vertex_err(path: &Path, i: usize, reason: String) -> GeomError {
    GeomError::format(path, format!("vertex {i}: {reason}"))
}

/// `x y z` of every vertex, `[V]`; error when there are none.
fn read_vertices(path: &Path, ply: &Ply<Element>) -> Result<Vec<Vec3>> {
    let verts = ply
        .payload
        .get("vertex")
        .filter(|v| !v.is_empty())
        .ok_or_else(|| {
            GeomError::format(
                path,
                "PLY has no vertices (no `vertex` element, or it is empty)",
            )
        })?;
    verts
        .iter()
        .enumerate()
        .map(|(i, v)| scalar_vec3(v, ["x", "y", "z"]).map_err(|r| vertex_err(path, i, r)))
        .collect()
}

fn scalar_vec3(e: &Element, names: [&str; 3]) -> std::result::Result<Vec3, String> {
    let mut out = [0.0f32; 3];
    for (slot, name) in out.iter_mut().zip(names) {
        *slot = e
            .get(name)
            .ok_or_else(|| format!("no `{name}` property"))?
            .to_f32_lossy()
            .ok_or_else(|| format!("`{name}` is a list, expected a number"))?;
    }
    Ok(Vec3::from_array(out))
}

/// An integer list widened to i64 (so negative values are reported, not wrapped).
fn int_list(p: &Property) -> Option<Vec<i64>> {
    Some(match p {
        Property::ListChar(v) => v.iter().map(|&x| x.into()).collect(),
        Property::ListUChar(v) => v.iter().map(|&x| x.into()).collect(),
        Property::ListShort(v) => v.iter().map(|&x| x.into()).collect(),
        Property::ListUShort(v) => v.iter().map(|&x| x.into()).collect(),
        Property::ListInt(v) => v.iter().map(|&x| x.into()).collect(),
        Property::ListUInt(v) => v.iter().map(|&x| x.into()).collect(),
        _ => return None,
    })
}

fn float_list(p: &Property) -> Option<Vec<f32>> {
    match p {
        Property::ListFloat(v) => Some(v.clone()),
        Property::ListDouble(v) => Some(v.iter().map(|&x| x as f32).collect()),
        _ => None,
    }
}
