//! Regions, skinning weights, joint regressor and landmarks of the procedural head.

use glam::{DMat4, DVec3, DVec4, Vec3};
use hc_geom::TriMesh;
use hc_geom::mesh::VertexRegions;
use hc_geom::spatial::MeshIndex;

use super::mesh::Grid;
use super::shape::{EYE_X, EYE_Y, IdentityKnobs, OFFSET, Y_BOTTOM, q2, skin_rho, smoothstep};
use crate::error::{OptimError, Result};

/// Height (local) below which skin is neck, at azimuth φ: under the chin at the front,
/// the nape at the back.
fn neck_line(phi: f64) -> f64 {
    -0.095 - 0.02 * phi.cos()
}

/// Forehead hairline height (local).
const HAIRLINE: f64 = 0.062;
/// Faces of the face chart and the face region: |φ| below this (65°).
const FACE_COS: f64 = 0.4226;

fn ear_q(y: f64, phi: f64) -> f64 {
    let k = [0.0; super::shape::NUM_IDENTITY];
    let z = super::shape::base_rho(y, phi, &k) * phi.cos();
    q2(z, y, -0.012, -0.014, 0.016, 0.03)
}

fn is_ear(y: f64, phi: f64) -> bool {
    phi.sin().abs() > 0.5 && ear_q(y, phi) < 1.25
}

/// The face region at local `(y, φ)`.
pub fn is_face(y: f64, phi: f64) -> bool {
    phi.cos() > FACE_COS && y < HAIRLINE && y >= neck_line(phi) && !is_ear(y, phi)
}

/// Named regions mirroring FLAME's masks. Every vertex is in exactly one of `scalp`,
/// `face`, `left_ear`, `right_ear`, `neck`, `left_eyeball`, `right_eyeball`; `boundary`
/// (the neck's bottom cap, where FLAME's mesh is open), `lips`, `mouth`, `nose`,
/// `forehead`, `eye_region` (with `left_`/`right_eye_region`), `inner_mouth` (the lips'
/// meeting line: the mouth is closed) and `backside` are subsets.
pub fn regions(grid: &Grid, rest: &[Vec3]) -> Result<VertexRegions> {
    let k = [0.0; super::shape::NUM_IDENTITY];
    let mut m: std::collections::BTreeMap<&str, Vec<u32>> = Default::default();
    for v in 0..grid.num_vertices() {
        let id = v as u32;
        let Some((y, phi)) = grid.skin_coords(v) else {
            let name = if v < grid.eye_start(1) {
                "left_eyeball"
            } else {
                "right_eyeball"
            };
            m.entry(name).or_default().push(id);
            continue;
        };
        let x = rest[v].x as f64 - OFFSET.x;
        let primary = if y < neck_line(phi) || v == grid.bottom_pole() as usize {
            "neck"
        } else if is_ear(y, phi) {
            if phi.sin() > 0.0 {
                "left_ear"
            } else {
                "right_ear"
            }
        } else if is_face(y, phi) {
            "face"
        } else {
            "scalp"
        };
        m.entry(primary).or_default().push(id);
        if primary == "neck" && y < Y_BOTTOM + 0.025 {
            m.entry("boundary").or_default().push(id);
        }
        if primary == "scalp" && phi.cos() < -0.7 && y < 0.02 {
            m.entry("backside").or_default().push(id);
        }
        if primary != "face" {
            continue;
        }
        let lips =
            q2(x, y, 0.0, -0.045, 0.026, 0.008) < 1.0 || q2(x, y, 0.0, -0.058, 0.022, 0.008) < 1.0;
        if lips {
            m.entry("lips").or_default().push(id);
        }
        if q2(x, y, 0.0, -0.0515, 0.026, 0.004) < 1.0 {
            m.entry("inner_mouth").or_default().push(id);
        }
        if q2(x, y, 0.0, -0.051, 0.036, 0.02) < 1.0 {
            m.entry("mouth").or_default().push(id);
        }
        if x.abs() < 0.022 && (-0.038..0.024).contains(&y) && skin_rho(y, phi, &k) > 0.0 {
            m.entry("nose").or_default().push(id);
        }
        if y > 0.04 {
            m.entry("forehead").or_default().push(id);
        }
        for (side, name) in [(1.0, "left_eye_region"), (-1.0, "right_eye_region")] {
            if q2(x, y, side * EYE_X, EYE_Y, 0.03, 0.022) < 1.0 {
                m.entry(name).or_default().push(id);
                m.entry("eye_region").or_default().push(id);
            }
        }
    }
    VertexRegions::new(
        m.into_iter().map(|(k, v)| (k.to_string(), v)),
        grid.num_vertices(),
    )
    .map_err(OptimError::from)
}

