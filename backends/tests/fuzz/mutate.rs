//! The mutations: a light lexer of `.ocp` text and the random edits ([`mutate`]).

use super::seeds::{Rng, Seed};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tk {
    Num,
    Word,
    Space,
    Punct,
}

/// Splits source text into numbers (`2`, `0.25`, `.5`, `1e-4`, `400e3`; `0..n` is `0`, `.`,
/// `.`, `n`), words, runs of whitespace and single other characters. Joining gives the text.
pub fn lex(src: &str) -> Vec<(Tk, String)> {
    let c: Vec<char> = src.chars().collect();
    let digit = |i: usize| c.get(i).is_some_and(|d| d.is_ascii_digit());
    let mut out = Vec::new();
    let mut i = 0;
    while i < c.len() {
        let start = i;
        let kind = if digit(i) || (c[i] == '.' && digit(i + 1) && (i == 0 || c[i - 1] != '.')) {
            while digit(i) {
                i += 1;
            }
            if c.get(i) == Some(&'.') && c.get(i + 1) != Some(&'.') {
                i += 1;
                while digit(i) {
                    i += 1;
                }
            }
            if matches!(c.get(i), Some('e' | 'E')) {
                let j = if matches!(c.get(i + 1), Some('+' | '-')) { i + 2 } else { i + 1 };
                if digit(j) {
                    i = j;
                    while digit(i) {
                        i += 1;
                    }
                }
            }
            Tk::Num
        } else if c[i].is_ascii_alphabetic() || c[i] == '_' {
            while c.get(i).is_some_and(|d| d.is_ascii_alphanumeric() || *d == '_') {
                i += 1;
            }
            Tk::Word
        } else if c[i].is_whitespace() {
            while c.get(i).is_some_and(|d| d.is_whitespace()) {
                i += 1;
            }
            Tk::Space
        } else {
            i += 1;
            Tk::Punct
        };
        out.push((kind, c[start..i].iter().collect()));
    }
    out
}

pub fn join(toks: &[(Tk, String)]) -> String {
    toks.iter().map(|(_, s)| s.as_str()).collect()
}

/// The source without `//` comments and blank lines.
pub fn strip_comments(src: &str) -> String {
    let mut out = String::new();
    for line in src.lines() {
        let code = match line.find("//") {
            Some(at) => &line[..at],
            None => line,
        };
        if !code.trim().is_empty() {
            out.push_str(code.trim_end());
            out.push('\n');
        }
    }
    out
}

/// Index of the previous (`back`) or next token that is not whitespace.
pub fn neighbour(toks: &[(Tk, String)], i: usize, back: bool) -> Option<usize> {
    if back {
        (0..i).rev().find(|&j| toks[j].0 != Tk::Space)
    } else {
        (i + 1..toks.len()).find(|&j| toks[j].0 != Tk::Space)
    }
}

pub fn is(toks: &[(Tk, String)], i: Option<usize>, text: &str) -> bool {
    i.is_some_and(|i| toks[i].1 == text)
}

/// A number as a literal the grammar reads back.
pub fn literal(v: f64) -> String {
    let s = format!("{v:e}");
    // `{:e}` gives `2.5e-1`: valid, short and exact; integers stay plain.
    if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{v}")
    } else {
        s
    }
}

/// Joint properties a mutation may drop or duplicate.
pub const PROPERTIES: &[&str] =
    &["damping", "spring", "com", "inertia", "theta", "alpha", "d", "a", "mass", "radius", "kd", "fill_rate", "range"];

/// Statements (first word of a line) a mutation may drop or duplicate.
pub const STATEMENTS: &[&str] =
    &["gravity", "terminal", "subject", "inputs", "solver", "reference", "param", "revolute", "rigid", "continuum"];

/// The end (exclusive) of the value that starts after token `eq`: the next `,`, closing bracket
/// or line break at depth 0.
pub fn value_end(toks: &[(Tk, String)], eq: usize) -> usize {
    let mut depth = 0i32;
    for (j, (_, s)) in toks.iter().enumerate().skip(eq + 1) {
        match s.as_str() {
            "(" | "[" | "{" => depth += 1,
            ")" | "]" | "}" if depth == 0 => return j,
            ")" | "]" | "}" => depth -= 1,
            "," if depth == 0 => return j,
            _ => {}
        }
        if toks[j].0 == Tk::Space && s.contains('\n') && depth == 0 {
            return j;
        }
    }
    toks.len()
}

