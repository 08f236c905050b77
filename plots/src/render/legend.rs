//! The legend box: placed in the plot corner that hides the least data.

use super::draw::{area_err, draw_path, draw_text, stroke, text_width, Res, TextOpts};
use super::Mapper;
use crate::figure::{darker, finite, Axes, Item, LegendKind, LEGEND_SIZE};
use plotters::coord::Shift;
use plotters::element::{Circle, Rectangle};
use plotters::prelude::{DrawingArea, DrawingBackend};
use plotters::style::text_anchor::{HPos, VPos};
use plotters::style::{Color, RGBColor};

/// How much of the axes' data lies in the pixel box `(x0, y0, x1, y1)`: line samples every few
/// pixels, markers, and rectangle area in units of 16 px².
fn hidden_data(ax: &Axes, map: &Mapper, (x0, y0, x1, y1): (i32, i32, i32, i32)) -> usize {
    let inside = |(x, y): (f64, f64)| x >= x0 as f64 && x <= x1 as f64 && y >= y0 as f64 && y <= y1 as f64;
    let to_f = |p: (i32, i32)| (p.0 as f64, p.1 as f64);
    let mut count = 0;
    for item in &ax.items {
        match item {
            Item::Line { pts, .. } => {
                for w in pts.windows(2).filter(|w| finite(&w[0]) && finite(&w[1])) {
                    let (a, b) = (to_f(map.px(w[0])), to_f(map.px(w[1])));
                    let steps = ((b.0 - a.0).hypot(b.1 - a.1) / 4.0).ceil().clamp(1.0, 1000.0) as usize;
                    count += (0..=steps)
                        .map(|k| k as f64 / steps as f64)
                        .filter(|t| inside((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1))))
                        .count();
                }
            }
            Item::Markers { pts, .. } => count += pts.iter().filter(|p| finite(p) && inside(to_f(map.px(**p)))).count(),
            Item::Rect { a, b, .. } if finite(a) && finite(b) => {
                let (pa, pb) = (map.px(*a), map.px(*b));
                let w = (pa.0.max(pb.0).min(x1) - pa.0.min(pb.0).max(x0)).max(0);
                let h = (pa.1.max(pb.1).min(y1) - pa.1.min(pb.1).max(y0)).max(0);
                count += (w * h / 16) as usize;
            }
            Item::Rect { .. } => {}
        }
    }
    count
}

/// The legend: a light box in the upper right corner of the plot rectangle (another corner when
/// that one would hide data and another hides less).
pub(crate) fn draw_legend<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, ax: &Axes, map: &Mapper) -> Res {
    let entries = &ax.legend;
    if entries.is_empty() {
        return Ok(());
    }
    let (row, sample, pad) = (19, 28, 8);
    let text_w = entries.iter().map(|e| text_width(&e.label, LEGEND_SIZE, false)).max().unwrap_or(0);
    let box_w = pad + sample + 6 + text_w + pad;
    let box_h = pad + row * entries.len() as i32 + pad / 2;
    let (box_w, box_h) = (box_w.min(map.right - map.left - 16), box_h.min(map.bottom - map.top - 16));
    // Upper right, unless that hides data and another corner hides less.
    let (right, left) = (map.right - 8 - box_w, map.left + 8);
    let (top, bottom) = (map.top + 8, map.bottom - 8 - box_h);
    let corners = [(right, top), (left, top), (right, bottom), (left, bottom)];
    let hidden: Vec<usize> = corners.iter().map(|&(x, y)| hidden_data(ax, map, (x, y, x + box_w, y + box_h))).collect();
    let best = (0..corners.len()).min_by_key(|&k| (hidden[k], k)).unwrap_or(0);
    let (x0, y0) = corners[best];
    let x1 = x0 + box_w;
    root.draw(&Rectangle::new([(x0, y0), (x1, y0 + box_h)], RGBColor(255, 255, 255).mix(0.88).filled()))
        .map_err(area_err)?;
    root.draw(&Rectangle::new([(x0, y0), (x1, y0 + box_h)], stroke(RGBColor(200, 200, 200), 1))).map_err(area_err)?;
    for (k, e) in entries.iter().enumerate() {
        let cy = y0 + pad + row * k as i32 + row / 2 - 2;
        let sx = x0 + pad;
        match e.kind {
            LegendKind::Line { dashed, marker } => {
                draw_path(root, vec![(sx, cy), (sx + sample, cy)], stroke(e.color, 2), dashed)?;
                if marker {
                    root.draw(&Circle::new((sx + sample / 2, cy), 4, e.color.filled())).map_err(area_err)?;
                }
            }
            LegendKind::Patch => {
                let (a, b) = ((sx + 4, cy - 6), (sx + sample - 4, cy + 6));
                root.draw(&Rectangle::new([a, b], e.color.mix(0.6).filled())).map_err(area_err)?;
                root.draw(&Rectangle::new([a, b], stroke(darker(e.color), 1))).map_err(area_err)?;
            }
        }
        draw_text(root, &e.label, (sx + sample + 6, cy), TextOpts::new(LEGEND_SIZE, HPos::Left, VPos::Center))?;
    }
    Ok(())
}