/// Joint positions (model coordinates) at rest, FLAME order: global (root, at the base of
/// the neck), neck, jaw (between the temporomandibular joints), left eye, right eye.
pub fn joint_positions(k: &IdentityKnobs) -> [DVec3; 5] {
    [
        DVec3::new(0.0, -0.16, -0.005) + OFFSET,
        DVec3::new(0.0, -0.09, -0.01) + OFFSET,
        DVec3::new(0.0, -0.02, -0.005) + OFFSET,
        super::shape::eyeball_centre(1.0, k),
        super::shape::eyeball_centre(-1.0, k),
    ]
}

/// Skinning weights `[V, 5]`, rows summing to one: the neck blends from the root (bottom)
/// to the neck joint; the lower face below the mouth line follows the jaw (only inside the
/// face region's azimuths, so scalp and ears stay fixed when the jaw opens); eyeballs
/// follow their eye joint rigidly.
pub fn skinning_weights(grid: &Grid) -> Vec<f64> {
    let mut w = Vec::with_capacity(5 * grid.num_vertices());
    for v in 0..grid.num_vertices() {
        let row = match grid.skin_coords(v) {
            None if v < grid.eye_start(1) => [0.0, 0.0, 0.0, 1.0, 0.0],
            None => [0.0, 0.0, 0.0, 0.0, 1.0],
            Some((y, phi)) => {
                let root = smoothstep(-0.12, -0.19, y);
                let jaw = smoothstep(-0.049, -0.056, y)
                    * smoothstep(-0.125, -0.105, y)
                    * smoothstep(FACE_COS, 0.7, phi.cos());
                let jaw = jaw.min(1.0 - root);
                [root, 1.0 - root - jaw, jaw, 0.0, 0.0]
            }
        };
        w.extend_from_slice(&row);
    }
    w
}

/// Minimum-norm affine weights `a` (`Σ a = 1`) with `Σ aᵢ pᵢ = target`: `a = Mᵀ(MMᵀ)⁻¹b`
/// with `M = [p; 1]` (4 × n) and `b = [target; 1]`. Needs points spanning 3-D.
fn affine_weights(points: &[DVec3], target: DVec3) -> Option<Vec<f64>> {
    let mut mmt = DMat4::ZERO;
    for p in points {
        let c = DVec4::new(p.x, p.y, p.z, 1.0);
        mmt += DMat4::from_cols(c * c.x, c * c.y, c * c.z, c * c.w);
    }
    if mmt.determinant().abs() < 1e-30 {
        return None;
    }
    let y = mmt.inverse() * DVec4::new(target.x, target.y, target.z, 1.0);
    Some(
        points
            .iter()
            .map(|p| DVec4::new(p.x, p.y, p.z, 1.0).dot(y))
            .collect(),
    )
}

/// Joint regressor `[5, V]`: global, neck and jaw are minimum-norm affine combinations of
/// the two skin rings nearest their height (so they reproduce the rest joints exactly and
/// move with the surrounding skin under identity changes); each eye is the mean of its
/// eyeball's vertices (the sphere's centre).
pub fn joint_regressor(grid: &Grid, rest: &[DVec3], joints: &[DVec3; 5]) -> Result<Vec<f64>> {
    let nv = grid.num_vertices();
    let mut reg = vec![0.0; 5 * nv];
    for (j, joint) in joints.iter().enumerate().take(3) {
        let y = joint.y - OFFSET.y;
        let mut order: Vec<usize> = (0..grid.rings()).collect();
        order.sort_by(|&a, &b| (grid.ys[a] - y).abs().total_cmp(&(grid.ys[b] - y).abs()));
        let ids: Vec<usize> = order[..2]
            .iter()
            .flat_map(|&i| (0..grid.segments()).map(move |s| (i, s)))
            .map(|(i, s)| grid.at(i, s) as usize)
            .collect();
        let pts: Vec<DVec3> = ids.iter().map(|&v| rest[v]).collect();
        let a = affine_weights(&pts, *joint).ok_or_else(|| {
            OptimError::InvalidArgument(format!("joint {j}: rings too degenerate to regress it"))
        })?;
        for (&v, w) in ids.iter().zip(a) {
            reg[j * nv + v] = w;
        }
    }
    for e in 0..2 {
        let n = grid.eye_dirs.len();
        for v in grid.eye_start(e)..grid.eye_start(e) + n {
            reg[(3 + e) * nv + v] = 1.0 / n as f64;
        }
    }
    Ok(reg)
}

/// Where a landmark is specified: at frontal x or at an azimuth, at a local height.
#[derive(Clone, Copy)]
enum Spot {
    Frontal(f64, f64),
    Azimuth(f64, f64),
}

