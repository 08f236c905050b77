//! `ocp_macros::model!` end to end (here rather than in `ocp-macros`, whose trybuild tests would
//! rebuild this runtime): the generated pendulum against its closed form, and a const
//! override producing a different chain.

ocp_macros::model!("../models/pendulum.ocp");
ocp_macros::model!("../models/nlink_planar.ocp", module = "planar5", n = 5);

use ocp_backends::Model;

#[test]
fn the_generated_pendulum_is_its_equation() {
    // der qd = (tau - b qd - m g l sin q) / (m l^2)
    let p = pendulum::PARAM_DEFAULTS;
    let (m, l, b, g) = (p[0], p[1], p[2], p[3]);
    let (x, u) = ([0.7, -0.3], [0.25]);
    let mut xdot = [0.0; 2];
    pendulum::xdot(&x, &u, &p, &mut xdot, &mut []);
    let want = (u[0] - b * x[1] - m * g * l * x[0].sin()) / (m * l * l);
    assert_eq!(xdot[0], x[1]);
    assert!((xdot[1] - want).abs() < 1e-15 * want.abs().max(1.0));
    // Through the runtime traits, with a dimension error for a wrong slice.
    let model = pendulum::model();
    let mut ws = model.workspace();
    let mut out = [0.0; 2];
    model.xdot(&x, &u, &p, &mut out, &mut ws).unwrap();
    assert_eq!(out, xdot);
    assert!(model.xdot(&x[..1], &u, &p, &mut out, &mut ws).is_err());
}

#[test]
fn const_overrides_reach_the_model() {
    assert_eq!(planar5::DOF, 5);
    assert_eq!(planar5::NX, 10);
}
