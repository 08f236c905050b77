//! From text to [`ast::File`](crate::ast::File): the pest grammar (`ocp.pest`), a nesting guard,
//! and resynchronisation after errors. After a syntax error the parser resumes at the next
//! top-level keyword, so one run reports an error per broken item.
//!
//! * `ast_builder.rs`: pest pairs to AST nodes (with a Pratt parser for expression precedence).
//! * `syntax_error.rs`: pest errors to [`Diagnostic`]s with what was expected and a hint.

mod ast_builder;
mod syntax_error;

use crate::ast::{File, Span};
use crate::diag::Diagnostic;
use crate::grammar::{Grammar, Rule};
use crate::keywords;
use ast_builder::build_item;
use pest::Parser as _;
use syntax_error::syntax_error;

/// Deepest nesting of brackets, and longest chain of operators that nest to the right (`^`,
/// prefix `-`/`not`), that a file may contain. Deeper input gets a diagnostic instead of
/// exhausting the parser's stack.
pub const MAX_NESTING: usize = 256;

/// Finds the first place where nesting exceeds [`MAX_NESTING`], skipping comments.
fn nesting_violation(source: &str) -> Option<(usize, &'static str)> {
    let b = source.as_bytes();
    let (mut depth, mut chain, mut ifs) = (0usize, 0usize, 0usize);
    // Whether the previous token ends an operand (so a following `-` is binary).
    let mut after_operand = false;
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        if c == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
            continue;
        }
        if c == b'/' && b.get(i + 1) == Some(&b'*') {
            let start = i;
            i += 2;
            while i + 1 < b.len() && !(b[i] == b'*' && b[i + 1] == b'/') {
                i += 1;
            }
            if i + 1 >= b.len() {
                return Some((start, "UNCLOSED_COMMENT"));
            }
            i += 2;
            continue;
        }
        match c {
            // `|a|`: opening when no operand precedes it, closing otherwise.
            b'|' if !after_operand => {
                depth += 1;
                if depth > MAX_NESTING {
                    return Some((i, "brackets are nested"));
                }
            }
            b'|' => {
                depth = depth.saturating_sub(1);
            }
            b'(' | b'[' | b'{' => {
                depth += 1;
                if depth > MAX_NESTING {
                    return Some((i, "brackets are nested"));
                }
                after_operand = false;
            }
            b')' | b']' | b'}' => {
                depth = depth.saturating_sub(1);
                after_operand = true;
            }
            b'^' => {
                chain += 1;
                after_operand = false;
            }
            b'-' if !after_operand => chain += 1,
            b'+' | b'-' | b'*' | b'/' | b',' | b';' | b'=' | b'<' | b'>' => {
                chain = 0;
                after_operand = false;
            }
            c if c.is_ascii_whitespace() => {}
            c if c.is_ascii_alphanumeric() || c == b'_' || c == b'.' => {
                let start = i;
                while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_' || b[i] == b'.') {
                    i += 1;
                }
                let word = &b[start..i];
                if word == b"not" {
                    chain += 1;
                    after_operand = false;
                } else if word == b"if" {
                    // `if` nests until its `else`; `else if` chains nest too.
                    ifs += 1;
                    if ifs > MAX_NESTING {
                        return Some((start, "`if` expressions are nested"));
                    }
                    after_operand = false;
                } else if word == b"else" {
                    let rest = &b[i..];
                    let next_word =
                        rest.iter().skip_while(|c| c.is_ascii_whitespace()).take(3).copied().collect::<Vec<u8>>();
                    let else_if = next_word.starts_with(b"if")
                        && !next_word.get(2).is_some_and(|c| c.is_ascii_alphanumeric() || *c == b'_');
                    if !else_if {
                        ifs = ifs.saturating_sub(1);
                    }
                    after_operand = false;
                } else if word == b"then" {
                    after_operand = false;
                } else {
                    if keywords::item_keywords().any(|k| k.as_bytes() == word) {
                        ifs = 0;
                    }
                    after_operand = true;
                }
                if chain > MAX_NESTING {
                    return Some((start, "operators are chained"));
                }
                continue;
            }
            _ => after_operand = false,
        }
        if chain > MAX_NESTING {
            return Some((i, "operators are chained"));
        }
        i += 1;
    }
    None
}