/// The 68 landmarks in the iBUG-300W order FLAME uses (jaw 0–16, brows 17–26, nose
/// 27–35, eyes 36–47, outer lips 48–59, inner lips 60–67); the subject's right is x < 0.
fn landmark_spots() -> Vec<Spot> {
    let mut s = Vec::with_capacity(68);
    for i in 0..17 {
        let t = -1.0 + 2.0 * i as f64 / 16.0;
        s.push(Spot::Azimuth(1.35 * t, -0.02 - 0.072 * (1.0 - t * t)));
    }
    for side in [-1.0, 1.0] {
        for i in 0..5 {
            // Right brow outer → inner, left brow inner → outer.
            let t = if side < 0.0 { i as f64 } else { 4.0 - i as f64 } / 4.0;
            let x = side * (0.056 - 0.044 * t);
            s.push(Spot::Frontal(
                x,
                0.03 + 0.006 * (1.0 - (2.0 * t - 1.0).powi(2)),
            ));
        }
    }
    for y in [0.02, 0.005, -0.01, -0.024] {
        s.push(Spot::Frontal(0.0, y));
    }
    for x in [-0.014, -0.007, 0.0, 0.007, 0.014] {
        s.push(Spot::Frontal(x, if x == 0.0 { -0.036 } else { -0.034 }));
    }
    for side in [-1.0, 1.0] {
        let c = side * EYE_X;
        let (outer, inner) = (c + side * 0.013, c - side * 0.013);
        let lid = |dx: f64, dy: f64| Spot::Frontal(c + dx, EYE_Y + dy);
        if side < 0.0 {
            s.extend([
                Spot::Frontal(outer, EYE_Y),
                lid(-0.0045, 0.004),
                lid(0.0045, 0.004),
                Spot::Frontal(inner, EYE_Y),
                lid(0.0045, -0.004),
                lid(-0.0045, -0.004),
            ]);
        } else {
            s.extend([
                Spot::Frontal(inner, EYE_Y),
                lid(-0.0045, 0.004),
                lid(0.0045, 0.004),
                Spot::Frontal(outer, EYE_Y),
                lid(0.0045, -0.004),
                lid(-0.0045, -0.004),
            ]);
        }
    }
    // Outer lips: right corner, upper lip to the left corner, lower lip back.
    s.push(Spot::Frontal(-0.025, -0.051));
    for (x, y) in [
        (-0.016, -0.047),
        (-0.007, -0.044),
        (0.0, -0.045),
        (0.007, -0.044),
        (0.016, -0.047),
    ] {
        s.push(Spot::Frontal(x, y));
    }
    s.push(Spot::Frontal(0.025, -0.051));
    for (x, y) in [
        (0.016, -0.058),
        (0.007, -0.061),
        (0.0, -0.062),
        (-0.007, -0.061),
        (-0.016, -0.058),
    ] {
        s.push(Spot::Frontal(x, y));
    }
    // Inner lips.
    s.push(Spot::Frontal(-0.02, -0.0515));
    for x in [-0.008, 0.0, 0.008] {
        s.push(Spot::Frontal(x, -0.05));
    }
    s.push(Spot::Frontal(0.02, -0.0515));
    for x in [0.008, 0.0, -0.008] {
        s.push(Spot::Frontal(x, -0.053));
    }
    s
}

/// The landmarks as `(face, barycentrics)` on the skin of `mesh` (the first
/// `skin_faces` faces): a horizontal ray from the vertical axis at the landmark's height
/// towards its azimuth meets the cylindrical-graph skin exactly once.
pub fn landmarks(mesh: &TriMesh, skin_faces: usize) -> Result<(Vec<u32>, Vec<[f64; 3]>)> {
    let k = [0.0; super::shape::NUM_IDENTITY];
    let skin = TriMesh::new(
        mesh.positions().to_vec(),
        mesh.faces()[..skin_faces].to_vec(),
        None,
    )?;
    let index = MeshIndex::build(&skin)?;
    let mut faces = Vec::new();
    let mut bary = Vec::new();
    for (l, spot) in landmark_spots().into_iter().enumerate() {
        let (phi, y) = match spot {
            Spot::Frontal(x, y) => (super::shape::azimuth_of_frontal_x(x, y, &k), y),
            Spot::Azimuth(phi, y) => (phi, y),
        };
        let origin = (DVec3::new(0.0, y, 0.0) + OFFSET).as_vec3();
        let dir = Vec3::new(phi.sin() as f32, 0.0, phi.cos() as f32);
        let hit = index.raycast(origin, dir, 1.0).ok_or_else(|| {
            OptimError::InvalidArgument(format!("landmark {l}: its ray misses the skin"))
        })?;
        faces.push(hit.face);
        bary.push(hit.bary.map(f64::from));
    }
    Ok((faces, bary))
}
