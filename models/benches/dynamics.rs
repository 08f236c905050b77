//! Generated Rust vs the Tape interpreter for M, C q̇, g and forward dynamics q̈ of the 7- and
//! 13-link planar chains, the Puma 560, the orange arm and the three-joint continuum chain
//! (`cargo bench -p ocp-models --bench dynamics`). With `--features energy-method` the orange
//! arm and the chain also by the energy method (8 Gauss–Legendre discs per joint), the path
//! the recursive closed forms replaced, in the same run. Compare with the CasADi/Pinocchio
//! figures of `shared/refs/ANCHORS.md`.

use criterion::{criterion_group, criterion_main, Criterion};
use ocp_backends::interpreter::TapeKernels;
use ocp_backends::{CompiledModel, KernelKind, Kernels, Model};
use ocp_dsl::kernels::KernelOptions;
use ocp_dsl::mechanics::continuum::DiscIntegration;
use std::hint::black_box;

fn interpreted(
    file: &str,
    consts: &[(&str, f64)],
    regressor: bool,
    disc: DiscIntegration,
) -> CompiledModel<TapeKernels> {
    let src = std::fs::read_to_string(format!("{}/{file}", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let consts: Vec<(String, f64)> = consts.iter().map(|(n, v)| (n.to_string(), *v)).collect();
    let mut program = ocp_dsl::check_source_with(&src, &consts).program.unwrap();
    let model = program.models[0].clone();
    let options = KernelOptions { regressor, disc, ..KernelOptions::default() };
    ocp_backends::interpret(&mut program, &model, &options).unwrap()
}

macro_rules! bench_model {
    ($c:expr, $label:literal, $m:ident, $file:literal, [$($k:literal = $v:literal),*], $regressor:expr) => {
        bench_model!($c, $label, $m, $file, [$($k = $v),*], $regressor, DiscIntegration::default())
    };
    ($c:expr, $label:literal, $m:ident, $file:literal, [$($k:literal = $v:literal),*], $regressor:expr, $disc:expr) => {{
        use ocp_models::$m as g;
        const N: usize = g::DOF;
        let interp = interpreted($file, &[$(($k, $v)),*], $regressor, $disc);
        let p = g::PARAM_DEFAULTS;
        let mut x = [0.0; g::NX];
        for (i, xi) in x.iter_mut().enumerate() {
            *xi = 0.3 * ((i as f64) * 0.7 + 0.2).sin();
        }
        let u = [0.1; g::NU];
        let q: [f64; N] = x[..N].try_into().unwrap();
        let qd: [f64; N] = x[N..2 * N].try_into().unwrap();
        let mut w = vec![0.0; g::WORKSPACE_LEN];
        let w: &mut [f64; g::WORKSPACE_LEN] = w.as_mut_slice().try_into().unwrap();
        let mut group = $c.benchmark_group($label);
        let mut m = [0.0; N * N];
        let mut v = [0.0; N];
        group.bench_function("M generated", |b| b.iter(|| g::mass_matrix(black_box(&q), &p, &mut m, w)));
        group.bench_function("Cqd generated", |b| b.iter(|| g::coriolis(black_box(&q), &qd, &p, &mut v, w)));
        group.bench_function("g generated", |b| b.iter(|| g::gravity(black_box(&q), &p, &mut v, w)));
        let gen = g::model();
        let mut gws = gen.workspace();
        group.bench_function("qdd generated", |b| {
            b.iter(|| gen.forward_dynamics(black_box(&x), &u, &p, &mut v, &mut gws).unwrap())
        });
        {
            // ẋ, A and B (what QP MPC linearizes with): exact from `jacobian_terms` where the
            // model has it, else central differences of ẋ (the energy method's orange arm).
            let nx = g::NX;
            let (mut xd, mut a, mut bm) = (vec![0.0; nx], vec![0.0; nx * nx], vec![0.0; nx * g::NU]);
            group.bench_function("A, B generated", |b| {
                b.iter(|| gen.jacobians(black_box(&x), &u, &p, &mut xd, &mut a, &mut bm, &mut gws).unwrap())
            });
        }
        let k = interp.kernels();
        let mut kws = k.workspace();
        let mut mv = vec![0.0; N * N];
        let mut vv = vec![0.0; N];
        group.bench_function("M interpreted", |b| {
            b.iter(|| k.run(KernelKind::MassMatrix, &[black_box(&q), &p], &mut [&mut mv], &mut kws).unwrap())
        });
        group.bench_function("Cqd interpreted", |b| {
            b.iter(|| k.run(KernelKind::Coriolis, &[black_box(&q), &qd, &p], &mut [&mut vv], &mut kws).unwrap())
        });
        group.bench_function("g interpreted", |b| {
            b.iter(|| k.run(KernelKind::Gravity, &[black_box(&q), &p], &mut [&mut vv], &mut kws).unwrap())
        });
        let mut iws = interp.workspace();
        group.bench_function("qdd interpreted", |b| {
            b.iter(|| interp.forward_dynamics(black_box(&x), &u, &p, &mut vv, &mut iws).unwrap())
        });
        group.finish();
    }};
}

fn dynamics(c: &mut Criterion) {
    bench_model!(c, "planar7", planar7, "nlink_planar_gplane.ocp", ["n" = 7.0], true);
    bench_model!(c, "planar13", planar13, "nlink_planar_gplane.ocp", ["n" = 13.0], true);
    bench_model!(c, "puma560", puma560, "puma560.ocp", [], true);
    bench_model!(c, "orange_arm", orange_arm, "orange_arm.ocp", [], false);
    bench_model!(c, "continuum_chain3", continuum_chain3, "continuum_chain3.ocp", [], false);
    #[cfg(feature = "energy-method")]
    {
        let energy = DiscIntegration::GaussLegendre(ocp_dsl::mechanics::MIXED_CHAIN_NODES);
        bench_model!(c, "orange_arm energy", orange_arm_energy, "orange_arm.ocp", [], false, energy);
        bench_model!(c, "continuum_chain3 energy", continuum_chain3_energy, "continuum_chain3.ocp", [], false, energy);
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    targets = dynamics
}
criterion_main!(benches);
