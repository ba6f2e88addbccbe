//! Face-corner UV layouts, seams, and the seam-split UV mesh used for rasterisation.
//!
//! A layout gives every corner of every face its own UV (the paper's `U_F`, `[F, 3, 2]`).
//! A vertex is on a *seam* when its corners carry different UVs; it then has no single
//! vertex UV ([`vertex_uvs`] says `None`), and rasterisation duplicates it, one copy per
//! distinct UV ([`split_seams`]), so each UV island is a mesh of its own.

use std::path::Path;

use glam::Vec2;

use crate::error::{GeomError, Result};
use crate::io::{read_npy_f64, read_obj};

/// Two corner UVs closer than this (in UV units, max-norm) are the same UV. The FLAME files
/// store seam copies bit-identical, so a tight tolerance separates seams cleanly; the
/// official code's 0.1 is far looser and is only needed for its vertex-UV guessing.
pub const SEAM_TOLERANCE: f32 = 1e-5;

/// A face-corner layout, `[F][3]` UVs, and which faces are rasterised (`false` for faces
/// excluded because they would straddle a seam, see [`crate::uv::transfer_layout`]).
#[derive(Clone, Debug, PartialEq)]
pub struct UvLayout {
    corner_uvs: Vec<[Vec2; 3]>,
    rasterised: Vec<bool>,
}

impl UvLayout {
    /// A layout from `[F][3]` corner UVs, all faces rasterised. Non-finite UVs are an error.
    pub fn new(corner_uvs: Vec<[Vec2; 3]>) -> Result<UvLayout> {
        if let Some(f) = corner_uvs
            .iter()
            .position(|c| c.iter().any(|uv| !uv.is_finite()))
        {
            return Err(GeomError::InvalidArgument(format!(
                "face {f} has a non-finite UV"
            )));
        }
        let rasterised = vec![true; corner_uvs.len()];
        Ok(UvLayout {
            corner_uvs,
            rasterised,
        })
    }

    /// The mesh's own face-corner UVs; an error when it has none.
    pub fn from_mesh(mesh: &crate::TriMesh) -> Result<UvLayout> {
        match mesh.corner_uvs() {
            Some(uvs) => UvLayout::new(uvs.to_vec()),
            None => Err(GeomError::InvalidArgument(
                "the mesh has no face-corner UVs (an OBJ with `vt` has them)".into(),
            )),
        }
    }

    /// The same layout with `[F]` rasterisation flags (`false` = excluded).
    pub fn with_rasterised(mut self, rasterised: Vec<bool>) -> Result<UvLayout> {
        if rasterised.len() != self.corner_uvs.len() {
            return Err(GeomError::ShapeMismatch(format!(
                "{} rasterisation flags for {} faces",
                rasterised.len(),
                self.corner_uvs.len()
            )));
        }
        self.rasterised = rasterised;
        Ok(self)
    }

    /// `[F][3]` corner UVs.
    pub fn corner_uvs(&self) -> &[[Vec2; 3]] {
        &self.corner_uvs
    }

    /// `[F]` whether each face is rasterised.
    pub fn rasterised(&self) -> &[bool] {
        &self.rasterised
    }

    /// Number of faces `F`.
    pub fn num_faces(&self) -> usize {
        self.corner_uvs.len()
    }

    /// Number of faces excluded from rasterisation.
    pub fn num_excluded(&self) -> usize {
        self.rasterised.iter().filter(|r| !**r).count()
    }

    /// Check that the layout fits `faces` (`[F][3]`, indices `< num_vertices`).
    pub fn check_topology(&self, num_vertices: usize, faces: &[[u32; 3]]) -> Result<()> {
        if faces.len() != self.corner_uvs.len() {
            return Err(GeomError::ShapeMismatch(format!(
                "the layout has {} faces but the mesh has {}",
                self.corner_uvs.len(),
                faces.len()
            )));
        }
        if let Some(f) = faces
            .iter()
            .position(|f| f.iter().any(|&v| v as usize >= num_vertices))
        {
            return Err(GeomError::ShapeMismatch(format!(
                "face {f} references a vertex >= {num_vertices}"
            )));
        }
        Ok(())
    }
}

fn same_uv(a: Vec2, b: Vec2, tol: f32) -> bool {
    (a - b).abs().max_element() <= tol
}

