//! Code generation from `ocp_cas::Tape`s: Rust tokens (build.rs helper and controller-crate
//! generator), WGSL rollout shaders, C, LaTeX and SymPy exports.
//!
//! Owns: turning Tapes into source text for other compilers. Must not: parse `.ocp` text itself
//! (it takes the IR from `ocp-dsl`) or run controllers.
//!
//! Status: empty; arrives with issue #5. Expression-level printers already live in `ocp_cas::print`.
