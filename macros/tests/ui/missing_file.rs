// A path that does not exist fails the build with the places looked at.
ocp_macros::model!("no_such_file.ocp");

fn main() {}
