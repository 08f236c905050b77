//! The figure model every plot kind builds and the renderer lays out: a title over stacked axes,
//! each with ranges, ticks, items and legend, everything in plot coordinates (log10 already
//! applied); plus the palette, colours and text sizes shared by all plots.

use crate::data::Series;
use plotters::style::{RGBAColor, RGBColor};

/// A figure: a title and vertically stacked axes.
pub(crate) struct Figure {
    pub(crate) size: (u32, u32),
    pub(crate) title: String,
    /// Height reserved for the title.
    pub(crate) header: u32,
    pub(crate) axes: Vec<Axes>,
}

/// One set of axes with its content.
pub(crate) struct Axes {
    pub(crate) title: String,
    pub(crate) x_range: (f64, f64),
    pub(crate) y_range: (f64, f64),
    pub(crate) x_ticks: Vec<(f64, String)>,
    pub(crate) y_ticks: Vec<(f64, String)>,
    /// Minor grid lines (log axes).
    pub(crate) y_minor: Vec<f64>,
    /// Vertical grid lines at the x ticks (off for categorical x).
    pub(crate) x_grid: bool,
    pub(crate) x_desc: String,
    pub(crate) y_desc: String,
    pub(crate) items: Vec<Item>,
    pub(crate) legend: Vec<LegendEntry>,
}

/// Something drawn inside the axes.
pub(crate) enum Item {
    /// A polyline, broken at non-finite points.
    Line { pts: Vec<(f64, f64)>, color: RGBColor, width: u32, dashed: bool },
    /// Point markers.
    Markers { pts: Vec<(f64, f64)>, color: RGBColor, radius: u32, filled: bool },
    /// A filled, outlined rectangle between two corners.
    Rect { a: (f64, f64), b: (f64, f64), fill: RGBAColor, stroke: RGBColor },
}

/// One legend row.
pub(crate) struct LegendEntry {
    pub(crate) label: String,
    pub(crate) color: RGBColor,
    pub(crate) kind: LegendKind,
}

/// How a legend row shows its series.
pub(crate) enum LegendKind {
    /// A line sample (dashed or solid), optionally with a point marker on it.
    Line { dashed: bool, marker: bool },
    /// A filled colour patch (histogram bars, boxes).
    Patch,
}

/// A fixed palette of distinct colours (Tableau 10).
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// The `i`-th palette colour, wrapping around.
pub(crate) fn palette(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

pub(crate) const TEXT_COLOR: RGBColor = RGBColor(30, 30, 30);
pub(crate) const FRAME_COLOR: RGBColor = RGBColor(110, 110, 110);
pub(crate) const GRID_COLOR: RGBColor = RGBColor(224, 224, 224);
pub(crate) const MINOR_GRID_COLOR: RGBColor = RGBColor(240, 240, 240);
pub(crate) const REFERENCE_COLOR: RGBColor = RGBColor(70, 70, 70);

pub(crate) const TITLE_SIZE: f64 = 21.0;
pub(crate) const PANEL_TITLE_SIZE: f64 = 15.0;
pub(crate) const DESC_SIZE: f64 = 15.0;
pub(crate) const TICK_SIZE: f64 = 13.0;
pub(crate) const LEGEND_SIZE: f64 = 13.0;

/// The (x, y) pairs of a series, as many as the shorter of its two vectors.
pub(crate) fn pairs(s: &Series) -> Vec<(f64, f64)> {
    s.x.iter().zip(&s.y).map(|(&x, &y)| (x, y)).collect()
}

/// Whether both coordinates of a point are finite.
pub(crate) fn finite(p: &(f64, f64)) -> bool {
    p.0.is_finite() && p.1.is_finite()
}

/// A darker shade of `c` (edges of bars and boxes).
pub(crate) fn darker(c: RGBColor) -> RGBColor {
    let f = |v: u8| (v as f64 * 0.7) as u8;
    RGBColor(f(c.0), f(c.1), f(c.2))
}
