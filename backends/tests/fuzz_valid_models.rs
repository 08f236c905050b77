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
//! ```text
//! cargo test -p ocp-backends --test fuzz_valid_models -- --nocapture
//! OCP_FUZZ_PROGRAMS=20000 cargo test -p ocp-backends --test fuzz_valid_models -- --nocapture
//! OCP_FUZZ_MODELS=orange_arm OCP_FUZZ_PROGRAMS=20 cargo test -p ocp-backends --test fuzz_valid_models
//! ```

use ocp_backends::control::{Controller, NonlinearProblem};
use ocp_backends::ddp::{DdpMpc, DdpSettings};
use ocp_backends::lmpc::cost::{CompiledCost, CostSource};
use ocp_backends::lmpc::linearize::Discretization;
use ocp_backends::lmpc::{ControlStep, Formulation, LinearMpc, LinearMpcSettings};
use ocp_backends::qp::SolverOptions;
use ocp_backends::{interpret, KernelKind, Model, ModelError, ModelInfo};
use ocp_cas::{ExprId, SymId, Tape};
use ocp_dsl::ir::{self, Dynamics, Program};
use ocp_dsl::kernels::KernelOptions;
use ocp_dsl::mechanics::continuum::DiscIntegration;
use ocp_dsl::mechanics::model_dynamics;
use std::collections::BTreeMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::Arc;
use std::time::{Duration, Instant};

// ---------------------------------------------------------------------------------------------
// Seeds

/// One model file the mutations start from.
struct Seed {
    file: &'static str,
    text: &'static str,
    /// Relative frequency.
    weight: u32,
    /// Random points per program.
    points: usize,
    /// Largest integer a count mutation draws (other than horizons and knots).
    max_count: u64,
    /// Slow to derive: capped (see [`HEAVY_EVERY`]).
    heavy: bool,
}

/// Heavy seeds (all together) are allowed twice per this many programs, and at least twice per
/// run; a heavy case past the cap is skipped (not redrawn, so that every case stays a function
/// of the seed and its number).
const HEAVY_EVERY: u64 = 500;

macro_rules! seed {
    ($file:literal, $weight:expr, $points:expr, $max:expr, $heavy:expr) => {
        Seed {
            file: $file,
            text: include_str!(concat!("../../models/", $file)),
            weight: $weight,
            points: $points,
            max_count: $max,
            heavy: $heavy,
        }
    };
}

/// The seeds and their mix, chosen so that 2,000 programs take well under a minute.
fn seeds() -> Vec<Seed> {
    vec![
        // Free-form (well under a millisecond per program) and a 3-link chain (about 8 ms).
        seed!("pendulum.ocp", 300, 50, 10, false),
        seed!("pendulum_nogravity.ocp", 180, 50, 10, false),
        seed!("swingup3.ocp", 160, 50, 6, false),
        // 40–80 ms per program (kernels with Jacobians and regressors, the eval path).
        seed!("nlink_planar.ocp", 50, 50, 10, false),
        seed!("nlink_planar_gplane.ocp", 50, 50, 10, false),
        seed!("continuum_joint.ocp", 45, 50, 6, false),
        seed!("grub.ocp", 35, 50, 6, false),
        seed!("puma560.ocp", 30, 50, 6, false),
        // 7-DoF DH chains: 100–150 ms per program.
        seed!("panda.ocp", 10, 50, 7, false),
        seed!("arm7_impedance.ocp", 10, 50, 7, false),
        // 0.3–0.6 s per program.
        seed!("continuum_chain3.ocp", 1, 20, 3, true),
        seed!("orange_arm.ocp", 1, 20, 3, true),
    ]
}

// ---------------------------------------------------------------------------------------------
// Random numbers

/// SplitMix64: small, seedable, good enough for test inputs.
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Self {
        let mut r = Rng(seed);
        r.next_u64();
        r
    }
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    /// Uniform in 0..n (n > 0).
    fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
    /// Uniform in lo..=hi.
    fn between(&mut self, lo: u64, hi: u64) -> u64 {
        lo + self.next_u64() % (hi - lo + 1)
    }
    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
}

// ---------------------------------------------------------------------------------------------
// Mutations

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Tk {
    Num,
    Word,
    Space,
    Punct,
}

/// Splits source text into numbers (`2`, `0.25`, `.5`, `1e-4`, `400e3`; `0..n` is `0`, `.`,
/// `.`, `n`), words, runs of whitespace and single other characters. Joining gives the text.
fn lex(src: &str) -> Vec<(Tk, String)> {
    let c: Vec<char> = src.chars().collect();
    let digit = |i: usize| c.get(i).is_some_and(|d| d.is_ascii_digit());
    let mut out = Vec::new();
    let mut i = 0;
    while i < c.len() {
        let start = i;
        let kind = if digit(i) || (c[i] == '.' && digit(i + 1) && (i == 0 || c[i - 1] != '.')) {
            while digit(i) {
                i += 1;
            }
            if c.get(i) == Some(&'.') && c.get(i + 1) != Some(&'.') {
                i += 1;
                while digit(i) {
                    i += 1;
                }
            }
            if matches!(c.get(i), Some('e' | 'E')) {
                let j = if matches!(c.get(i + 1), Some('+' | '-')) { i + 2 } else { i + 1 };
                if digit(j) {
                    i = j;
                    while digit(i) {
                        i += 1;
                    }
                }
            }
            Tk::Num
        } else if c[i].is_ascii_alphabetic() || c[i] == '_' {
            while c.get(i).is_some_and(|d| d.is_ascii_alphanumeric() || *d == '_') {
                i += 1;
            }
            Tk::Word
        } else if c[i].is_whitespace() {
            while c.get(i).is_some_and(|d| d.is_whitespace()) {
                i += 1;
            }
            Tk::Space
        } else {
            i += 1;
            Tk::Punct
        };
        out.push((kind, c[start..i].iter().collect()));
    }
    out
}

fn join(toks: &[(Tk, String)]) -> String {
    toks.iter().map(|(_, s)| s.as_str()).collect()
}

