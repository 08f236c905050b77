//! The `.ocp` language: grammar (pest), AST with spans, diagnostics, and elaboration into an IR of
//! CAS expressions; the equations of motion of mechanical models ([`mechanics`]); and what the
//! back ends compile from a program: a model's kernels ([`kernels`]) and a problem's cost, as
//! Tapes ([`cost`]) and as an exact quadratic form ([`quadratic`]).
//!
//! Owns: everything between `.ocp` text and CAS expressions and their Tapes. Must not: generate
//! code, solve anything numerically at run time, or depend on `ocp-codegen`/`ocp-backends`.
//!
//! Pipeline: [`parse::parse_file`] → [`ast::File`] (+ syntax diagnostics) →
//! [`elaborate::elaborate`] → [`ir::Program`] (+ semantic diagnostics). [`check_source`] runs
//! both and never panics on any input.

pub mod ast;
pub mod diag;
mod grammar;
mod keywords;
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

/// The size limit [`check_source`] gives a program's context ([`ocp_cas::Context::size`]: nodes
/// and their operands, about [`mechanics::BYTES_PER_UNIT`] bytes each): the derivations of its
/// kernels (equations of motion, Jacobians, regressor, quadratic costs) stop with a budget error
/// past 10 million beyond the elaborated program (about 0.6 GB and 8 s of derivation), five times
/// what the largest built-in model needs by the energy method (the orange arm: 2.1 million; 0.28
/// million by the default recursions); a 40-link planar chain needs 9.3 million, 50 links 20.6
/// million. Change it with [`ocp_cas::Context::set_node_limit`] on [`ir::Program::ctx`].
pub const DEFAULT_NODE_LIMIT: usize = 10_000_000;

/// Like [`check_source`], with `const` values overridden (e.g. `n = 13` links).
pub fn check_source_with(source: &str, const_overrides: &[(String, f64)]) -> Checked {
    let (file, mut diagnostics) = parse::parse_file(source);
    let (mut program, semantic) = elaborate::elaborate_with(&file, const_overrides);
    program.ctx.set_node_limit(Some(program.ctx.size().saturating_add(DEFAULT_NODE_LIMIT)));
    diagnostics.extend(semantic);
    let failed = diagnostics.iter().any(Diagnostic::is_error);
    Checked { program: if failed { None } else { Some(program) }, diagnostics }
}
