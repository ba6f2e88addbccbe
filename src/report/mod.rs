//! Figures written beside the numbers.

mod bars;
mod plot;

pub use bars::{PALETTE, grouped_bars_png, grouped_bars_with_intervals_png, image_grid};
pub use plot::{Series, line_plot_png};
