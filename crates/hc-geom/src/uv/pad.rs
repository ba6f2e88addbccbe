//! Padding: grow every UV island outward so bilinear lookups near island borders (and on
//! both sides of a seam) read valid values instead of the empty background.

use rayon::prelude::*;

use super::map::UvMap;
use crate::error::{GeomError, Result};

/// Grow the covered texels of `map` (`covered`, `[H·W]`) outward by `rings` texels: in
/// each of `rings` passes, every uncovered texel with a filled 8-neighbour copies the value
/// of the nearest (Euclidean) source texel among its neighbours' sources (ties: the lower
/// texel index), so every texel within Chebyshev distance `rings` of an island takes the
/// value of a nearby covered texel (the nearest one, up to the propagation approximation of
/// distance-transform sweeps). Deterministic. Returns `[H·W]` the covered texel whose value
/// each texel now holds (itself where covered, `u32::MAX` where still empty).
pub fn pad_islands(map: &mut UvMap, covered: &[bool], rings: u32) -> Result<Vec<u32>> {
    let (h, w) = (map.height(), map.width());
    if covered.len() != h * w {
        return Err(GeomError::ShapeMismatch(format!(
            "coverage mask has {} texels, the map {}x{}",
            covered.len(),
            h,
            w
        )));
    }
    // source[i]: the covered texel whose value texel i holds.
    let mut source: Vec<u32> = (0..h * w)
        .map(|i| if covered[i] { i as u32 } else { u32::MAX })
        .collect();
    for _ in 0..rings {
        let prev = source.clone();
        let changed = source
            .par_iter_mut()
            .enumerate()
            .map(|(i, s)| {
                if *s != u32::MAX {
                    return false;
                }
                let (y, x) = ((i / w) as i64, (i % w) as i64);
                let mut best: Option<(i64, u32)> = None;
                for dy in -1..=1i64 {
                    for dx in -1..=1i64 {
                        let (ny, nx) = (y + dy, x + dx);
                        if (dy == 0 && dx == 0)
                            || ny < 0
                            || nx < 0
                            || ny >= h as i64
                            || nx >= w as i64
                        {
                            continue;
                        }
                        let src = prev[ny as usize * w + nx as usize];
                        if src == u32::MAX {
                            continue;
                        }
                        let (sy, sx) = ((src as usize / w) as i64, (src as usize % w) as i64);
                        let d = (sy - y).pow(2) + (sx - x).pow(2);
                        if best.is_none_or(|b| (d, src) < b) {
                            best = Some((d, src));
                        }
                    }
                }
                match best {
                    Some((_, src)) => {
                        *s = src;
                        true
                    }
                    None => false,
                }
            })
            .reduce(|| false, |a, b| a | b);
        if !changed {
            break;
        }
    }
    let n = h * w;
    for c in 0..map.channels() {
        let plane = &mut map.data_mut()[c * n..(c + 1) * n];
        let copy = plane.to_vec();
        plane.par_iter_mut().enumerate().for_each(|(i, v)| {
            let s = source[i];
            if s != u32::MAX && s as usize != i {
                *v = copy[s as usize];
            }
        });
    }
    Ok(source)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn islands_grow_by_the_ring_count_from_their_nearest_texel() {
        // 1×9 strip: texel 2 = 1.0 and texel 6 = 5.0 covered.
        let mut m = UvMap::new(1, 1, 9, vec![0.0; 9]).unwrap();
        m.data_mut()[2] = 1.0;
        m.data_mut()[6] = 5.0;
        let mut covered = vec![false; 9];
        covered[2] = true;
        covered[6] = true;
        let source = pad_islands(&mut m, &covered, 1).unwrap();
        assert_eq!(m.data(), vec![0.0, 1.0, 1.0, 1.0, 0.0, 5.0, 5.0, 5.0, 0.0]);
        let none = u32::MAX;
        assert_eq!(source, vec![none, 2, 2, 2, none, 6, 6, 6, none]);
        let source = pad_islands(&mut m, &covered, 5).unwrap();
        // Texel 4 is equidistant: the lower source index (2) wins.
        assert_eq!(m.data(), vec![1.0, 1.0, 1.0, 1.0, 1.0, 5.0, 5.0, 5.0, 5.0]);
        assert_eq!(source, vec![2, 2, 2, 2, 2, 6, 6, 6, 6]);
        assert!(pad_islands(&mut m, &covered[..3], 1).is_err());
    }
}
