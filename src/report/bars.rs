//! Grouped bar charts and image grids for the evaluation figures (no fonts: the numbers are
//! in the CSV/Markdown/JSON beside them; the figure shows who wins).

use std::path::Path;

use hc_geom::io::{Image, write_png};

/// Method colours, in method order (then repeated).
pub const PALETTE: [[u8; 3]; 6] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
];

/// One panel per metric (left to right), one bar per method in [`PALETTE`] order; each
/// panel is scaled to its own largest value (`values[panel][method]`, non-negative; a
/// non-finite value draws no bar). Writes an 8-bit RGB PNG of `panel_size` square panels.
pub fn grouped_bars_png(
    path: impl AsRef<Path>,
    values: &[Vec<f64>],
    panel_size: u32,
) -> hc_geom::Result<()> {
    grouped_bars_with_intervals_png(path, values, &[], panel_size)
}

/// [`grouped_bars_png`] with a black whisker over each bar from `intervals[panel][method]`
/// `(lo, hi)` (missing or non-finite entries draw none); each panel's scale includes its
/// whiskers' tops.
pub fn grouped_bars_with_intervals_png(
    path: impl AsRef<Path>,
    values: &[Vec<f64>],
    intervals: &[Vec<(f64, f64)>],
    panel_size: u32,
) -> hc_geom::Result<()> {
    let s = panel_size.max(32) as usize;
    let panels = values.len().max(1);
    let (w, h) = (s * panels, s);
    let mut px = vec![255u16; w * h * 3];
    let mut put = |x: usize, y: usize, rgb: [u8; 3]| {
        let k = (y * w + x) * 3;
        for c in 0..3 {
            px[k + c] = rgb[c] as u16;
        }
    };
    let margin = s / 10;
    for (p, panel) in values.iter().enumerate() {
        let x0 = p * s;
        // Frame and baseline.
        for x in x0 + margin..x0 + s - margin {
            put(x, h - margin, [120, 120, 120]);
        }
        for y in margin..=h - margin {
            put(x0 + margin, y, [200, 200, 200]);
        }
        let whiskers = intervals.get(p).map_or(&[][..], Vec::as_slice);
        let top = panel
            .iter()
            .copied()
            .chain(whiskers.iter().map(|w| w.1))
            .filter(|v| v.is_finite())
            .fold(0.0f64, f64::max);
        let n = panel.len().max(1);
        let slot = (s - 2 * margin) / n;
        for (m, &v) in panel.iter().enumerate() {
            if !(v.is_finite() && top > 0.0) {
                continue;
            }
            let height = ((v.max(0.0) / top) * (h - 2 * margin) as f64).round() as usize;
            let bx0 = x0 + margin + m * slot + slot / 6;
            let bx1 = x0 + margin + (m + 1) * slot - slot / 6;
            for x in bx0..bx1.max(bx0 + 1) {
                for y in (h - margin).saturating_sub(height)..h - margin {
                    put(x, y, PALETTE[m % PALETTE.len()]);
                }
            }
            if let Some(&(lo, hi)) = whiskers.get(m)
                && lo.is_finite()
                && hi.is_finite()
            {
                let row = |v: f64| {
                    let rise = (v.clamp(0.0, top) / top * (h - 2 * margin) as f64).round();
                    (h - margin).saturating_sub(rise as usize).min(h - 1)
                };
                let (y_hi, y_lo) = (row(hi.max(lo)), row(lo.min(hi)));
                let xc = (bx0 + bx1) / 2;
                for y in y_hi..=y_lo {
                    put(xc, y, [0, 0, 0]);
                }
                let cap = ((bx1 - bx0) / 4).max(1);
                for x in xc.saturating_sub(cap)..=(xc + cap).min(w - 1) {
                    put(x, y_hi, [0, 0, 0]);
                    put(x, y_lo, [0, 0, 0]);
                }
            }
        }
    }
    write_png(path, &Image::new(w as u32, h as u32, 3, 8, px)?)
}

/// Grey 8-bit `cells` (`[rows][cols]`, any sizes) laid out in a grid of equal cells (the
/// largest one's size), white between and around them.
pub fn image_grid(cells: &[Vec<Image>]) -> hc_geom::Result<Image> {
    let cw = cells.iter().flatten().map(|i| i.width).max().unwrap_or(1) as usize;
    let ch = cells.iter().flatten().map(|i| i.height).max().unwrap_or(1) as usize;
    let cols = cells.iter().map(|r| r.len()).max().unwrap_or(1).max(1);
    let rows = cells.len().max(1);
    let gap = 4usize;
    let (w, h) = (cols * (cw + gap) + gap, rows * (ch + gap) + gap);
    let mut data = vec![255u16; w * h];
    for (r, row) in cells.iter().enumerate() {
        for (c, im) in row.iter().enumerate() {
            let (x0, y0) = (gap + c * (cw + gap), gap + r * (ch + gap));
            let ch_in = im.channels as usize;
            for y in 0..im.height as usize {
                for x in 0..im.width as usize {
                    data[(y0 + y) * w + x0 + x] = im.data[(y * im.width as usize + x) * ch_in];
                }
            }
        }
    }
    Image::new(w as u32, h as u32, 1, 8, data)
}
