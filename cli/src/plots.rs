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

use plotters::coord::Shift;
use plotters::element::{Circle, DashedPathElement, PathElement, Rectangle, Text};
use plotters::prelude::{
    BitMapBackend, DrawingArea, DrawingAreaErrorKind, DrawingBackend, IntoDrawingArea, SVGBackend,
};
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{
    Color, FontDesc, FontFamily, FontStyle, FontTransform, RGBAColor, RGBColor, ShapeStyle, TextStyle,
};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// One line of a plot.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label (an empty name leaves the series out of the legend).
    pub name: String,
    /// x values (paired with `y`; extra values of the longer one are ignored).
    pub x: Vec<f64>,
    /// y values.
    pub y: Vec<f64>,
    /// dashed (commands, references)
    pub dashed: bool,
}

/// One panel (own y axis) of a stacked figure sharing the x axis.
#[derive(Clone, Debug)]
pub struct Panel {
    /// Panel title, shown above the panel (may be empty).
    pub title: String,
    /// y-axis label, with units.
    pub y_label: String,
    /// The lines of the panel.
    pub series: Vec<Series>,
}

/// Files written and warnings.
#[derive(Clone, Debug, Default)]
pub struct PlotOutcome {
    /// The files written, SVG and PNG.
    pub written: Vec<PathBuf>,
    /// Problems that did not stop the run (a missing font, a failed write), each once.
    pub warnings: Vec<String>,
}

impl PlotOutcome {
    /// Appends another outcome's files and its warnings not already present.
    pub fn merge(&mut self, other: PlotOutcome) {
        self.written.extend(other.written);
        for w in other.warnings {
            self.warn(w);
        }
    }

    fn warn(&mut self, w: String) {
        if !self.warnings.contains(&w) {
            self.warnings.push(w);
        }
    }
}

/// One box of a box plot: label and values (quartiles box, median marker, whiskers to the furthest
/// points within 1.5 IQR, outliers as points — the dissertation's convention).
#[derive(Clone, Debug)]
pub struct BoxGroup {
    /// Category label on the x axis (groups with the same label in different series share a slot).
    pub label: String,
    /// The sample; non-finite values are ignored.
    pub values: Vec<f64>,
}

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

// ---------------------------------------------------------------------------------------------
// Fonts

/// The warning returned when a PNG is written without text.
const NO_FONT_WARNING: &str = "no TrueType font found (set OCP_FONT=/path/to/font.ttf); PNG plots have no text";

/// The family name every text style uses and the found font is registered under.
const FAMILY: FontFamily<'static> = FontFamily::SansSerif;

/// Whether PNG text may use the system font (tests force `NoFont`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum FontChoice {
    /// Look the font up (once) and use it when found.
    System,
    /// Write PNGs without text, as on a machine without fonts.
    #[cfg_attr(not(test), allow(dead_code))]
    NoFont,
}

/// The result of the one font lookup.
struct FontState {
    /// A font is registered under "sans-serif".
    available: bool,
    /// A remark for the user (e.g. an unusable `OCP_FONT`).
    note: Option<String>,
}

static FONT_STATE: OnceLock<FontState> = OnceLock::new();

/// Looks for a TrueType font once and registers it for plotters' ab_glyph text.
fn system_font() -> &'static FontState {
    FONT_STATE.get_or_init(|| {
        let mut note = None;
        let env = std::env::var_os("OCP_FONT").filter(|v| !v.is_empty()).map(PathBuf::from);
        if let Some(path) = &env {
            if let Some(bytes) = load_font(path) {
                register(bytes, path);
                return FontState { available: true, note: None };
            }
            note =
                Some(format!("OCP_FONT={} is not a readable TrueType font; looking for a system font", path.display()));
        }
        let fixed = FONT_PATHS.iter().map(PathBuf::from);
        let walked = find_ttf(Path::new("/usr/share/fonts"), 4);
        for path in fixed.chain(walked) {
            if let Some(bytes) = load_font(&path) {
                register(bytes, &path);
                return FontState { available: true, note };
            }
        }
        FontState { available: false, note }
    })
}

