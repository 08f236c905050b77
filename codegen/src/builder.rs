//! The build.rs helper: compiles `.ocp` files into Rust modules in `OUT_DIR`.
//!
//! ```no_run
//! // build.rs
//! ocp_codegen::Builder::new()
//!     .file("models/pendulum.ocp")
//!     .file_with("models/nlink_planar.ocp", "planar7", &[("n", 7.0)])
//!     .compile_or_exit();
//! // src/lib.rs:
//! // include!(concat!(env!("OUT_DIR"), "/ocp_models.rs"));   // `pub mod pendulum { … }` …
//! ```
//!
//! Each model becomes `OUT_DIR/<module>.rs` and `OUT_DIR/ocp_models.rs` declares one
//! `pub mod <module>` per model around an `include!` of it. The helper prints
//! `cargo:rerun-if-changed` for every file, keeps unchanged models (same cache key, see
//! [`crate::generate`](mod@crate::generate)) without re-deriving or rewriting them, and reports `.ocp` errors as
//! rendered diagnostics with file, line and column.

use crate::generate::{generate_cached, GenerateError, GeneratedModel, Request};
use crate::rust::RustOptions;
use ocp_dsl::kernels::KernelOptions;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// Compiles `.ocp` files at build time (see the [module docs](self)).
#[derive(Clone, Debug, Default)]
pub struct Builder {
    files: Vec<(PathBuf, Request)>,
    kernels: Option<KernelOptions>,
    rust: Option<RustOptions>,
    out_dir: Option<PathBuf>,
    quiet: bool,
}

/// What [`Builder::compile`] wrote.
#[derive(Clone, Debug)]
pub struct Built {
    /// Every generated model and whether it was regenerated (false: cache hit).
    pub models: Vec<(GeneratedModel, bool)>,
    /// The file that declares the modules.
    pub index: PathBuf,
}

impl Builder {
    /// An empty builder.
    pub fn new() -> Self {
        Builder::default()
    }

    /// Compiles every model of `path` (relative to the crate root), each into a module named
    /// after the model.
    pub fn file(mut self, path: impl Into<PathBuf>) -> Self {
        self.files.push((path.into(), Request::default()));
        self
    }

    /// Compiles `path` with `const` overrides into module `module` (or `module_<model>` when the
    /// file has several models).
    pub fn file_with(mut self, path: impl Into<PathBuf>, module: &str, consts: &[(&str, f64)]) -> Self {
        let request = Request {
            consts: consts.iter().map(|(n, v)| (n.to_string(), *v)).collect(),
            module: Some(module.to_string()),
            ..Request::default()
        };
        self.files.push((path.into(), request));
        self
    }

    /// Compiles `path` as `request` says (module name, `const` overrides, kernels, emitter
    /// options); the builder-wide options below do not override it.
    pub fn request(mut self, path: impl Into<PathBuf>, request: Request) -> Self {
        self.files.push((path.into(), Request { fixed: true, ..request }));
        self
    }

    /// Which kernels to build for every file (default: all).
    pub fn kernel_options(mut self, options: KernelOptions) -> Self {
        self.kernels = Some(options);
        self
    }

    /// Emitter options for every file.
    pub fn rust_options(mut self, options: RustOptions) -> Self {
        self.rust = Some(options);
        self
    }

    /// Where to write (default: `$OUT_DIR`).
    pub fn out_dir(mut self, dir: impl Into<PathBuf>) -> Self {
        self.out_dir = Some(dir.into());
        self
    }

    /// Do not print `cargo:` lines (for use outside build scripts).
    pub fn quiet(mut self) -> Self {
        self.quiet = true;
        self
    }

    /// Generates every file; fails on the first file with errors.
    pub fn compile(self) -> Result<Built, GenerateError> {
        let out_dir = match &self.out_dir {
            Some(d) => d.clone(),
            None => PathBuf::from(std::env::var_os("OUT_DIR").ok_or_else(|| {
                GenerateError::io(
                    "$OUT_DIR",
                    std::io::Error::new(
                        std::io::ErrorKind::NotFound,
                        "not set: call the Builder from a build script or give it .out_dir(…)",
                    ),
                )
            })?),
        };
        std::fs::create_dir_all(&out_dir).map_err(|e| io(&out_dir, e))?;
        let root = std::env::var_os("CARGO_MANIFEST_DIR").map(PathBuf::from);
        let mut models = Vec::new();
        for (path, request) in &self.files {
            let full = match &root {
                Some(r) if path.is_relative() => r.join(path),
                _ => path.clone(),
            };
            if !self.quiet {
                println!("cargo:rerun-if-changed={}", full.display());
            }
            let mut request = request.clone();
            if !request.fixed {
                if let Some(k) = &self.kernels {
                    request.kernels = k.clone();
                }
                if let Some(r) = &self.rust {
                    request.rust = r.clone();
                }
            }
            request.rust.origin = format!("`{}`", path.display());
            for (g, fresh) in generate_cached(&full, &request, Some(&out_dir))? {
                if fresh {
                    let file = out_dir.join(format!("{}.rs", g.module));
                    std::fs::write(&file, &g.code).map_err(|e| io(&file, e))?;
                }
                models.push((g, fresh));
            }
        }
        let mut index = String::from("// @generated by ocp-codegen: one module per compiled `.ocp` model.\n");
        for (g, _) in &models {
            let _ = write!(
                index,
                "\n/// Model `{}`, compiled from its `.ocp` file at build time.\n\
                 #[allow(clippy::all)]\n\
                 pub mod {} {{\n    include!(concat!(env!(\"OUT_DIR\"), \"/{}.rs\"));\n}}\n",
                g.model, g.module, g.module
            );
        }
        let index_path = out_dir.join("ocp_models.rs");
        if std::fs::read_to_string(&index_path).ok().as_deref() != Some(index.as_str()) {
            std::fs::write(&index_path, index).map_err(|e| io(&index_path, e))?;
        }
        Ok(Built { models, index: index_path })
    }

    /// [`Builder::compile`] for build scripts: on failure prints the diagnostics and exits 1.
    pub fn compile_or_exit(self) -> Built {
        match self.compile() {
            Ok(b) => b,
            Err(e) => {
                eprintln!("error: {e}");
                std::process::exit(1);
            }
        }
    }
}

fn io(path: &Path, e: std::io::Error) -> GenerateError {
    GenerateError::io(path.display().to_string(), e)
}
