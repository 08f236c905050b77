//! Drawing primitives in pixel coordinates: text (measured and placed without asking plotters for
//! a font it may not have), strokes and solid or dashed paths.

use crate::figure::TEXT_COLOR;
use crate::fonts::FAMILY;
use plotters::coord::Shift;
use plotters::element::{DashedPathElement, PathElement, Text};
use plotters::prelude::{DrawingArea, DrawingAreaErrorKind, DrawingBackend};
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{Color, FontDesc, FontStyle, FontTransform, RGBColor, ShapeStyle, TextStyle};

/// A drawing error as the message of a warning.
pub(crate) fn area_err<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> String {
    e.to_string()
}

/// The result of a drawing step: an error is a message.
pub(crate) type Res = Result<(), String>;

/// Width in pixels of `s` at `size`: the registered font's advance widths when there is one, an
/// average-glyph estimate otherwise.
pub(crate) fn text_width(s: &str, size: f64, bold: bool) -> i32 {
    let style = if bold { FontStyle::Bold } else { FontStyle::Normal };
    match FontDesc::new(FAMILY, size, style).box_size(s) {
        Ok((w, _)) => w as i32,
        Err(_) => (s.chars().count() as f64 * size * if bold { 0.62 } else { 0.56 }).ceil() as i32,
    }
}

/// Text placement options.
#[derive(Clone, Copy)]
pub(crate) struct TextOpts {
    pub(crate) size: f64,
    pub(crate) bold: bool,
    pub(crate) h: HPos,
    pub(crate) v: VPos,
    pub(crate) vertical: bool,
}

impl TextOpts {
    /// Regular, horizontal text of `size` anchored at (`h`, `v`).
    pub(crate) fn new(size: f64, h: HPos, v: VPos) -> Self {
        TextOpts { size, bold: false, h, v, vertical: false }
    }
}

/// Draws `s` (nothing if empty) at `at` in the text colour.
pub(crate) fn draw_text<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    s: &str,
    at: (i32, i32),
    o: TextOpts,
) -> Res {
    if s.is_empty() {
        return Ok(());
    }
    let mut font = FontDesc::new(FAMILY, o.size, if o.bold { FontStyle::Bold } else { FontStyle::Normal });
    if o.vertical {
        font = font.transform(FontTransform::Rotate270);
    }
    let mut style = TextStyle::from(font).pos(Pos::new(o.h, o.v));
    style.color = TEXT_COLOR.to_backend_color();
    area.draw(&Text::new(s.to_string(), at, style)).map_err(area_err)
}

/// A line style of `color` and `width` pixels.
pub(crate) fn stroke(color: RGBColor, width: u32) -> ShapeStyle {
    color.stroke_width(width)
}

/// A polyline of at least two points, solid or dashed (dash length growing with the width).
pub(crate) fn draw_path<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    pts: Vec<(i32, i32)>,
    style: ShapeStyle,
    dashed: bool,
) -> Res {
    if pts.len() < 2 {
        return Ok(());
    }
    if dashed {
        let dash = 7 + 2 * style.stroke_width as i32;
        area.draw(&DashedPathElement::new(pts, dash, 5, style)).map_err(area_err)
    } else {
        area.draw(&PathElement::new(pts, style)).map_err(area_err)
    }
}
