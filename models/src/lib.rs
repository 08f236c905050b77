//! The benchmark robots' `.ocp` files (in `models/`), compiled at build time into Rust used by
//! tests and benches.
//!
//! Status: empty; arrives with issue #5.
