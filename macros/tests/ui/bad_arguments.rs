// A const override must be a number.
ocp_macros::model!("../../../models/nlink_planar.ocp", n = "seven");

fn main() {}
