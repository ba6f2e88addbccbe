//! A run's map format against the UV square a head is baked in: a 3-channel run's maps
//! are the square itself (`[3, R, R]`); a 6-channel run's are the training layout, the
//! square `[3, R, 2R]` split into its face and scalp halves (`[6, R, R]`, HeadCraft §3.2).
//! Every conversion between the two goes through here.

use hc_geom::uv::{UvMap, split_halves};
use hc_invert::MapLayout;

/// A `[c, R, W]` map over the UV square in the format of a `channels`-channel run: as it is
/// (`W = R`), or split into the training layout's halves (`W = 2R`).
pub fn to_run_format(square: &UvMap, channels: usize) -> anyhow::Result<UvMap> {
    Ok(match MapLayout::for_channels(channels) {
        MapLayout::Square => square.clone(),
        MapLayout::Halves => split_halves(square)?,
    })
}

/// A one-channel mask over the UV square (`[1, R, R]`, or `[1, R, 2R]` for the training
/// layout) as one value per map value of a `channels`-channel run, `[C·R·R]`: each half's
/// mask covers that half's channels (channel k takes half k / (C/2)).
pub fn mask_per_value(square: &UvMap, channels: usize) -> anyhow::Result<Vec<f64>> {
    if square.channels() != 1 {
        anyhow::bail!(
            "a UV-square mask has one channel, this one {}",
            square.channels()
        );
    }
    let planes = to_run_format(square, channels)?;
    let hw = planes.height() * planes.width();
    let per_plane = channels / planes.channels();
    Ok((0..channels * hw)
        .map(|i| f64::from(planes.data()[(i / hw / per_plane) * hw + i % hw]))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A mask over the `[1, r, w]` square that is 1 on the columns `keep` accepts.
    fn columns(r: usize, w: usize, keep: impl Fn(usize) -> bool) -> UvMap {
        let v = (0..r * w)
            .map(|i| f32::from(u8::from(keep(i % w))))
            .collect();
        UvMap::new(1, r, w, v).unwrap()
    }

    #[test]
    fn a_square_run_takes_the_mask_on_every_channel() {
        let mask = columns(4, 4, |x| x < 2);
        let v = mask_per_value(&mask, 3).unwrap();
        assert_eq!(v.len(), 3 * 16);
        for (i, &m) in v.iter().enumerate() {
            assert_eq!(m, f64::from(u8::from(i % 4 < 2)), "value {i}");
        }
    }

    #[test]
    fn a_training_layout_run_gives_each_half_its_channels() {
        // The left half of the square is fully observed, the right half not at all.
        let (r, w) = (4, 8);
        let mask = columns(r, w, |x| x < r);
        let v = mask_per_value(&mask, 6).unwrap();
        assert_eq!(v.len(), 6 * r * r);
        let hw = r * r;
        for (i, &m) in v.iter().enumerate() {
            let channel = i / hw;
            assert_eq!(m, if channel < 3 { 1.0 } else { 0.0 }, "value {i}");
        }
        // The maps themselves split the same way.
        let square = columns(r, w, |x| x >= r);
        let run = to_run_format(&square, 6).unwrap();
        assert_eq!(run.shape(), [2, r, r]);
        assert!(run.data()[..hw].iter().all(|&x| x == 0.0));
        assert!(run.data()[hw..].iter().all(|&x| x == 1.0));
    }

    #[test]
    fn a_mask_of_several_channels_is_refused() {
        let two = UvMap::new(2, 2, 2, vec![0.0; 8]).unwrap();
        assert!(mask_per_value(&two, 3).is_err());
    }
}
