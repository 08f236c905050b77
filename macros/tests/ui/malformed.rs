// The `.ocp` file has an error: the build must fail naming its line and column.
ocp_macros::model!("malformed.ocp");

fn main() {}
