//! `ocp export FILE [--model NAME] --what dynamics|mass|coriolis|gravity|regressor
//! --format rust|c|latex|sympy|json [--out PATH] [--p name=value]`: one quantity of a model as
//! source text, through [`ocp_codegen::export`].
//!
//! `--p` entries that name a `const` of the file change the model's structure (e.g. `n=13`); those
//! that name a parameter become its default value (in the C header and the JSON); parameters stay
//! symbolic in every format.

use crate::source;
use crate::Failure;
use ocp_codegen::export::{export_with, ExportOptions, Format, What};
use std::path::PathBuf;

/// The quantity to export.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum WhatArg {
    /// ẋ: free-form f(x, u, p); mechanical M, b = τ − C q̇ − g − D q̇ − K q and actuator rates.
    Dynamics,
    /// The mass matrix M(q) (mechanical models).
    Mass,
    /// C(q, q̇) and C(q, q̇) q̇ (mechanical models).
    Coriolis,
    /// The gravity torque g(q) (mechanical models).
    Gravity,
    /// The regressor Y and f₀ (models with adaptive parameters).
    Regressor,
}

/// The output format.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum FormatArg {
    /// Rust source.
    Rust,
    /// C99 (header and source in one file).
    C,
    /// LaTeX math (aligned block).
    Latex,
    /// A SymPy script.
    Sympy,
    /// JSON with the compiled Tape.
    Json,
}

/// Arguments of `ocp export`.
#[derive(clap::Args, Clone, Debug)]
pub struct ExportArgs {
    /// The .ocp file.
    #[arg(value_name = "FILE")]
    pub file: PathBuf,
    /// The model to export (needed when the file defines several).
    #[arg(long, value_name = "NAME")]
    pub model: Option<String>,
    /// The quantity to export.
    #[arg(long, value_enum)]
    pub what: WhatArg,
    /// The output format.
    #[arg(long, value_enum)]
    pub format: FormatArg,
    /// Write to this file instead of standard output.
    #[arg(long, value_name = "PATH")]
    pub out: Option<PathBuf>,
    /// Overrides `name=value`, comma-separated or repeated: a `const` of the file (a structural
    /// parameter such as a chain's `n`) changes the model; a parameter gets a new default value
    /// (parameters stay symbolic).
    #[arg(long, value_name = "NAME=VALUE,...", allow_hyphen_values = true)]
    pub p: Vec<String>,
}

/// Runs `ocp export`.
pub fn run(args: &ExportArgs) -> Result<(), Failure> {
    let (loaded, rest) = crate::eval::load_with_consts(&args.file, &args.p)?;
    let Some(mut program) = loaded.checked.program else {
        return Err(Failure::new(format!("{} has errors; fix them first (see `ocp check`)", loaded.name)));
    };
    let models = std::mem::take(&mut program.models);
    let mut model = crate::eval::pick_model(&loaded.name, models, args.model.as_deref())?;
    let defaults = crate::eval::parameter_values(&model, &rest)?;
    for (p, v) in model.params.iter_mut().zip(defaults) {
        p.default = v;
    }
    let what = match args.what {
        WhatArg::Dynamics => What::Dynamics,
        WhatArg::Mass => What::Mass,
        WhatArg::Coriolis => What::Coriolis,
        WhatArg::Gravity => What::Gravity,
        WhatArg::Regressor => What::Regressor,
    };
    let format = match args.format {
        FormatArg::Rust => Format::Rust,
        FormatArg::C => Format::C,
        FormatArg::Latex => Format::Latex,
        FormatArg::Sympy => Format::Sympy,
        FormatArg::Json => Format::Json,
    };
    let source_name = args.file.file_name().map_or_else(|| loaded.name.clone(), |f| f.to_string_lossy().into_owned());
    let options = ExportOptions { source_name: Some(source_name), ..ExportOptions::default() };
    let text = export_with(&mut program, &model, what, format, &options).map_err(|e| Failure::new(e.to_string()))?;
    match &args.out {
        Some(path) => std::fs::write(path, text)
            .map_err(|e| Failure::new(format!("cannot write {}: {}", path.display(), io_reason(&e))))?,
        None => source::print(&text),
    }
    Ok(())
}

fn io_reason(e: &std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::NotFound => "no such file or directory".to_string(),
        std::io::ErrorKind::PermissionDenied => "permission denied".to_string(),
        _ => {
            let s = e.to_string();
            s.split(" (os error").next().unwrap_or(&s).to_string()
        }
    }
}
