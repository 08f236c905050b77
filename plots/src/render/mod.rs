//! Rendering a [`Figure`] onto any plotters backend: the common left margin, one plot rectangle per
//! axes, grid, content, frame, ticks and labels; the legend in [`legend`], primitives in [`draw`].

mod draw;
mod legend;

pub(crate) use draw::{area_err, Res};

use crate::figure::{
    finite, Axes, Figure, Item, DESC_SIZE, FRAME_COLOR, GRID_COLOR, MINOR_GRID_COLOR, PANEL_TITLE_SIZE, TICK_SIZE,
    TITLE_SIZE,
};
use draw::{draw_path, draw_text, stroke, text_width, TextOpts};
use legend::draw_legend;
use plotters::coord::Shift;
use plotters::element::{Circle, Rectangle};
use plotters::prelude::{DrawingArea, DrawingBackend};
use plotters::style::text_anchor::{HPos, VPos};
use plotters::style::{Color, RGBColor};

/// Maps plot coordinates to pixels of a plot rectangle.
pub(crate) struct Mapper {
    /// Pixel bounds of the plot rectangle.
    pub(crate) left: i32,
    pub(crate) right: i32,
    pub(crate) top: i32,
    pub(crate) bottom: i32,
    /// The x range mapped onto `left..right`.
    pub(crate) x: (f64, f64),
    /// The y range mapped onto `bottom..top`.
    pub(crate) y: (f64, f64),
}

impl Mapper {
    /// The pixel of a point in plot coordinates (clamped far outside, never overflowing).
    pub(crate) fn px(&self, (x, y): (f64, f64)) -> (i32, i32) {
        let fx = (x - self.x.0) / (self.x.1 - self.x.0);
        let fy = (y - self.y.0) / (self.y.1 - self.y.0);
        let px = self.left as f64 + fx * (self.right - self.left) as f64;
        let py = self.bottom as f64 - fy * (self.bottom - self.top) as f64;
        (px.clamp(-1e5, 1e5).round() as i32, py.clamp(-1e5, 1e5).round() as i32)
    }
}

/// Renders a figure; `text` false draws no text at all (PNG without a font).
pub(crate) fn render<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, fig: &Figure, text: bool) -> Res {
    root.fill(&RGBColor(255, 255, 255)).map_err(area_err)?;
    let (w, h) = (fig.size.0 as i32, fig.size.1 as i32);
    if text {
        let mut o = TextOpts::new(TITLE_SIZE, HPos::Center, VPos::Center);
        o.bold = true;
        draw_text(root, &fig.title, (w / 2, fig.header as i32 / 2 + 2), o)?;
    }
    if fig.axes.is_empty() {
        return Ok(());
    }
    // A common left margin keeps stacked panels aligned.
    let left = fig
        .axes
        .iter()
        .map(|ax| {
            let labels = ax.y_ticks.iter().map(|(_, l)| text_width(l, TICK_SIZE, false)).max().unwrap_or(0);
            let desc = if ax.y_desc.is_empty() { 0 } else { 26 };
            14 + desc + labels + 8
        })
        .max()
        .unwrap_or(60)
        .clamp(48, w / 3);
    let n = fig.axes.len() as i32;
    let panel_h = (h - fig.header as i32) / n;
    for (i, ax) in fig.axes.iter().enumerate() {
        let top = fig.header as i32 + i as i32 * panel_h;
        let map = Mapper {
            left,
            right: w - 24,
            top: top + if ax.title.is_empty() { 12 } else { 30 },
            bottom: top + panel_h - if ax.x_desc.is_empty() { 26 } else { 52 },
            x: ax.x_range,
            y: ax.y_range,
        };
        if map.right - map.left < 10 || map.bottom - map.top < 10 {
            continue;
        }
        render_axes(root, ax, &map, text)?;
    }
    Ok(())
}

