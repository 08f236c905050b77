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
