//! FLAME-named vertex regions on the ICT template, so every mask and `--regions` option
//! written for FLAME works unchanged.
//!
//! Every vertex is in exactly one of `scalp`, `face`, `left_ear`, `right_ear`, `neck`,
//! `left_eyeball`, `right_eyeball`, `inner_mouth`. They come from ICT's own partition
//! where it has one and from the 68 landmarks where it does not:
//!
//! - `M_BackHead` is several UV islands: scalp, back of the neck, the mouth bag, two eye
//!   sockets and two ear canals. An island below the chin is neck; one beside the jaw
//!   contour's ends is an ear canal; one near the mouth or an eye is that part's inside.
//! - Eye sockets join their eyeball and the mouth bag joins the gums and teeth (frozen
//!   in registration, as HeadCraft freezes FLAME's eyeballs); vertices they share with
//!   the face (eyelid and lip rims) stay in the face.
//! - `M_Face` reaches over the front of the scalp: above the hairline (a forehead's
//!   height over the brows, and at the temples above and behind the eyes) it is scalp.
//! - Ears are the `M_Face` vertices around each ear canal that stand out from the side of
//!   the head; the neck's front is the `M_Face` skin below the jaw line (chin → jaw angle,
//!   landmarks 8 and 4/12).
//! - Subsets as FLAME's masks: `boundary` (the neck's open rim: vertices on a boundary
//!   edge of the skin),
//!   `backside`, `lips`, `mouth`, `nose`, `forehead`, `eye_region` with
//!   `left_`/`right_eye_region`, and `face_without_lips`, `face_without_mouth`,
//!   `face_free_parts` (face minus eyes, nose and mouth).
//!
//! Lengths are in the template's centimetres. Left is the subject's left (+x).

use std::collections::{BTreeMap, HashMap};

use glam::Vec3;
use hc_geom::mesh::VertexRegions;

use super::template::{IctPart, IctTemplate};
use crate::error::{OptimError, Result};

/// Ear: within this distance of the ear canal's centre…
const EAR_RADIUS_CM: f32 = 4.5;
/// …and this far out from the midline, as a fraction of the canal's |x|.
const EAR_MIN_X: f32 = 0.89;
/// Lips: within this distance of a lip landmark (48–67).
const LIPS_CM: f32 = 0.8;
/// Mouth: within this distance of a lip landmark.
const MOUTH_CM: f32 = 1.8;
/// Nose: within this distance of a nose landmark (27–35).
const NOSE_CM: f32 = 1.4;
/// Eye regions: within this distance of the eye's landmark centroid.
const EYE_REGION_CM: f32 = 2.4;
/// Hairline: this far above the highest brow landmark (a forehead's height)…
const HAIRLINE_ABOVE_BROW_CM: f32 = 5.0;
/// …and, at the temples, above the eyes and behind their outer corners.
const TEMPLE_ABOVE_EYES_CM: f32 = 1.5;
const TEMPLE_BEHIND_EYE_CORNER_CM: f32 = 3.0;
/// Forehead: this far above the highest brow landmark.
const FOREHEAD_ABOVE_CM: f32 = 0.8;

fn mean(points: impl Iterator<Item = Vec3>) -> Vec3 {
    let (sum, n) = points.fold((Vec3::ZERO, 0usize), |(s, n), p| (s + p, n + 1));
    sum / n.max(1) as f32
}

/// ICT's UV islands among the faces for which `keep` holds, as vertex lists.
fn uv_islands(template: &IctTemplate, keep: impl Fn(IctPart) -> bool) -> Vec<Vec<u32>> {
    let mut islands: BTreeMap<u32, Vec<u32>> = BTreeMap::new();
    for (f, tri) in template.mesh.faces().iter().enumerate() {
        if keep(template.face_part[f]) {
            islands
                .entry(template.face_island[f])
                .or_default()
                .extend_from_slice(tri);
        }
    }
    islands
        .into_values()
        .map(|mut v| {
            v.sort_unstable();
            v.dedup();
            v
        })
        .collect()
}

