//! Colour-coded previews: a map's channels as RGB, a layout's islands and seams.

use std::collections::HashMap;

use super::layout::{SEAM_TOLERANCE, UvLayout, split_seams};
use super::map::UvMap;
use super::raster::{Coverage, rasterise};
use super::sampler::uv_to_pixel;
use crate::error::Result;
use crate::io::Image;

/// An 8-bit RGB image of a map: channels 0..3 (one channel: grey) as `½ + ½·x/m_c`
/// with `m_c` the largest |value| of channel `c`, so zero offset is mid-grey; texels whose
/// channels are all exactly zero (uncovered background) are black.
pub fn preview_map(map: &UvMap) -> Result<Image> {
    let n = map.height() * map.width();
    let shown: Vec<usize> = if map.channels() >= 3 {
        vec![0, 1, 2]
    } else {
        vec![0, 0, 0]
    };
    let scale: Vec<f32> = (0..map.channels())
        .map(|c| {
            map.plane(c)
                .iter()
                .fold(0.0f32, |m, v| m.max(v.abs()))
                .max(f32::MIN_POSITIVE)
        })
        .collect();
    let mut data = vec![0u16; n * 3];
    for i in 0..n {
        if (0..map.channels()).all(|c| map.plane(c)[i] == 0.0) {
            continue;
        }
        for (k, &c) in shown.iter().enumerate() {
            let x = 0.5 + 0.5 * map.plane(c)[i] / scale[c];
            data[i * 3 + k] = (x.clamp(0.0, 1.0) * 255.0).round() as u16;
        }
    }
    Image::new(map.width() as u32, map.height() as u32, 3, 8, data)
}

fn find(parent: &mut [u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        parent[x as usize] = parent[parent[x as usize] as usize];
        x = parent[x as usize];
    }
    x
}

/// An 8-bit RGB image of a layout: every UV island (connected component of the seam-split
/// mesh) in its own colour, alternate faces slightly darker, island borders (seams and mesh
/// boundaries) in red; faces excluded from rasterisation and empty texels stay black.
pub fn preview_layout(
    num_vertices: usize,
    faces: &[[u32; 3]],
    layout: &UvLayout,
    width: usize,
    height: usize,
) -> Result<Image> {
    let mesh = split_seams(num_vertices, faces, layout, SEAM_TOLERANCE)?;
    let coverage = rasterise(&mesh, width, height)?;
    let mut parent: Vec<u32> = (0..mesh.uvs.len() as u32).collect();
    for f in &mesh.faces {
        for k in 1..3 {
            let (a, b) = (find(&mut parent, f[0]), find(&mut parent, f[k]));
            parent[a.max(b) as usize] = a.min(b);
        }
    }
    let colour = |island: u32| -> [f32; 3] {
        // A golden-ratio hue walk: neighbouring island numbers get distinct hues.
        let h = (island as f32 * 0.618_034).fract() * 6.0;
        let x = 1.0 - (h % 2.0 - 1.0).abs();
        let rgb = match h as u32 {
            0 => [1.0, x, 0.0],
            1 => [x, 1.0, 0.0],
            2 => [0.0, 1.0, x],
            3 => [0.0, x, 1.0],
            4 => [x, 0.0, 1.0],
            _ => [1.0, 0.0, x],
        };
        rgb.map(|c| 0.35 + 0.55 * c)
    };
    let mut data = vec![0u16; width * height * 3];
    for i in 0..width * height {
        let f = coverage.face[i];
        if f == Coverage::NONE {
            continue;
        }
        let island = find(&mut parent, mesh.faces[f as usize][0]);
        let shade = if mesh.source_face[f as usize] % 2 == 0 {
            1.0
        } else {
            0.85
        };
        for (k, c) in colour(island).iter().enumerate() {
            data[i * 3 + k] = (c * shade * 255.0).round() as u16;
        }
    }
    // Island borders: edges of the split mesh used by one face.
    let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
    for f in &mesh.faces {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            *edges.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    for (&(a, b), &count) in &edges {
        if count != 1 {
            continue;
        }
        let p = uv_to_pixel(mesh.uvs[a as usize], width, height);
        let q = uv_to_pixel(mesh.uvs[b as usize], width, height);
        let steps = ((q - p).abs().max_element() * 2.0).ceil().max(1.0) as usize;
        for s in 0..=steps {
            let r = p + (q - p) * (s as f32 / steps as f32);
            let (x, y) = (r.x.round(), r.y.round());
            if x >= 0.0 && y >= 0.0 && (x as usize) < width && (y as usize) < height {
                let i = (y as usize * width + x as usize) * 3;
                data[i..i + 3].copy_from_slice(&[255, 0, 0]);
            }
        }
    }
    Image::new(width as u32, height as u32, 3, 8, data)
}
