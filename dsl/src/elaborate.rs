//! Elaboration (in progress).
use crate::{ast, diag::Diagnostic, ir};
/// Elaborates a parsed file.
pub fn elaborate(_file: &ast::File) -> (ir::Program, Vec<Diagnostic>) {
    (ir::Program { ctx: ocp_cas::Context::new(), models: vec![], problems: vec![], scenarios: vec![] }, vec![])
}
