//! The layout of the emitted text as rustfmt lays it out (generated files pass `rustfmt
//! --check` with rustfmt's defaults): widths, signatures, calls, array items, literals.

use std::fmt::Write;

/// rustfmt's default line width (generated files carry no rustfmt.toml of their own).
pub(super) const WIDTH: usize = 100;

/// rustfmt's default `array_width` and `fn_call_width` (60 % of the line width): longer array
/// literals and argument lists are broken over lines.
pub(super) const ARRAY_WIDTH: usize = 60;

/// Widest line (with its `;`) the bodies are written in: rustfmt's 100, less the indent of a
/// split kernel's parts.
pub(super) const LINE_WIDTH: usize = 95;

/// rustfmt's `single_line_let_else_max_width` (half the line width by default): longer
/// `let … else { return };` statements are broken over three lines.
pub(super) const LET_ELSE_WIDTH: usize = 50;

/// Appends `text` with every non-empty line indented by `indent`.
pub(crate) fn indented(s: &mut String, indent: &str, text: &str) {
    for line in text.lines() {
        if line.is_empty() {
            s.push('\n');
        } else {
            let _ = writeln!(s, "{indent}{line}");
        }
    }
}

/// `head(params) {` on one line if it fits in the width at `indent`, else one parameter a line.
pub(super) fn signature(s: &mut String, indent: &str, head: &str, params: &[String], tail: &str) {
    let one = format!("{indent}{head}({}){tail} {{", params.join(", "));
    if one.len() <= WIDTH {
        let _ = writeln!(s, "{one}");
        return;
    }
    let _ = writeln!(s, "{indent}{head}(");
    for p in params {
        let _ = writeln!(s, "{indent}    {p},");
    }
    let _ = writeln!(s, "{indent}){tail} {{");
}

/// `name(args);` at `indent`, laid out as rustfmt does.
pub(super) fn call(s: &mut String, indent: &str, name: &str, args: &[String]) {
    let one = format!("{indent}{name}({});", args.join(", "));
    if one.len() <= WIDTH && args.join(", ").chars().count() <= ARRAY_WIDTH {
        let _ = writeln!(s, "{one}");
        return;
    }
    let _ = writeln!(s, "{indent}{name}(");
    for a in args {
        let _ = writeln!(s, "{indent}    {a},");
    }
    let _ = writeln!(s, "{indent});");
}

/// `head[items];` laid out as rustfmt does: one line if it fits, else rustfmt's "mixed" layout
/// for short items and one item per line otherwise.
pub(super) fn array_item(s: &mut String, doc: &str, head: &str, items: &[String]) {
    let _ = writeln!(s, "/// {doc}");
    let bracketed = format!("[{}]", items.join(", "));
    let one_line = format!("{head}{bracketed};");
    if one_line.len() <= WIDTH && bracketed.chars().count() <= ARRAY_WIDTH {
        let _ = writeln!(s, "{one_line}");
        return;
    }
    let _ = writeln!(s, "{head}[");
    array_lines(s, "", items, WIDTH);
    let _ = writeln!(s, "];");
}

/// The items of an array literal broken over lines at `indent` as rustfmt breaks them: short
/// items (at most 10 bytes) several to a line of at most `width` bytes ("mixed" layout), longer
/// ones one a line.
pub(crate) fn array_lines(s: &mut String, indent: &str, items: &[String], width: usize) {
    if items.iter().all(|i| i.len() <= 10) {
        let mut line = format!("{indent}   ");
        for item in items {
            if line.len() + 1 + item.len() + 1 > width {
                let _ = writeln!(s, "{line}");
                line = format!("{indent}   ");
            }
            line.push(' ');
            line.push_str(item);
            line.push(',');
        }
        let _ = writeln!(s, "{line}");
    } else {
        for item in items {
            let _ = writeln!(s, "{indent}    {item},");
        }
    }
}

/// A Rust string literal.
pub(super) fn string_lit(x: &str) -> String {
    format!("{x:?}")
}

/// An `f64` constant as a Rust expression that reads back bit for bit.
pub(crate) fn f64_expr(x: f64) -> String {
    if x.is_nan() {
        "f64::NAN".into()
    } else if x == f64::INFINITY {
        "f64::INFINITY".into()
    } else if x == f64::NEG_INFINITY {
        "f64::NEG_INFINITY".into()
    } else {
        let t = format!("{x:?}");
        if t.contains(['.', 'e', 'E']) {
            t
        } else {
            format!("{t}.0")
        }
    }
}
