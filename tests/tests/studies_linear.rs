//! The closed-loop studies of dissertation section 5.3 (`ocp experiment knots|horizon|robustness`)
//! at their quick size, run through the built binary, with the chapter's qualitative findings.

mod common;

use serde_json::Value;
use std::path::PathBuf;

/// Runs `ocp experiment <study> --json --out <tmp>` and parses its stdout; also checks that the
/// summary, the CSV and the plots were written.
fn run_study(study: &str, files: &[&str]) -> Value {
    let out: PathBuf = std::env::temp_dir().join(format!("ocp_studies_linear_{study}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let res = common::ocp_command().args(["experiment", study, "--json", "--out"]).arg(&out).output().expect("run ocp");
    assert!(
        res.status.success(),
        "ocp experiment {study} failed:\n{}\n{}",
        String::from_utf8_lossy(&res.stdout),
        String::from_utf8_lossy(&res.stderr)
    );
    let v: Value = serde_json::from_slice(&res.stdout).expect("stdout is one JSON object");
    assert_eq!(v["study"], study);
    for f in ["summary.json"].iter().chain(files) {
        assert!(out.join(f).is_file(), "{study}: {f} was not written");
    }
    let _ = std::fs::remove_dir_all(&out);
    v
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

/// The groups (one per varied value) of `robot` in a knots/horizon summary.
fn groups<'a>(v: &'a Value, robot: &str) -> &'a Vec<Value> {
    let robots = v["robots"].as_array().expect("robots");
    let r = robots.iter().find(|r| r["robot"] == robot).unwrap_or_else(|| panic!("no robot {robot}"));
    r["groups"].as_array().expect("groups")
}

#[test]
fn robustness_overshoot_falls_with_inertia_and_two_knots_rise_slower() {
    let v = run_study("robustness", &["robustness.csv", "table5_1_overshoot.svg", "table5_2_rise_time.svg"]);
    let controllers: Vec<String> = v["controllers"]
        .as_array()
        .expect("controllers")
        .iter()
        .map(|c| c.as_str().unwrap_or("").to_string())
        .collect();
    assert_eq!(controllers, ["2 knots", "4 knots", "8 knots", "traditional"]);
    let rows = v["rows"].as_array().expect("rows");
    assert!(rows.len() >= 5, "too few multipliers");
    let mults: Vec<f64> = rows.iter().map(|r| num(&r["multiplier"])).collect();
    assert!(mults.windows(2).all(|w| w[1] > w[0]), "multipliers must increase: {mults:?}");
    let cell = |ri: usize, ci: usize, key: &str| num(&rows[ri]["controllers"][ci][key]);
    for (ci, name) in controllers.iter().enumerate() {
        let os: Vec<f64> = (0..rows.len()).map(|ri| cell(ri, ci, "overshoot_percent")).collect();
        assert!(os.iter().all(|x| x.is_finite()), "{name}: overshoot missing: {os:?}");
        for w in os.windows(2) {
            assert!(w[1] <= w[0] + 1e-6, "{name}: overshoot rises with the multiplier: {os:?}");
        }
        // The nominal run has normalized cost 1.
        let nominal = mults.iter().position(|m| (m - 1.0).abs() < 1e-9).expect("multiplier 1");
        assert!((cell(nominal, ci, "normalized_cost") - 1.0).abs() < 1e-12);
    }
    // Overshoot does fall somewhere over the range (not flat at 0) for traditional MPC.
    assert!(cell(0, 3, "overshoot_percent") > cell(rows.len() - 1, 3, "overshoot_percent") + 1.0);
    for (ri, m) in mults.iter().enumerate() {
        let two = cell(ri, 0, "rise_time_s");
        let trad = cell(ri, 3, "rise_time_s");
        assert!(trad.is_finite(), "traditional MPC never reaches 90 % at multiplier {m}");
        // A 2-knot controller that never reaches 90 % (null) has an infinite rise time.
        let two = if two.is_nan() { f64::INFINITY } else { two };
        assert!(two > trad, "multiplier {m}: 2 knots rise in {two} s, traditional in {trad} s");
    }
    for r in rows {
        assert!(r["dissertation_overshoot_percent"].is_array() && r["dissertation_rise_time_s"].is_array());
    }
}

#[test]
fn knots_four_or_more_are_close_to_traditional_on_the_linear_pendulum() {
    let v = run_study("knots", &["knots.csv", "fig5_2_knots.svg"]);
    let g = groups(&v, "linear pendulum");
    let mut checked = 0;
    for grp in g {
        let k = grp["knots"].as_u64().expect("knots");
        let med = num(&grp["median"]);
        assert!(med.is_finite(), "{k} knots: no median");
        // Linear model, linear plant, long horizon: traditional MPC is (near) optimal.
        assert!(med > 0.99, "{k} knots: median ratio {med} below 1 on the linear pendulum");
        if k >= 4 {
            assert!(med <= 1.25, "{k} knots: median cost ratio {med} > 1.25");
            checked += 1;
        }
    }
    assert!(checked >= 2);
    // Fewer knots never do much better than more: one knot is the worst on the linear pendulum.
    let one = g.iter().find(|grp| grp["knots"] == 1).map(|grp| num(&grp["median"])).expect("1 knot");
    assert!(g.iter().all(|grp| num(&grp["median"]) <= one + 1e-9));
    for robot in ["nonlinear pendulum", "Puma 560"] {
        assert!(groups(&v, robot).iter().all(|grp| num(&grp["median"]).is_finite()), "{robot}: missing ratios");
    }
}

#[test]
fn horizon_short_horizons_cost_more() {
    let v = run_study("horizon", &["horizon.csv", "fig5_3_horizon.svg"]);
    for robot in ["linear pendulum", "nonlinear pendulum", "Puma 560"] {
        let g = groups(&v, robot);
        let meds: Vec<f64> = g.iter().map(|grp| num(&grp["median"])).collect();
        assert!(meds.iter().all(|m| m.is_finite()), "{robot}: {meds:?}");
    }
    // The shortest horizon is the greediest: clearly worse than T = 50 on the linear pendulum.
    let g = groups(&v, "linear pendulum");
    let first = g.first().expect("a horizon");
    assert!(num(&first["median"]) > 1.05, "T = {}: median {}", first["horizon"], first["median"]);
}
