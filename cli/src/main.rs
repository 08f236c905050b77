//! The `ocp` command-line tool.
fn main() {}
