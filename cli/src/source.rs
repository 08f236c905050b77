//! Reading and checking one `.ocp` file, and writing to the terminal without panicking.

use crate::Failure;
use ocp_dsl::{diag, Checked};
use std::io::Write;
use std::path::Path;

/// A file read from disk and checked.
pub struct Loaded {
    /// The path as the user wrote it.
    pub name: String,
    /// The result of [`ocp_dsl::check_source`].
    pub checked: Checked,
}

/// Reads `path` as UTF-8 text. The error is a one-line message naming the file.
pub fn read(path: &Path) -> Result<String, Failure> {
    let name = path.display();
    let bytes = std::fs::read(path).map_err(|e| Failure(format!("cannot read {name}: {}", io_reason(&e))))?;
    String::from_utf8(bytes).map_err(|e| {
        let valid = &e.as_bytes()[..e.utf8_error().valid_up_to()];
        // The valid prefix is UTF-8 by construction.
        let prefix = std::str::from_utf8(valid).unwrap_or("");
        let (line, col) = diag::line_column(prefix, prefix.len());
        Failure(format!("{name}:{line}:{col}: the file is not UTF-8 text (invalid byte at this position)"))
    })
}

fn io_reason(e: &std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::NotFound => "no such file".to_string(),
        std::io::ErrorKind::PermissionDenied => "permission denied".to_string(),
        _ => {
            // `Is a directory (os error 21)` → `is a directory`
            let s = e.to_string();
            let s = s.split(" (os error").next().unwrap_or(&s).to_string();
            let mut c = s.chars();
            match c.next() {
                Some(f) => f.to_lowercase().chain(c).collect(),
                None => s,
            }
        }
    }
}

static SYMBOLIC_NODES: std::sync::OnceLock<Option<usize>> = std::sync::OnceLock::new();

/// Sets the node budget of the symbolic derivations of every file checked from now on (`None`:
/// [`ocp_dsl::DEFAULT_NODE_LIMIT`]); the global `--symbolic-nodes`. The first call wins.
pub fn set_symbolic_nodes(nodes: Option<usize>) {
    let _ = SYMBOLIC_NODES.set(nodes);
}

/// The budget of `--symbolic-nodes`, if given.
pub fn symbolic_nodes() -> Option<usize> {
    SYMBOLIC_NODES.get().copied().flatten()
}

/// [`ocp_dsl::check_source_with`] with the node budget of `--symbolic-nodes`.
pub fn check(text: &str, const_overrides: &[(String, f64)]) -> Checked {
    let mut checked = ocp_dsl::check_source_with(text, const_overrides);
    if let (Some(program), Some(nodes)) = (checked.program.as_mut(), symbolic_nodes()) {
        let limit = program.ctx.size().saturating_add(nodes);
        program.ctx.set_node_limit(Some(limit));
    }
    checked
}

/// Reads and checks `path`, printing every diagnostic (warnings too) to stderr.
pub fn load(path: &Path) -> Result<Loaded, Failure> {
    let text = read(path)?;
    let name = path.display().to_string();
    let checked = check(&text, &[]);
    if !checked.diagnostics.is_empty() {
        eprint(&diag::render(&name, &text, &checked.diagnostics));
    }
    Ok(Loaded { name, checked })
}

/// Writes `s` to stdout. A closed pipe (`ocp check … | head`) is not an error worth a panic.
pub fn print(s: &str) {
    let mut out = std::io::stdout().lock();
    let _ = out.write_all(s.as_bytes()).and_then(|()| out.flush());
}

/// Writes `s` to stderr, ignoring failures.
pub fn eprint(s: &str) {
    let _ = std::io::stderr().lock().write_all(s.as_bytes());
}

/// `n word` or `n words`.
pub fn count(n: usize, word: &str) -> String {
    if n == 1 {
        format!("1 {word}")
    } else {
        format!("{n} {word}s")
    }
}
