//! Syntax errors as [`Diagnostic`]s: what was found, what the grammar expected (named for
//! people, not by rule), and a hint for the common mistakes (a reserved word as a name, `**`,
//! `=` for `==`, a missing `{` or closing bracket).

use super::is_item_start;
use crate::ast::Span;
use crate::diag::{join_or, Diagnostic};
use crate::grammar::Rule;
use crate::keywords;
use std::borrow::Cow;

/// How "expected …" messages name a rule; `None` for rules they leave out.
fn rule_name(r: &Rule) -> Option<Cow<'static, str>> {
    if let Some(name) = keywords::expected_name(*r) {
        return Some(Cow::Owned(name));
    }
    Some(Cow::Borrowed(match r {
        Rule::ident => "a name",
        Rule::number => "a number",
        Rule::expr | Rule::primary => "an expression",
        Rule::unit => "a unit",
        Rule::interval => "an interval `[lo, hi]`",
        Rule::props => "`{`",
        Rule::prop => "a `key = value` entry",
        Rule::EOI => "end of file",
        Rule::op_or | Rule::op_and => "an operator",
        Rule::op_eq | Rule::op_ne | Rule::op_le | Rule::op_ge | Rule::op_lt | Rule::op_gt => "an operator",
        Rule::op_add | Rule::op_sub | Rule::op_mul | Rule::op_div | Rule::op_pow => "an operator",
        Rule::index => "`[`",
        Rule::chain_elem => {
            return Some(Cow::Owned(format!("a chain element ({})", keywords::elem_kind_words(false).join(", "))))
        }
        Rule::rate_stmt => "`control_rate` or `plant_rate`",
        Rule::parameterization => "`full`, `knots(p)` or `hold(p)`",
        Rule::interpolation => "`linear` or `cubic`",
        Rule::range_op => "`..`",
        Rule::unit_atom | Rule::unit_name => "a unit",
        _ => return None,
    }))
}

/// The diagnostic of a pest error in the text from `offset` on, with the error's position in
/// `source`.
pub(super) fn syntax_error(e: &pest::error::Error<Rule>, offset: usize, source: &str) -> (usize, Diagnostic) {
    use pest::error::{ErrorVariant, InputLocation};
    let pos = match e.location {
        InputLocation::Pos(p) => p + offset,
        InputLocation::Span((a, _)) => a + offset,
    };
    let found = source[pos..].chars().next();
    let word_len: usize =
        source[pos..].chars().take_while(|c| c.is_alphanumeric() || *c == '_').map(char::len_utf8).sum();
    let end = pos + if word_len > 0 { word_len } else { found.map_or(0, |c| c.len_utf8()) };
    let found_text = match found {
        None => "end of file".to_string(),
        Some(c) if c.is_alphanumeric() || c == '_' => {
            let w: String = source[pos..].chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
            format!("`{w}`")
        }
        Some(c) => format!("`{c}`"),
    };
    let mut expected: Vec<Cow<str>> = match &e.variant {
        ErrorVariant::ParsingError { positives, .. } => positives.iter().filter_map(rule_name).collect(),
        ErrorVariant::CustomError { .. } => Vec::new(),
    };
    expected.sort_unstable();
    expected.dedup();
    if let Some((at, header)) = missing_item_brace(source, pos) {
        let w: String = source[at..].chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
        let what = match source[at..].chars().next() {
            None => "end of file".to_string(),
            Some(_) if !w.is_empty() => format!("`{w}`"),
            Some(c) => format!("`{c}`"),
        };
        let d = Diagnostic::error(
            format!("expected `{{` after `{header}`, found {what}"),
            Span::new(at, at),
            "expected `{`",
        )
        .with_help(format!("an item's body is written in braces: `{header} {{ … }}`"));
        return (at, d);
    }
    let msg = format!("unexpected {found_text}");
    let label =
        if expected.is_empty() { "not expected here".to_string() } else { format!("expected {}", join_or(&expected)) };
    let mut d = Diagnostic::error(msg, Span::new(pos, end.max(pos)), label);
    let unclosed = unclosed_bracket(source, pos);
    if let Some(h) = syntax_help(source, pos, &expected) {
        d = d.with_help(h);
    } else if let Some((_, c)) = unclosed {
        let close = match c {
            '(' => ')',
            '[' => ']',
            _ => '}',
        };
        d = d.with_help(format!("is a `{close}` missing?"));
    }
    if let Some((at, c)) = unclosed {
        d = d.with_note(Span::new(at, at + 1), format!("this `{c}` is not closed"));
    }
    (pos, d)
}