/// The distinct UVs of every vertex, in order of first appearance over the faces
/// (`[V]` lists; empty for vertices in no face). UVs within `tol` are one.
pub fn vertex_corner_uvs(
    num_vertices: usize,
    faces: &[[u32; 3]],
    layout: &UvLayout,
    tol: f32,
) -> Result<Vec<Vec<Vec2>>> {
    layout.check_topology(num_vertices, faces)?;
    let mut out: Vec<Vec<Vec2>> = vec![Vec::new(); num_vertices];
    for (f, c) in faces.iter().zip(layout.corner_uvs()) {
        for k in 0..3 {
            let list = &mut out[f[k] as usize];
            if !list.iter().any(|&u| same_uv(u, c[k], tol)) {
                list.push(c[k]);
            }
        }
    }
    Ok(out)
}

/// `[V]` flags: the vertex's corners carry more than one distinct UV (it lies on a seam).
pub fn seam_vertices(
    num_vertices: usize,
    faces: &[[u32; 3]],
    layout: &UvLayout,
    tol: f32,
) -> Result<Vec<bool>> {
    Ok(vertex_corner_uvs(num_vertices, faces, layout, tol)?
        .iter()
        .map(|l| l.len() > 1)
        .collect())
}

/// `[V]` vertex UVs where they are unambiguous: `Some(uv)` when all the vertex's corners
/// agree, `None` on seams and for vertices in no face. Never collapses a seam silently.
pub fn vertex_uvs(
    num_vertices: usize,
    faces: &[[u32; 3]],
    layout: &UvLayout,
    tol: f32,
) -> Result<Vec<Option<Vec2>>> {
    Ok(vertex_corner_uvs(num_vertices, faces, layout, tol)?
        .into_iter()
        .map(|l| if l.len() == 1 { Some(l[0]) } else { None })
        .collect())
}

/// A mesh in UV space with seam vertices duplicated: `[V']` UVs, `[F']` faces over them
/// (the rasterised faces only), and where each copy and face came from.
#[derive(Clone, Debug, PartialEq)]
pub struct UvMesh {
    /// `[V']` one UV per vertex copy.
    pub uvs: Vec<Vec2>,
    /// `[F']` faces over the copies, same corner order as the source faces.
    pub faces: Vec<[u32; 3]>,
    /// `[V']` the source vertex of each copy.
    pub source_vertex: Vec<u32>,
    /// `[F']` the source face of each face.
    pub source_face: Vec<u32>,
}

/// Duplicate every seam vertex once per distinct UV among the rasterised faces, so that
/// each UV island becomes its own mesh with per-vertex UVs (what a rasteriser needs).
/// Faces with `layout.rasterised() == false` are left out.
pub fn split_seams(
    num_vertices: usize,
    faces: &[[u32; 3]],
    layout: &UvLayout,
    tol: f32,
) -> Result<UvMesh> {
    layout.check_topology(num_vertices, faces)?;
    // copies[v] = (uv, copy index) for each distinct UV of v seen so far.
    let mut copies: Vec<Vec<(Vec2, u32)>> = vec![Vec::new(); num_vertices];
    let mut mesh = UvMesh {
        uvs: Vec::new(),
        faces: Vec::new(),
        source_vertex: Vec::new(),
        source_face: Vec::new(),
    };
    for (fi, (f, c)) in faces.iter().zip(layout.corner_uvs()).enumerate() {
        if !layout.rasterised()[fi] {
            continue;
        }
        let mut out = [0u32; 3];
        for k in 0..3 {
            let list = &mut copies[f[k] as usize];
            out[k] = match list.iter().find(|(u, _)| same_uv(*u, c[k], tol)) {
                Some(&(_, i)) => i,
                None => {
                    let i = mesh.uvs.len() as u32;
                    mesh.uvs.push(c[k]);
                    mesh.source_vertex.push(f[k]);
                    list.push((c[k], i));
                    i
                }
            };
        }
        mesh.faces.push(out);
        mesh.source_face.push(fi as u32);
    }
    Ok(mesh)
}

/// `[V']` island of every vertex copy of a seam-split mesh: the connected components of
/// its faces, numbered `0..` in order of their lowest copy index.
pub fn uv_islands(mesh: &UvMesh) -> Vec<u32> {
    fn find(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            parent[x as usize] = parent[parent[x as usize] as usize];
            x = parent[x as usize];
        }
        x
    }
    let mut parent: Vec<u32> = (0..mesh.uvs.len() as u32).collect();
    for f in &mesh.faces {
        for k in 1..3 {
            let (a, b) = (find(&mut parent, f[0]), find(&mut parent, f[k]));
            parent[a.max(b) as usize] = a.min(b);
        }
    }
    let mut label = vec![u32::MAX; parent.len()];
    let mut next = 0;
    (0..parent.len() as u32)
        .map(|v| {
            let r = find(&mut parent, v) as usize;
            if label[r] == u32::MAX {
                label[r] = next;
                next += 1;
            }
            label[r]
        })
        .collect()
}

