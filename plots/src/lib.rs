//! Plots: stacked line panels, histograms, box plots and x–y plots, each written as `<stem>.svg`
//! and `<stem>.png`.
//!
//! Plots need no system fonts at build time. The SVG backend needs none at all (the viewer renders
//! the text); the PNG backend rasterizes text with ab_glyph from a TrueType font looked up once at
//! run time (`OCP_FONT`, then common system paths, then a shallow walk of `/usr/share/fonts`). Without
//! a font the PNG is still written, with no text, and the outcome carries a warning. No data makes
//! a plot panic: non-finite points are skipped, empty data gives a default range, and drawing or
//! writing errors become warnings.
//!
//! plotters is used as a 2-D drawing library only (paths, rectangles, circles, text in pixel
//! coordinates): axes, ticks, labels and legends are laid out here, so that no layout step ever asks
//! plotters for a font it may not have.
//!
//! Modules, one job each: `data` (the public types), `kinds` (each plot kind builds a `figure`),
//! `axis` (ranges and ticks), `fonts` (font discovery), `render` (drawing a figure on a plotters
//! backend) and `write` (the two files and the warnings).

mod axis;
mod data;
mod figure;
mod fonts;
mod kinds;
mod render;
mod write;

#[cfg(test)]
mod tests;

pub use data::{BoxGroup, Panel, PlotOutcome, Series};
pub use fonts::NO_FONT_WARNING;

use fonts::FontChoice;
use kinds::{boxes::box_plot_figure, histogram::histogram_figure, lines::line_panels_figure, xy::xy_figure};
use std::path::Path;
use write::write_figure;

/// Stacked line panels (e.g. joint angles vs commands, inputs) → `<stem>.svg` and `<stem>.png`.
pub fn line_panels(stem: &Path, title: &str, x_label: &str, panels: &[Panel]) -> PlotOutcome {
    write_figure(stem, &line_panels_figure(title, x_label, panels), FontChoice::System)
}

/// Histogram of `values` (e.g. solve times; the caller scales them and names the unit in
/// `x_label`) with `bins` bins and an optional vertical marker line (value, label), e.g. the
/// control period.
pub fn histogram(
    stem: &Path,
    title: &str,
    x_label: &str,
    values: &[f64],
    bins: usize,
    marker: Option<(f64, &str)>,
) -> PlotOutcome {
    write_figure(stem, &histogram_figure(title, x_label, values, bins, marker), FontChoice::System)
}

/// Box plots of several groups (categorical x) with several series per group (e.g. x = number of
/// knots, series = robot), an optional dashed horizontal reference line (e.g. at 1), optional log y.
pub fn box_plot(
    stem: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(String, Vec<BoxGroup>)],
    reference: Option<f64>,
    log_y: bool,
) -> PlotOutcome {
    let fig = box_plot_figure(title, x_label, y_label, series, reference, log_y);
    write_figure(stem, &fig, FontChoice::System)
}

/// Lines with point markers over a numeric x (e.g. solve time vs number of links), optional log y.
pub fn xy_plot(stem: &Path, title: &str, x_label: &str, y_label: &str, series: &[Series], log_y: bool) -> PlotOutcome {
    write_figure(stem, &xy_figure(title, x_label, y_label, series, log_y), FontChoice::System)
}
