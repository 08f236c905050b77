//! The generated QP-assembly modules: emitted for `qp(...)` problems only (and not when
//! disabled), with the structure the symbolic Jacobians give, and rustfmt-clean. Their values
//! are checked against the runtime formulations in `tests/tests/qp_assembly.rs`.

mod common;
use common::assert_rustfmt_clean;
use ocp_codegen::{generate, QpOptions, Request};

fn source(file: &str) -> String {
    std::fs::read_to_string(format!("{}/../models/{file}", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

fn emit(file: &str, consts: &[(&str, f64)], qp: QpOptions) -> String {
    let request =
        Request { consts: consts.iter().map(|(n, v)| (n.to_string(), *v)).collect(), qp, ..Request::default() };
    generate(file, &source(file), &request).unwrap().remove(0).code
}

#[test]
fn qp_problems_get_a_module_and_it_is_rustfmt_clean() {
    let qp = QpOptions { horizons: vec![20], ..QpOptions::default() };
    let code = emit("nlink_planar.ocp", &[("n", 3.0)], qp);
    assert!(code.contains("pub mod qp_reach {"));
    assert!(code.contains("pub mod qp_reach_t20 {"));
    assert!(code.contains("pub const T: usize = 20;"));
    assert!(code.contains("pub mod euler {") && code.contains("pub mod zoh {"));
    // n = 3 Euler: q rows [I dt·I] (2 each), q̇ rows on q_2, q_3 and q̇ (M(q) and C(q, q̇) do not
    // depend on q_1): 3·2 + 3·5 = 21.
    assert!(code.contains("pub const A_NNZ: usize = 21;"), "{}", &code[code.find("A_NNZ").unwrap()..][..40]);
    assert_rustfmt_clean("the QP modules", &code);
    // The orange arm's 12 inputs: a column-pointer array that fits on the line after its head.
    let code = emit("orange_arm.ocp", &[], QpOptions::default());
    assert!(code.contains("pub const B_COLPTR: [usize; NU + 1] =\n"), "layout case not exercised");
    assert_rustfmt_clean("the QP modules", &code);
}

#[test]
fn disabled_or_non_qp_problems_get_none() {
    let off = QpOptions { enabled: false, ..QpOptions::default() };
    assert!(!emit("nlink_planar.ocp", &[("n", 2.0)], off).contains("pub mod qp_"));
    assert!(
        !emit("pendulum.ocp", &[], QpOptions::default()).contains("pub mod qp_")
            || source("pendulum.ocp").contains("qp(")
    );
}
