//! What the fuzzer of valid programs (`fuzz_valid_models.rs`) and its regression tests
//! (`fuzz_regressions.rs`) share: seeds and random numbers, mutations, checks, and one program's
//! run. See `fuzz_valid_models.rs` for what is fuzzed and checked.

// Each test crate that includes this module uses only part of it.
#![allow(dead_code)]

pub mod checks;
pub mod mutate;
pub mod programs;
pub mod seeds;
