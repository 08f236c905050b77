//! Stacked line panels sharing one x axis, and the line legend the x–y plot shares.

use crate::axis::{axis_range, extent, linear_ticks};
use crate::data::{Panel, Series};
use crate::figure::{finite, pairs, palette, Axes, Figure, Item, LegendEntry, LegendKind};

/// Legend rows for the named series (palette colour by position), with point markers if `marker`.
pub(crate) fn line_legend(series: &[Series], marker: bool) -> Vec<LegendEntry> {
    series
        .iter()
        .enumerate()
        .filter(|(_, s)| !s.name.is_empty())
        .map(|(i, s)| LegendEntry {
            label: s.name.clone(),
            color: palette(i),
            kind: LegendKind::Line { dashed: s.dashed, marker },
        })
        .collect()
}

/// One axes per panel, the x range over all panels, the x label under the last one.
pub(crate) fn line_panels_figure(title: &str, x_label: &str, panels: &[Panel]) -> Figure {
    let all_x = panels.iter().flat_map(|p| &p.series).flat_map(|s| pairs(s).into_iter().filter(finite).map(|p| p.0));
    let x_range = axis_range(extent(all_x), 0.0, (0.0, 1.0));
    let x_ticks = linear_ticks(x_range.0, x_range.1, 10, 0.0);
    let n = panels.len();
    let mut axes: Vec<Axes> = panels
        .iter()
        .enumerate()
        .map(|(k, panel)| {
            let ys = panel.series.iter().flat_map(|s| pairs(s).into_iter().filter(finite).map(|p| p.1));
            let y_range = axis_range(extent(ys), 0.06, (0.0, 1.0));
            let items = panel
                .series
                .iter()
                .enumerate()
                .map(|(i, s)| Item::Line { pts: pairs(s), color: palette(i), width: 2, dashed: s.dashed })
                .collect();
            Axes {
                title: panel.title.clone(),
                x_range,
                y_range,
                x_ticks: x_ticks.clone(),
                y_ticks: linear_ticks(y_range.0, y_range.1, 5, 0.0),
                y_minor: Vec::new(),
                x_grid: true,
                x_desc: if k + 1 == n { x_label.to_string() } else { String::new() },
                y_desc: panel.y_label.clone(),
                items,
                legend: line_legend(&panel.series, false),
            }
        })
        .collect();
    if axes.is_empty() {
        axes.push(empty_axes(x_range, x_ticks, x_label, ""));
    }
    let header = 50;
    Figure { size: (1000, header + 250 * axes.len() as u32), title: title.to_string(), header, axes }
}

/// Data-less axes on `(0, 1)` in y, for a figure without panels.
fn empty_axes(x_range: (f64, f64), x_ticks: Vec<(f64, String)>, x_desc: &str, y_desc: &str) -> Axes {
    Axes {
        title: String::new(),
        x_range,
        y_range: (0.0, 1.0),
        x_ticks,
        y_ticks: linear_ticks(0.0, 1.0, 5, 0.0),
        y_minor: Vec::new(),
        x_grid: true,
        x_desc: x_desc.to_string(),
        y_desc: y_desc.to_string(),
        items: Vec::new(),
        legend: Vec::new(),
    }
}