/// Where an item's header at `pos` (`model NAME`, `problem NAME for MODEL`, `scenario NAME for
/// PROBLEM`), complete in itself, is not followed by `{`: the position after it and the header.
/// (The grammar then fails the whole item, and pest reports its first word.)
fn missing_item_brace(source: &str, pos: usize) -> Option<(usize, String)> {
    let rest = &source[pos..];
    let word =
        |s: &str| -> usize { s.chars().take_while(|c| c.is_alphanumeric() || *c == '_').map(char::len_utf8).sum() };
    let skip_ws = |s: &str| -> usize { s.chars().take_while(|c| c.is_whitespace()).map(char::len_utf8).sum() };
    let kw_len = word(rest);
    let kw = &rest[..kw_len];
    let parts = match kw {
        "model" => 1,
        "problem" | "scenario" => 3,
        _ => return None,
    };
    let mut at = kw_len;
    for i in 0..parts {
        let ws = skip_ws(&rest[at..]);
        if ws == 0 {
            return None;
        }
        at += ws;
        let n = word(&rest[at..]);
        if n == 0 || (i == 1 && &rest[at..at + n] != "for") {
            return None;
        }
        at += n;
    }
    let header = rest[..at].split_whitespace().collect::<Vec<_>>().join(" ");
    at += skip_ws(&rest[at..]);
    (!rest[at..].starts_with('{')).then(|| (pos + at, header))
}

/// The innermost bracket still open at `pos` (skipping comments), with its position.
fn unclosed_bracket(source: &str, pos: usize) -> Option<(usize, char)> {
    let b = source.as_bytes();
    let mut stack: Vec<(usize, char)> = Vec::new();
    let mut i = 0;
    while i < pos.min(b.len()) {
        match b[i] {
            b'/' if b.get(i + 1) == Some(&b'/') => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
                continue;
            }
            b'/' if b.get(i + 1) == Some(&b'*') => {
                i += 2;
                while i + 1 < b.len() && !(b[i] == b'*' && b[i + 1] == b'/') {
                    i += 1;
                }
                i += 2;
                continue;
            }
            c @ (b'(' | b'[' | b'{') => stack.push((i, c as char)),
            b')' | b']' | b'}' => {
                stack.pop();
            }
            _ => {}
        }
        i += 1;
    }
    let (at, c) = stack.last().copied()?;
    let close = match c {
        '(' => ')',
        '[' => ']',
        _ => '}',
    };
    // Only worth a note where the bracket really cannot be closed any more: at the end of the
    // file, at a closing bracket of another kind, or at the next top-level item.
    let next = source[pos..].trim_start().chars().next();
    let missing = match next {
        None => true,
        Some(n @ (')' | ']' | '}')) => n != close,
        _ => is_item_start(source, pos),
    };
    missing.then_some((at, c))
}

/// A hint for the common mistakes at `pos`, given what was expected there.
fn syntax_help(source: &str, pos: usize, expected: &[Cow<str>]) -> Option<String> {
    let rest = &source[pos..];
    let word: String = rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
    if keywords::is_reserved(&word) && expected.iter().any(|e| e == "a name") {
        return Some(format!("`{word}` is a reserved word and cannot be used as a name"));
    }
    if rest.starts_with("**") || (rest.starts_with('*') && source[..pos].ends_with('*')) {
        return Some("powers are written `a^b`".into());
    }
    if rest.starts_with('=') && !rest.starts_with("==") {
        return Some("comparisons use `==`; bindings are `name = value` after `let`, `param` or `const`".into());
    }
    if rest.starts_with('}') {
        return Some("a block may be missing a statement or have an unfinished one just before this".into());
    }
    None
}