/// The source without `//` comments and blank lines.
fn strip_comments(src: &str) -> String {
    let mut out = String::new();
    for line in src.lines() {
        let code = match line.find("//") {
            Some(at) => &line[..at],
            None => line,
        };
        if !code.trim().is_empty() {
            out.push_str(code.trim_end());
            out.push('\n');
        }
    }
    out
}

/// Index of the previous (`back`) or next token that is not whitespace.
fn neighbour(toks: &[(Tk, String)], i: usize, back: bool) -> Option<usize> {
    if back {
        (0..i).rev().find(|&j| toks[j].0 != Tk::Space)
    } else {
        (i + 1..toks.len()).find(|&j| toks[j].0 != Tk::Space)
    }
}

fn is(toks: &[(Tk, String)], i: Option<usize>, text: &str) -> bool {
    i.is_some_and(|i| toks[i].1 == text)
}

/// A number as a literal the grammar reads back.
fn literal(v: f64) -> String {
    let s = format!("{v:e}");
    // `{:e}` gives `2.5e-1`: valid, short and exact; integers stay plain.
    if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{v}")
    } else {
        s
    }
}

/// Joint properties a mutation may drop or duplicate.
const PROPERTIES: &[&str] =
    &["damping", "spring", "com", "inertia", "theta", "alpha", "d", "a", "mass", "radius", "kd", "fill_rate", "range"];

/// Statements (first word of a line) a mutation may drop or duplicate.
const STATEMENTS: &[&str] =
    &["gravity", "terminal", "subject", "inputs", "solver", "reference", "param", "revolute", "rigid", "continuum"];

/// The end (exclusive) of the value that starts after token `eq`: the next `,`, closing bracket
/// or line break at depth 0.
fn value_end(toks: &[(Tk, String)], eq: usize) -> usize {
    let mut depth = 0i32;
    for (j, (_, s)) in toks.iter().enumerate().skip(eq + 1) {
        match s.as_str() {
            "(" | "[" | "{" => depth += 1,
            ")" | "]" | "}" if depth == 0 => return j,
            ")" | "]" | "}" => depth -= 1,
            "," if depth == 0 => return j,
            _ => {}
        }
        if toks[j].0 == Tk::Space && s.contains('\n') && depth == 0 {
            return j;
        }
    }
    toks.len()
}

/// Applies one random edit; returns the edited text and a short description of the edit.
fn mutate_once(src: &str, seed: &Seed, rng: &mut Rng) -> (String, String) {
    let mut toks = lex(src);
    let pick = |rng: &mut Rng, at: &[usize]| if at.is_empty() { None } else { Some(at[rng.below(at.len())]) };
    let roll = rng.below(100);
    match roll {
        // Scale a non-zero literal (now and then: set it to 0).
        0..=34 => {
            let at: Vec<usize> = (0..toks.len())
                .filter(|&i| toks[i].0 == Tk::Num && toks[i].1.parse::<f64>().is_ok_and(|v| v != 0.0))
                .collect();
            if let Some(i) = pick(rng, &at) {
                let v: f64 = toks[i].1.parse().unwrap_or(1.0);
                let new = if rng.chance(0.08) { 0.0 } else { v * 10f64.powf(rng.uniform(-1.0, 1.0)) };
                let what = format!("scale {} → {}", toks[i].1, literal(new));
                toks[i].1 = literal(new);
                return (join(&toks), what);
            }
        }
        // Redraw an integer literal as a count.
        35..=54 => {
            let at: Vec<usize> = (0..toks.len())
                .filter(|&i| toks[i].0 == Tk::Num && toks[i].1.bytes().all(|b| b.is_ascii_digit()))
                .collect();
            if let Some(i) = pick(rng, &at) {
                let prev = neighbour(&toks, i, true);
                let prev2 = prev.and_then(|p| neighbour(&toks, p, true));
                let new = if is(&toks, prev, "horizon") {
                    rng.between(1, 60)
                } else if is(&toks, prev, "(") && (is(&toks, prev2, "knots") || is(&toks, prev2, "hold")) {
                    rng.between(1, 10)
                } else {
                    rng.between(if toks[i].1 == "0" { 0 } else { 1 }, seed.max_count)
                };
                let what = format!("count {} → {new}", toks[i].1);
                toks[i].1 = new.to_string();
                return (join(&toks), what);
            }
        }
        // Flip the sign of `name = literal` (or remove the `-` of `name = -literal`).
        55..=69 => {
            let at: Vec<usize> = (0..toks.len())
                .filter(|&i| {
                    let p = neighbour(&toks, i, true);
                    toks[i].0 == Tk::Num
                        && (is(&toks, p, "=")
                            || (is(&toks, p, "-") && is(&toks, p.and_then(|p| neighbour(&toks, p, true)), "=")))
                })
                .collect();
            if let Some(i) = pick(rng, &at) {
                let p = neighbour(&toks, i, true).unwrap_or(i);
                let what = format!("flip sign of {}", toks[i].1);
                if toks[p].1 == "-" {
                    toks[p].1.clear();
                } else {
                    toks[i].1 = format!("-{}", toks[i].1);
                }
                return (join(&toks), what);
            }
        }
        // Swap a binary + and -.
        70..=79 => {
            let at: Vec<usize> = (0..toks.len())
                .filter(|&i| {
                    (toks[i].1 == "+" || toks[i].1 == "-")
                        && neighbour(&toks, i, true).is_some_and(|p| {
                            matches!(toks[p].0, Tk::Num | Tk::Word) || toks[p].1 == ")" || toks[p].1 == "]"
                        })
                })
                .collect();
            if let Some(i) = pick(rng, &at) {
                toks[i].1 = if toks[i].1 == "+" { "-".into() } else { "+".into() };
                return (join(&toks), format!("swap to {}", toks[i].1));
            }
        }
        // Swap * and /.
        80..=84 => {
            let at: Vec<usize> = (0..toks.len()).filter(|&i| toks[i].1 == "*" || toks[i].1 == "/").collect();
            if let Some(i) = pick(rng, &at) {
                toks[i].1 = if toks[i].1 == "*" { "/".into() } else { "*".into() };
                return (join(&toks), format!("swap to {}", toks[i].1));
            }
        }
        // Drop or duplicate a joint property.
        85..=94 => {
            let at: Vec<usize> = (0..toks.len())
                .filter(|&i| {
                    toks[i].0 == Tk::Word
                        && PROPERTIES.contains(&toks[i].1.as_str())
                        && is(&toks, neighbour(&toks, i, false), "=")
                        && !is(&toks, neighbour(&toks, i, false).and_then(|e| neighbour(&toks, e, false)), "=")
                        && neighbour(&toks, i, true).is_some_and(|p| toks[p].1 == "," || toks[p].1 == "{")
                })
                .collect();
            if let Some(i) = pick(rng, &at) {
                let eq = neighbour(&toks, i, false).unwrap_or(i);
                let end = value_end(&toks, eq);
                let text = join(&toks[i..end]);
                let what = format!("{} property `{}`", if roll < 92 { "drop" } else { "duplicate" }, toks[i].1);
                if roll < 92 {
                    let prev = neighbour(&toks, i, true).unwrap_or(i);
                    if toks[prev].1 == "," {
                        toks.drain(prev..end);
                    } else {
                        let after = if toks.get(end).is_some_and(|t| t.1 == ",") { end + 1 } else { end };
                        toks.drain(i..after);
                    }
                } else {
                    toks.insert(end, (Tk::Punct, format!(", {text}")));
                }
                return (join(&toks), what);
            }
        }
        // Drop or duplicate a statement line.
        _ => {
            let lines: Vec<&str> = src.split_inclusive('\n').collect();
            let at: Vec<usize> = (0..lines.len())
                .filter(|&i| STATEMENTS.iter().any(|s| lines[i].trim_start().split([' ', '{']).next() == Some(s)))
                .collect();
            if let Some(i) = pick(rng, &at) {
                let mut out: Vec<&str> = lines.clone();
                let drop = rng.chance(0.7);
                if drop {
                    out.remove(i);
                } else {
                    out.insert(i, lines[i]);
                }
                let what = format!("{} line `{}`", if drop { "drop" } else { "duplicate" }, lines[i].trim());
                return (out.concat(), what);
            }
        }
    }
    (src.to_string(), "no-op".into())
}

