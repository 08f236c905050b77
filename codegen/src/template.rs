//! Text templates: source files of the emitted languages (`.wgsl` beside the emitters) with
//! `${name}` placeholders, filled when code is emitted, so that the emitted code stays readable
//! as code and a piece used in two places is written once.

/// `template` with every `${name}` replaced by the value of `name` in `values`. A placeholder
/// alone on its line (after spaces) stands for a block: each line of its value is indented like
/// the placeholder (empty lines stay empty) and ends with a newline. Panics on a placeholder
/// without a value, a bug of the emitter that any test emitting the template finds.
pub(crate) fn fill(template: &str, values: &[(&str, &str)]) -> String {
    let value = |name: &str| -> &str {
        values.iter().find(|(n, _)| *n == name).map(|(_, v)| *v).unwrap_or_else(|| panic!("no value for `${{{name}}}`"))
    };
    let mut out = String::with_capacity(template.len() * 2);
    for line in template.split_inclusive('\n') {
        let text = line.strip_suffix('\n').unwrap_or(line);
        let content = text.trim_start();
        let block = content.strip_prefix("${").and_then(|r| r.strip_suffix('}')).filter(|n| is_name(n));
        if let Some(name) = block {
            let indent = &text[..text.len() - content.len()];
            for l in value(name).lines() {
                if !l.is_empty() {
                    out.push_str(indent);
                    out.push_str(l);
                }
                out.push('\n');
            }
            continue;
        }
        let mut rest = line;
        while let Some(at) = rest.find("${") {
            let end = rest[at..].find('}').map(|e| at + e).filter(|&e| is_name(&rest[at + 2..e]));
            let Some(end) = end else {
                out.push_str(&rest[..at + 2]);
                rest = &rest[at + 2..];
                continue;
            };
            out.push_str(&rest[..at]);
            out.push_str(value(&rest[at + 2..end]));
            rest = &rest[end + 1..];
        }
        out.push_str(rest);
    }
    out
}

fn is_name(s: &str) -> bool {
    !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
}

#[cfg(test)]
mod tests {
    use super::fill;

    #[test]
    fn placeholders_and_blocks_are_filled() {
        let t = "fn ${name}() {\n    ${body}\n}\n";
        assert_eq!(
            fill(t, &[("name", "f"), ("body", "let a = 1;\n\nreturn a;\n")]),
            "fn f() {\n    let a = 1;\n\n    return a;\n}\n"
        );
        assert_eq!(fill("a ${x}${x} b\n", &[("x", "1")]), "a 11 b\n");
        assert_eq!(fill("${x}\n", &[("x", "one line")]), "one line\n");
        assert_eq!(fill("keep ${ and $x\n", &[]), "keep ${ and $x\n");
    }
}
