//! Property tests: `check_source` (and rendering its diagnostics) never panics, whatever the text.
//!
//! Inputs are mutations of valid files (the examples of `dsl/LANGUAGE.md`: byte, token and line
//! edits, truncation) and random token soups from the grammar's vocabulary, so that both the
//! parser and the elaborator see almost-valid programs as well as garbage.
//!
//! The total number of inputs is `OCP_FUZZ_CASES` (default 100 000), split evenly across the five
//! properties. A panic fails the test; the input that panicked first is printed in full (the
//! panic is caught only to print it, then resumed), and proptest then prints a shrunk input.

use ocp_dsl::{check_source, diag::render};
use proptest::prelude::*;
use proptest::sample::Index;
use std::sync::atomic::{AtomicBool, Ordering};

const LANGUAGE_MD: &str = include_str!("../LANGUAGE.md");

/// Number of properties the total is split across.
const PROPERTIES: u32 = 5;

/// Cases for one property: `OCP_FUZZ_CASES / PROPERTIES`.
fn cases() -> u32 {
    let total = std::env::var("OCP_FUZZ_CASES").ok().and_then(|s| s.trim().parse::<u32>().ok()).unwrap_or(100_000);
    (total / PROPERTIES).max(1)
}

fn config() -> ProptestConfig {
    ProptestConfig { cases: cases(), max_shrink_iters: 2_000, ..ProptestConfig::default() }
}

/// The `ocp` and `ocp-error` blocks of LANGUAGE.md: the seeds of the mutations.
fn seeds() -> &'static [String] {
    static SEEDS: std::sync::OnceLock<Vec<String>> = std::sync::OnceLock::new();
    SEEDS.get_or_init(|| {
        let mut out = Vec::new();
        let mut cur: Option<String> = None;
        for line in LANGUAGE_MD.lines() {
            let t = line.trim_start();
            match cur.as_mut() {
                None if t.starts_with("```ocp") => cur = Some(String::new()),
                None => {}
                Some(_) if t.trim_end() == "```" => out.push(cur.take().expect("open block")),
                Some(s) => {
                    s.push_str(line);
                    s.push('\n');
                }
            }
        }
        assert!(out.len() >= 10, "LANGUAGE.md should provide at least 10 seed files, found {}", out.len());
        out
    })
}

/// Tokens of the language (and a few near-misses), for insertions and soups.
#[rustfmt::skip]
const VOCAB: &[&str] = &[
    // reserved words
    "model", "problem", "scenario", "param", "state", "input", "der", "let", "const", "for", "in", "if", "then",
    "else", "and", "or", "not", "chain", "actuator", "gravity", "true", "false",
    // contextual keywords and words
    "horizon", "step", "reference", "minimize", "terminal", "subject", "to", "inputs", "solver", "full", "knots",
    "hold", "linear", "cubic", "duration", "initial", "at", "mismatch", "disturbance", "noise", "seed",
    "control_rate", "plant_rate", "adaptive", "standard", "modified", "revolute", "prismatic", "fixed",
    "continuum", "rigid", "torque", "impedance", "pressure", "qp", "empc", "nempc", "mppi", "ddp", "dense",
    // property keys
    "a", "alpha", "d", "theta", "mass", "com", "inertia", "damping", "spring", "height", "radius", "length",
    "kp", "kd", "chambers", "fill_rate", "torque_map", "range", "population", "parents",
    // built-ins
    "sin", "cos", "tan", "exp", "log", "sqrt", "abs", "sign", "atan2", "min", "max", "sum", "dot", "quad",
    "diag", "zeros", "ones", "eye", "transpose", "stumpff", "prev", "pi", "t",
    // names
    "x", "q", "qd", "p", "u", "tau", "m", "k", "goal", "N", "i", "_", "x1",
    // units
    "kg", "mm", "cm", "ms", "s", "rad", "deg", "Nm", "MPa", "kPa", "Pa", "bar", "Hz", "m/s^2", "kg*m^2",
    // numbers
    "0", "1", "2", "3", "0.5", ".5", "1e3", "2.5E-3", "1e308", "1e999", "1e-320", "4294967296", "1.", "00",
    // punctuation and operators
    "+", "-", "*", "/", "^", "**", "==", "!=", "<", "<=", ">", ">=", "=", "*=", "..", "..=", "|", ",", ";", "(",
    ")", "[", "]", "{", "}", ".", "//", "/*", "*/", "\n", "\t", "é", "∞", "\u{0}",
];

