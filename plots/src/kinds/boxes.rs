//! Box plots over categorical x: box statistics of a sample and the figure of several series of
//! groups.

use crate::axis::{axis_range, extent, log_axis_range, y_map, y_ticks};
use crate::data::BoxGroup;
use crate::figure::{darker, palette, Axes, Figure, Item, LegendEntry, LegendKind, REFERENCE_COLOR};
use plotters::style::Color;

/// Box-plot statistics of a sample.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct BoxStats {
    q1: f64,
    median: f64,
    q3: f64,
    whisker_lo: f64,
    whisker_hi: f64,
    outliers: Vec<f64>,
}

/// Quartiles (linear interpolation), whiskers to the furthest points within 1.5 IQR of the box,
/// the points beyond as outliers; `None` without finite values.
pub(crate) fn box_stats(values: &[f64]) -> Option<BoxStats> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| {
        let h = (v.len() - 1) as f64 * p;
        let i = h.floor() as usize;
        let j = (i + 1).min(v.len() - 1);
        v[i] + (h - i as f64) * (v[j] - v[i])
    };
    let (q1, median, q3) = (q(0.25), q(0.5), q(0.75));
    let iqr = q3 - q1;
    let (lo_fence, hi_fence) = (q1 - 1.5 * iqr, q3 + 1.5 * iqr);
    let whisker_lo = v.iter().copied().find(|&x| x >= lo_fence).unwrap_or(q1).min(q1);
    let whisker_hi = v.iter().rev().copied().find(|&x| x <= hi_fence).unwrap_or(q3).max(q3);
    let outliers = v.iter().copied().filter(|&x| x < lo_fence || x > hi_fence).collect();
    Some(BoxStats { q1, median, q3, whisker_lo, whisker_hi, outliers })
}

/// One slot per category label (in order of first appearance), the series side by side in it,
/// with an optional dashed reference line; non-positive values are dropped on a log y axis.
pub(crate) fn box_plot_figure(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(String, Vec<BoxGroup>)],
    reference: Option<f64>,
    log_y: bool,
) -> Figure {
    let ymap = y_map(log_y);
    // Categories in order of first appearance.
    let mut labels: Vec<&str> = Vec::new();
    for g in series.iter().flat_map(|(_, groups)| groups) {
        if !labels.contains(&g.label.as_str()) {
            labels.push(&g.label);
        }
    }
    let n_series = series.len().max(1);
    let slot = 0.8 / n_series as f64;
    let half = slot * 0.36;
    let mut items = Vec::new();
    let mut ys = Vec::new();
    for (s, (_, groups)) in series.iter().enumerate() {
        let color = palette(s);
        let edge = darker(color);
        for g in groups {
            let Some(gi) = labels.iter().position(|l| *l == g.label) else { continue };
            let positive: Vec<f64> = g.values.iter().copied().filter(|v| !log_y || *v > 0.0).collect();
            let Some(st) = box_stats(&positive) else { continue };
            let cx = gi as f64 + (s as f64 - (n_series as f64 - 1.0) / 2.0) * slot;
            let (q1, med, q3, wl, wh) =
                (ymap(st.q1), ymap(st.median), ymap(st.q3), ymap(st.whisker_lo), ymap(st.whisker_hi));
            ys.extend([wl, wh]);
            let cap = half * 0.5;
            items.push(Item::Line { pts: vec![(cx, q3), (cx, wh)], color: edge, width: 1, dashed: false });
            items.push(Item::Line { pts: vec![(cx, q1), (cx, wl)], color: edge, width: 1, dashed: false });
            items.push(Item::Line { pts: vec![(cx - cap, wh), (cx + cap, wh)], color: edge, width: 1, dashed: false });
            items.push(Item::Line { pts: vec![(cx - cap, wl), (cx + cap, wl)], color: edge, width: 1, dashed: false });
            items.push(Item::Rect { a: (cx - half, q1), b: (cx + half, q3), fill: color.mix(0.35), stroke: edge });
            items.push(Item::Line {
                pts: vec![(cx - half, med), (cx + half, med)],
                color: edge,
                width: 3,
                dashed: false,
            });
            let out: Vec<(f64, f64)> = st.outliers.iter().map(|&v| (cx, ymap(v))).collect();
            ys.extend(out.iter().map(|p| p.1));
            items.push(Item::Markers { pts: out, color: edge, radius: 3, filled: false });
        }
    }
    let n_groups = labels.len();
    let x_range = if n_groups == 0 { (0.0, 1.0) } else { (-0.5, n_groups as f64 - 0.5) };
    let reference = reference.map(&ymap).filter(|r| r.is_finite());
    ys.extend(reference);
    let y_range = if log_y { log_axis_range(extent(ys)) } else { axis_range(extent(ys), 0.06, (0.0, 1.0)) };
    if let Some(r) = reference {
        items.push(Item::Line {
            pts: vec![(x_range.0, r), (x_range.1, r)],
            color: REFERENCE_COLOR,
            width: 1,
            dashed: true,
        });
    }
    let (y_ticks, y_minor) = y_ticks(y_range, log_y, 6);
    let legend = series
        .iter()
        .enumerate()
        .filter(|(_, (name, _))| !name.is_empty())
        .map(|(s, (name, _))| LegendEntry { label: name.clone(), color: palette(s), kind: LegendKind::Patch })
        .collect();
    let axes = Axes {
        title: String::new(),
        x_range,
        y_range,
        x_ticks: labels.iter().enumerate().map(|(i, l)| (i as f64, l.to_string())).collect(),
        y_ticks,
        y_minor,
        x_grid: false,
        x_desc: x_label.to_string(),
        y_desc: y_label.to_string(),
        items,
        legend,
    };
    Figure { size: (900, 550), title: title.to_string(), header: 44, axes: vec![axes] }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_stats_follow_the_convention() {
        let mut v: Vec<f64> = (1..=9).map(f64::from).collect();
        v.push(100.0);
        let st = box_stats(&v).unwrap();
        assert_eq!(st.median, 5.5);
        assert_eq!(st.q1, 3.25);
        assert_eq!(st.q3, 7.75);
        assert_eq!(st.whisker_lo, 1.0);
        assert_eq!(st.whisker_hi, 9.0);
        assert_eq!(st.outliers, vec![100.0]);
        assert!(box_stats(&[f64::NAN]).is_none());
    }
}
