//! Sampling the analytic skin ([`super::shape`]) on a ring grid, the eyeballs, and the
//! custom UV layout (face chart on the left half, scalp chart on the right half).

use glam::{DVec3, Vec2, Vec3};
use hc_geom::mesh::primitives::icosphere;

use super::shape::{
    EYEBALL_RADIUS, IdentityKnobs, OFFSET, Y_BOTTOM, Y_TOP, eyeball_centre, skin_point, skin_rho,
    warp_y,
};

/// Ring heights (local, top to bottom) and segment azimuths of the skin grid.
#[derive(Clone, Debug)]
pub struct Grid {
    pub ys: Vec<f64>,
    pub phis: Vec<f64>,
    /// Unit directions of one eyeball's icosphere vertices, and its faces.
    pub eye_dirs: Vec<DVec3>,
    pub eye_faces: Vec<[u32; 3]>,
}

/// Azimuth warp `φ = t − α sin t`: segments are `1 − α` times as wide on the face (t = 0)
/// as uniform, `1 + α` times at the back.
const AZIMUTH_WARP: f64 = 0.45;

impl Grid {
    /// `rings` heights at equal arc length along the mean of the front, side and back
    /// profiles of the zero-identity skin, and `segments` warped azimuths (φ = 0, the face
    /// midline, and φ = −π are among them; mirror-symmetric).
    pub fn new(rings: usize, segments: usize, eyeball_level: u32) -> Grid {
        let k = [0.0; super::shape::NUM_IDENTITY];
        let n = 4000;
        let profile_phis = [0.0, std::f64::consts::FRAC_PI_2, std::f64::consts::PI, -1.0];
        let mut cum = vec![0.0f64; n + 1];
        let y_at = |i: usize| Y_TOP - (Y_TOP - Y_BOTTOM) * i as f64 / n as f64;
        let mut prev: Vec<(f64, f64)> = profile_phis
            .iter()
            .map(|&p| (y_at(0), skin_rho(y_at(0), p, &k)))
            .collect();
        for i in 1..=n {
            let y = y_at(i);
            let mut len = 0.0;
            for (q, &p) in prev.iter_mut().zip(&profile_phis) {
                let r = skin_rho(y, p, &k);
                len += ((y - q.0).powi(2) + (r - q.1).powi(2)).sqrt();
                *q = (y, r);
            }
            cum[i] = cum[i - 1] + len / profile_phis.len() as f64;
        }
        let total = cum[n];
        let mut ys = Vec::with_capacity(rings);
        let mut i = 0;
        for r in 1..=rings {
            let target = total * r as f64 / (rings + 1) as f64;
            while cum[i + 1] < target {
                i += 1;
            }
            let f = (target - cum[i]) / (cum[i + 1] - cum[i]).max(f64::MIN_POSITIVE);
            ys.push(y_at(i) + f * (y_at(i + 1) - y_at(i)));
        }
        let phis = (0..segments)
            .map(|j| {
                let t = -std::f64::consts::PI + std::f64::consts::TAU * j as f64 / segments as f64;
                t - AZIMUTH_WARP * t.sin()
            })
            .collect();
        let sphere = icosphere(eyeball_level);
        Grid {
            ys,
            phis,
            eye_dirs: sphere.positions().iter().map(|p| p.as_dvec3()).collect(),
            eye_faces: sphere.faces().to_vec(),
        }
    }

    pub fn rings(&self) -> usize {
        self.ys.len()
    }

    pub fn segments(&self) -> usize {
        self.phis.len()
    }

    /// Skin vertices: two poles and `rings × segments`.
    pub fn num_skin(&self) -> usize {
        2 + self.rings() * self.segments()
    }

    /// Index of ring `i`, segment `j` (wrapping in `j`).
    pub fn at(&self, i: usize, j: usize) -> u32 {
        (1 + i * self.segments() + j % self.segments()) as u32
    }

    pub fn top_pole(&self) -> u32 {
        0
    }

    pub fn bottom_pole(&self) -> u32 {
        (self.num_skin() - 1) as u32
    }

    /// First vertex of eyeball `e` (0 left, 1 right).
    pub fn eye_start(&self, e: usize) -> usize {
        self.num_skin() + e * self.eye_dirs.len()
    }

    pub fn num_vertices(&self) -> usize {
        self.num_skin() + 2 * self.eye_dirs.len()
    }

    /// Local `(y, φ)` of skin vertex `v` (`φ = 0` at the poles), `None` for eyeballs.
    pub fn skin_coords(&self, v: usize) -> Option<(f64, f64)> {
        let s = self.segments();
        match v {
            0 => Some((Y_TOP, 0.0)),
            v if v + 1 == self.num_skin() => Some((Y_BOTTOM, 0.0)),
            v if v < self.num_skin() => Some((self.ys[(v - 1) / s], self.phis[(v - 1) % s])),
            _ => None,
        }
    }

    /// Vertex positions (model coordinates) for identity knobs `k`, `[V]`.
    pub fn positions(&self, k: &IdentityKnobs) -> Vec<DVec3> {
        let mut p = Vec::with_capacity(self.num_vertices());
        p.push(DVec3::new(0.0, warp_y(Y_TOP, k), 0.0) + OFFSET);
        for &y in &self.ys {
            for &phi in &self.phis {
                p.push(skin_point(y, phi, k));
            }
        }
        p.push(DVec3::new(0.0, Y_BOTTOM, 0.0) + OFFSET);
        for side in [1.0, -1.0] {
            let c = eyeball_centre(side, k);
            p.extend(self.eye_dirs.iter().map(|d| c + *d * EYEBALL_RADIUS));
        }
        p
    }

