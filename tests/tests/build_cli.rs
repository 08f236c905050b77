//! `ocp build` end to end: generate controller crates for two models into a temporary folder,
//! then build and test each with cargo, offline, against this workspace's `ocp-backends`; the
//! second puts its kernels' parts in part crates (as the orange arm's crate does by default).
//! Slow (it compiles the runtime once for both crates); part of CI on purpose.

mod common;
use common::{ocp, root, stderr, stdout};
use std::path::PathBuf;
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let dir = root().join("target").join("ocp-build-test").join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn cargo() -> Command {
    Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()))
}

#[test]
fn generated_crates_build_and_pass_their_tests() {
    let target = root().join("target").join("ocp-build-test").join("target");
    for (file, extra, package, part_crates) in [
        ("models/pendulum.ocp", vec![], "pendulum-controller", 0),
        (
            "models/nlink_planar.ocp",
            vec!["--const", "n=4", "--chunk-ops", "100", "--part-crate-ops", "500"],
            "nlink-planar-controller",
            2,
        ),
    ] {
        let out = scratch(package);
        let out_s = out.display().to_string();
        let mut args = vec!["build", file, "--out", &out_s];
        args.extend(extra.iter().copied());
        let o = ocp(&args);
        assert!(o.status.success(), "ocp build {file}: {}", stderr(&o));
        assert!(stdout(&o).contains(package), "{}", stdout(&o));
        for f in ["Cargo.toml", "src/lib.rs", "src/model.rs", "examples/simulate.rs", "tests/model.rs"] {
            assert!(out.join(f).is_file(), "{file}: {f} missing");
        }
        let model_rs = std::fs::read_to_string(out.join("src/model.rs")).unwrap();
        let parts: Vec<String> = match std::fs::read_dir(out.join("parts")) {
            Ok(d) => d.flatten().map(|e| e.file_name().to_string_lossy().to_string()).collect(),
            Err(_) => Vec::new(),
        };
        assert!(parts.len() >= part_crates, "{file}: part crates {parts:?}");
        let lib_rs = std::fs::read_to_string(out.join("src/lib.rs")).unwrap();
        assert!(lib_rs.contains("\n#![forbid(unsafe_code)]\n"), "{file}: lib.rs allows unsafe code");
        for p in &parts {
            assert!(model_rs.contains(&format!("::{p}::")), "{file}: {p} is not called");
            let part_rs = std::fs::read_to_string(out.join("parts").join(p).join("src/lib.rs")).unwrap();
            assert!(part_rs.contains("\n#![forbid(unsafe_code)]\n"), "{file}: {p} allows unsafe code");
            assert!(out.join("parts").join(p).join("Cargo.toml").is_file(), "{file}: {p}/Cargo.toml");
        }
        // Unchanged model: not re-derived (cache hit) and nothing rewritten.
        let again = ocp(&args);
        assert!(stdout(&again).contains("model unchanged (cached), 0 files written"), "{}", stdout(&again));
        if let Some(p) = parts.first() {
            // A part crate gone: the model is derived again and the crate written back.
            std::fs::remove_dir_all(out.join("parts").join(p)).unwrap();
            let o = ocp(&args);
            assert!(o.status.success() && !stdout(&o).contains("cached"), "{}", stdout(&o));
            assert!(out.join("parts").join(p).join("src/lib.rs").is_file(), "{file}: {p} not rewritten");
        }

        let test = cargo()
            .args(["test", "--offline", "--quiet", "--manifest-path"])
            .arg(out.join("Cargo.toml"))
            .env("CARGO_TARGET_DIR", &target)
            .output()
            .expect("run cargo");
        assert!(
            test.status.success(),
            "cargo test of the crate generated from {file} failed:\n{}\n{}",
            String::from_utf8_lossy(&test.stdout),
            String::from_utf8_lossy(&test.stderr)
        );
        let run = cargo()
            .args(["run", "--offline", "--quiet", "--example", "simulate", "--manifest-path"])
            .arg(out.join("Cargo.toml"))
            .env("CARGO_TARGET_DIR", &target)
            .output()
            .expect("run cargo");
        assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
        assert!(String::from_utf8_lossy(&run.stdout).contains(" = "), "{}", String::from_utf8_lossy(&run.stdout));
        if package == "pendulum-controller" {
            // The crate's controller is the problem's (QP MPC here): one step from the same state
            // equals `ocp plan`'s.
            let step = cargo()
                .args(["run", "--offline", "--quiet", "--example", "step", "--manifest-path"])
                .arg(out.join("Cargo.toml"))
                .args(["--", "3.0,0"])
                .env("CARGO_TARGET_DIR", &target)
                .output()
                .expect("run cargo");
            let text = String::from_utf8_lossy(&step.stdout).to_string();
            assert!(step.status.success(), "{text}{}", String::from_utf8_lossy(&step.stderr));
            let u: f64 = text
                .lines()
                .find_map(|l| l.strip_prefix("u = [")?.strip_suffix(']')?.parse().ok())
                .unwrap_or_else(|| panic!("no u in {text}"));
            assert!(text.contains("status = solved"), "{text}");
            let plan = ocp(&["plan", file, "--problem", "swingup", "--x0", "3.0,0", "--json"]);
            assert!(plan.status.success(), "{}", stderr(&plan));
            let v: serde_json::Value = serde_json::from_str(&stdout(&plan)).expect("plan JSON");
            let want = v["u0"][0].as_f64().expect("u0");
            assert!(
                (u - want).abs() <= 1e-9 * (1.0 + want.abs()),
                "generated controller u = {u}, ocp plan u0 = {want}"
            );
            assert!(want.abs() < 1.9, "a saturated input would be a weak comparison: {want}");
        }
        // The generated sources are rustfmt-clean (when rustfmt is installed).
        if let Ok(fmt) =
            cargo().args(["fmt", "--all", "--check", "--manifest-path"]).arg(out.join("Cargo.toml")).output()
        {
            let missing = !fmt.status.success() && String::from_utf8_lossy(&fmt.stderr).contains("not installed");
            assert!(!missing || std::env::var_os("OCP_REQUIRE_RUSTFMT").is_none(), "rustfmt is required here");
            if !missing {
                assert!(fmt.status.success(), "cargo fmt --check: {}", String::from_utf8_lossy(&fmt.stdout));
            }
        }
    }
}