/// Read a face-corner layout stored as a float `.npy` of shape `[F, 3, 2]` (the standard
/// FLAME layout, `flame_triangle_uvs.npy`).
pub fn read_layout_npy(path: impl AsRef<Path>) -> Result<UvLayout> {
    let path = path.as_ref();
    let a = read_npy_f64(path)?;
    let shape = a.shape().to_vec();
    if shape.len() != 3 || shape[1] != 3 || shape[2] != 2 {
        return Err(GeomError::format(
            path,
            format!("face-corner UVs must have shape [F, 3, 2], found {shape:?}"),
        ));
    }
    let flat: Vec<f64> = a.iter().copied().collect();
    let uvs = flat
        .chunks_exact(6)
        .map(|c| {
            [
                Vec2::new(c[0] as f32, c[1] as f32),
                Vec2::new(c[2] as f32, c[3] as f32),
                Vec2::new(c[4] as f32, c[5] as f32),
            ]
        })
        .collect();
    UvLayout::new(uvs).map_err(|e| e.in_file(path))
}

/// Read the face-corner UVs (`vt`) of an OBJ (e.g. the HeadCraft custom layout,
/// `flame_uv_mod.obj`) with the faces they belong to.
pub fn read_layout_obj(path: impl AsRef<Path>) -> Result<(UvLayout, Vec<[u32; 3]>)> {
    let path = path.as_ref();
    let mesh = read_obj(path)?;
    let layout = UvLayout::from_mesh(&mesh).map_err(|e| e.in_file(path))?;
    let (_, faces, _) = mesh.into_parts();
    Ok((layout, faces))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two triangles sharing edge 1–2, the second with a different UV at vertex 2.
    fn pair() -> (Vec<[u32; 3]>, UvLayout) {
        let faces = vec![[0, 1, 2], [2, 1, 3]];
        let uv = |x, y| Vec2::new(x, y);
        let layout = UvLayout::new(vec![
            [uv(0.0, 0.0), uv(0.5, 0.0), uv(0.0, 0.5)],
            [uv(0.9, 0.9), uv(0.5, 0.0), uv(0.5, 0.5)],
        ])
        .unwrap();
        (faces, layout)
    }

    #[test]
    fn seams_vertex_uvs_and_split() {
        let (faces, layout) = pair();
        let seams = seam_vertices(4, &faces, &layout, SEAM_TOLERANCE).unwrap();
        assert_eq!(seams, vec![false, false, true, false]);
        let vuv = vertex_uvs(4, &faces, &layout, SEAM_TOLERANCE).unwrap();
        assert_eq!(vuv[1], Some(Vec2::new(0.5, 0.0)));
        assert_eq!(vuv[2], None);
        let split = split_seams(4, &faces, &layout, SEAM_TOLERANCE).unwrap();
        assert_eq!(split.uvs.len(), 5, "vertex 2 gets two copies");
        assert_eq!(split.source_vertex, vec![0, 1, 2, 2, 3]);
        assert_eq!(split.faces, vec![[0, 1, 2], [3, 1, 4]]);
        for (f, sf) in split.faces.iter().zip(&split.source_face) {
            for k in 0..3 {
                assert_eq!(
                    split.uvs[f[k] as usize],
                    layout.corner_uvs()[*sf as usize][k]
                );
            }
        }
    }

    #[test]
    fn excluded_faces_are_not_split_and_topology_is_checked() {
        let (faces, layout) = pair();
        let layout = layout.with_rasterised(vec![true, false]).unwrap();
        let split = split_seams(4, &faces, &layout, SEAM_TOLERANCE).unwrap();
        assert_eq!(split.faces.len(), 1);
        assert_eq!(split.uvs.len(), 3);
        assert!(split_seams(4, &faces[..1], &layout, SEAM_TOLERANCE).is_err());
        assert!(split_seams(3, &faces, &layout, SEAM_TOLERANCE).is_err());
        assert!(UvLayout::new(vec![[Vec2::NAN; 3]]).is_err());
    }
}
