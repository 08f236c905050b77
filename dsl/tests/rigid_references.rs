//! Rigid-chain equations of motion (`ocp_dsl::mechanics::rigid`) against references: Pinocchio's
//! values in `shared/refs/*.json` (20 states per robot: M, C q̇, g, b q̇, q̈, the tip pose and the
//! energies) for the `.ocp` models in the workspace's `tests/fixtures/robots/` written from each
//! file's `description`, and the independent Jacobian path of `rigid_common` (see there for
//! where the references live). Run with `--nocapture` to see the error table.

#![allow(clippy::needless_range_loop)] // index loops read like the formulas

mod rigid_common;

use ocp_cas::ExprId;
use ocp_dsl::mechanics::{forward_kinematics, potential_energy};
use rigid_common::*;
use std::f64::consts::PI;

/// (model file, reference file)
const REFERENCED: [(&str, &str); 13] = [
    ("planar1_gperp", "planar1_gperp.json"),
    ("planar1_gplane", "planar1_gplane.json"),
    ("planar2_gperp", "planar2_gperp.json"),
    ("planar2_gplane", "planar2_gplane.json"),
    ("planar3_gperp", "planar3_gperp.json"),
    ("planar3_gplane", "planar3_gplane.json"),
    ("planar6_gperp", "planar6_gperp.json"),
    ("planar6_gplane", "planar6_gplane.json"),
    ("planar7_gperp", "planar7_gperp.json"),
    ("planar7_gplane", "planar7_gplane.json"),
    ("puma560", "puma560.json"),
    ("swingup3", "swingup3.json"),
    ("pendulum", "pendulum.json"),
];

#[test]
fn matches_pinocchio_on_every_reference_state() {
    println!(
        "{:<16} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "robot", "M", "Cqd", "g", "bqd", "qdd", "T_ee", "energy"
    );
    let mut failures = Vec::new();
    for (model, file) in REFERENCED {
        let refv = reference(file);
        let mut r = Robot::load(model);
        let n = r.n;
        assert_eq!(n, refv["n"].as_u64().unwrap() as usize, "{model}: dof");
        let mut eom = Eom::new(&r);
        // The module's own kinematics and potential energy, for the pose and energy columns.
        let qe = r.qe();
        let frames = forward_kinematics(&mut r.ctx, &r.mech, &qe).unwrap();
        let tip = *frames.last().unwrap();
        let v = potential_energy(&mut r.ctx, &r.mech, &qe).unwrap();
        let mut pose_roots: Vec<ExprId> = tip.rotation.to_vec();
        pose_roots.extend(tip.origin);
        pose_roots.push(v);
        let pose_roots = r.fixed(&pose_roots);
        let mut pose = r.compile(&pose_roots);
        let mut worst = [0.0f64; 7];
        let states = refv["states"].as_array().unwrap();
        assert_eq!(states.len(), 20);
        for st in states {
            let (q, qd, tau) = (nums(&st["q"]), nums(&st["qd"]), nums(&st["tau"]));
            let m = eom.m.at(&q, &qd);
            let e = [
                max_rel(&m, &nums(&st["M"])),
                max_rel(&eom.cqd.at(&q, &qd), &nums(&st["Cqd"])),
                max_rel(&eom.g.at(&q, &qd), &nums(&st["g"])),
                max_rel(&eom.bqd.at(&q, &qd), &nums(&st["bqd"])),
                max_rel(&eom.qdd(&q, &qd, &tau, true), &nums(&st["qdd"])),
            ];
            let p = pose.at(&q, &qd);
            let t = nums(&st["T_ee"]);
            let t_ref = [t[0], t[1], t[2], t[4], t[5], t[6], t[8], t[9], t[10], t[3], t[7], t[11]];
            let e_pose = max_rel(&p[..12], &t_ref);
            let ke: f64 = 0.5
                * (0..n)
                    .flat_map(|a| (0..n).map(move |b| (a, b)))
                    .map(|(a, b)| qd[a] * m[a * n + b] * qd[b])
                    .sum::<f64>();
            let e_energy = rel(ke, st["kinetic_energy"].as_f64().unwrap())
                .max(rel(p[12], st["potential_energy"].as_f64().unwrap()));
            for (w, x) in worst.iter_mut().zip(e.iter().chain(&[e_pose, e_energy])) {
                *w = w.max(*x);
            }
        }
        println!(
            "{:<16} {:>9.1e} {:>9.1e} {:>9.1e} {:>9.1e} {:>9.1e} {:>9.1e} {:>9.1e}",
            model, worst[0], worst[1], worst[2], worst[3], worst[4], worst[5], worst[6]
        );
        let limits = [1e-9, 1e-9, 1e-9, 1e-9, 1e-8, 1e-9, 1e-9];
        for ((w, l), what) in worst.iter().zip(limits).zip(["M", "Cqd", "g", "bqd", "qdd", "T_ee", "energy"]) {
            if !(*w <= l) {
                failures.push(format!("{model}: {what} relative error {w:e} > {l:e}"));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The `.ocp` files and the independent Jacobian path read the same robots: M, g, C q̇ and the
/// potential energy agree at random states (C q̇ by central differences, so to 1e-6).
#[test]
fn agrees_with_jacobian_form_computed_from_the_json_description() {
    let mut rng = Rng(7);
    let cases: Vec<(&str, &str)> =
        REFERENCED.iter().copied().chain([("panda", "panda_mdh_description.json")]).collect();
    for (model, file) in cases {
        let desc = Desc::from_json(&reference(file));
        let mut r = Robot::load(model);
        let mut eom = Eom::new(&r);
        let qe = r.qe();
        let v = potential_energy(&mut r.ctx, &r.mech, &qe).unwrap();
        let v = r.fixed(&[v]);
        let mut pot = r.compile(&v);
        let mut worst = [0.0f64; 4];
        for _ in 0..10 {
            let q = rng.vec(r.n, -PI, PI);
            let qd = rng.vec(r.n, -2.0, 2.0);
            worst[0] = worst[0].max(max_rel(&eom.m.at(&q, &qd), &desc.mass_matrix(&q)));
            worst[1] = worst[1].max(max_rel(&eom.g.at(&q, &qd), &desc.gravity_torque(&q)));
            worst[2] = worst[2].max(max_rel(&eom.cqd.at(&q, &qd), &desc.coriolis_fd(&q, &qd)));
            worst[3] = worst[3].max(rel(pot.at(&q, &qd)[0], desc.potential(&q)));
        }
        println!("{model:<16} M {:.1e}  g {:.1e}  Cqd(fd) {:.1e}  V {:.1e}", worst[0], worst[1], worst[2], worst[3]);
        assert!(worst[0] < 1e-12 && worst[1] < 1e-12 && worst[3] < 1e-12, "{model}: {worst:?}");
        assert!(worst[2] < 1e-6, "{model}: C qd against finite differences {:e}", worst[2]);
    }
}