/// Characters for byte-level insertions: ASCII punctuation and letters plus some multi-byte ones.
#[rustfmt::skip]
const INSERT_CHARS: &[&str] = &[
    "{", "}", "(", ")", "[", "]", ",", ";", "=", "+", "-", "*", "/", "^", "|", ".", "<", ">", "!", "a", "z", "0", "9",
    "_", " ", "\n", "\r", "\t", "\"", "'", "#", "é", "μ", "∞", "😀", "\u{0}", "\u{feff}",
];

/// Numbers substituted for numbers: boundary values of the checks. Sizes stay at most 100 so that
/// a substituted length cannot make one input take seconds (lengths up to 10^7 are accepted;
/// that is reported separately).
#[rustfmt::skip]
const NUMBERS: &[&str] = &[
    "0", "1", "2", "3", "7", "64", "65", "100", "0.5", "1e-9", "1e-320", "1e308", "1e999", "4294967296", "(-1)",
    "(-0.5)",
];

#[derive(Clone, Debug)]
enum Edit {
    ReplaceNumber(Index, Index),
    ReplaceName(Index, Index),
    DeleteBytes(Index, usize),
    InsertChar(Index, Index),
    ReplaceByte(Index, u8),
    DeleteToken(Index),
    InsertToken(Index, Index),
    ReplaceToken(Index, Index),
    DuplicateToken(Index),
    DuplicateLine(Index),
    SwapLines(Index, Index),
    DeleteLine(Index),
    Truncate(Index),
}

fn byte_edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<Index>(), 1usize..8).prop_map(|(i, n)| Edit::DeleteBytes(i, n)),
        (any::<Index>(), any::<Index>()).prop_map(|(i, c)| Edit::InsertChar(i, c)),
        (any::<Index>(), any::<u8>()).prop_map(|(i, b)| Edit::ReplaceByte(i, b)),
        any::<Index>().prop_map(Edit::Truncate),
    ]
}

fn token_edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        any::<Index>().prop_map(Edit::DeleteToken),
        (any::<Index>(), any::<Index>()).prop_map(|(i, t)| Edit::InsertToken(i, t)),
        (any::<Index>(), any::<Index>()).prop_map(|(i, t)| Edit::ReplaceToken(i, t)),
        any::<Index>().prop_map(Edit::DuplicateToken),
    ]
}

/// Edits that mostly keep the syntax valid, to exercise the elaborator's checks.
fn value_edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<Index>(), any::<Index>()).prop_map(|(i, n)| Edit::ReplaceNumber(i, n)),
        (any::<Index>(), any::<Index>()).prop_map(|(i, n)| Edit::ReplaceName(i, n)),
    ]
}

fn line_edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        any::<Index>().prop_map(Edit::DuplicateLine),
        (any::<Index>(), any::<Index>()).prop_map(|(a, b)| Edit::SwapLines(a, b)),
        any::<Index>().prop_map(Edit::DeleteLine),
        any::<Index>().prop_map(Edit::Truncate),
    ]
}

/// Splits text into tokens: words (letters, digits, `_`, and `.` before a digit, so `2.5e3` and
/// `.5` are one token but `0..n` is three), runs of whitespace, and single other characters.
/// Concatenating the tokens gives the text back.
fn tokens(s: &str) -> Vec<&str> {
    let word = |c: char| c.is_alphanumeric() || c == '_';
    let mut out = Vec::new();
    let mut rest = s;
    while let Some(c) = rest.chars().next() {
        let dot_digit = |r: &str| r.starts_with('.') && r[1..].starts_with(|d: char| d.is_ascii_digit());
        let mut end = c.len_utf8();
        if word(c) || dot_digit(rest) {
            end = if word(c) { c.len_utf8() } else { 1 };
            while let Some(d) = rest[end..].chars().next() {
                if word(d) || dot_digit(&rest[end..]) {
                    end += d.len_utf8();
                } else {
                    break;
                }
            }
        } else if c.is_whitespace() {
            while let Some(d) = rest[end..].chars().next().filter(|d| d.is_whitespace()) {
                end += d.len_utf8();
            }
        }
        out.push(&rest[..end]);
        rest = &rest[end..];
    }
    out
}

fn is_number(t: &str) -> bool {
    t.starts_with(|c: char| c.is_ascii_digit() || c == '.')
}

fn is_name(t: &str) -> bool {
    t.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_')
}

