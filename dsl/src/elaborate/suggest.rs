//! Suggestions for unknown names: the closest known name by edit distance.

use crate::ast;
use crate::diag::Diagnostic;

/// "unknown X `name`" with a suggestion of the closest known name.
pub(crate) fn unknown(what: &str, id: &ast::Ident, known: &[&str]) -> Diagnostic {
    let label = if what == "name" { "not defined".to_string() } else { format!("no {what} of this name") };
    let d = Diagnostic::error(format!("unknown {what} `{}`", id.name), id.span, label);
    match closest(&id.name, known) {
        Some(s) => d.with_help(format!("did you mean `{s}`?")),
        None if known.is_empty() => d,
        None if known.len() <= 12 => d.with_help(format!("known: {}", known.join(", "))),
        None => d,
    }
}

/// The known name within a small edit distance, if any.
pub(crate) fn closest<'k>(name: &str, known: &[&'k str]) -> Option<&'k str> {
    // One edit per three characters; names of one or two characters get no guess.
    let limit = name.chars().count() / 3;
    if limit == 0 {
        return None;
    }
    known
        .iter()
        .map(|k| (edit_distance(name, k), *k))
        .filter(|(d, _)| *d <= limit)
        .min_by_key(|(d, k)| (*d, k.len()))
        .map(|(_, k)| k)
}

fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for i in 1..=a.len() {
        let mut cur = vec![i; b.len() + 1];
        for j in 1..=b.len() {
            let sub = prev[j - 1] + usize::from(a[i - 1] != b[j - 1]);
            cur[j] = sub.min(prev[j] + 1).min(cur[j - 1] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}
