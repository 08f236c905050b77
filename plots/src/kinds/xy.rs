//! Lines with point markers over a numeric x, linear or log y.

use super::lines::line_legend;
use crate::axis::{axis_range, extent, linear_ticks, log_axis_range, y_map, y_ticks};
use crate::data::Series;
use crate::figure::{finite, pairs, palette, Axes, Figure, Item};

/// One axes: each series as a line with filled markers, log10 applied to y when `log_y`.
pub(crate) fn xy_figure(title: &str, x_label: &str, y_label: &str, series: &[Series], log_y: bool) -> Figure {
    let ymap = y_map(log_y);
    let mapped: Vec<Vec<(f64, f64)>> =
        series.iter().map(|s| pairs(s).into_iter().map(|(x, y)| (x, ymap(y))).collect()).collect();
    let finite_pts = || mapped.iter().flatten().filter(|p| finite(p));
    let x_range = axis_range(extent(finite_pts().map(|p| p.0)), 0.05, (0.0, 1.0));
    let y_ext = extent(finite_pts().map(|p| p.1));
    let y_range = if log_y { log_axis_range(y_ext) } else { axis_range(y_ext, 0.06, (0.0, 1.0)) };
    let mut items = Vec::new();
    for (i, (s, pts)) in series.iter().zip(&mapped).enumerate() {
        let color = palette(i);
        items.push(Item::Line { pts: pts.clone(), color, width: 2, dashed: s.dashed });
        items.push(Item::Markers { pts: pts.clone(), color, radius: 4, filled: true });
    }
    let (y_ticks, y_minor) = y_ticks(y_range, log_y, 6);
    let axes = Axes {
        title: String::new(),
        x_range,
        y_range,
        x_ticks: linear_ticks(x_range.0, x_range.1, 8, 0.0),
        y_ticks,
        y_minor,
        x_grid: true,
        x_desc: x_label.to_string(),
        y_desc: y_label.to_string(),
        items,
        legend: line_legend(series, true),
    };
    Figure { size: (900, 550), title: title.to_string(), header: 44, axes: vec![axes] }
}
