//! Fuzzing past the checker (issue #21, item 7): random *valid* programs driven through the
//! runtime.
//!
//! Every case is a mutation of one of the model files in `models/*.ocp` (comments stripped):
//! numeric literals scaled by log-uniform factors in [0.1, 10] (now and then set to 0), signs of
//! `name = value` literals (parameter defaults, joint properties, constants) flipped, integer
//! literals redrawn as counts (`const n = 7` → 1..10, `horizon` → 1..60, `knots(…)` → 1..10),
//! binary `+`/`-` and `*`/`/` swapped, optional joint properties (`damping`, `spring`, `com`, …)
//! and optional statements (`gravity`, `terminal`, `subject to`, `solver`, …) dropped or
//! duplicated — one to four edits per case. Only programs that `ocp_dsl::check_source` accepts
//! without errors count; the rest are tallied as rejected and skipped.
//!
//! Each valid program's models go through
//! 1. the interpreted kernels (`ocp_backends::interpret`, i.e. `CompiledModel<TapeKernels>`) at
//!    random finite points (joint coordinates |q| ≤ π, velocities |q̇| ≤ 5, actuator states and
//!    inputs inside the input bounds, the program's parameter defaults): ẋ, A and B (checked
//!    against central differences at the first two points of each program where the Jacobians
//!    are analytic and M is not numerically singular), and for mechanical models M (symmetric), C q̇, g, q̈ and, with adaptive
//!    parameters, the regressor;
//! 2. the quantities `ocp eval` prints, computed as the CLI computes them (one Tape of `[x, u, p]`:
//!    ẋ, A, B for free-form models; M, C, C q̇, g, D q̇, K q, τ and the actuator rates from
//!    `ocp_dsl::mechanics::model_dynamics` for mechanical ones), compared with the kernels (C q̇
//!    against C·q̇, M q̈ against τ − C q̇ − g − D q̇ − K q);
//! 3. for about one in ten programs whose problem has a quadratic cost, two steps of the linear MPC
//!    (`LinearMpc` with the problem's compiled quadratic form, as `ocp plan` builds it), and for
//!    about one in twenty-five programs with a problem, one cold DDP step of a few iterations.
//!
//! Properties: nothing panics (each case runs under `catch_unwind`; a panic is reported with the
//! mutated source); no NaN or ±∞ comes back inside an `Ok` from finite inputs (a non-finite
//! result must be an `Err` or a failed status); the two evaluation paths agree; the controllers'
//! inputs are finite and inside the input bounds. Expected failures of valid programs (a mass
//! matrix that is not positive definite for a negative mass, a cost that is not quadratic, an
//! infeasible QP, …) are counted by kind and printed with `--nocapture`.
//!
//! Size: `OCP_FUZZ_PROGRAMS` valid programs (default 2,000, × 50 points each ≈ 10⁵ evaluated
//! points, about 30 s in the test profile on two busy cores; set it higher for more). The models
//! whose kernels take long to derive (the orange arm, `continuum_chain3`: 0.2–0.6 s each) are
//! drawn rarely and capped at two per 500 programs. `OCP_FUZZ_MODELS` (comma-separated file
//! stems, e.g. `orange_arm,continuum_chain3`) fuzzes only those seeds, without the cap. The run is
//! reproducible: `OCP_FUZZ_SEED` (decimal or 0x-hex) changes the seed; a failure prints its case
//! number, and `OCP_FUZZ_CASE=k` reruns only case k (with the same seed and models).
//! `OCP_FUZZ_SHOW=text` prints the first program with an outcome whose kind (as listed with
//! `--nocapture`) contains `text`, e.g. `OCP_FUZZ_SHOW="mass_matrix: "`.
//!
//! The helpers live in `tests/fuzz/` (shared with `fuzz_regressions.rs`: the checks fail on
//! wrong results, and what the fuzzer found stays fixed).
//!
//! ```text
//! cargo test -p ocp-backends --test fuzz_valid_models -- --nocapture
//! OCP_FUZZ_PROGRAMS=20000 cargo test -p ocp-backends --test fuzz_valid_models -- --nocapture
//! OCP_FUZZ_MODELS=orange_arm OCP_FUZZ_PROGRAMS=20 cargo test -p ocp-backends --test fuzz_valid_models
//! ```

mod fuzz;

use fuzz::checks::Tally;
use fuzz::mutate::mutate;
use fuzz::programs::run_program;
use fuzz::seeds::{seeds, Rng, Seed, HEAVY_EVERY};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::Instant;

fn env_u64(name: &str) -> Option<u64> {
    let s = std::env::var(name).ok()?;
    let s = s.trim();
    match s.strip_prefix("0x") {
        Some(hex) => u64::from_str_radix(hex, 16).ok(),
        None => s.parse().ok(),
    }
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "(non-string panic payload)".into()
    }
}

/// A property failure: where, what, and the program.
struct Failure {
    case: u64,
    file: &'static str,
    edits: Vec<String>,
    what: String,
    source: String,
}

/// Outcome of one case.
enum Case {
    Rejected,
    SkippedHeavy,
    Ran(Result<(), String>),
}