fn apply(src: &str, edit: &Edit) -> String {
    let bytes = src.as_bytes();
    match edit {
        Edit::ReplaceNumber(i, n) => {
            let mut toks = tokens(src);
            let at: Vec<usize> = (0..toks.len()).filter(|&k| is_number(toks[k])).collect();
            if !at.is_empty() {
                toks[at[i.index(at.len())]] = *n.get(NUMBERS);
            }
            toks.concat()
        }
        Edit::ReplaceName(i, n) => {
            // Replace a name by another name of the same text (or a built-in), so that the
            // result is usually still valid syntax but refers to something else.
            let mut toks = tokens(src);
            let at: Vec<usize> = (0..toks.len()).filter(|&k| is_name(toks[k])).collect();
            if !at.is_empty() {
                let mut pool: Vec<&str> = at.iter().map(|&k| toks[k]).collect();
                pool.extend(["x", "u", "q", "qd", "p", "t", "pi", "sin", "prev", "zz"]);
                toks[at[i.index(at.len())]] = *n.get(&pool);
            }
            toks.concat()
        }
        // `Index::index(0)` panics: edits of an empty text that need a position leave it empty.
        Edit::DeleteBytes(..) | Edit::ReplaceByte(..) if bytes.is_empty() => String::new(),
        Edit::DeleteBytes(i, n) => {
            let mut b = bytes.to_vec();
            let at = i.index(b.len());
            b.drain(at..(at + n).min(bytes.len()));
            String::from_utf8_lossy(&b).into_owned()
        }
        Edit::InsertChar(i, c) => {
            let mut b = bytes.to_vec();
            let at = i.index(b.len() + 1);
            b.splice(at..at, (*c.get(INSERT_CHARS)).bytes());
            String::from_utf8_lossy(&b).into_owned()
        }
        Edit::ReplaceByte(i, byte) => {
            let mut b = bytes.to_vec();
            let at = i.index(b.len());
            b[at] = *byte;
            String::from_utf8_lossy(&b).into_owned()
        }
        Edit::Truncate(i) => String::from_utf8_lossy(&bytes[..i.index(bytes.len() + 1)]).into_owned(),
        Edit::InsertToken(i, t) => {
            let mut toks = tokens(src);
            let at = i.index(toks.len() + 1);
            let t = format!(" {} ", t.get(VOCAB));
            toks.insert(at, &t);
            toks.concat()
        }
        Edit::DeleteToken(..) | Edit::ReplaceToken(..) | Edit::DuplicateToken(..) if src.is_empty() => String::new(),
        Edit::DeleteToken(i) => {
            let mut toks = tokens(src);
            toks.remove(i.index(toks.len()));
            toks.concat()
        }
        Edit::ReplaceToken(i, t) => {
            let mut toks = tokens(src);
            let at = i.index(toks.len());
            toks[at] = *t.get(VOCAB);
            toks.concat()
        }
        Edit::DuplicateToken(i) => {
            let mut toks = tokens(src);
            let at = i.index(toks.len());
            toks.insert(at, toks[at]);
            toks.concat()
        }
        Edit::DuplicateLine(..) | Edit::SwapLines(..) | Edit::DeleteLine(..) if src.is_empty() => String::new(),
        Edit::DuplicateLine(i) => {
            let mut lines: Vec<&str> = src.split_inclusive('\n').collect();
            let at = i.index(lines.len());
            lines.insert(at, lines[at]);
            lines.concat()
        }
        Edit::SwapLines(i, j) => {
            let mut lines: Vec<&str> = src.split_inclusive('\n').collect();
            let (a, b) = (i.index(lines.len()), j.index(lines.len()));
            lines.swap(a, b);
            lines.concat()
        }
        Edit::DeleteLine(i) => {
            let mut lines: Vec<&str> = src.split_inclusive('\n').collect();
            lines.remove(i.index(lines.len()));
            lines.concat()
        }
    }
}

static REPORTED: AtomicBool = AtomicBool::new(false);

/// Runs the checker and the renderer on `src`. A panic is printed with its input (once per
/// process, before proptest starts shrinking) and then resumed, so the test fails.
fn must_not_panic(src: &str) {
    let result = std::panic::catch_unwind(|| {
        let checked = check_source(src);
        for d in &checked.diagnostics {
            assert!(
                d.span.start <= d.span.end && d.span.end <= src.len(),
                "diagnostic span {:?} outside the source ({} bytes): {}",
                d.span,
                src.len(),
                d.message
            );
            let _ = d.line_column(src);
        }
        let rendered = render("fuzz.ocp", src, &checked.diagnostics);
        assert!(checked.diagnostics.is_empty() || !rendered.is_empty());
        if checked.diagnostics.iter().any(|d| d.is_error()) {
            assert!(checked.program.is_none(), "a program was produced despite errors");
        }
    });
    if let Err(payload) = result {
        if !REPORTED.swap(true, Ordering::SeqCst) {
            eprintln!(
                "\n==== check_source panicked on this input ({} bytes) ====\n{src}\n==== as a Rust string ====\n{src:?}\n====",
                src.len()
            );
        }
        std::panic::resume_unwind(payload);
    }
}

