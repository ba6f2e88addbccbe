//! A minimal line plot rasteriser for loss curves (no fonts: the numbers go in CSV/JSON
//! beside the figure; the figure shows the shape).

use std::path::Path;

use hc_geom::io::{Image, write_png};

/// One curve: its values (x = index) and an RGB colour.
pub struct Series<'a> {
    pub values: &'a [f64],
    pub rgb: [u8; 3],
}

/// Draw `series` on a `width × height` white canvas with a light frame and write it as an
/// 8-bit RGB PNG. With `log_y`, values are plotted as log10 (non-positive values skipped).
pub fn line_plot_png(
    path: impl AsRef<Path>,
    series: &[Series<'_>],
    width: u32,
    height: u32,
    log_y: bool,
) -> hc_geom::Result<()> {
    let (w, h) = (width.max(16) as i64, height.max(16) as i64);
    let mut px = vec![255u16; (w * h * 3) as usize];
    let margin = 8i64;
    let tf = |v: f64| {
        if log_y {
            (v > 0.0).then(|| v.log10())
        } else {
            v.is_finite().then_some(v)
        }
    };
    let ys: Vec<f64> = series
        .iter()
        .flat_map(|s| s.values.iter().filter_map(|&v| tf(v)))
        .collect();
    let (lo, hi) = ys
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &y| {
            (a.min(y), b.max(y))
        });
    let n = series
        .iter()
        .map(|s| s.values.len())
        .max()
        .unwrap_or(0)
        .max(2);
    let span = if hi > lo { hi - lo } else { 1.0 };
    let to_px = |i: usize, y: f64| -> (i64, i64) {
        let x = margin + ((i as f64 / (n - 1) as f64) * (w - 2 * margin - 1) as f64) as i64;
        let yy = h - 1 - margin - (((y - lo) / span) * (h - 2 * margin - 1) as f64) as i64;
        (x, yy)
    };
    let mut put = |x: i64, y: i64, rgb: [u8; 3]| {
        if (0..w).contains(&x) && (0..h).contains(&y) {
            let k = ((y * w + x) * 3) as usize;
            for c in 0..3 {
                px[k + c] = rgb[c] as u16;
            }
        }
    };
    for x in margin..w - margin {
        put(x, h - 1 - margin, [180, 180, 180]);
        put(x, margin, [220, 220, 220]);
    }
    for y in margin..h - margin {
        put(margin, y, [180, 180, 180]);
        put(w - 1 - margin, y, [220, 220, 220]);
    }
    for s in series {
        let mut prev: Option<(i64, i64)> = None;
        for (i, &v) in s.values.iter().enumerate() {
            let Some(y) = tf(v) else {
                prev = None;
                continue;
            };
            let p = to_px(i, y);
            if let Some(q) = prev {
                // Bresenham between q and p.
                let (mut x0, mut y0) = q;
                let (dx, dy) = ((p.0 - x0).abs(), -(p.1 - y0).abs());
                let (sx, sy) = ((p.0 - x0).signum(), (p.1 - y0).signum());
                let mut err = dx + dy;
                loop {
                    put(x0, y0, s.rgb);
                    if (x0, y0) == p {
                        break;
                    }
                    let e2 = 2 * err;
                    if e2 >= dy {
                        err += dy;
                        x0 += sx;
                    }
                    if e2 <= dx {
                        err += dx;
                        y0 += sy;
                    }
                }
            } else {
                put(p.0, p.1, s.rgb);
            }
            prev = Some(p);
        }
    }
    let image = Image::new(w as u32, h as u32, 3, 8, px)?;
    write_png(path, &image)
}