/// Runs case `case`: picks a seed, mutates it, checks it and runs it if valid.
fn run_case(
    seeds: &[Seed],
    base: u64,
    case: u64,
    heavy_left: &mut u64,
    t: &mut Tally,
) -> (usize, String, Vec<String>, Case) {
    let mut rng = Rng::new(base ^ case.wrapping_mul(0xD1B5_4A32_D192_ED03));
    let total: u32 = seeds.iter().map(|s| s.weight).sum();
    let mut w = rng.below(total as usize) as u32;
    let si = seeds.iter().position(|s| {
        if w < s.weight {
            true
        } else {
            w -= s.weight;
            false
        }
    });
    let si = si.unwrap_or(0);
    let seed = &seeds[si];
    let (src, edits) = mutate(seed, &mut rng);
    if seed.heavy {
        if *heavy_left == 0 {
            return (si, src, edits, Case::SkippedHeavy);
        }
        *heavy_left -= 1;
    }
    let checked = match catch_unwind(|| ocp_dsl::check_source(&src)) {
        Ok(c) => c,
        Err(p) => return (si, src, edits, Case::Ran(Err(format!("check_source panicked: {}", panic_message(&*p))))),
    };
    let Some(program) = checked.program else {
        let first = checked.diagnostics.iter().find(|d| d.is_error()).map(|d| d.message.as_str()).unwrap_or("");
        t.count("rejected by the checker", first);
        if seed.heavy {
            *heavy_left += 1;
        }
        return (si, src, edits, Case::Rejected);
    };
    let start = Instant::now();
    let result = catch_unwind(AssertUnwindSafe(|| run_program(seed, program, &mut rng, t)));
    let e = t.programs.entry(seed.file).or_default();
    e.0 += 1;
    e.1 += start.elapsed();
    let result = match result {
        Ok(r) => r,
        Err(p) => Err(format!("panicked: {}", panic_message(&*p))),
    };
    (si, src, edits, Case::Ran(result))
}

#[test]
fn mutated_valid_models_evaluate_without_panics_or_silent_non_finite_values() {
    let filter = std::env::var("OCP_FUZZ_MODELS").ok().filter(|f| !f.trim().is_empty());
    let seeds: Vec<Seed> = match &filter {
        Some(f) => {
            let wanted: Vec<&str> = f.split(',').map(str::trim).collect();
            seeds().into_iter().filter(|s| wanted.contains(&s.file.trim_end_matches(".ocp"))).collect()
        }
        None => seeds(),
    };
    assert!(!seeds.is_empty(), "OCP_FUZZ_MODELS names none of the seed files");
    let programs = env_u64("OCP_FUZZ_PROGRAMS").unwrap_or(2_000);
    let base = env_u64("OCP_FUZZ_SEED").unwrap_or(0x0c9f_0021_0007);
    let only = env_u64("OCP_FUZZ_CASE");
    let started = Instant::now();
    let mut t = Tally { show: std::env::var("OCP_FUZZ_SHOW").ok(), ..Tally::default() };
    let mut failures: Vec<Failure> = Vec::new();
    let (mut valid, mut rejected, mut skipped_heavy) = (0u64, 0u64, 0u64);
    let mut heavy_left = if filter.is_some() { u64::MAX } else { (programs / HEAVY_EVERY).max(1) * 2 };
    let cases: Box<dyn Iterator<Item = u64>> = match only {
        Some(k) => Box::new(std::iter::once(k)),
        None => Box::new(0..programs.saturating_mul(20)),
    };
    for case in cases {
        if only.is_none() && valid >= programs {
            break;
        }
        let (si, source, edits, outcome) = run_case(&seeds, base, case, &mut heavy_left, &mut t);
        if t.matched {
            eprintln!("case {case} ({}, edits {edits:?}) matches OCP_FUZZ_SHOW:\n{source}", seeds[si].file);
            t.show = None;
            t.matched = false;
        }
        if only.is_some() {
            eprintln!("case {case} ({}), edits {edits:?}:\n{source}", seeds[si].file);
        }
        match outcome {
            Case::Rejected => rejected += 1,
            Case::SkippedHeavy => skipped_heavy += 1,
            Case::Ran(r) => {
                valid += 1;
                if let Err(what) = r {
                    failures.push(Failure { case, file: seeds[si].file, edits, what, source });
                }
            }
        }
    }
    let wall = started.elapsed();

    println!("fuzz_valid_models: seed {base:#x}, {valid} valid programs ({rejected} rejected by the checker, {skipped_heavy} heavy ones skipped), {} points, {} Jacobian columns against differences, {} controller steps, {:.1} s", t.points, t.fd_columns, t.controller_steps, wall.as_secs_f64());
    let ph = t.phases.map(|d| d.as_secs_f64());
    println!("seconds in kernels {:.2}, eval path {:.2}, points {:.2}, controllers {:.2}", ph[0], ph[1], ph[2], ph[3]);
    println!("programs by seed (count, seconds):");
    for (file, (n, d)) in &t.programs {
        println!("  {file:28} {n:6} {:8.2}", d.as_secs_f64());
    }
    println!("expected errors and statuses by kind:");
    for (k, n) in &t.counts {
        println!("  {n:8}  {k}");
    }
    if !failures.is_empty() {
        for f in failures.iter().take(5) {
            eprintln!(
                "\n==== case {} ({}, edits {:?}; rerun with {}OCP_FUZZ_SEED={base:#x} OCP_FUZZ_CASE={}) ====\n{}\n---- source ----\n{}----",
                f.case,
                f.file,
                f.edits,
                filter.as_ref().map(|f| format!("OCP_FUZZ_MODELS={f} ")).unwrap_or_default(),
                f.case,
                f.what,
                f.source
            );
        }
        let list: Vec<String> = failures
            .iter()
            .map(|f| format!("case {} ({}): {}", f.case, f.file, f.what.lines().next().unwrap_or("")))
            .collect();
        panic!("{} of {valid} valid programs failed:\n{}", failures.len(), list.join("\n"));
    }
    if only.is_none() {
        assert!(valid >= programs, "only {valid} of {programs} programs were valid after {rejected} rejections");
    }
}
