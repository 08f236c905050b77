//! Proc-macro that compiles a `.ocp` file at build time into allocation-free Rust, reporting
//! `.ocp` diagnostics as compile errors.
//!
//! Owns: the macro front end only; all work is delegated to `ocp-codegen`.
//!
//! Status: empty; arrives with issue #5.
