//! The `.ocp` language: grammar (pest), AST with spans, diagnostics, and elaboration into an IR of
//! CAS expressions; the `mechanics` module (issue #4) will derive equations of motion.
//!
//! Owns: everything between `.ocp` text and CAS expressions. Must not: generate code, solve
//! anything numerically at run time, or depend on `ocp-codegen`/`ocp-backends`.
//!
//! Pipeline: [`parse::parse_file`] → [`ast::File`] (+ syntax diagnostics) →
//! [`elaborate::elaborate`] → [`ir::Program`] (+ semantic diagnostics). [`check_source`] runs
//! both and never panics on any input.

pub mod ast;
pub mod diag;
pub mod parse;

pub use diag::{Diagnostic, Severity};
pub mod cost;
pub mod elaborate;
pub mod ir;
pub mod kernels;
pub mod mechanics;
pub mod quadratic;

/// The result of checking one source text.
#[derive(Debug)]
pub struct Checked {
    /// The elaborated program, when there was no error (warnings allowed).
    pub program: Option<ir::Program>,
    /// Every diagnostic, syntax errors first, in source order within each phase.
    pub diagnostics: Vec<Diagnostic>,
}

/// Parses and elaborates `source`. Never panics; every problem is a diagnostic.
pub fn check_source(source: &str) -> Checked {
    check_source_with(source, &[])
}

/// Like [`check_source`], with `const` values overridden (e.g. `n = 13` links).
pub fn check_source_with(source: &str, const_overrides: &[(String, f64)]) -> Checked {
    let (file, mut diagnostics) = parse::parse_file(source);
    let (program, semantic) = elaborate::elaborate_with(&file, const_overrides);
    diagnostics.extend(semantic);
    let failed = diagnostics.iter().any(Diagnostic::is_error);
    Checked { program: if failed { None } else { Some(program) }, diagnostics }
}
