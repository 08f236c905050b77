//! The `.ocp` language: grammar (pest), AST with spans, diagnostics, and elaboration into an IR of
//! CAS expressions; the `mechanics` module derives equations of motion (DH chains, continuum
//! joints, actuators).
//!
//! Owns: everything between `.ocp` text and CAS expressions. Must not: generate code, solve
//! anything numerically at run time, or depend on `ocp-codegen`/`ocp-backends`.
//!
//! Status: empty; the language arrives with issue #3, mechanics with #4.