/// Parses a whole file. Returns the items that parsed and one diagnostic per syntax error.
pub fn parse_file(source: &str) -> (File, Vec<Diagnostic>) {
    let mut file = File::default();
    let mut diags = Vec::new();
    if let Some((pos, what)) = nesting_violation(source) {
        if what == "UNCLOSED_COMMENT" {
            diags.push(
                Diagnostic::error("unclosed block comment", Span::new(pos, pos + 2), "`/*` without `*/`")
                    .with_help("close the comment with `*/`"),
            );
            return (file, diags);
        }
        let end = pos + source[pos..].chars().next().map_or(0, char::len_utf8);
        diags.push(
            Diagnostic::error(format!("{what} more than {MAX_NESTING} deep"), Span::new(pos, end), "too deep")
                .with_help("split the expression with `let` definitions"),
        );
        return (file, diags);
    }
    let mut start = 0usize;
    // Bounded: every round either finishes or moves `start` forward.
    while start <= source.len() {
        let rest = &source[start..];
        match Grammar::parse(Rule::file, rest) {
            Ok(mut pairs) => {
                let top = pairs.next().expect("file rule");
                for p in top.into_inner() {
                    if p.as_rule() != Rule::EOI {
                        file.items.push(build_item(p, start, source));
                    }
                }
                break;
            }
            Err(e) => {
                let (pos, d) = syntax_error(&e, start, source);
                diags.push(d);
                // Keep the items before the broken one: re-parse the prefix up to the start of
                // the item containing the error.
                let item_start = last_item_start(source, start, pos);
                if item_start > start {
                    if let Ok(mut pairs) = Grammar::parse(Rule::file, &source[start..item_start]) {
                        for p in pairs.next().expect("file rule").into_inner() {
                            if p.as_rule() != Rule::EOI {
                                file.items.push(build_item(p, start, source));
                            }
                        }
                    }
                }
                match next_item_start(source, pos.max(item_start + 1)) {
                    Some(n) => start = n,
                    None => break,
                }
            }
        }
    }
    (file, diags)
}

/// Whether an item (a line beginning with a top-level keyword) starts at `i`.
pub(super) fn is_item_start(source: &str, i: usize) -> bool {
    let at_line_start = i == 0 || source[..i].ends_with('\n');
    at_line_start
        && keywords::item_keywords().any(|k| {
            source[i..].starts_with(k) && source[i + k.len()..].chars().next().is_some_and(|c| c.is_whitespace())
        })
}

/// Start (at or after `from`) of the next line that begins with a top-level keyword.
fn next_item_start(source: &str, from: usize) -> Option<usize> {
    let mut i = from.min(source.len());
    while i < source.len() {
        if source.is_char_boundary(i) && is_item_start(source, i) {
            return Some(i);
        }
        i += 1;
    }
    None
}

/// The last item start in `[lo, pos]`, or `lo`.
fn last_item_start(source: &str, lo: usize, pos: usize) -> usize {
    let mut best = lo;
    let mut i = lo;
    while i <= pos.min(source.len().saturating_sub(1)) {
        if source.is_char_boundary(i) && is_item_start(source, i) {
            best = i;
        }
        i += 1;
    }
    best
}
#[cfg(test)]
mod tests {
    use super::*;
    use crate::ast::*;

    #[test]
    fn precedence() {
        let (f, d) = parse_file("const a = -x^2 + 3*y[1] / 2 < 4 and not b or c");
        assert!(d.is_empty(), "{d:?}");
        let Item::Const(bs) = &f.items[0] else { panic!() };
        // ((( -(x^2) + ((3*y[1])/2) ) < 4) and (not b)) or c
        let ExprKind::Binary(BinOp::Or, l, _) = &bs[0].value.kind else { panic!("{:?}", bs[0].value) };
        let ExprKind::Binary(BinOp::And, l, r) = &l.kind else { panic!() };
        assert!(matches!(r.kind, ExprKind::Unary(UnOp::Not, _)));
        let ExprKind::Binary(BinOp::Lt, l, _) = &l.kind else { panic!() };
        let ExprKind::Binary(BinOp::Add, l, _) = &l.kind else { panic!() };
        let ExprKind::Unary(UnOp::Neg, l) = &l.kind else { panic!() };
        assert!(matches!(l.kind, ExprKind::Binary(BinOp::Pow, _, _)));
    }

    #[test]
    fn pendulum_parses() {
        let src = "model pendulum {\n  param m = 1.0 kg, l = 1.0 m, b = 0.1, g = 9.81 m/s^2\n  state q, qd\n  input tau in [-1, 1]\n  der q = qd\n  der qd = (tau - b*qd - m*g*l*sin(q)) / (m*l^2)\n}\n";
        let (f, d) = parse_file(src);
        assert!(d.is_empty(), "{d:?}");
        let Item::Model(m) = &f.items[0] else { panic!() };
        assert_eq!(m.stmts.len(), 5);
        let ModelStmt::Param(ps) = &m.stmts[0] else { panic!() };
        assert_eq!(ps.len(), 4);
        assert_eq!(ps[3].unit.as_ref().unwrap().atoms.len(), 2);
    }

    #[test]
    fn errors_resume_at_next_item() {
        let src = "model a {\n  state x\n  der x = * 2\n}\nmodel b {\n  state y\n  der y = 1 +\n}\nmodel c { state z der z = 0 }\n";
        let (f, d) = parse_file(src);
        assert_eq!(d.len(), 2, "{d:?}");
        assert_eq!(f.items.len(), 1);
        assert_eq!(crate::diag::line_column(src, d[0].span.start), (3, 11));
        assert_eq!(crate::diag::line_column(src, d[1].span.start), (8, 1));
    }
}
