//! Conservation of energy by rigid-chain equations of motion integrated with RK4 (the energy
//! from the independent kinematics of `rigid_common`). Run with `--nocapture` to see the drifts.

#![allow(clippy::needless_range_loop)] // index loops read like the formulas

mod rigid_common;

use rigid_common::*;
use std::f64::consts::PI;

/// Largest |E(t) − E(0)| / (T(0) + |V(0)|) over 1 s of RK4 with step `dt`, τ = 0 and no damping;
/// E = ½ q̇ᵀ M q̇ + V with V from this file's own kinematics.
fn energy_drift(eom: &mut Eom, desc: &Desc, q0: &[f64], qd0: &[f64], dt: f64) -> f64 {
    let n = q0.len();
    let zero = vec![0.0; n];
    let energy = |eom: &mut Eom, q: &[f64], qd: &[f64]| -> (f64, f64) {
        let m = eom.m.at(q, qd);
        let ke = 0.5
            * (0..n).flat_map(|a| (0..n).map(move |b| (a, b))).map(|(a, b)| qd[a] * m[a * n + b] * qd[b]).sum::<f64>();
        let v = desc.potential(q);
        (ke + v, ke + v.abs())
    };
    let f =
        |eom: &mut Eom, q: &[f64], qd: &[f64]| -> (Vec<f64>, Vec<f64>) { (qd.to_vec(), eom.qdd(q, qd, &zero, false)) };
    let step = |x: &[f64], k: &[f64], h: f64| -> Vec<f64> { x.iter().zip(k).map(|(a, b)| a + h * b).collect() };
    let (e0, scale) = energy(eom, q0, qd0);
    let (mut q, mut qd) = (q0.to_vec(), qd0.to_vec());
    let mut worst = 0.0f64;
    for _ in 0..(1.0 / dt).round() as usize {
        let (k1q, k1v) = f(eom, &q, &qd);
        let (k2q, k2v) = f(eom, &step(&q, &k1q, dt / 2.0), &step(&qd, &k1v, dt / 2.0));
        let (k3q, k3v) = f(eom, &step(&q, &k2q, dt / 2.0), &step(&qd, &k2v, dt / 2.0));
        let (k4q, k4v) = f(eom, &step(&q, &k3q, dt), &step(&qd, &k3v, dt));
        for i in 0..n {
            q[i] += dt / 6.0 * (k1q[i] + 2.0 * k2q[i] + 2.0 * k3q[i] + k4q[i]);
            qd[i] += dt / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
        }
        let (e, _) = energy(eom, &q, &qd);
        worst = worst.max((e - e0).abs() / scale);
    }
    worst
}

const ENERGY_CASES: [(&str, &str); 7] = [
    ("planar2_gplane", "planar2_gplane.json"),
    ("planar7_gplane", "planar7_gplane.json"),
    ("planar7_gperp", "planar7_gperp.json"),
    ("puma560", "puma560.json"),
    ("swingup3", "swingup3.json"),
    ("pendulum", "pendulum.json"),
    ("panda", "panda_mdh_description.json"),
];

/// RK4 at 1 kHz over 1 s with τ = 0 and no damping conserves energy to 1e-9, from states of
/// moderate energy: within ±0.3 rad of hanging down (gravity-in-plane chains, the swing-up arm,
/// the pendulum, the Panda with q₂ = π) or of a random pose (the rest), and |q̇| ≤ 0.5 rad/s.
#[test]
fn energy_is_conserved_at_1khz_from_moderate_states() {
    let mut rng = Rng(17);
    for (name, file) in ENERGY_CASES {
        let desc = Desc::from_json(&reference(file));
        let r = Robot::load(name);
        let n = r.n;
        let mut eom = Eom::new(&r);
        let mut q = match name {
            "swingup3" | "pendulum" => vec![0.0; n],
            "panda" => vec![0.0, std::f64::consts::PI, 0.0, 0.0, 0.0, 0.0, 0.0],
            _ if name.ends_with("_gplane") => {
                let mut q = vec![0.0; n];
                q[0] = -std::f64::consts::FRAC_PI_2;
                q
            }
            _ => rng.vec(n, -PI, PI),
        };
        for x in &mut q {
            *x += rng.uniform(-0.3, 0.3);
        }
        let qd = rng.vec(n, -0.5, 0.5);
        let drift = energy_drift(&mut eom, &desc, &q, &qd, 1e-3);
        println!("{name:<16} 1 kHz, moderate state: max |E − E0| / (T0 + |V0|) = {drift:.1e}");
        assert!(drift < 1e-9, "{name}: energy drift {drift:e}");
    }
}

/// From random states (q anywhere, |q̇| ≤ 1) fast chains whip and RK4 at 1 kHz drifts by more
/// than 1e-9 (up to ~1e-4 for the 7-link chain in gravity); the drift must then be the
/// integrator's: it falls at fourth order (≈ 16×) when the step is halved, or is at round-off.
#[test]
fn energy_drift_from_random_states_is_fourth_order_in_the_step() {
    let mut rng = Rng(19);
    for (name, file) in ENERGY_CASES {
        let desc = Desc::from_json(&reference(file));
        let r = Robot::load(name);
        let n = r.n;
        let mut eom = Eom::new(&r);
        let q = rng.vec(n, -PI, PI);
        let qd = rng.vec(n, -1.0, 1.0);
        let d1 = energy_drift(&mut eom, &desc, &q, &qd, 1e-3);
        let d2 = energy_drift(&mut eom, &desc, &q, &qd, 5e-4);
        println!("{name:<16} random state: drift {d1:.1e} at 1 kHz, {d2:.1e} at 2 kHz (ratio {:.1})", d1 / d2);
        assert!(d1 < 1e-12 || d2 < d1 / 12.0, "{name}: drift {d1:e} at 1 kHz, {d2:e} at 2 kHz");
    }
}
