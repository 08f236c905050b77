//! Syntax errors as [`Diagnostic`]s: what was found, what the grammar expected (named for
//! people, not by rule), and a hint for the common mistakes (a reserved word as a name, `**`,
//! `=` for `==`, a missing `{` or closing bracket).

use super::is_item_start;
use crate::ast::Span;
use crate::diag::Diagnostic;
use crate::grammar::Rule;

fn rule_name(r: &Rule) -> Option<&'static str> {
    Some(match r {
        Rule::ident => "a name",
        Rule::number => "a number",
        Rule::expr | Rule::primary => "an expression",
        Rule::unit => "a unit",
        Rule::interval => "an interval `[lo, hi]`",
        Rule::props => "`{`",
        Rule::prop => "a `key = value` entry",
        Rule::model => "`model`",
        Rule::problem => "`problem`",
        Rule::scenario => "`scenario`",
        Rule::const_decl => "`const`",
        Rule::EOI => "end of file",
        Rule::op_or | Rule::op_and => "an operator",
        Rule::op_eq | Rule::op_ne | Rule::op_le | Rule::op_ge | Rule::op_lt | Rule::op_gt => "an operator",
        Rule::op_add | Rule::op_sub | Rule::op_mul | Rule::op_div | Rule::op_pow => "an operator",
        Rule::index => "`[`",
        Rule::param_decl => "`param`",
        Rule::state_decl => "`state`",
        Rule::input_decl => "`input`",
        Rule::der_stmt => "`der`",
        Rule::let_stmt => "`let`",
        Rule::gravity_stmt => "`gravity`",
        Rule::chain_block => "`chain`",
        Rule::actuator_decl => "`actuator`",
        Rule::model_for | Rule::chain_for => "`for`",
        Rule::chain_elem => "a chain element (`revolute`, `prismatic`, `fixed`, `continuum`, `rigid`)",
        Rule::horizon_stmt => "`horizon`",
        Rule::step_stmt => "`step`",
        Rule::reference_decl => "`reference`",
        Rule::minimize_stmt => "`minimize`",
        Rule::terminal_stmt => "`terminal`",
        Rule::subject_stmt => "`subject to`",
        Rule::inputs_stmt => "`inputs`",
        Rule::solver_stmt => "`solver`",
        Rule::parameterization => "`full`, `knots(p)` or `hold(p)`",
        Rule::interpolation => "`linear` or `cubic`",
        Rule::duration_stmt => "`duration`",
        Rule::initial_stmt => "`initial`",
        Rule::at_stmt => "`at`",
        Rule::mismatch_stmt => "`mismatch`",
        Rule::disturbance_stmt => "`disturbance`",
        Rule::noise_stmt => "`noise`",
        Rule::rate_stmt => "`control_rate` or `plant_rate`",
        Rule::seed_stmt => "`seed`",
        Rule::kw_adaptive => "`adaptive`",
        Rule::kw_model => "`model`",
        Rule::kw_problem => "`problem`",
        Rule::kw_scenario => "`scenario`",
        Rule::kw_const => "`const`",
        Rule::kw_let => "`let`",
        Rule::kw_param => "`param`",
        Rule::kw_state => "`state`",
        Rule::kw_input => "`input`",
        Rule::kw_der => "`der`",
        Rule::kw_gravity => "`gravity`",
        Rule::kw_chain => "`chain`",
        Rule::kw_actuator => "`actuator`",
        Rule::kw_for => "`for`",
        Rule::kw_in => "`in`",
        Rule::kw_then => "`then`",
        Rule::kw_else => "`else`",
        Rule::kw_knots => "`knots`",
        Rule::kw_hold => "`hold`",
        Rule::kw_horizon => "`horizon`",
        Rule::kw_step => "`step`",
        Rule::kw_reference => "`reference`",
        Rule::kw_minimize => "`minimize`",
        Rule::kw_terminal => "`terminal`",
        Rule::kw_subject => "`subject to`",
        Rule::kw_to => "`to`",
        Rule::kw_inputs => "`inputs`",
        Rule::kw_solver => "`solver`",
        Rule::kw_duration => "`duration`",
        Rule::kw_initial => "`initial`",
        Rule::kw_at => "`at`",
        Rule::kw_mismatch => "`mismatch`",
        Rule::kw_disturbance => "`disturbance`",
        Rule::kw_noise => "`noise`",
        Rule::kw_seed => "`seed`",
        Rule::range_op => "`..`",
        Rule::unit_atom | Rule::unit_name => "a unit",
        _ => return None,
    })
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
    let mut expected: Vec<&str> = match &e.variant {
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

fn syntax_help(source: &str, pos: usize, expected: &[&str]) -> Option<String> {
    let rest = &source[pos..];
    let word: String = rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
    let reserved = [
        "model", "problem", "scenario", "param", "state", "input", "der", "let", "const", "for", "in", "if", "then",
        "else", "and", "or", "not", "chain", "actuator", "gravity", "true", "false",
    ];
    if reserved.contains(&word.as_str()) && expected.contains(&"a name") {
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

/// `a`, `a or b`, `a, b or c`.
fn join_or(xs: &[&str]) -> String {
    match xs.len() {
        0 => String::new(),
        1 => xs[0].to_string(),
        _ => format!("{} or {}", xs[..xs.len() - 1].join(", "), xs[xs.len() - 1]),
    }
}
