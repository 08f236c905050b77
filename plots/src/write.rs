//! Writing files: a figure rendered to `<stem>.svg` (always with text) and `<stem>.png` (text when
//! a font was found), every failure a warning in the outcome.

use crate::data::PlotOutcome;
use crate::figure::Figure;
use crate::fonts::{system_font, FontChoice, NO_FONT_WARNING};
use crate::render::{area_err, render};
use plotters::prelude::{BitMapBackend, IntoDrawingArea, SVGBackend};
use std::path::{Path, PathBuf};

/// `<stem>.<ext>`, keeping any dots already in the stem.
pub(crate) fn with_ext(stem: &Path, ext: &str) -> PathBuf {
    let mut s = stem.as_os_str().to_owned();
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

/// Renders `fig` to `<stem>.svg` (always with text) and `<stem>.png` (with text when a font is
/// available under `choice`); every failure becomes a warning.
pub(crate) fn write_figure(stem: &Path, fig: &Figure, choice: FontChoice) -> PlotOutcome {
    let mut out = PlotOutcome::default();
    let png_text = match choice {
        FontChoice::System => {
            let state = system_font();
            if let Some(note) = &state.note {
                out.warn(note.clone());
            }
            state.available
        }
        FontChoice::NoFont => false,
    };

    let svg_path = with_ext(stem, "svg");
    let mut svg = String::new();
    let drawn = {
        let root = SVGBackend::with_string(&mut svg, fig.size).into_drawing_area();
        render(&root, fig, true).and_then(|()| root.present().map_err(area_err))
    };
    match drawn {
        Ok(()) => match std::fs::write(&svg_path, svg.as_bytes()) {
            Ok(()) => out.written.push(svg_path),
            Err(e) => out.warn(format!("could not write {}: {e}", svg_path.display())),
        },
        Err(e) => out.warn(format!("could not draw {}: {e}", svg_path.display())),
    }

    let png_path = with_ext(stem, "png");
    if !png_text {
        out.warn(NO_FONT_WARNING.to_string());
    }
    let drawn = {
        let root = BitMapBackend::new(&png_path, fig.size).into_drawing_area();
        render(&root, fig, png_text).and_then(|()| root.present().map_err(area_err))
    };
    match drawn {
        Ok(()) => out.written.push(png_path),
        Err(e) => out.warn(format!("could not write {}: {e}", png_path.display())),
    }
    out
}