/// Common locations of a plain sans-serif TrueType font.
const FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation-sans/LiberationSans-Regular.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
    "/Library/Fonts/Arial.ttf",
    "C:\\Windows\\Fonts\\arial.ttf",
];

/// Reads a font file and checks that ab_glyph can parse it; the bytes live for the whole run.
fn load_font(path: &Path) -> Option<&'static [u8]> {
    let bytes = std::fs::read(path).ok()?;
    if bytes.len() < 12 {
        return None;
    }
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    // Registering under a private name validates the file without touching "sans-serif".
    plotters::style::register_font("ocp-font-probe", FontStyle::Normal, bytes).ok()?;
    Some(bytes)
}

/// Registers `bytes` as "sans-serif" regular, and a bold sibling file (if any) as bold.
fn register(bytes: &'static [u8], path: &Path) {
    let _ = plotters::style::register_font(FAMILY.as_str(), FontStyle::Normal, bytes);
    let bold = bold_sibling(path).and_then(|p| load_font(&p)).unwrap_or(bytes);
    let _ = plotters::style::register_font(FAMILY.as_str(), FontStyle::Bold, bold);
}

/// The bold variant next to a regular font file, for the common families.
fn bold_sibling(path: &Path) -> Option<PathBuf> {
    let name = path.file_name()?.to_str()?;
    let bold = match name {
        "DejaVuSans.ttf" => "DejaVuSans-Bold.ttf".to_string(),
        "arial.ttf" => "arialbd.ttf".to_string(),
        "Arial.ttf" => "Arial Bold.ttf".to_string(),
        n if n.contains("-Regular.") => n.replace("-Regular.", "-Bold."),
        _ => return None,
    };
    let p = path.with_file_name(bold);
    p.is_file().then_some(p)
}

/// The first `*.ttf` under `dir` (files of a folder in name order before its subfolders),
/// descending at most `depth` levels.
fn find_ttf(dir: &Path, depth: usize) -> Option<PathBuf> {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir).ok()?.filter_map(|e| e.ok().map(|e| e.path())).collect();
    entries.sort();
    let is_ttf = |p: &PathBuf| p.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("ttf"));
    if let Some(p) = entries.iter().find(|p| p.is_file() && is_ttf(p)) {
        return Some(p.clone());
    }
    if depth == 0 {
        return None;
    }
    entries.iter().filter(|p| p.is_dir()).find_map(|p| find_ttf(p, depth - 1))
}

// ---------------------------------------------------------------------------------------------
// Figure model: everything in plot coordinates (log10 already applied), laid out by `render`.

/// A figure: a title and vertically stacked axes.
struct Figure {
    size: (u32, u32),
    title: String,
    /// Height reserved for the title.
    header: u32,
    axes: Vec<Axes>,
}

/// One set of axes with its content.
struct Axes {
    title: String,
    x_range: (f64, f64),
    y_range: (f64, f64),
    x_ticks: Vec<(f64, String)>,
    y_ticks: Vec<(f64, String)>,
    /// Minor grid lines (log axes).
    y_minor: Vec<f64>,
    /// Vertical grid lines at the x ticks (off for categorical x).
    x_grid: bool,
    x_desc: String,
    y_desc: String,
    items: Vec<Item>,
    legend: Vec<LegendEntry>,
}

/// Something drawn inside the axes.
enum Item {
    /// A polyline, broken at non-finite points.
    Line { pts: Vec<(f64, f64)>, color: RGBColor, width: u32, dashed: bool },
    /// Point markers.
    Markers { pts: Vec<(f64, f64)>, color: RGBColor, radius: u32, filled: bool },
    /// A filled, outlined rectangle between two corners.
    Rect { a: (f64, f64), b: (f64, f64), fill: RGBAColor, stroke: RGBColor },
}

/// One legend row.
struct LegendEntry {
    label: String,
    color: RGBColor,
    kind: LegendKind,
}

