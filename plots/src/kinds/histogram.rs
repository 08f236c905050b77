//! Histogram: equal-width bins over the finite values, a count axis, an optional marker line.

use crate::axis::{axis_range, extent, linear_ticks};
use crate::figure::{darker, palette, Axes, Figure, Item, LegendEntry, LegendKind};
use plotters::style::Color;

/// `bins` (clamped to 1..=10000) bars over the finite values, with `n = …` in the legend and the
/// marker (if finite) as a dashed vertical line.
pub(crate) fn histogram_figure(
    title: &str,
    x_label: &str,
    values: &[f64],
    bins: usize,
    marker: Option<(f64, &str)>,
) -> Figure {
    let data: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    let bins = bins.clamp(1, 10_000);
    let mut items = Vec::new();
    let mut legend = Vec::new();
    let mut max_count = 0usize;
    let mut x_ext = None;
    if let Some((lo, hi)) = extent(data.iter().copied()) {
        let (lo, hi) = if hi > lo { (lo, hi) } else { axis_range(Some((lo, hi)), 0.0, (lo - 0.5, hi + 0.5)) };
        let width = (hi - lo) / bins as f64;
        let mut counts = vec![0usize; bins];
        for v in &data {
            let k = (((v - lo) / (hi - lo)) * bins as f64).floor();
            let k = if k.is_finite() { (k.max(0.0) as usize).min(bins - 1) } else { 0 };
            counts[k] += 1;
        }
        max_count = counts.iter().copied().max().unwrap_or(0);
        let color = palette(0);
        for (k, &c) in counts.iter().enumerate() {
            if c > 0 {
                let a = (lo + k as f64 * width, 0.0);
                let b = (lo + (k + 1) as f64 * width, c as f64);
                items.push(Item::Rect { a, b, fill: color.mix(0.75), stroke: darker(color) });
            }
        }
        legend.push(LegendEntry { label: format!("n = {}", data.len()), color, kind: LegendKind::Patch });
        x_ext = Some((lo, hi));
    }
    let marker = marker.filter(|(v, _)| v.is_finite());
    if let Some((v, _)) = marker {
        x_ext = extent(x_ext.into_iter().flat_map(|(a, b)| [a, b]).chain([v]));
    }
    let x_range = axis_range(x_ext, 0.03, (0.0, 1.0));
    let y_range = if max_count > 0 { (0.0, max_count as f64 * 1.15) } else { (0.0, 1.0) };
    if let Some((v, label)) = marker {
        let color = palette(3);
        items.push(Item::Line { pts: vec![(v, y_range.0), (v, y_range.1)], color, width: 2, dashed: true });
        if !label.is_empty() {
            legend.push(LegendEntry {
                label: label.to_string(),
                color,
                kind: LegendKind::Line { dashed: true, marker: false },
            });
        }
    }
    let axes = Axes {
        title: String::new(),
        x_range,
        y_range,
        x_ticks: linear_ticks(x_range.0, x_range.1, 8, 0.0),
        y_ticks: linear_ticks(y_range.0, y_range.1, 6, if max_count > 0 { 1.0 } else { 0.0 }),
        y_minor: Vec::new(),
        x_grid: true,
        x_desc: x_label.to_string(),
        y_desc: "count".to_string(),
        items,
        legend,
    };
    Figure { size: (900, 550), title: title.to_string(), header: 44, axes: vec![axes] }
}
