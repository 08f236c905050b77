//! Compiles every `.ocp` file of this folder into Rust (see `ocp_codegen::Builder`), plus the
//! n-link planar chain with gravity in the plane (`nlink_planar_gplane.ocp`, the set-up of the
//! CasADi figures it is benchmarked against) at 7 and 13 links for the benches. With the feature
//! `energy-method`, the orange arm and the three-joint continuum chain also by the energy method
//! (`orange_arm_energy`, `continuum_chain3_energy`), for the dynamics bench's comparison.
fn main() {
    let builder = ocp_codegen::Builder::new()
        .file("pendulum.ocp")
        .file("pendulum_nogravity.ocp")
        // the reach problem's generated QP assembly also at T = 100 (`qp_reach_t100`), for the bench
        .request(
            "nlink_planar.ocp",
            ocp_codegen::Request {
                qp: ocp_codegen::QpOptions { horizons: vec![100], ..Default::default() },
                ..Default::default()
            },
        )
        .file("nlink_planar_gplane.ocp")
        .file_with("nlink_planar_gplane.ocp", "planar7", &[("n", 7.0)])
        .file_with("nlink_planar_gplane.ocp", "planar13", &[("n", 13.0)])
        .file("swingup3.ocp")
        .file("puma560.ocp")
        .file("panda.ocp")
        .file("arm7_impedance.ocp")
        .file("continuum_joint.ocp")
        .file("grub.ocp")
        .file("continuum_chain3.ocp")
        // The orange arm without its regressor (whose symbolic export is tested in ocp-codegen).
        .request(
            "orange_arm.ocp",
            ocp_codegen::Request {
                kernels: ocp_dsl::kernels::KernelOptions { regressor: false, ..Default::default() },
                // No generated QP assembly for its Table 4.2 problem (24 states, 12 inputs): the
                // runtime formulation serves `ocp demo`.
                qp: ocp_codegen::QpOptions { enabled: false, ..Default::default() },
                ..Default::default()
            },
        );
    let builder = if std::env::var_os("CARGO_FEATURE_ENERGY_METHOD").is_some() {
        let energy = |module: &str| ocp_codegen::Request {
            module: Some(module.to_string()),
            kernels: ocp_dsl::kernels::KernelOptions {
                regressor: false,
                disc: ocp_dsl::mechanics::continuum::DiscIntegration::GaussLegendre(
                    ocp_dsl::mechanics::MIXED_CHAIN_NODES,
                ),
                ..Default::default()
            },
            qp: ocp_codegen::QpOptions { enabled: false, ..Default::default() },
            ..Default::default()
        };
        builder
            .request("orange_arm.ocp", energy("orange_arm_energy"))
            .request("continuum_chain3.ocp", energy("continuum_chain3_energy"))
    } else {
        builder
    };
    builder.compile_or_exit();
}
