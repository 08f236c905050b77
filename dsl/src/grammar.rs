//! The pest parser generated from `ocp.pest`. Its [`Rule`]s name the grammar's productions for
//! the parser (`parse`, which drives it) and the keyword tables (`keywords`, which list its
//! words).
#![allow(missing_docs)]

/// The pest parser generated from `ocp.pest`.
#[derive(pest_derive::Parser)]
#[grammar = "ocp.pest"]
pub(crate) struct Grammar;