    /// Faces: skin (outward, counter-clockwise seen from outside), then left and right
    /// eyeball. The first [`Grid::num_skin_faces`] faces are the skin.
    pub fn faces(&self) -> Vec<[u32; 3]> {
        let (r, s) = (self.rings(), self.segments());
        let mut f = Vec::with_capacity(2 * r * s + 2 * self.eye_faces.len());
        for j in 0..s {
            f.push([self.top_pole(), self.at(0, j), self.at(0, j + 1)]);
        }
        for i in 0..r - 1 {
            for j in 0..s {
                let (a, b) = (self.at(i, j), self.at(i, j + 1));
                let (c, d) = (self.at(i + 1, j + 1), self.at(i + 1, j));
                f.push([a, d, c]);
                f.push([a, c, b]);
            }
        }
        for j in 0..s {
            f.push([self.at(r - 1, j), self.bottom_pole(), self.at(r - 1, j + 1)]);
        }
        for e in 0..2 {
            let o = self.eye_start(e) as u32;
            f.extend(self.eye_faces.iter().map(|t| t.map(|i| i + o)));
        }
        f
    }

    /// Number of skin faces (they come first).
    pub fn num_skin_faces(&self) -> usize {
        2 * self.rings() * self.segments()
    }
}

/// Half-angle (radians) of the face chart around the front.
pub const FACE_CHART_AZIMUTH: f64 = 1.5;
/// Centre of the scalp chart's directions (local).
const SCALP_CHART_CENTRE: DVec3 = DVec3::new(0.0, -0.02, 0.0);

/// Face chart: a cylindrical map of `(y, φ)` into the left half (u ∈ [0.02, 0.48]).
fn face_uv(y: f64, phi: f64) -> Vec2 {
    Vec2::new(
        (0.25 + 0.23 * phi / FACE_CHART_AZIMUTH) as f32,
        (0.5 + 0.23 * (y + 0.025) / 0.1) as f32,
    )
}

/// Scalp chart: the (mirrored) azimuthal-equidistant map, about the back (−z), of the direction from
/// an interior centre, into a disk of radius 0.245 around (0.75, 0.5). Singular only at
/// the front (+z), which lies in the face chart.
fn scalp_uv(p_local: DVec3) -> Vec2 {
    let d = (p_local - SCALP_CHART_CENTRE).normalize_or_zero();
    let alpha = (-d.z).clamp(-1.0, 1.0).acos();
    let beta = d.y.atan2(d.x);
    let r = (0.235 * alpha / 2.7).min(0.245);
    // Mirrored in u so that outward (counter-clockwise) faces stay counter-clockwise in UV,
    // as in the face chart.
    Vec2::new(
        (0.75 - r * beta.cos()) as f32,
        (0.5 + r * beta.sin()) as f32,
    )
}

/// Eyeball charts: front and back hemispheres in four disks of radius 0.05 at the corners
/// of the left half.
fn eye_uv(dir: DVec3, eye: usize, front: bool) -> Vec2 {
    let (axis, v0) = if front { (1.0, 0.06) } else { (-1.0, 0.94) };
    let u0 = if eye == 0 { 0.06 } else { 0.44 };
    let alpha = (axis * dir.z).clamp(-1.0, 1.0).acos();
    let beta = dir.y.atan2(dir.x);
    let r = 0.05 * alpha / 1.8;
    Vec2::new((u0 + r * beta.cos()) as f32, (v0 + r * beta.sin()) as f32)
}

/// Face-corner UVs `[F][3]` of `faces` (from [`Grid::faces`]) for rest positions
/// `positions`: a skin face goes to the face chart when at least two of its corners are
/// in `face_region` (and none is a pole), otherwise to the scalp chart; eyeball faces go
/// to their hemisphere's disk. No face straddles u = 0.5.
pub fn corner_uvs(
    grid: &Grid,
    faces: &[[u32; 3]],
    positions: &[Vec3],
    face_region: &[bool],
) -> Vec<[Vec2; 3]> {
    let n_skin = grid.num_skin();
    faces
        .iter()
        .map(|f| {
            let v0 = f[0] as usize;
            if v0 >= n_skin {
                let eye = usize::from(v0 >= grid.eye_start(1));
                let start = grid.eye_start(eye);
                let dirs = f.map(|v| grid.eye_dirs[v as usize - start]);
                let front = (dirs[0] + dirs[1] + dirs[2]).z >= 0.0;
                return dirs.map(|d| eye_uv(d, eye, front));
            }
            let has_pole = f
                .iter()
                .any(|&v| v == grid.top_pole() || v == grid.bottom_pole());
            let in_face = f.iter().filter(|&&v| face_region[v as usize]).count();
            if !has_pole && in_face >= 2 {
                return f.map(|v| {
                    let (y, p) = grid.skin_coords(v as usize).unwrap_or((0.0, 0.0));
                    face_uv(y, p)
                });
            }
            f.map(|v| scalp_uv(positions[v as usize].as_dvec3() - OFFSET))
        })
        .collect()
}