/// The regions of `template`, given its 68 landmark vertices (template indices).
pub fn regions(template: &IctTemplate, landmarks: &[u32]) -> Result<VertexRegions> {
    let mesh = &template.mesh;
    let p = mesh.positions();
    let nv = mesh.num_vertices();
    if landmarks.len() != 68 {
        return Err(OptimError::InvalidArgument(format!(
            "ICT regions need the 68 landmarks, got {}",
            landmarks.len()
        )));
    }
    let lm = |i: usize| p[landmarks[i] as usize];
    let centroid = |r: std::ops::Range<usize>| mean(r.map(lm));
    let (eye_right, eye_left) = (centroid(36..42), centroid(42..48));
    let mouth = centroid(48..68);
    let chin = lm(8);
    let jaw_x = lm(0).x.abs().max(lm(16).x.abs());

    // Which parts touch each vertex.
    let mut on_face = vec![false; nv];
    let mut part_of = vec![None::<IctPart>; nv];
    for (f, tri) in mesh.faces().iter().enumerate() {
        let part = template.face_part[f];
        for &v in tri {
            if part == IctPart::Face {
                on_face[v as usize] = true;
            }
            part_of[v as usize].get_or_insert(part);
        }
    }

    #[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Debug)]
    enum Primary {
        LeftEyeball,
        RightEyeball,
        InnerMouth,
        LeftEar,
        RightEar,
        Neck,
        Face,
        Scalp,
    }
    let mut primary: Vec<Option<Primary>> = vec![None; nv];
    let set = |v: u32, r: Primary, primary: &mut Vec<Option<Primary>>| {
        let slot = &mut primary[v as usize];
        if slot.is_none_or(|s| r < s) {
            *slot = Some(r);
        }
    };
    for v in 0..nv {
        match part_of[v] {
            Some(IctPart::LeftEye) => set(v as u32, Primary::LeftEyeball, &mut primary),
            Some(IctPart::RightEye) => set(v as u32, Primary::RightEyeball, &mut primary),
            Some(IctPart::InnerMouth) => set(v as u32, Primary::InnerMouth, &mut primary),
            _ => {}
        }
    }
    // The back of the head's islands.
    let mut canals: Vec<(f32, Vec3)> = Vec::new();
    for island in uv_islands(template, |part| part == IctPart::BackHead) {
        let c = mean(island.iter().map(|&v| p[v as usize]));
        let kind = if c.y < chin.y {
            Primary::Neck
        } else if c.x.abs() > 0.8 * jaw_x {
            canals.push((c.x, c));
            if c.x > 0.0 {
                Primary::LeftEar
            } else {
                Primary::RightEar
            }
        } else {
            let near = [
                (c.distance(mouth), Primary::InnerMouth),
                (c.distance(eye_left), Primary::LeftEyeball),
                (c.distance(eye_right), Primary::RightEyeball),
            ]
            .into_iter()
            .min_by(|a, b| a.0.total_cmp(&b.0));
            match near {
                Some((d, r)) if d < 7.0 => r,
                _ => Primary::Scalp,
            }
        };
        for &v in &island {
            // Rims shared with the face stay face (eyelids and lips move).
            let inside = matches!(
                kind,
                Primary::InnerMouth | Primary::LeftEyeball | Primary::RightEyeball
            );
            if !(inside && on_face[v as usize]) {
                set(v, kind, &mut primary);
            }
        }
    }
    // The face material: ears around the canals, neck below the jaw line, face.
    let (z4, y4) = (0.5 * (lm(4).z + lm(12).z), 0.5 * (lm(4).y + lm(12).y));
    // The hairline: above the forehead, and at the temples behind the eyes' outer corners.
    let brow_top = (17..27).map(|i| lm(i).y).fold(f32::MIN, f32::max);
    let temple_y = 0.5 * (eye_left.y + eye_right.y) + TEMPLE_ABOVE_EYES_CM;
    let temple_z = 0.5 * (lm(36).z + lm(45).z) - TEMPLE_BEHIND_EYE_CORNER_CM;
    let jaw_line = |z: f32| {
        if z >= z4 {
            chin.y + (z - chin.z) * (y4 - chin.y) / (z4 - chin.z).min(-1e-3)
        } else {
            y4
        }
    };
    for v in 0..nv {
        if !on_face[v] {
            continue;
        }
        let q = p[v];
        let ear = canals.iter().find(|(x, c)| {
            q.x * x.signum() > EAR_MIN_X * x.abs() && q.distance(*c) < EAR_RADIUS_CM
        });
        let hair = q.y > brow_top + HAIRLINE_ABOVE_BROW_CM || (q.y > temple_y && q.z < temple_z);
        let r = match ear {
            Some((x, _)) if *x > 0.0 => Primary::LeftEar,
            Some(_) => Primary::RightEar,
            None if q.y < jaw_line(q.z) => Primary::Neck,
            None if hair => Primary::Scalp,
            None => Primary::Face,
        };
        set(v as u32, r, &mut primary);
    }

    let name = |r: Primary| match r {
        Primary::LeftEyeball => "left_eyeball",
        Primary::RightEyeball => "right_eyeball",
        Primary::InnerMouth => "inner_mouth",
        Primary::LeftEar => "left_ear",
        Primary::RightEar => "right_ear",
        Primary::Neck => "neck",
        Primary::Face => "face",
        Primary::Scalp => "scalp",
    };
    let mut m: BTreeMap<&str, Vec<u32>> = BTreeMap::new();
    for (v, r) in primary.iter().enumerate() {
        let r = r.ok_or_else(|| {
            OptimError::InvalidArgument(format!("ICT template vertex {v} is on no part"))
        })?;
        m.entry(name(r)).or_default().push(v as u32);
    }

    // Subsets.
    let near_any =
        |q: Vec3, r: std::ops::Range<usize>, d: f32| r.clone().any(|i| q.distance(lm(i)) < d);
    let face: Vec<u32> = m.get("face").cloned().unwrap_or_default();
    let mut subsets: BTreeMap<&str, Vec<u32>> = BTreeMap::new();
    for &v in &face {
        let q = p[v as usize];
        let mut add = |n: &'static str| subsets.entry(n).or_default().push(v);
        let lips = near_any(q, 48..68, LIPS_CM);
        let mouth_r = near_any(q, 48..68, MOUTH_CM);
        let nose = near_any(q, 27..36, NOSE_CM);
        let left_eye = q.distance(eye_left) < EYE_REGION_CM;
        let right_eye = q.distance(eye_right) < EYE_REGION_CM;
        if lips {
            add("lips");
        } else {
            add("face_without_lips");
        }
        if mouth_r {
            add("mouth");
        } else {
            add("face_without_mouth");
        }
        if nose {
            add("nose");
        }
        if left_eye {
            add("left_eye_region");
        }
        if right_eye {
            add("right_eye_region");
        }
        if left_eye || right_eye {
            add("eye_region");
        }
        if !(mouth_r || nose || left_eye || right_eye) {
            add("face_free_parts");
        }
        if q.y > brow_top + FOREHEAD_ABOVE_CM {
            add("forehead");
        }
    }
    let back_z = mean(m.get("scalp").into_iter().flatten().map(|&v| p[v as usize])).z;
    for &v in m.get("scalp").into_iter().flatten() {
        let q = p[v as usize];
        if q.z < back_z - 3.0 && q.y < eye_left.y {
            subsets.entry("backside").or_default().push(v);
        }
    }
    // The open rim at the bottom of the neck: vertices on a boundary edge of the skin.
    let skin = &mesh.faces()[..template.skin_faces];
    let mut edge_count: HashMap<(u32, u32), u32> = HashMap::new();
    for t in skin {
        for c in 0..3 {
            let (a, b) = (t[c], t[(c + 1) % 3]);
            *edge_count.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    let neck: std::collections::HashSet<u32> =
        m.get("neck").into_iter().flatten().copied().collect();
    let mut boundary: Vec<u32> = edge_count
        .iter()
        .filter(|(_, n)| **n == 1)
        .flat_map(|((a, b), _)| [*a, *b])
        .filter(|v| neck.contains(v))
        .collect();
    boundary.sort_unstable();
    boundary.dedup();
    subsets.insert("boundary", boundary);
    m.extend(subsets);
    VertexRegions::new(m.into_iter().map(|(k, v)| (k.to_string(), v)), nv).map_err(OptimError::from)
}