#[test]
fn build_reports_bad_input_clearly() {
    let out = scratch("never-written");
    let out_s = out.display().to_string();
    let o = ocp(&["build", "tests/fixtures/robots/../../../models/no_such.ocp", "--out", &out_s]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("no_such.ocp"), "{}", stderr(&o));
    let o = ocp(&["build", "models/nlink_planar.ocp", "--const", "n", "--out", &out_s]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("NAME=VALUE"), "{}", stderr(&o));
    let o = ocp(&["build", "models/pendulum.ocp", "--problem", "nope", "--out", &out_s]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("nope"), "{}", stderr(&o));
    assert!(!out.join("src").join("model.rs").exists());
}

/// A model without a problem gives a light crate: `ocp-runtime` is its only dependency of ours
/// (no faer, Clarabel or wgpu in its tree), and it builds `no_std` (`--no-default-features`:
/// the kernels then take `libm`'s functions), as does the runtime itself.
#[test]
fn a_model_without_a_problem_builds_alone_and_no_std() {
    let target = root().join("target").join("ocp-build-test").join("target");
    let out = scratch("continuum-joint-controller");
    let out_s = out.display().to_string();
    let o = ocp(&["build", "models/continuum_joint.ocp", "--kernels", "dynamics", "--out", &out_s]);
    assert!(o.status.success(), "ocp build: {}", stderr(&o));
    let manifest = std::fs::read_to_string(out.join("Cargo.toml")).unwrap();
    assert!(manifest.contains("ocp-runtime = { path = ") && !manifest.contains("ocp-backends"), "{manifest}");
    let lib_rs = std::fs::read_to_string(out.join("src/lib.rs")).unwrap();
    assert!(lib_rs.contains("#![cfg_attr(not(feature = \"std\"), no_std)]"), "{lib_rs}");
    let tree = cargo()
        .args(["tree", "--offline", "--prefix", "none", "--edges", "normal", "--manifest-path"])
        .arg(out.join("Cargo.toml"))
        .output()
        .expect("run cargo tree");
    let tree_s = String::from_utf8_lossy(&tree.stdout);
    assert!(
        tree.status.success() && tree_s.contains("ocp-runtime"),
        "{tree_s}{}",
        String::from_utf8_lossy(&tree.stderr)
    );
    for heavy in ["faer", "clarabel", "wgpu", "ocp-backends", "ocp-dsl", "ocp-cas"] {
        assert!(!tree_s.lines().any(|l| l.starts_with(&format!("{heavy} "))), "{heavy} in the tree:\n{tree_s}");
    }
    let built = |manifest: PathBuf| {
        let b = cargo()
            .args(["build", "--offline", "--quiet", "--no-default-features", "--manifest-path"])
            .arg(&manifest)
            .env("CARGO_TARGET_DIR", &target)
            .output()
            .expect("run cargo");
        assert!(b.status.success(), "no_std build of {}:\n{}", manifest.display(), String::from_utf8_lossy(&b.stderr));
    };
    built(out.join("Cargo.toml"));
    built(root().join("runtime").join("Cargo.toml"));
}
