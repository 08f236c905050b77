//! Helpers shared by the CLI tests: running the `ocp` binary (this package's `ocp-e2e`) in the
//! workspace root, and reading the reference JSON files of `shared/refs` (or `$OCP_REFS_DIR`).
#![allow(dead_code)]

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The workspace root (every command runs there).
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("workspace root").to_path_buf()
}

/// A command running the `ocp` binary under test: `ocp-e2e`, which this package compiles from
/// the CLI's source (see `tests/Cargo.toml`), with `argv[0]` = "ocp" so that clap's messages read
/// as the real binary's.
pub fn ocp_command() -> Command {
    #[allow(unused_mut)]
    let mut command = Command::new(env!("CARGO_BIN_EXE_ocp-e2e"));
    #[cfg(unix)]
    std::os::unix::process::CommandExt::arg0(&mut command, "ocp");
    command
}

/// The reference folder: `<workspace>/../shared/refs`, or `$OCP_REFS_DIR` when set.
pub fn refs_dir() -> PathBuf {
    std::env::var_os("OCP_REFS_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/refs")))
}

/// The reference file `name.json`, with a message naming the path when it is missing.
pub fn reference(name: &str) -> Value {
    let path = refs_dir().join(format!("{name}.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "reference file {} cannot be read ({e}); set OCP_REFS_DIR to the folder of the reference JSON files",
            path.display()
        )
    });
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("reference file {} is not JSON: {e}", path.display()))
}

/// Runs `ocp ARGS` in the workspace root.
pub fn ocp(args: &[&str]) -> Output {
    ocp_command().args(args).current_dir(root()).output().expect("run ocp")
}

/// Standard output as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}
