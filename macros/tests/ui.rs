//! Compile-fail tests of `ocp_macros::model!`: malformed `.ocp` input fails the build with a
//! message naming the `.ocp` file, line and column (snapshots in `tests/ui/*.stderr`; refresh them
//! with `TRYBUILD=overwrite cargo test -p ocp-macros --test ui` and review the diff).

#[test]
fn malformed_ocp_files_fail_to_compile_with_their_location() {
    let t = trybuild::TestCases::new();
    t.compile_fail("tests/ui/malformed.rs");
    t.compile_fail("tests/ui/missing_file.rs");
    t.compile_fail("tests/ui/bad_arguments.rs");
}
