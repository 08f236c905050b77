//! Every example in `dsl/LANGUAGE.md` is checked: blocks tagged ```` ```ocp ```` must check
//! without errors, blocks tagged ```` ```ocp-error ```` must give at least one error.
//!
//! The examples go through [`ocp_dsl::check_source`], which is exactly what `ocp check` runs on a
//! file (the CLI adds only reading the file and printing [`ocp_dsl::diag::render`]'s output), so
//! this is the acceptance test "LANGUAGE.md's examples are all checked by `ocp check`" without
//! depending on the CLI crate.

use ocp_dsl::{check_source, diag::render};

const LANGUAGE_MD: &str = include_str!("../LANGUAGE.md");

/// A fenced example: its tag (`ocp` or `ocp-error`), the line of its opening fence and its text.
struct Example {
    tag: String,
    line: usize,
    source: String,
}

/// The fenced code blocks of a Markdown text, with their info strings.
fn fenced_blocks(markdown: &str) -> Vec<Example> {
    let mut out = Vec::new();
    let mut open: Option<Example> = None;
    for (i, line) in markdown.lines().enumerate() {
        let trimmed = line.trim_start();
        match open.as_mut() {
            None => {
                if let Some(info) = trimmed.strip_prefix("```") {
                    open = Some(Example { tag: info.trim().to_string(), line: i + 1, source: String::new() });
                }
            }
            Some(ex) => {
                if trimmed.starts_with("```") && trimmed.trim_end() == "```" {
                    out.push(open.take().expect("an open block"));
                } else {
                    ex.source.push_str(line);
                    ex.source.push('\n');
                }
            }
        }
    }
    assert!(open.is_none(), "LANGUAGE.md has an unterminated code block");
    out
}

fn examples(tag: &str) -> Vec<Example> {
    fenced_blocks(LANGUAGE_MD).into_iter().filter(|e| e.tag == tag).collect()
}

#[test]
fn valid_examples_check_without_errors_or_warnings() {
    let exs = examples("ocp");
    assert!(exs.len() >= 15, "expected at least 15 `ocp` examples in LANGUAGE.md, found {}", exs.len());
    let mut failures = Vec::new();
    for ex in &exs {
        let checked = check_source(&ex.source);
        let errors = checked.diagnostics.iter().filter(|d| d.is_error()).count();
        // Examples teach by example: they must be clean, so warnings fail the test too.
        if !checked.diagnostics.is_empty() || checked.program.is_none() {
            let name = format!("LANGUAGE.md line {}", ex.line);
            failures.push(format!(
                "the example at {name} has {errors} error(s) and {} warning(s):\n{}\n{}",
                checked.diagnostics.len() - errors,
                ex.source,
                render(&name, &ex.source, &checked.diagnostics)
            ));
        }
    }
    assert!(failures.is_empty(), "{} of {} examples fail:\n\n{}", failures.len(), exs.len(), failures.join("\n"));
}

#[test]
fn error_examples_give_errors() {
    let exs = examples("ocp-error");
    assert!(!exs.is_empty(), "expected `ocp-error` examples in LANGUAGE.md");
    for ex in &exs {
        let checked = check_source(&ex.source);
        assert!(
            checked.diagnostics.iter().any(|d| d.is_error()),
            "the `ocp-error` example at LANGUAGE.md:{} checks without errors:\n{}",
            ex.line,
            ex.source
        );
        assert!(checked.program.is_none(), "an erroneous file must not produce a program");
    }
}

/// Every example's tag is one this test knows, so that a typo (` ```opc `) cannot hide an
/// example from the checks above.
#[test]
fn every_code_block_has_a_known_tag() {
    for ex in fenced_blocks(LANGUAGE_MD) {
        assert!(
            matches!(ex.tag.as_str(), "ocp" | "ocp-error" | "text"),
            "code block at LANGUAGE.md:{} has tag `{}`; use `ocp`, `ocp-error` or `text`",
            ex.line,
            ex.tag
        );
    }
}

#[test]
fn fence_extraction_works() {
    let md = "intro\n```ocp\nconst a = 1\n```\ntext\n```text\nnot code\n```\n```ocp-error\nconst = \n```\n";
    let blocks = fenced_blocks(md);
    assert_eq!(blocks.len(), 3);
    assert_eq!((blocks[0].tag.as_str(), blocks[0].line, blocks[0].source.as_str()), ("ocp", 2, "const a = 1\n"));
    assert_eq!(blocks[1].tag, "text");
    assert_eq!((blocks[2].tag.as_str(), blocks[2].source.as_str()), ("ocp-error", "const = \n"));
}