fn seed() -> impl Strategy<Value = &'static str> {
    (0..seeds().len()).prop_map(|i| seeds()[i].as_str())
}

fn soup() -> impl Strategy<Value = String> {
    let header = prop_oneof![
        Just(""),
        Just("model m {\n"),
        Just("model m {\n  chain {\n"),
        Just("model m {\n  state x\n  input u\n  der x = u\n}\nproblem p for m {\n"),
        Just("model m {\n  state x\n  input u\n  der x = u\n}\nproblem p for m {\n  horizon 3\n  step 0.1\n}\nscenario s for p {\n"),
        Just("const c = "),
    ];
    let sep = prop_oneof![Just(" "), Just(""), Just("\n")];
    (header, prop::collection::vec((any::<Index>(), sep), 0..120), any::<bool>()).prop_map(|(h, toks, close)| {
        let mut s = h.to_string();
        for (t, sep) in toks {
            s.push_str(t.get::<&str>(VOCAB));
            s.push_str(sep);
        }
        if close {
            s.push_str("\n}\n");
        }
        s
    })
}

fn mutated(edit: impl Strategy<Value = Edit>) -> impl Strategy<Value = String> {
    (seed(), prop::collection::vec(edit, 1..5)).prop_map(|(src, edits)| {
        let mut s = src.to_string();
        for e in &edits {
            s = apply(&s, e);
        }
        s
    })
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn byte_mutations_of_examples_do_not_panic(src in mutated(byte_edit())) {
        must_not_panic(&src);
    }

    #[test]
    fn token_mutations_of_examples_do_not_panic(src in mutated(token_edit())) {
        must_not_panic(&src);
    }

    #[test]
    fn number_and_name_substitutions_in_examples_do_not_panic(src in mutated(value_edit())) {
        must_not_panic(&src);
    }

    #[test]
    fn line_mutations_of_examples_do_not_panic(src in mutated(line_edit())) {
        must_not_panic(&src);
    }

    #[test]
    fn token_soups_do_not_panic(src in soup()) {
        must_not_panic(&src);
    }
}

#[test]
fn tokens_round_trip() {
    for s in seeds() {
        assert_eq!(tokens(s).concat(), *s);
    }
    assert_eq!(tokens("der x[0] = -2.5e3*x"), ["der", " ", "x", "[", "0", "]", " ", "=", " ", "-", "2.5e3", "*", "x"]);
    assert_eq!(
        tokens("for i in 0..n { .5 }"),
        ["for", " ", "i", " ", "in", " ", "0", ".", ".", "n", " ", "{", " ", ".5", " ", "}"]
    );
    assert_eq!(tokens("μ = 1 é"), ["μ", " ", "=", " ", "1", " ", "é"]);
}

#[test]
fn seeds_are_the_valid_examples() {
    // The seeds must start valid (except the `ocp-error` ones), or the mutations explore little.
    let valid = seeds().iter().filter(|s| !check_source(s).diagnostics.iter().any(|d| d.is_error())).count();
    assert!(valid * 2 > seeds().len(), "most seeds should be valid files ({valid} of {})", seeds().len());
}

/// Deeply nested input must give a diagnostic, not overflow the stack (an abort, which no test
/// can catch). The parser limits the nesting of brackets and operator chains to
/// `ocp_dsl::parse::MAX_NESTING`, but not of `|…|`: 5,000 nested norms overflow an 8 MiB stack
/// (the main thread of `ocp check`). This test aborts the process until that is fixed.
#[test]
fn deep_nesting_is_an_error_not_a_stack_overflow() {
    let inputs: Vec<String> = [("(", ")"), ("[", "]"), ("if 1 then ", " else 0"), ("-", ""), ("2^", ""), ("|", "|")]
        .iter()
        .map(|(open, close)| format!("const a = {}1{}\n", open.repeat(5_000), close.repeat(5_000)))
        .collect();
    std::thread::Builder::new()
        .stack_size(8 << 20)
        .spawn(move || {
            for src in &inputs {
                must_not_panic(src);
            }
        })
        .expect("thread")
        .join()
        .expect("no panic");
}
