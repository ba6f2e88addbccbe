//! From a generated map to dense-vertex offsets.

use glam::Vec3;
use hc_geom::uv::{UvLayout, UvMap, from_training_sample, resize, sample_vertex_values};

use crate::error::{OptimError, Result};

/// One `[3, R, R]` map from a generated one: a `[6, S, S]` training sample has its halves
/// put side by side (face left, scalp right) and is resized to `res × res` (`docs/method.md` §6);
/// a 3-channel map is returned as it is.
pub fn reassemble_map(map: &UvMap, res: usize) -> Result<UvMap> {
    match map.channels() {
        3 => Ok(map.clone()),
        6 => Ok(from_training_sample(map, res)?),
        c => Err(OptimError::InvalidArgument(format!(
            "a map of {c} channels is neither an offset map (3) nor a training sample (6)"
        ))),
    }
}

/// The face (left) half of `map` lightly smoothed: 2×2 average pooling, then bilinear
/// upsampling ×2 (texel-centre aligned), as the official sampling script does; the right
/// half is unchanged. Needs a height and a half-width that are even.
pub fn smooth_face_half(map: &UvMap) -> Result<UvMap> {
    let (c, h, w) = (map.channels(), map.height(), map.width());
    let hw = w / 2;
    if w % 2 != 0 || hw % 2 != 0 || h % 2 != 0 {
        return Err(OptimError::InvalidArgument(format!(
            "face smoothing needs even sizes, got a {h}×{w} map"
        )));
    }
    let left: Vec<f32> = (0..c)
        .flat_map(|ch| (0..h).flat_map(move |y| (0..hw).map(move |x| (ch, y, x))))
        .map(|(ch, y, x)| map.at(ch, y, x))
        .collect();
    let left = UvMap::new(c, h, hw, left)?;
    let smooth = resize(&resize(&left, h / 2, hw / 2)?, h, hw)?;
    let mut out = map.clone();
    for ch in 0..c {
        for y in 0..h {
            for x in 0..hw {
                out.data_mut()[(ch * h + y) * w + x] = smooth.at(ch, y, x);
            }
        }
    }
    Ok(out)
}

/// `[V]` positions plus `scale ×` the map's 3 channels sampled at the vertices' UVs
/// (bilinear; seam vertices: the mean over their UV copies). `map`: `[3, H, W]`.
pub fn apply_map(
    positions: &[Vec3],
    faces: &[[u32; 3]],
    layout: &UvLayout,
    map: &UvMap,
    scale: f32,
) -> Result<Vec<Vec3>> {
    if map.channels() != 3 {
        return Err(OptimError::InvalidArgument(format!(
            "offsets need a 3-channel map, got {}",
            map.channels()
        )));
    }
    let d = sample_vertex_values(map, positions.len(), faces, layout)?;
    Ok(positions
        .iter()
        .zip(d.chunks_exact(3))
        .map(|(p, d)| *p + scale * Vec3::new(d[0], d[1], d[2]))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn face_smoothing_touches_the_left_half_only_and_keeps_constants() {
        let (h, w) = (4, 8);
        let data: Vec<f32> = (0..3 * h * w)
            .map(|i| if i % 2 == 0 { 1.0 } else { 3.0 })
            .collect();
        let m = UvMap::new(3, h, w, data).unwrap();
        let s = smooth_face_half(&m).unwrap();
        for y in 0..h {
            for x in 0..w {
                if x < w / 2 {
                    assert!((s.at(1, y, x) - 2.0).abs() < 1e-6);
                } else {
                    assert_eq!(s.at(1, y, x), m.at(1, y, x));
                }
            }
        }
        assert!(smooth_face_half(&UvMap::zeros(3, 4, 6).unwrap()).is_err());
        let six = UvMap::zeros(6, 4, 4).unwrap();
        assert_eq!(reassemble_map(&six, 8).unwrap().shape(), [3, 8, 8]);
        assert!(reassemble_map(&UvMap::zeros(2, 4, 4).unwrap(), 8).is_err());
    }
}