/// One axes in its plot rectangle: grid, items, frame, ticks, then (if `text`) labels and legend.
fn render_axes<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, ax: &Axes, map: &Mapper, text: bool) -> Res {
    let (l, r, t, b) = (map.left, map.right, map.top, map.bottom);
    let in_y = |y: f64| y >= ax.y_range.0 - 1e-9 && y <= ax.y_range.1 + 1e-9;
    let in_x = |x: f64| x >= ax.x_range.0 - 1e-9 && x <= ax.x_range.1 + 1e-9;
    // Grid.
    for &y in ax.y_minor.iter().filter(|y| in_y(**y)) {
        let py = map.px((ax.x_range.0, y)).1;
        draw_path(root, vec![(l, py), (r, py)], stroke(MINOR_GRID_COLOR, 1), false)?;
    }
    for &(y, _) in ax.y_ticks.iter().filter(|(y, _)| in_y(*y)) {
        let py = map.px((ax.x_range.0, y)).1;
        draw_path(root, vec![(l, py), (r, py)], stroke(GRID_COLOR, 1), false)?;
    }
    if ax.x_grid {
        for &(x, _) in ax.x_ticks.iter().filter(|(x, _)| in_x(*x)) {
            let px = map.px((x, ax.y_range.0)).0;
            draw_path(root, vec![(px, t), (px, b)], stroke(GRID_COLOR, 1), false)?;
        }
    }
    // Content.
    for item in &ax.items {
        match item {
            Item::Line { pts, color, width, dashed } => {
                let style = stroke(*color, *width);
                let mut seg: Vec<(i32, i32)> = Vec::new();
                let flush = |seg: &mut Vec<(i32, i32)>| -> Res {
                    if seg.len() == 1 {
                        root.draw(&Circle::new(seg[0], *width, color.filled())).map_err(area_err)?;
                    }
                    draw_path(root, std::mem::take(seg), style, *dashed)
                };
                for p in pts {
                    if finite(p) {
                        let q = map.px(*p);
                        if seg.last() != Some(&q) {
                            seg.push(q);
                        }
                    } else {
                        flush(&mut seg)?;
                    }
                }
                flush(&mut seg)?;
            }
            Item::Markers { pts, color, radius, filled } => {
                let style = if *filled { color.filled() } else { stroke(*color, 1) };
                for p in pts.iter().filter(|p| finite(p)) {
                    root.draw(&Circle::new(map.px(*p), *radius, style)).map_err(area_err)?;
                }
            }
            Item::Rect { a, b, fill, stroke: edge } => {
                if finite(a) && finite(b) {
                    let (pa, pb) = (map.px(*a), map.px(*b));
                    let (ul, br) = ((pa.0.min(pb.0), pa.1.min(pb.1)), (pa.0.max(pb.0), pa.1.max(pb.1)));
                    root.draw(&Rectangle::new([ul, br], fill.filled())).map_err(area_err)?;
                    root.draw(&Rectangle::new([ul, br], stroke(*edge, 1))).map_err(area_err)?;
                }
            }
        }
    }
    // Frame and ticks.
    root.draw(&Rectangle::new([(l, t), (r, b)], stroke(FRAME_COLOR, 1))).map_err(area_err)?;
    let tick = stroke(FRAME_COLOR, 1);
    for &(x, _) in ax.x_ticks.iter().filter(|(x, _)| in_x(*x)) {
        let px = map.px((x, ax.y_range.0)).0;
        draw_path(root, vec![(px, b), (px, b + 5)], tick, false)?;
    }
    for &(y, _) in ax.y_ticks.iter().filter(|(y, _)| in_y(*y)) {
        let py = map.px((ax.x_range.0, y)).1;
        draw_path(root, vec![(l - 5, py), (l, py)], tick, false)?;
    }
    if !text {
        return Ok(());
    }
    // Labels.
    for (x, label) in ax.x_ticks.iter().filter(|(x, _)| in_x(*x)) {
        let px = map.px((*x, ax.y_range.0)).0;
        draw_text(root, label, (px, b + 8), TextOpts::new(TICK_SIZE, HPos::Center, VPos::Top))?;
    }
    for (y, label) in ax.y_ticks.iter().filter(|(y, _)| in_y(*y)) {
        let py = map.px((ax.x_range.0, *y)).1;
        draw_text(root, label, (l - 8, py), TextOpts::new(TICK_SIZE, HPos::Right, VPos::Center))?;
    }
    draw_text(root, &ax.x_desc, ((l + r) / 2, b + 30), TextOpts::new(DESC_SIZE, HPos::Center, VPos::Top))?;
    let mut o = TextOpts::new(DESC_SIZE, HPos::Center, VPos::Center);
    o.vertical = true;
    draw_text(root, &ax.y_desc, (18, (t + b) / 2), o)?;
    let mut o = TextOpts::new(PANEL_TITLE_SIZE, HPos::Left, VPos::Bottom);
    o.bold = true;
    draw_text(root, &ax.title, (l, t - 7), o)?;
    draw_legend(root, ax, map)
}