enum LegendKind {
    Line { dashed: bool, marker: bool },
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

fn palette(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

const TEXT_COLOR: RGBColor = RGBColor(30, 30, 30);
const FRAME_COLOR: RGBColor = RGBColor(110, 110, 110);
const GRID_COLOR: RGBColor = RGBColor(224, 224, 224);
const MINOR_GRID_COLOR: RGBColor = RGBColor(240, 240, 240);
const REFERENCE_COLOR: RGBColor = RGBColor(70, 70, 70);

const TITLE_SIZE: f64 = 21.0;
const PANEL_TITLE_SIZE: f64 = 15.0;
const DESC_SIZE: f64 = 15.0;
const TICK_SIZE: f64 = 13.0;
const LEGEND_SIZE: f64 = 13.0;

fn pairs(s: &Series) -> Vec<(f64, f64)> {
    s.x.iter().zip(&s.y).map(|(&x, &y)| (x, y)).collect()
}

fn finite(p: &(f64, f64)) -> bool {
    p.0.is_finite() && p.1.is_finite()
}

/// The y transform of an axis: identity, or log10 with non-positive values dropped (NaN).
fn y_map(log_y: bool) -> impl Fn(f64) -> f64 {
    move |y| {
        if !log_y {
            y
        } else if y > 0.0 {
            y.log10()
        } else {
            f64::NAN
        }
    }
}

/// Min and max of the finite values.
fn extent(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values.into_iter().filter(|v| v.is_finite()).fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// An axis range from a data extent: padded by `pad` of the span, widened if degenerate,
/// `default` without data.
fn axis_range(ext: Option<(f64, f64)>, pad: f64, default: (f64, f64)) -> (f64, f64) {
    let Some((lo, hi)) = ext else { return default };
    let span = hi - lo;
    let (lo, hi) = if !span.is_finite() {
        (lo.max(-f64::MAX / 4.0), hi.min(f64::MAX / 4.0))
    } else if span <= f64::EPSILON * lo.abs().max(hi.abs()) || span == 0.0 {
        let d = if lo == 0.0 { 0.5 } else { 0.05 * lo.abs() };
        (lo - d, hi + d)
    } else {
        (lo - pad * span, hi + pad * span)
    };
    if lo < hi && (hi - lo).is_finite() {
        (lo, hi)
    } else {
        default
    }
}

/// A log10 axis range from an extent of log10 values.
fn log_axis_range(ext: Option<(f64, f64)>) -> (f64, f64) {
    match ext {
        Some((lo, hi)) if hi - lo < 1e-9 => (lo - 0.5, hi + 0.5),
        Some((lo, hi)) => {
            let pad = 0.05 * (hi - lo).max(0.5);
            (lo - pad, hi + pad)
        }
        None => (0.0, 1.0),
    }
}

/// "Nice" tick positions (1, 2, 5 × 10^k steps) in `lo..=hi`, about `target` of them, with labels.
/// `min_step` bounds the step from below (1 for counts).
fn linear_ticks(lo: f64, hi: f64, target: usize, min_step: f64) -> Vec<(f64, String)> {
    let span = hi - lo;
    if !(span > 0.0) || !span.is_finite() {
        return Vec::new();
    }
    let raw = (span / target.max(1) as f64).max(min_step);
    let exp = raw.log10().floor();
    let base = 10f64.powf(exp);
    let mult = [1.0, 2.0, 5.0, 10.0].into_iter().find(|m| m * base >= raw * (1.0 - 1e-9)).unwrap_or(10.0);
    let step = mult * base;
    if !(step > 0.0) || !step.is_finite() {
        return Vec::new();
    }
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    if last < first || last - first > 200 {
        return Vec::new();
    }
    let step_exp = step.log10().floor() as i32;
    let mag = lo.abs().max(hi.abs());
    let scientific = !(1e-3..1e5).contains(&mag);
    (first..=last)
        .map(|k| {
            let v = k as f64 * step;
            let v = if (v / step).abs() < 1e-9 { 0.0 } else { v };
            let label = if v == 0.0 && scientific {
                "0".to_string()
            } else if scientific {
                let digits = (v.abs().log10().floor() as i32 - step_exp).clamp(0, 6) as usize;
                fmt_sci(v, digits)
            } else {
                format!("{:.*}", (-step_exp).max(0) as usize, v)
            };
            (v, label)
        })
        .collect()
}

/// `v` in scientific notation with `digits` decimals, trailing zeros dropped: "2.5e-4", "1e6".
fn fmt_sci(v: f64, digits: usize) -> String {
    let s = format!("{:.*e}", digits, v);
    match s.split_once('e') {
        Some((m, e)) if m.contains('.') => format!("{}e{}", m.trim_end_matches('0').trim_end_matches('.'), e),
        _ => s,
    }
}

/// A compact label for a value of a log axis.
fn fmt_compact(v: f64) -> String {
    let a = v.abs();
    if (1e-3..1e5).contains(&a) {
        let s = format!("{:.6}", v);
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        fmt_sci(v, 3)
    }
}

/// Major (labelled) and minor ticks of a log10 axis spanning `lo..=hi` (in log10 units).
fn log_ticks(lo: f64, hi: f64) -> (Vec<(f64, String)>, Vec<f64>) {
    let (mut major, mut minor) = (Vec::new(), Vec::new());
    let span = hi - lo;
    if !(span > 0.0) || !span.is_finite() || span > 400.0 {
        return (major, minor);
    }
    let mults: &[f64] = if span <= 1.2 {
        &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]
    } else if span <= 3.5 {
        &[1.0, 2.0, 5.0]
    } else {
        &[1.0]
    };
    let decade_step = ((span / 8.0).ceil() as i64).max(1);
    let (e0, e1) = (lo.floor() as i64, hi.ceil() as i64);
    for e in e0..=e1 {
        for m in 1..10 {
            let m = m as f64;
            let t = e as f64 + m.log10();
            if !(lo - 1e-9..=hi + 1e-9).contains(&t) {
                continue;
            }
            if mults.contains(&m) && (m != 1.0 || e.rem_euclid(decade_step) == 0) {
                major.push((t, fmt_compact(m * 10f64.powi(e as i32))));
            } else if span <= 8.0 {
                minor.push(t);
            }
        }
    }
    (major, minor)
}

/// Ticks for a y axis, linear or log.
fn y_ticks(range: (f64, f64), log_y: bool, target: usize) -> (Vec<(f64, String)>, Vec<f64>) {
    if log_y {
        log_ticks(range.0, range.1)
    } else {
        (linear_ticks(range.0, range.1, target, 0.0), Vec::new())
    }
}

fn line_legend(series: &[Series], marker: bool) -> Vec<LegendEntry> {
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

fn line_panels_figure(title: &str, x_label: &str, panels: &[Panel]) -> Figure {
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

fn histogram_figure(title: &str, x_label: &str, values: &[f64], bins: usize, marker: Option<(f64, &str)>) -> Figure {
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

/// Box-plot statistics of a sample.
#[derive(Clone, Debug, PartialEq)]
struct BoxStats {
    q1: f64,
    median: f64,
    q3: f64,
    whisker_lo: f64,
    whisker_hi: f64,
    outliers: Vec<f64>,
}

/// Quartiles (linear interpolation), whiskers to the furthest points within 1.5 IQR of the box,
/// the points beyond as outliers; `None` without finite values.
fn box_stats(values: &[f64]) -> Option<BoxStats> {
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

fn darker(c: RGBColor) -> RGBColor {
    let f = |v: u8| (v as f64 * 0.7) as u8;
    RGBColor(f(c.0), f(c.1), f(c.2))
}

fn box_plot_figure(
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

fn xy_figure(title: &str, x_label: &str, y_label: &str, series: &[Series], log_y: bool) -> Figure {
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

// ---------------------------------------------------------------------------------------------
// Writing and rendering

/// `<stem>.<ext>`, keeping any dots already in the stem.
fn with_ext(stem: &Path, ext: &str) -> PathBuf {
    let mut s = stem.as_os_str().to_owned();
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

/// Renders `fig` to `<stem>.svg` (always with text) and `<stem>.png` (with text when a font is
/// available under `choice`); every failure becomes a warning.
fn write_figure(stem: &Path, fig: &Figure, choice: FontChoice) -> PlotOutcome {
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

fn area_err<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> String {
    e.to_string()
}

type Res = Result<(), String>;

/// Width in pixels of `s` at `size`: the registered font's advance widths when there is one, an
/// average-glyph estimate otherwise.
fn text_width(s: &str, size: f64, bold: bool) -> i32 {
    let style = if bold { FontStyle::Bold } else { FontStyle::Normal };
    match FontDesc::new(FAMILY, size, style).box_size(s) {
        Ok((w, _)) => w as i32,
        Err(_) => (s.chars().count() as f64 * size * if bold { 0.62 } else { 0.56 }).ceil() as i32,
    }
}

/// Text placement options.
#[derive(Clone, Copy)]
struct TextOpts {
    size: f64,
    bold: bool,
    h: HPos,
    v: VPos,
    vertical: bool,
}

impl TextOpts {
    fn new(size: f64, h: HPos, v: VPos) -> Self {
        TextOpts { size, bold: false, h, v, vertical: false }
    }
}

fn draw_text<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, s: &str, at: (i32, i32), o: TextOpts) -> Res {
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

fn stroke(color: RGBColor, width: u32) -> ShapeStyle {
    color.stroke_width(width)
}

fn draw_path<DB: DrawingBackend>(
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

/// Maps plot coordinates to pixels of a plot rectangle.
struct Mapper {
    left: i32,
    right: i32,
    top: i32,
    bottom: i32,
    x: (f64, f64),
    y: (f64, f64),
}

impl Mapper {
    fn px(&self, (x, y): (f64, f64)) -> (i32, i32) {
        let fx = (x - self.x.0) / (self.x.1 - self.x.0);
        let fy = (y - self.y.0) / (self.y.1 - self.y.0);
        let px = self.left as f64 + fx * (self.right - self.left) as f64;
        let py = self.bottom as f64 - fy * (self.bottom - self.top) as f64;
        (px.clamp(-1e5, 1e5).round() as i32, py.clamp(-1e5, 1e5).round() as i32)
    }
}

/// Renders a figure; `text` false draws no text at all (PNG without a font).
fn render<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, fig: &Figure, text: bool) -> Res {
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
fn draw_legend<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, ax: &Axes, map: &Mapper) -> Res {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp_dir(name: &str) -> PathBuf {
        let nanos =
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0);
        let dir = std::env::temp_dir().join(format!("ocp-plots-{name}-{}-{nanos}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// Width and height from a PNG's IHDR chunk, after checking the signature.
    fn png_size(path: &Path) -> (u32, u32) {
        let bytes = std::fs::read(path).unwrap();
        assert!(bytes.len() > 24, "PNG too short");
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
        assert_eq!(&bytes[12..16], b"IHDR");
        let be = |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
        (be(16), be(20))
    }

    fn check_files(out: &PlotOutcome, stem: &Path, size: (u32, u32), names: &[&str]) -> String {
        let svg = with_ext(stem, "svg");
        let png = with_ext(stem, "png");
        assert!(out.written.contains(&svg), "{:?}", out);
        assert!(out.written.contains(&png), "{:?}", out);
        assert_eq!(png_size(&png), size);
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.starts_with("<svg"), "{}", &text[..text.len().min(100)]);
        for n in names {
            assert!(text.contains(n), "SVG lacks {n}");
        }
        text
    }

    fn sine(name: &str, phase: f64, dashed: bool) -> Series {
        let x: Vec<f64> = (0..=500).map(|k| k as f64 * 0.01).collect();
        let y = x.iter().map(|t| (2.0 * t + phase).sin() * 0.8).collect();
        Series { name: name.to_string(), x, y, dashed }
    }

    fn panels() -> Vec<Panel> {
        vec![
            Panel {
                title: "Joint angles".into(),
                y_label: "q [rad]".into(),
                series: vec![sine("q1", 0.0, false), sine("q1 cmd", 0.3, true), sine("q2", 1.0, false)],
            },
            Panel { title: "Inputs".into(), y_label: "τ [N m]".into(), series: vec![sine("tau1", 2.0, false)] },
        ]
    }

    #[test]
    fn line_panels_write_svg_and_png() {
        let dir = tmp_dir("lines");
        let stem = dir.join("tracking");
        let out = line_panels(&stem, "Tracking <test> & co", "time [s]", &panels());
        assert!(out.warnings.is_empty(), "{:?}", out.warnings);
        let svg = check_files(&out, &stem, (1000, 50 + 2 * 250), &["q1 cmd", "tau1", "time [s]", "Joint angles"]);
        assert!(svg.contains("&lt;test&gt; &amp; co"));
    }

    #[test]
    fn histogram_writes_both() {
        let dir = tmp_dir("hist");
        let stem = dir.join("solve.times");
        let values: Vec<f64> = (0..500).map(|k| 1.0 + ((k * 37 % 101) as f64 / 40.0).powi(2)).collect();
        let out = histogram(&stem, "Solve times", "solve time [ms]", &values, 30, Some((5.0, "control period")));
        assert!(out.warnings.is_empty(), "{:?}", out.warnings);
        check_files(&out, &stem, (900, 550), &["control period", "n = 500", "count"]);
    }

    #[test]
    fn box_plot_writes_both() {
        let dir = tmp_dir("box");
        let stem = dir.join("speedup");
        let group = |label: &str, scale: f64| BoxGroup {
            label: label.into(),
            values: (0..40).map(|k| scale * (1.0 + (k as f64 * 0.77).sin() * 0.3)).chain([scale * 3.0]).collect(),
        };
        let series = vec![
            ("panda".to_string(), vec![group("5", 1.0), group("10", 2.0), group("20", 4.0)]),
            ("snake".to_string(), vec![group("5", 0.5), group("10", 1.2), group("40", 8.0)]),
        ];
        for log_y in [false, true] {
            let stem = with_ext(&stem, if log_y { "log" } else { "lin" });
            let out = box_plot(&stem, "Speed-up", "knots", "speed-up [-]", &series, Some(1.0), log_y);
            assert!(out.warnings.is_empty(), "{:?}", out.warnings);
            check_files(&out, &stem, (900, 550), &["panda", "snake", "40"]);
        }
    }

    #[test]
    fn xy_plot_writes_both() {
        let dir = tmp_dir("xy");
        let stem = dir.join("scaling");
        let n: Vec<f64> = (1..=10).map(|k| k as f64 * 2.0).collect();
        let s = |name: &str, p: f64, dashed| Series {
            name: name.into(),
            x: n.clone(),
            y: n.iter().map(|k| 1e-5 * k.powf(p)).collect(),
            dashed,
        };
        let series = vec![s("dense", 3.0, false), s("sparse", 1.5, false), s("O(n)", 1.0, true)];
        for log_y in [false, true] {
            let stem = with_ext(&stem, if log_y { "log" } else { "lin" });
            let out = xy_plot(&stem, "QP solve time", "links", "time [s]", &series, log_y);
            assert!(out.warnings.is_empty(), "{:?}", out.warnings);
            check_files(&out, &stem, (900, 550), &["dense", "sparse", "O(n)"]);
        }
    }

    #[test]
    fn no_font_writes_png_without_text_and_warns() {
        let dir = tmp_dir("nofont");
        let figs = [
            ("lines", line_panels_figure("T", "t", &panels()), (1000, 550)),
            ("hist", histogram_figure("H", "x", &[1.0, 2.0, 2.5, 3.0], 4, Some((2.0, "m"))), (900, 550)),
            (
                "box",
                box_plot_figure(
                    "B",
                    "x",
                    "y",
                    &[("a".into(), vec![BoxGroup { label: "1".into(), values: vec![1.0, 2.0, 3.0] }])],
                    Some(1.0),
                    true,
                ),
                (900, 550),
            ),
            ("xy", xy_figure("X", "x", "y", &[sine("s", 0.0, false)], false), (900, 550)),
        ];
        for (name, fig, size) in figs {
            let stem = dir.join(name);
            let out = write_figure(&stem, &fig, FontChoice::NoFont);
            assert!(out.warnings.iter().any(|w| w == NO_FONT_WARNING), "{:?}", out.warnings);
            assert_eq!(out.warnings.len(), 1, "{:?}", out.warnings);
            check_files(&out, &stem, size, &[]);
        }
    }

    #[test]
    fn nan_and_empty_data_do_not_panic() {
        let dir = tmp_dir("nan");
        let nan = Series {
            name: "nan".into(),
            x: vec![f64::NAN, 1.0, 2.0, f64::INFINITY],
            y: vec![1.0, f64::NAN, 3.0, 4.0],
            dashed: true,
        };
        let all_nan = Series { name: "all nan".into(), x: vec![f64::NAN; 3], y: vec![f64::NAN; 3], dashed: false };
        let empty = Series { name: String::new(), x: vec![], y: vec![], dashed: false };
        let short = Series { name: "short".into(), x: vec![0.0, 1.0, 2.0], y: vec![5.0], dashed: false };
        let huge = Series { name: "huge".into(), x: vec![-1e308, 1e308], y: vec![-1e308, 1e308], dashed: false };
        let series = vec![nan, all_nan, empty, short, huge];
        for choice in [FontChoice::System, FontChoice::NoFont] {
            let outs = vec![
                write_figure(&dir.join("l0"), &line_panels_figure("", "", &[]), choice),
                write_figure(
                    &dir.join("l1"),
                    &line_panels_figure(
                        "t",
                        "x",
                        &[Panel { title: String::new(), y_label: String::new(), series: series.clone() }],
                    ),
                    choice,
                ),
                write_figure(&dir.join("h0"), &histogram_figure("h", "x", &[], 0, Some((f64::NAN, ""))), choice),
                write_figure(&dir.join("h1"), &histogram_figure("h", "x", &[f64::NAN, 2.0, 2.0], 10, None), choice),
                write_figure(
                    &dir.join("h2"),
                    &histogram_figure("h", "x", &[1e300, -1e300, 0.0], 3, Some((0.0, "z"))),
                    choice,
                ),
                write_figure(&dir.join("b0"), &box_plot_figure("b", "x", "y", &[], None, true), choice),
                write_figure(
                    &dir.join("b1"),
                    &box_plot_figure(
                        "b",
                        "x",
                        "y",
                        &[("s".into(), vec![BoxGroup { label: "g".into(), values: vec![f64::NAN, -1.0, 0.0] }])],
                        Some(-1.0),
                        true,
                    ),
                    choice,
                ),
                write_figure(&dir.join("x0"), &xy_figure("x", "x", "y", &series, true), choice),
                write_figure(&dir.join("x1"), &xy_figure("x", "x", "y", &series, false), choice),
                write_figure(&dir.join("x2"), &xy_figure("x", "x", "y", &[], false), choice),
            ];
            for out in outs {
                assert_eq!(out.written.len(), 2, "{:?}", out);
            }
        }
        let out = line_panels(&dir.join("empty"), "", "", &[]);
        assert_eq!(png_size(&with_ext(&dir.join("empty"), "png")), (1000, 300));
        assert_eq!(out.written.len(), 2);
    }

    #[test]
    fn missing_directory_is_a_warning() {
        let stem = std::env::temp_dir().join("ocp-plots-no-such-dir-4711").join("x").join("plot");
        let out = xy_plot(&stem, "t", "x", "y", &[sine("s", 0.0, false)], false);
        assert!(out.written.is_empty());
        assert_eq!(out.warnings.len(), 2, "{:?}", out.warnings);
    }

    #[test]
    fn merge_dedups_warnings() {
        let mut a = PlotOutcome { written: vec!["a.svg".into()], warnings: vec![NO_FONT_WARNING.into()] };
        a.merge(PlotOutcome { written: vec!["b.svg".into()], warnings: vec![NO_FONT_WARNING.into(), "other".into()] });
        assert_eq!(a.written.len(), 2);
        assert_eq!(a.warnings, vec![NO_FONT_WARNING.to_string(), "other".to_string()]);
    }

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

    #[test]
    fn ticks_are_nice() {
        let t = linear_ticks(0.0, 1.0, 5, 0.0);
        let labels: Vec<&str> = t.iter().map(|(_, l)| l.as_str()).collect();
        assert_eq!(labels, ["0.0", "0.2", "0.4", "0.6", "0.8", "1.0"]);
        let t = linear_ticks(0.0, 4e-4, 4, 0.0);
        assert_eq!(t[1].1, "1e-4");
        let (major, _) = log_ticks(-5.0, -1.0);
        let labels: Vec<&str> = major.iter().map(|(_, l)| l.as_str()).collect();
        assert_eq!(labels, ["1e-5", "1e-4", "0.001", "0.01", "0.1"]);
    }
}
