//! `ocp build FILE [--model NAME] [--problem NAME] [--const NAME=VALUE]… --out DIR`: writes a
//! standalone controller crate (see `ocp_codegen::controller_crate`) that builds offline against
//! this workspace's `ocp-backends` by path.

use crate::source;
use crate::Failure;
use ocp_codegen::controller_crate::{write_controller_crate, CrateSpec};
use ocp_codegen::GenerateError;
use ocp_dsl::kernels::{KernelKind, KernelOptions};
use std::path::PathBuf;

/// The flags of `ocp build`.
#[derive(clap::Args, Clone)]
pub struct BuildArgs {
    /// The .ocp file.
    #[arg(value_name = "FILE")]
    file: PathBuf,
    /// The model (default: the problem's model, or the file's only model).
    #[arg(long)]
    model: Option<String>,
    /// The problem to wire in (default: the model's first problem, if any).
    #[arg(long)]
    problem: Option<String>,
    /// Override a `const` of the file, e.g. `--const n=7` (repeatable).
    #[arg(long = "const", value_name = "NAME=VALUE")]
    consts: Vec<String>,
    /// The folder to write the crate into (created if missing).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Which kernels to compile: `dynamics` (ẋ and its Jacobians, what the controllers need; the
    /// default), `all`, or a comma-separated list of xdot, jacobians, mass_matrix, coriolis,
    /// gravity, dynamics_terms, jacobian_terms, regressor. Large models compile much faster with
    /// fewer kernels.
    #[arg(long, default_value = "dynamics", value_name = "WHICH")]
    kernels: String,
    /// Put the parts of large kernels in part crates of at most this many instructions (cargo
    /// compiles them in parallel) once the split kernels total more; 0 keeps every part in
    /// `src/model.rs`.
    #[arg(long, default_value_t = ocp_codegen::controller_crate::PART_CRATE_OPS, value_name = "N")]
    part_crate_ops: usize,
    /// Split kernels into parts of at most this many instructions (the unit LLVM optimizes).
    #[arg(long, default_value_t = ocp_codegen::RustOptions::default().chunk_ops, value_name = "N")]
    chunk_ops: usize,
    /// The `ocp-backends` crate a crate with a problem depends on (default: this workspace's).
    #[arg(long, value_name = "DIR")]
    backends: Option<PathBuf>,
    /// The `ocp-runtime` crate every generated crate depends on (default: this workspace's).
    #[arg(long, value_name = "DIR")]
    runtime: Option<PathBuf>,
}

/// A crate folder of this workspace (`backends`, `runtime`), as known when the tool was compiled.
fn workspace_crate(name: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/..")).join(name)
}

/// Runs `ocp build`.
pub fn run(args: &BuildArgs) -> Result<(), Failure> {
    let mut consts = Vec::new();
    for c in &args.consts {
        let Some((name, value)) = c.split_once('=') else {
            return Err(Failure::new(format!("--const {c}: expected NAME=VALUE")));
        };
        let v: f64 = value
            .trim()
            .parse()
            .map_err(|_| Failure::new(format!("--const {c}: `{}` is not a number", value.trim())))?;
        consts.push((name.trim().to_string(), v));
    }
    let only = match args.kernels.trim() {
        "all" => None,
        "dynamics" => {
            Some(vec![KernelKind::Xdot, KernelKind::Jacobians, KernelKind::DynamicsTerms, KernelKind::JacobianTerms])
        }
        list => Some(
            list.split(',')
                .map(|name| {
                    let name = name.trim();
                    KernelKind::ALL.into_iter().find(|k| k.name() == name).ok_or_else(|| {
                        let known: Vec<&str> = KernelKind::ALL.iter().map(|k| k.name()).collect();
                        Failure::new(format!(
                            "--kernels: unknown kernel `{name}` (known: all, dynamics, {})",
                            known.join(", ")
                        ))
                    })
                })
                .collect::<Result<Vec<_>, _>>()?,
        ),
    };
    if args.chunk_ops == 0 {
        return Err(Failure::new("--chunk-ops: a part holds at least 1 instruction".to_string()));
    }
    let found = |dir: Option<&PathBuf>, default: &str, name: &str, flag: &str| -> Result<PathBuf, Failure> {
        let dir = dir.cloned().unwrap_or_else(|| workspace_crate(default));
        dir.canonicalize().map_err(|e| {
            Failure::new(format!("cannot find the {name} crate at {} ({e}); pass {flag} DIR", dir.display()))
        })
    };
    let backends = found(args.backends.as_ref(), "backends", "ocp-backends", "--backends")?;
    let runtime = found(args.runtime.as_ref(), "runtime", "ocp-runtime", "--runtime")?;
    let spec = CrateSpec {
        file: args.file.clone(),
        model: args.model.clone(),
        problem: args.problem.clone(),
        consts,
        out: args.out.clone(),
        backends,
        runtime,
        kernels: KernelOptions { only, ..KernelOptions::default() },
        part_crate_ops: args.part_crate_ops,
        chunk_ops: args.chunk_ops,
        symbolic_nodes: source::symbolic_nodes(),
    };
    let started = std::time::Instant::now();
    let report = write_controller_crate(&spec).map_err(|e| match e {
        GenerateError::Diagnostics { path, source, diagnostics } => {
            source::eprint(&ocp_dsl::diag::render(&path, &source, &diagnostics));
            Failure::new(format!("{path} has errors; no crate written"))
        }
        other => Failure::new(other.to_string()),
    })?;
    let problem = report.problem.as_deref().map(|p| format!(", problem {p}")).unwrap_or_default();
    source::print(&format!(
        "wrote crate {} (model {}{problem}) to {} in {:.2} s: {}\n  build and test it: cargo test --manifest-path {}\n",
        report.package,
        report.model,
        args.out.display(),
        started.elapsed().as_secs_f64(),
        if report.regenerated {
            format!("{} files written", report.written.len())
        } else {
            format!("model unchanged (cached), {} files written", report.written.len())
        },
        args.out.join("Cargo.toml").display()
    ));
    Ok(())
}