/// Applies one random edit; returns the edited text and a short description of the edit.
pub fn mutate_once(src: &str, seed: &Seed, rng: &mut Rng) -> (String, String) {
    let mut toks = lex(src);
    let pick = |rng: &mut Rng, at: &[usize]| if at.is_empty() { None } else { Some(at[rng.below(at.len())]) };
    let roll = rng.below(100);
    match roll {
        // Scale a non-zero literal (now and then: set it to 0).
        0..=34 => {
            let at: Vec<usize> = (0..toks.len())
                .filter(|&i| toks[i].0 == Tk::Num && toks[i].1.parse::<f64>().is_ok_and(|v| v != 0.0))
                .collect();
            if let Some(i) = pick(rng, &at) {
                let v: f64 = toks[i].1.parse().unwrap_or(1.0);
                let new = if rng.chance(0.08) { 0.0 } else { v * 10f64.powf(rng.uniform(-1.0, 1.0)) };
                let what = format!("scale {} → {}", toks[i].1, literal(new));
                toks[i].1 = literal(new);
                return (join(&toks), what);
            }
        }
        // Redraw an integer literal as a count.
        35..=54 => {
            let at: Vec<usize> = (0..toks.len())
                .filter(|&i| toks[i].0 == Tk::Num && toks[i].1.bytes().all(|b| b.is_ascii_digit()))
                .collect();
            if let Some(i) = pick(rng, &at) {
                let prev = neighbour(&toks, i, true);
                let prev2 = prev.and_then(|p| neighbour(&toks, p, true));
                let new = if is(&toks, prev, "horizon") {
                    rng.between(1, 60)
                } else if is(&toks, prev, "(") && (is(&toks, prev2, "knots") || is(&toks, prev2, "hold")) {
                    rng.between(1, 10)
                } else {
                    rng.between(if toks[i].1 == "0" { 0 } else { 1 }, seed.max_count)
                };
                let what = format!("count {} → {new}", toks[i].1);
                toks[i].1 = new.to_string();
                return (join(&toks), what);
            }
        }
        // Flip the sign of `name = literal` (or remove the `-` of `name = -literal`).
        55..=69 => {
            let at: Vec<usize> = (0..toks.len())
                .filter(|&i| {
                    let p = neighbour(&toks, i, true);
                    toks[i].0 == Tk::Num
                        && (is(&toks, p, "=")
                            || (is(&toks, p, "-") && is(&toks, p.and_then(|p| neighbour(&toks, p, true)), "=")))
                })
                .collect();
            if let Some(i) = pick(rng, &at) {
                let p = neighbour(&toks, i, true).unwrap_or(i);
                let what = format!("flip sign of {}", toks[i].1);
                if toks[p].1 == "-" {
                    toks[p].1.clear();
                } else {
                    toks[i].1 = format!("-{}", toks[i].1);
                }
                return (join(&toks), what);
            }
        }
        // Swap a binary + and -.
        70..=79 => {
            let at: Vec<usize> = (0..toks.len())
                .filter(|&i| {
                    (toks[i].1 == "+" || toks[i].1 == "-")
                        && neighbour(&toks, i, true).is_some_and(|p| {
                            matches!(toks[p].0, Tk::Num | Tk::Word) || toks[p].1 == ")" || toks[p].1 == "]"
                        })
                })
                .collect();
            if let Some(i) = pick(rng, &at) {
                toks[i].1 = if toks[i].1 == "+" { "-".into() } else { "+".into() };
                return (join(&toks), format!("swap to {}", toks[i].1));
            }
        }
        // Swap * and /.
        80..=84 => {
            let at: Vec<usize> = (0..toks.len()).filter(|&i| toks[i].1 == "*" || toks[i].1 == "/").collect();
            if let Some(i) = pick(rng, &at) {
                toks[i].1 = if toks[i].1 == "*" { "/".into() } else { "*".into() };
                return (join(&toks), format!("swap to {}", toks[i].1));
            }
        }
        // Drop or duplicate a joint property.
        85..=94 => {
            let at: Vec<usize> = (0..toks.len())
                .filter(|&i| {
                    toks[i].0 == Tk::Word
                        && PROPERTIES.contains(&toks[i].1.as_str())
                        && is(&toks, neighbour(&toks, i, false), "=")
                        && !is(&toks, neighbour(&toks, i, false).and_then(|e| neighbour(&toks, e, false)), "=")
                        && neighbour(&toks, i, true).is_some_and(|p| toks[p].1 == "," || toks[p].1 == "{")
                })
                .collect();
            if let Some(i) = pick(rng, &at) {
                let eq = neighbour(&toks, i, false).unwrap_or(i);
                let end = value_end(&toks, eq);
                let text = join(&toks[i..end]);
                let what = format!("{} property `{}`", if roll < 92 { "drop" } else { "duplicate" }, toks[i].1);
                if roll < 92 {
                    let prev = neighbour(&toks, i, true).unwrap_or(i);
                    if toks[prev].1 == "," {
                        toks.drain(prev..end);
                    } else {
                        let after = if toks.get(end).is_some_and(|t| t.1 == ",") { end + 1 } else { end };
                        toks.drain(i..after);
                    }
                } else {
                    toks.insert(end, (Tk::Punct, format!(", {text}")));
                }
                return (join(&toks), what);
            }
        }
        // Drop or duplicate a statement line.
        _ => {
            let lines: Vec<&str> = src.split_inclusive('\n').collect();
            let at: Vec<usize> = (0..lines.len())
                .filter(|&i| STATEMENTS.iter().any(|s| lines[i].trim_start().split([' ', '{']).next() == Some(s)))
                .collect();
            if let Some(i) = pick(rng, &at) {
                let mut out: Vec<&str> = lines.clone();
                let drop = rng.chance(0.7);
                if drop {
                    out.remove(i);
                } else {
                    out.insert(i, lines[i]);
                }
                let what = format!("{} line `{}`", if drop { "drop" } else { "duplicate" }, lines[i].trim());
                return (out.concat(), what);
            }
        }
    }
    (src.to_string(), "no-op".into())
}

/// One to four edits of the seed's text.
pub fn mutate(seed: &Seed, rng: &mut Rng) -> (String, Vec<String>) {
    let mut src = strip_comments(seed.text);
    let mut edits = Vec::new();
    for _ in 0..rng.between(1, 4) {
        let (s, what) = mutate_once(&src, seed, rng);
        src = s;
        edits.push(what);
    }
    (src, edits)
}
