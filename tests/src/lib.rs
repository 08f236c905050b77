//! `ocp-tests`: the workspace's end-to-end tests, in one crate with no code of its own.
//!
//! The integration tests of this package (`tests/tests/*.rs`) cross crate boundaries:
//!
//! * the `ocp` command-line tool, run as a process in the workspace root (`cli.rs`, `build_cli.rs`
//!   with the generated controller crates built and tested by cargo, `export_cli.rs`,
//!   `mechanical.rs`, `plan_cli.rs`, `regressor_cli.rs`, `simulate_cli.rs`, `studies_*.rs`);
//! * the models of `models/`, compiled to Rust by `ocp-models`' build script, against the Tape
//!   interpreter of `ocp-dsl`'s kernels (`generated_vs_interpreter.rs`), the CPU and GPU rollout
//!   engines of `ocp-backends` (`lane_rollouts.rs`, `gpu_rollouts.rs`), the generated QP assembly
//!   against the runtime formulation (`qp_assembly.rs`) and `ocp_macros::model!` end to end
//!   (`macro_expand.rs`).
//!
//! The CLI tests run `ocp-e2e`, the `ocp` binary compiled by this package from `cli/src/main.rs`
//! (cargo builds a binary only for its own package's tests; see `Cargo.toml`). The robot fixtures
//! shared by these tests and `ocp-dsl`'s are in `tests/fixtures/robots/`; the reference values
//! (Pinocchio, anchors) are outside the workspace, in `../shared/refs` or `$OCP_REFS_DIR`.