/// One to four edits of the seed's text.
fn mutate(seed: &Seed, rng: &mut Rng) -> (String, Vec<String>) {
    let mut src = strip_comments(seed.text);
    let mut edits = Vec::new();
    for _ in 0..rng.between(1, 4) {
        let (s, what) = mutate_once(&src, seed, rng);
        src = s;
        edits.push(what);
    }
    (src, edits)
}

// ---------------------------------------------------------------------------------------------
// Bookkeeping

/// Counts of expected outcomes by kind, and timings.
#[derive(Default)]
struct Tally {
    counts: BTreeMap<String, u64>,
    programs: BTreeMap<&'static str, (u64, Duration)>,
    /// Seconds spent per phase: kernels, the eval path, points, controllers.
    phases: [Duration; 4],
    points: u64,
    fd_columns: u64,
    controller_steps: u64,
    /// `OCP_FUZZ_SHOW`: print the first program whose outcome's kind contains this text.
    show: Option<String>,
    /// Set when the current program's outcome matched [`Tally::show`].
    matched: bool,
}

/// A message with its numbers replaced by `#` (so that counts group by kind), shortened.
fn kind_of(msg: &str) -> String {
    let mut out = String::new();
    let mut in_num = false;
    for c in msg.chars() {
        if c.is_ascii_digit() {
            if !in_num {
                out.push('#');
            }
            in_num = true;
        } else {
            in_num = in_num && (c == '.' || c == 'e');
            if !in_num {
                out.push(c);
            }
        }
    }
    let short: String = out.chars().take(110).collect();
    if short.len() < out.len() {
        format!("{short}…")
    } else {
        short
    }
}

impl Tally {
    fn count(&mut self, what: &str, why: &str) {
        let key = format!("{what}: {}", kind_of(why));
        if self.show.as_ref().is_some_and(|s| key.contains(s.as_str())) {
            self.matched = true;
        }
        *self.counts.entry(key).or_default() += 1;
    }
    fn model_err(&mut self, what: &str, e: &ModelError) {
        self.count(what, &e.to_string());
    }
}

