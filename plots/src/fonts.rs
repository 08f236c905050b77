//! Font discovery for PNG text: a TrueType font looked up once at run time (`OCP_FONT`, then common
//! system paths, then a shallow walk of `/usr/share/fonts`) and registered with plotters' ab_glyph
//! text under the family every text style uses. SVG text needs no font.

use plotters::style::{FontFamily, FontStyle};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The warning returned when a PNG is written without text.
pub const NO_FONT_WARNING: &str = "no TrueType font found (set OCP_FONT=/path/to/font.ttf); PNG plots have no text";

/// The family name every text style uses and the found font is registered under.
pub(crate) const FAMILY: FontFamily<'static> = FontFamily::SansSerif;

/// Whether PNG text may use the system font (tests force `NoFont`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum FontChoice {
    /// Look the font up (once) and use it when found.
    System,
    /// Write PNGs without text, as on a machine without fonts.
    #[cfg_attr(not(test), allow(dead_code))]
    NoFont,
}

/// The result of the one font lookup.
pub(crate) struct FontState {
    /// A font is registered under "sans-serif".
    pub(crate) available: bool,
    /// A remark for the user (e.g. an unusable `OCP_FONT`).
    pub(crate) note: Option<String>,
}

static FONT_STATE: OnceLock<FontState> = OnceLock::new();

/// Looks for a TrueType font once and registers it for plotters' ab_glyph text.
pub(crate) fn system_font() -> &'static FontState {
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
