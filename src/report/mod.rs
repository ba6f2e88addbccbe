//! Figures written beside the numbers.

mod plot;

pub use plot::{Series, line_plot_png};
