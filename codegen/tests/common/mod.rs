//! Helpers shared by the emission tests.

/// Asserts that `code` passes `rustfmt --check` with rustfmt's defaults (a `rustfmt.toml` of its
/// own beside it, whatever encloses the temporary folder). Without rustfmt the layout is not
/// checked, with a notice, unless `OCP_REQUIRE_RUSTFMT` is set (as `.ci/run` sets it): then that
/// is a failure.
pub fn assert_rustfmt_clean(what: &str, code: &str) {
    let dir = std::env::temp_dir().join(format!(
        "ocp_rustfmt_{}_{}",
        std::process::id(),
        what.chars().filter(|c| c.is_ascii_alphanumeric()).collect::<String>()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("rustfmt.toml"), "edition = \"2021\"\n").unwrap();
    let path = dir.join("code.rs");
    std::fs::write(&path, code).unwrap();
    let out = std::process::Command::new("rustfmt").args(["--edition", "2021", "--check"]).arg(&path).output();
    let _ = std::fs::remove_dir_all(&dir);
    match out {
        Ok(o) => assert!(
            o.status.success(),
            "{what} is not rustfmt-clean:\n{}",
            String::from_utf8_lossy(&o.stdout).lines().take(40).collect::<Vec<_>>().join("\n")
        ),
        Err(e) => {
            assert!(std::env::var_os("OCP_REQUIRE_RUSTFMT").is_none(), "rustfmt is required here: {e}");
            eprintln!("rustfmt not available ({e}); layout of {what} not checked")
        }
    }
}