fn finite(what: &str, v: &[f64]) -> Result<(), String> {
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(i) => Err(format!("{what} returned Ok with a non-finite entry {what}[{i}] = {}: {v:?}", v[i])),
    }
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// `a` and `b` agree entry by entry within `rel` of the larger of their max-norms.
fn close(what: &str, a: &[f64], b: &[f64], rel: f64) -> Result<(), String> {
    if a.len() != b.len() {
        return Err(format!("{what}: lengths {} and {}", a.len(), b.len()));
    }
    let scale = max_abs(a).max(max_abs(b));
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        let ok = (x - y).abs() <= rel * scale;
        if !ok {
            return Err(format!("{what}: entry {i} differs, {x} against {y} (scale {scale:e}, tolerance {rel:e})"));
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// The `ocp eval` path

/// One Tape of `[x, u, p]`, built the way `ocp eval` builds it.
enum EvalPath {
    /// Outputs ẋ (n), A (n × n), B (n × m).
    FreeForm { tape: Tape },
    /// Outputs M, C (dof × dof each), C q̇, g, D q̇, K q, τ (dof each), actuator rates.
    Mechanical { tape: Tape, n: usize },
}

impl EvalPath {
    fn build(program: &mut Program, model: &ir::Model) -> Result<EvalPath, String> {
        let ctx = &mut program.ctx;
        let inputs: Vec<SymId> =
            model.states.syms().iter().chain(&model.inputs.syms()).chain(&model.param_syms()).copied().collect();
        match &model.dynamics {
            Dynamics::FreeForm { rhs } => {
                let a = ctx.jacobian(rhs, &model.states.syms());
                let b = ctx.jacobian(rhs, &model.inputs.syms());
                let mut outputs = rhs.clone();
                outputs.extend(a.iter().flatten().copied());
                outputs.extend(b.iter().flatten().copied());
                let tape = Tape::compile(ctx, &outputs, &inputs).map_err(|e| format!("compile: {e}"))?;
                Ok(EvalPath::FreeForm { tape })
            }
            Dynamics::Mechanical(mech) => {
                let n = mech.dof;
                let d = model_dynamics(ctx, model, DiscIntegration::default()).map_err(|e| e.to_string())?;
                let mut outputs: Vec<ExprId> = d.mass_matrix.iter().flatten().copied().collect();
                outputs.extend(d.coriolis_matrix.iter().flatten());
                for v in [&d.coriolis, &d.gravity, &d.damping, &d.spring, &d.actuation] {
                    if v.len() != n {
                        return Err(format!("sizes: {} of {n}", v.len()));
                    }
                    outputs.extend(v.iter());
                }
                outputs.extend(&d.actuator_rates);
                let tape = Tape::compile(ctx, &outputs, &inputs).map_err(|e| format!("compile: {e}"))?;
                Ok(EvalPath::Mechanical { tape, n })
            }
        }
    }

    fn eval(&self, x: &[f64], u: &[f64], p: &[f64]) -> Result<Vec<f64>, String> {
        let tape = match self {
            EvalPath::FreeForm { tape } | EvalPath::Mechanical { tape, .. } => tape,
        };
        let values: Vec<f64> = x.iter().chain(u).chain(p).copied().collect();
        tape.eval_vec(&values).map_err(|e| e.to_string())
    }
}

// ---------------------------------------------------------------------------------------------
// Points and checks

/// A random state and input: q in [−π, π], q̇ in [−5, 5], actuator states and inputs inside the
/// input bounds (or [−10, 10] where unbounded); free-form states in [−π, π].
fn random_point(info: &ModelInfo, rng: &mut Rng) -> (Vec<f64>, Vec<f64>) {
    let inside = |rng: &mut Rng, (lo, hi): (f64, f64)| {
        let (lo, hi) = match (lo.is_finite(), hi.is_finite()) {
            (true, true) => (lo, hi),
            (true, false) => (lo, lo + 10.0),
            (false, true) => (hi - 10.0, hi),
            (false, false) => (-10.0, 10.0),
        };
        if lo < hi {
            rng.uniform(lo, hi)
        } else {
            lo
        }
    };
    let nx = info.nx();
    let x = match info.dof {
        Some(n) => (0..nx)
            .map(|i| {
                if i < n {
                    rng.uniform(-std::f64::consts::PI, std::f64::consts::PI)
                } else if i < 2 * n {
                    rng.uniform(-5.0, 5.0)
                } else {
                    let b = info.input_bounds.get(i - 2 * n).copied().unwrap_or((-1.0, 1.0));
                    inside(rng, b)
                }
            })
            .collect(),
        None => (0..nx).map(|_| rng.uniform(-std::f64::consts::PI, std::f64::consts::PI)).collect(),
    };
    let u = info.input_bounds.iter().map(|&b| inside(rng, b)).collect();
    (x, u)
}

/// The smallest Cholesky pivot L_jj² of the `n × n` matrix `m` over its largest diagonal entry
/// (about 1/κ(M)); 0 when a pivot is not positive.
fn pivot_ratio(m: &[f64], n: usize) -> f64 {
    let mut l = m.to_vec();
    let mut min_pivot = f64::INFINITY;
    for j in 0..n {
        let d = l[j * n + j] - (0..j).map(|k| l[j * n + k] * l[j * n + k]).sum::<f64>();
        if !(d > 0.0) {
            return 0.0;
        }
        min_pivot = min_pivot.min(d);
        let r = d.sqrt();
        l[j * n + j] = r;
        for i in j + 1..n {
            l[i * n + j] = (l[i * n + j] - (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum::<f64>()) / r;
        }
    }
    let max_diag = (0..n).map(|j| m[j * n + j]).fold(0.0, f64::max);
    if n == 0 {
        1.0
    } else {
        min_pivot / max_diag
    }
}

/// The kernels' M, C q̇, g and q̈ (empty where forward dynamics failed) at one point.
struct MechResults {
    m: Vec<f64>,
    cqd: Vec<f64>,
    g: Vec<f64>,
    qdd: Vec<f64>,
}

/// Checks of one point (with central differences of ẋ where `fd`); `Err` is a property failure.
#[allow(clippy::too_many_arguments)]
fn check_point<M: Model>(
    model: &M,
    ws: &mut M::Workspace,
    eval: Option<&EvalPath>,
    x: &[f64],
    u: &[f64],
    p: &[f64],
    fd: bool,
    t: &mut Tally,
) -> Result<(), String> {
    let info = model.info();
    let (nx, nu) = (info.nx(), info.nu());
    let mut xdot = vec![0.0; nx];
    let xdot_ok = match model.xdot(x, u, p, &mut xdot, ws) {
        Ok(()) => {
            finite("xdot", &xdot)?;
            true
        }
        Err(e) => {
            t.model_err("xdot", &e);
            false
        }
    };
    let (mut xd2, mut a, mut b) = (vec![0.0; nx], vec![0.0; nx * nx], vec![0.0; nx * nu]);
    let jac_ok = match model.jacobians(x, u, p, &mut xd2, &mut a, &mut b, ws) {
        Ok(()) => {
            finite("xdot of jacobians", &xd2)?;
            finite("A", &a)?;
            finite("B", &b)?;
            if xdot_ok {
                close("xdot of jacobians against xdot", &xd2, &xdot, 1e-9)?;
            }
            true
        }
        Err(e) => {
            t.model_err("jacobians", &e);
            false
        }
    };
    if xdot_ok != jac_ok {
        t.count("xdot and jacobians", if xdot_ok { "only xdot succeeded" } else { "only jacobians succeeded" });
    }

    // Mechanical: M, C q̇, g, q̈ (and the regressor).
    let mut well_conditioned = true;
    let mut mech: Option<MechResults> = None;
    if let Some(n) = info.dof {
        let (q, qd) = (&x[..n], &x[n..2 * n]);
        let mut m = vec![0.0; n * n];
        let m_ok = match model.mass_matrix(q, p, &mut m, ws) {
            Ok(()) => {
                finite("M", &m)?;
                let scale = max_abs(&m);
                for i in 0..n {
                    for j in 0..i {
                        if (m[i * n + j] - m[j * n + i]).abs() > 1e-10 * scale {
                            return Err(format!(
                                "M is not symmetric: M[{i}][{j}] = {}, M[{j}][{i}] = {}",
                                m[i * n + j],
                                m[j * n + i]
                            ));
                        }
                    }
                }
                true
            }
            Err(e) => {
                t.model_err("mass_matrix", &e);
                false
            }
        };
        let mut cqd = vec![0.0; n];
        let c_ok = match model.coriolis(q, qd, p, &mut cqd, ws) {
            Ok(()) => finite("C q̇", &cqd).map(|()| true)?,
            Err(e) => {
                t.model_err("coriolis", &e);
                false
            }
        };
        let mut g = vec![0.0; n];
        let g_ok = match model.gravity(q, p, &mut g, ws) {
            Ok(()) => finite("g", &g).map(|()| true)?,
            Err(e) => {
                t.model_err("gravity", &e);
                false
            }
        };
        let mut qdd = vec![0.0; n];
        let qdd_ok = match model.forward_dynamics(x, u, p, &mut qdd, ws) {
            Ok(()) => {
                finite("q̈", &qdd)?;
                if xdot_ok {
                    close("q̈ against ẋ", &qdd, &xdot[n..2 * n], 1e-12)?;
                }
                true
            }
            Err(e) => {
                t.model_err("forward_dynamics", &e);
                false
            }
        };
        if xdot_ok != qdd_ok {
            t.count("xdot and forward_dynamics", "only one succeeded");
        }
        if info.has(KernelKind::Regressor) {
            let k = info.regressor_columns.len();
            let (mut y, mut known) = (vec![0.0; n * k], vec![0.0; n]);
            match model.regressor(q, qd, &x[n..2 * n], &qdd, p, &mut y, &mut known, ws) {
                Ok(()) => {
                    finite("regressor Y", &y)?;
                    finite("regressor f₀", &known)?;
                }
                Err(e) => t.model_err("regressor", &e),
            }
        }
        // A numerically singular M (two coaxial joints with nothing between them, which mutations
        // of the DH parameters make) passes Cholesky on rounding-sized pivots and gives a q̈ of
        // 1e20: both A and its differences are then rounding noise.
        well_conditioned = m_ok && pivot_ratio(&m, n) > 1e-8;
        if fd && !well_conditioned {
            t.count("finite differences skipped", "M is singular or ill-conditioned");
        }
        if m_ok && c_ok && g_ok {
            mech = Some(MechResults { m, cqd, g, qdd: if qdd_ok { qdd } else { Vec::new() } });
        }
    }

    // The `ocp eval` path against the kernels.
    if let Some(ev) = eval {
        let out = match ev.eval(x, u, p) {
            Ok(o) => o,
            Err(e) => {
                t.count("eval path", &e);
                return Ok(());
            }
        };
        match ev {
            EvalPath::FreeForm { .. } => {
                if xdot_ok {
                    close("eval ẋ against the kernel", &out[..nx], &xdot, 1e-9)?;
                }
                if jac_ok {
                    close("eval A against the kernel", &out[nx..nx + nx * nx], &a, 1e-9)?;
                    close("eval B against the kernel", &out[nx + nx * nx..], &b, 1e-9)?;
                }
            }
            &EvalPath::Mechanical { n, .. } => {
                let mut rest = out.as_slice();
                let mut take = |k: usize| {
                    let (a, b) = rest.split_at(k.min(rest.len()));
                    rest = b;
                    a.to_vec()
                };
                let (me, ce, cqde, ge) = (take(n * n), take(n * n), take(n), take(n));
                let (de, ke, taue, rates) = (take(n), take(n), take(n), take(nx - 2 * n));
                if let Some(MechResults { m, cqd, g, qdd }) = &mech {
                    close("eval M against the kernel", &me, m, 1e-9)?;
                    close("eval C q̇ against the kernel", &cqde, cqd, 1e-9)?;
                    close("eval g against the kernel", &ge, g, 1e-9)?;
                    finite("eval C", &ce)?;
                    // C (Christoffel) times q̇ against C q̇ (Newton–Euler).
                    let qd = &x[n..2 * n];
                    let cq: Vec<f64> = (0..n).map(|i| (0..n).map(|j| ce[i * n + j] * qd[j]).sum()).collect();
                    let scale = max_abs(&ce) * max_abs(qd) * n as f64 + max_abs(&cqde);
                    for i in 0..n {
                        if (cq[i] - cqde[i]).abs() > 1e-7 * scale {
                            return Err(format!(
                                "eval: (C q̇)[{i}] = {} from C but {} from C q̇ (scale {scale:e})",
                                cq[i], cqde[i]
                            ));
                        }
                    }
                    if !qdd.is_empty() {
                        // M q̈ = τ − C q̇ − g − D q̇ − K q, within a backward-stable solve's residual.
                        let rhs: Vec<f64> = (0..n).map(|i| taue[i] - cqde[i] - ge[i] - de[i] - ke[i]).collect();
                        finite("eval τ − C q̇ − g − D q̇ − K q", &rhs)?;
                        let scale = max_abs(&me) * max_abs(qdd) * n as f64 + max_abs(&rhs);
                        for i in 0..n {
                            let r: f64 = (0..n).map(|j| me[i * n + j] * qdd[j]).sum::<f64>() - rhs[i];
                            if r.abs() > 1e-9 * scale {
                                return Err(format!("q̈ = {qdd:?} leaves a residual {r:e} in row {i} of M q̈ = τ − C q̇ − g − D q̇ − K q (scale {scale:e})"));
                            }
                        }
                    }
                    if xdot_ok {
                        close("eval actuator rates against ẋ", &rates, &xdot[2 * n..], 1e-9)?;
                    }
                }
            }
        }
    }

    // A and B against central differences of ẋ (where they are analytic).
    let analytic =
        if info.dof.is_some() { info.has(KernelKind::JacobianTerms) } else { info.has(KernelKind::Jacobians) };
    if fd && jac_ok && analytic && well_conditioned {
        let mut z: Vec<f64> = x.iter().chain(u).copied().collect();
        let mut f = vec![vec![0.0; nx]; 4];
        'columns: for j in 0..nx + nu {
            let v = z[j];
            let h = 1e-5 * v.abs().max(1.0);
            for (k, step) in [h, -h, h / 2.0, -h / 2.0].into_iter().enumerate() {
                z[j] = v + step;
                let r = model.xdot(&z[..nx], &z[nx..], p, &mut f[k], ws);
                z[j] = v;
                match r {
                    Ok(()) => finite("xdot (perturbed)", &f[k])?,
                    Err(e) => {
                        t.model_err("finite differences", &e);
                        continue 'columns;
                    }
                }
            }
            t.fd_columns += 1;
            let d1: Vec<f64> = (0..nx).map(|i| (f[0][i] - f[1][i]) / (2.0 * h)).collect();
            let d2: Vec<f64> = (0..nx).map(|i| (f[2][i] - f[3][i]) / h).collect();
            let an: Vec<f64> = (0..nx).map(|i| if j < nx { a[i * nx + j] } else { b[i * nu + j - nx] }).collect();
            let col_scale = max_abs(&an).max(max_abs(&d2));
            for i in 0..nx {
                let fmax = f.iter().map(|fk| fk[i].abs()).fold(0.0, f64::max);
                let noise = (d1[i] - d2[i]).abs();
                let allowed = 1e-6 * col_scale + 10.0 * noise + 1e3 * f64::EPSILON * fmax / h;
                let err = (an[i] - d2[i]).abs();
                if err > allowed {
                    let name = if j < nx { format!("A[{i}][{j}]") } else { format!("B[{i}][{}]", j - nx) };
                    return Err(format!(
                        "{name} = {} but central differences give {} (h = {h:e}: {}; allowed {allowed:e})",
                        an[i], d2[i], d1[i]
                    ));
                }
            }
        }
    }
    t.points += 1;
    Ok(())
}

/// Checks a control step's input.
fn check_step(what: &str, st: &ControlStep, bounds: &[(f64, f64)], t: &mut Tally) -> Result<(), String> {
    t.controller_steps += 1;
    t.count(what, st.status.word());
    if st.u.len() != bounds.len() {
        return Err(format!("{what}: input of length {} for {} inputs", st.u.len(), bounds.len()));
    }
    for (i, (&v, &(lo, hi))) in st.u.iter().zip(bounds).enumerate() {
        if !v.is_finite() || v < lo || v > hi {
            return Err(format!("{what}: input u[{i}] = {v} outside its bounds [{lo}, {hi}] (status {})", st.status));
        }
    }
    if st.status.plan_applied() && st.plan.iter().any(|v| !v.is_finite()) {
        return Err(format!("{what}: status {} with a non-finite plan", st.status));
    }
    Ok(())
}

/// `ocp plan`'s linear MPC of problem `pi`: two steps from random states towards the defaults.
fn lmpc_steps<M: Model>(
    program: &mut Program,
    pi: usize,
    model: M,
    params: &[f64],
    rng: &mut Rng,
    t: &mut Tally,
) -> Result<(), String> {
    let pb = program.problems[pi].clone();
    let quad = match ocp_dsl::quadratic::quadratic_cost(program, pi) {
        Ok(q) => q,
        Err(e) => {
            t.count("lmpc: quadratic form", &e.to_string());
            return Ok(());
        }
    };
    let args: Vec<&str> =
        if pb.solver.kind == "qp" { pb.solver.args.iter().map(String::as_str).collect() } else { vec![] };
    let formulation = if rng.chance(0.5) {
        match args.iter().find(|a| ["dense", "sparse", "partial"].contains(a)) {
            Some(&"sparse") => Formulation::Sparse,
            Some(&"partial") => Formulation::Partial(0),
            _ => Formulation::Condensed,
        }
    } else {
        [Formulation::Condensed, Formulation::Sparse, Formulation::Partial(1 + rng.below(5))][rng.below(3)]
    };
    let solver = match args.iter().find(|a| ["clarabel", "box", "auto"].contains(a)) {
        Some(&"box") => "boxqp",
        Some(other) => other,
        None => "auto",
    };
    let settings = LinearMpcSettings {
        horizon: pb.horizon,
        dt: pb.step,
        parameterization: pb.parameterization,
        formulation,
        solver: solver.to_string(),
        solver_options: SolverOptions::default(),
        discretization: if rng.chance(0.8) { Discretization::ZeroOrderHold } else { Discretization::Euler },
        state_bounds: pb.state_bounds.clone(),
        input_bounds: pb.input_bounds.clone(),
        integral: None,
        relinearize_every: 1,
    };
    let source = CostSource::Compiled(CompiledCost {
        stage: quad.stage,
        terminal: quad.terminal,
        params: params.to_vec(),
        nr: quad.nr,
    });
    let info = model.info().clone();
    let mut mpc = match LinearMpc::new(model, params.to_vec(), source, settings) {
        Ok(m) => m,
        Err(e) => {
            t.count("lmpc: new", &e.to_string());
            return Ok(());
        }
    };
    let goal: Vec<f64> = pb.references.iter().map(|r| r.default).collect();
    for _ in 0..2 {
        let (x, _) = random_point(&info, rng);
        let st = mpc.step(&x, &goal);
        check_step("lmpc step", &st, &pb.input_bounds, t)?;
        if let ocp_backends::lmpc::MpcStatus::Failed(why) = &st.status {
            t.count("lmpc failed", why);
        }
    }
    Ok(())
}

/// One cold DDP step of a few iterations on problem `pi`.
fn ddp_step<M: Model>(
    program: &mut Program,
    pi: usize,
    model: M,
    params: &[f64],
    rng: &mut Rng,
    t: &mut Tally,
) -> Result<(), String> {
    let pb = program.problems[pi].clone();
    let cost = match ocp_dsl::cost::cost_kernels(program, pi) {
        Ok(c) => c,
        Err(e) => {
            t.count("ddp: cost kernels", &e.to_string());
            return Ok(());
        }
    };
    let mut problem =
        NonlinearProblem::new(Arc::new(cost), pb.horizon, pb.step, params.to_vec(), pb.input_bounds.clone());
    problem.references = pb.references.iter().map(|r| r.default).collect();
    problem.state_bounds = pb.state_bounds.clone();
    let settings = DdpSettings { iterations: 3, cold_iterations: 5, ..DdpSettings::default() };
    let info = model.info().clone();
    let mut ddp = match DdpMpc::new(model, problem, settings) {
        Ok(d) => d,
        Err(e) => {
            t.count("ddp: new", &e.to_string());
            return Ok(());
        }
    };
    let (x, _) = random_point(&info, rng);
    let st = ddp.control(&x);
    check_step("ddp step", &st, &pb.input_bounds, t)
}

/// Everything for one valid program; `Err` is a property failure.
fn run_program(seed: &Seed, mut program: Program, rng: &mut Rng, t: &mut Tally) -> Result<(), String> {
    for mi in 0..program.models.len() {
        let model_ir = program.models[mi].clone();
        let mut clock = Instant::now();
        let mut lap = |t: &mut Tally, phase: usize| {
            t.phases[phase] += clock.elapsed();
            clock = Instant::now();
        };
        let model = match interpret(&mut program, &model_ir, &KernelOptions::default()) {
            Ok(m) => Arc::new(m),
            Err(e) => {
                t.count("kernels", &e.to_string());
                continue;
            }
        };
        lap(t, 0);
        // The eval path of a mechanical model re-derives its equations of motion (a third of
        // the time of the kernels): one program in two.
        let free_form = matches!(model_ir.dynamics, Dynamics::FreeForm { .. });
        let eval = if free_form || rng.chance(0.5) {
            match EvalPath::build(&mut program, &model_ir) {
                Ok(e) => Some(e),
                Err(e) => {
                    t.count("eval path", &e);
                    None
                }
            }
        } else {
            None
        };
        lap(t, 1);
        let info = model.info().clone();
        if info.nx() != model_ir.states.len() || info.nu() != model_ir.inputs.len() {
            return Err(format!("model info has {} states and {} inputs", info.nx(), info.nu()));
        }
        let params = info.param_defaults.clone();
        if params.iter().any(|v| !v.is_finite()) {
            t.count("skipped", "non-finite parameter default");
            continue;
        }
        let mut ws = model.workspace();
        for k in 0..seed.points {
            let (x, u) = random_point(&info, rng);
            check_point(&*model, &mut ws, eval.as_ref(), &x, &u, &params, k < 2, t)
                .map_err(|e| format!("{e}\n  at x = {x:?}\n     u = {u:?}\n     p = {params:?}"))?;
        }
        lap(t, 2);
        let problems: Vec<usize> = (0..program.problems.len()).filter(|&pi| program.problems[pi].model == mi).collect();
        for pi in problems {
            if rng.chance(0.1) {
                lmpc_steps(&mut program, pi, model.clone(), &params, rng, t)
                    .map_err(|e| format!("problem {}: {e}", program.problems[pi].name))?;
            }
            if rng.chance(0.04) {
                ddp_step(&mut program, pi, model.clone(), &params, rng, t)
                    .map_err(|e| format!("problem {}: {e}", program.problems[pi].name))?;
            }
        }
        lap(t, 3);
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// The driver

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

// ---------------------------------------------------------------------------------------------
// The checks can fail; regression tests of what the fuzzer found

/// How [`Corrupt`] spoils a model's results.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Corruption {
    /// ẋ[0] is NaN inside an `Ok`.
    NanXdot,
    /// B[0][0] is 0.1 % off.
    JacobianB,
    /// A's last entry of its first q̈ row (or of its last row) is 0.1 % off.
    JacobianA,
    /// M[0][0] is 1e-6 relative off.
    MassMatrix,
}

/// A model that delegates to `inner` and then spoils one result, to show that the fuzzer's checks
/// fail on wrong results.
struct Corrupt<M> {
    inner: M,
    how: Corruption,
}

impl<M: Model> Model for Corrupt<M> {
    type Workspace = M::Workspace;
    fn info(&self) -> &ModelInfo {
        self.inner.info()
    }
    fn workspace(&self) -> M::Workspace {
        self.inner.workspace()
    }
    fn xdot(&self, x: &[f64], u: &[f64], p: &[f64], xdot: &mut [f64], ws: &mut M::Workspace) -> Result<(), ModelError> {
        self.inner.xdot(x, u, p, xdot, ws)?;
        if self.how == Corruption::NanXdot {
            xdot[0] = f64::NAN;
        }
        Ok(())
    }
    fn jacobians(
        &self,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        xdot: &mut [f64],
        a: &mut [f64],
        b: &mut [f64],
        ws: &mut M::Workspace,
    ) -> Result<(), ModelError> {
        self.inner.jacobians(x, u, p, xdot, a, b, ws)?;
        let nx = self.info().nx();
        let row = self.info().dof.unwrap_or(nx - 1);
        match self.how {
            Corruption::JacobianB => b[0] += 1e-3 * (1.0 + b[0].abs()),
            Corruption::JacobianA => a[row * nx + nx - 1] += 1e-3 * (1.0 + a[row * nx + nx - 1].abs()),
            _ => {}
        }
        Ok(())
    }
    fn mass_matrix(&self, q: &[f64], p: &[f64], m: &mut [f64], ws: &mut M::Workspace) -> Result<(), ModelError> {
        self.inner.mass_matrix(q, p, m, ws)?;
        if self.how == Corruption::MassMatrix {
            m[0] *= 1.0 + 1e-6;
        }
        Ok(())
    }
    fn coriolis(
        &self,
        q: &[f64],
        qd: &[f64],
        p: &[f64],
        cqd: &mut [f64],
        ws: &mut M::Workspace,
    ) -> Result<(), ModelError> {
        self.inner.coriolis(q, qd, p, cqd, ws)
    }
    fn gravity(&self, q: &[f64], p: &[f64], g: &mut [f64], ws: &mut M::Workspace) -> Result<(), ModelError> {
        self.inner.gravity(q, p, g, ws)
    }
    fn forward_dynamics(
        &self,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        qdd: &mut [f64],
        ws: &mut M::Workspace,
    ) -> Result<(), ModelError> {
        self.inner.forward_dynamics(x, u, p, qdd, ws)
    }
    fn regressor(
        &self,
        q: &[f64],
        qd: &[f64],
        qd_ref: &[f64],
        qdd_ref: &[f64],
        p: &[f64],
        y: &mut [f64],
        known: &mut [f64],
        ws: &mut M::Workspace,
    ) -> Result<(), ModelError> {
        self.inner.regressor(q, qd, qd_ref, qdd_ref, p, y, known, ws)
    }
}

/// The first model of `src`, interpreted, with its program and `ocp eval` path.
fn load(src: &str) -> (Program, ocp_backends::CompiledModel<ocp_backends::TapeKernels>, EvalPath) {
    let mut program = ocp_dsl::check_source(src).program.expect("a valid program");
    let m = program.models[0].clone();
    let model = interpret(&mut program, &m, &KernelOptions::default()).expect("kernels");
    let eval = EvalPath::build(&mut program, &m).expect("the eval path");
    (program, model, eval)
}

#[test]
fn the_checks_fail_on_wrong_results() {
    let pendulum = include_str!("../../models/pendulum.ocp");
    let swingup3 = include_str!("../../models/swingup3.ocp");
    // (model, corruption, compare with the eval path, what the failure names)
    let cases = [
        (pendulum, Corruption::NanXdot, true, "non-finite"),
        (pendulum, Corruption::JacobianB, true, "eval B against the kernel"),
        (pendulum, Corruption::JacobianB, false, "B[0][0]"),
        (swingup3, Corruption::JacobianB, false, "B[0][0]"),
        (swingup3, Corruption::JacobianA, false, "A[3][5]"),
        (swingup3, Corruption::MassMatrix, true, "eval M against the kernel"),
    ];
    for (src, how, with_eval, expect) in cases {
        let (_, model, eval) = load(src);
        let eval = if with_eval { Some(&eval) } else { None };
        let p = model.info().param_defaults.clone();
        let bad = Corrupt { inner: model, how };
        let mut ws = bad.workspace();
        let mut rng = Rng::new(1);
        let (x, u) = random_point(bad.info(), &mut rng);
        let mut t = Tally::default();
        match check_point(&bad, &mut ws, eval, &x, &u, &p, true, &mut t) {
            Err(e) => assert!(e.contains(expect), "{how:?}: {e} should mention {expect}"),
            Ok(()) => panic!("{how:?} went unnoticed"),
        }
        // and the same point passes unspoiled
        let good = &bad.inner;
        let mut ws = good.workspace();
        check_point(good, &mut ws, eval, &x, &u, &p, true, &mut t).expect("the model itself passes");
    }
}

/// Found by this fuzzer (pendulum_nogravity.ocp with `l = 0`): ẋ = (τ − b q̇ − m g l sin q)/(m l²)
/// is ±∞ at every state, and `Model::xdot` returned it as `Ok`. Non-finite results are now
/// `ModelError::NotFinite`, for free-form and mechanical models alike (here a damping of 1e308,
/// whose D q̇ overflows).
#[test]
fn non_finite_results_are_errors() {
    let free = "model p {\n  param m = 1, l = 0, b = 0.1\n  state q, qd\n  input tau in [-2, 2]\n  der q = qd\n  der qd = (tau - b*qd) / (m*l^2)\n}\n";
    let chain = "model c {\n  param b = 1e308\n  input tau[1]\n  gravity [0, 0, -9.81]\n  chain standard {\n    revolute { a = 0.5, alpha = 0, d = 0, theta = 0, mass = 1, com = [-0.25, 0, 0], inertia = [0, 0.02, 0.02], damping = b }\n  }\n  actuator torque(tau)\n}\n";
    for (src, x) in [(free, vec![0.3, 1.0]), (chain, vec![0.3, 5.0])] {
        let (_, model, _) = load(src);
        let p = model.info().param_defaults.clone();
        let mut ws = model.workspace();
        let (nx, nu) = (model.info().nx(), model.info().nu());
        let u = vec![0.5; nu];
        let mut xdot = vec![0.0; nx];
        let (mut a, mut b) = (vec![0.0; nx * nx], vec![0.0; nx * nu]);
        let not_finite = |r: Result<(), ModelError>| matches!(r, Err(ModelError::NotFinite { .. }));
        assert!(not_finite(model.xdot(&x, &u, &p, &mut xdot, &mut ws)), "{src}");
        assert!(not_finite(model.jacobians(&x, &u, &p, &mut xdot, &mut a, &mut b, &mut ws)), "{src}");
        if model.info().dof.is_some() {
            let mut qdd = vec![0.0; 1];
            assert!(not_finite(model.forward_dynamics(&x, &u, &p, &mut qdd, &mut ws)));
            // M, C q̇ and g are finite here
            let mut m = vec![0.0; 1];
            model.mass_matrix(&x[..1], &p, &mut m, &mut ws).expect("M");
        }
        let e = model.xdot(&x, &u, &p, &mut xdot, &mut ws).expect_err("not finite");
        assert!(e.to_string().contains("not finite"), "{e}");
        // a finite point of the same model is fine
        let p_ok: Vec<f64> = p.iter().map(|&v| if v == 0.0 { 0.5 } else { v.min(1.0) }).collect();
        model.xdot(&x, &u, &p_ok, &mut xdot, &mut ws).expect("finite");
        assert!(xdot.iter().all(|v| v.is_finite()));
    }
}
