//! From a `.ocp` file to Rust source, with diagnostics and a cache: the one entry point shared by
//! the build.rs [`Builder`](crate::builder::Builder), the `ocp_macros::model!` proc-macro and
//! `ocp build`.
//!
//! Caching: every generated file starts with a key line, `// ocp-cache-key: <hex>`, a 64-bit
//! FNV-1a hash of the pipeline (the sources of the CAS, the language and mechanics, and the
//! emitters, fingerprinted by build.rs), the source text, the `const` overrides and the options.
//! [`generate_cached`] returns the file already on disk when its key matches, so an unchanged
//! model is neither re-derived nor rewritten (its modification time stays, and cargo does not
//! recompile it).

use crate::cost::emit_cost_modules;
use crate::qp_assembly::{emit_problem_modules, QpOptions};
use crate::rust::{emit_model_with_parts, RustOptions};
use ocp_dsl::check_source_with;
use ocp_dsl::diag::render;
use ocp_dsl::kernels::{model_kernels, KernelError, KernelOptions};
pub use ocp_dsl::Diagnostic;
use std::fmt;
use std::path::Path;
use std::sync::Arc;

/// Generated Rust for one model.
#[derive(Clone, Debug, PartialEq)]
pub struct GeneratedModel {
    /// Module name (the model's name, or the caller's choice).
    pub module: String,
    /// Model name in the `.ocp` file.
    pub model: String,
    /// The Rust items (starting with the cache-key line).
    pub code: String,
    /// The part crates the items call, each `lib.rs` starting with the same key line (only with
    /// [`RustOptions::part_crates`](crate::RustOptions::part_crates) and a model large enough;
    /// a cache hit of [`generate_cached`] does not read them: see
    /// [`part_crates_of`](crate::rust::part_crates_of)).
    pub part_crates: Vec<crate::rust::PartCrate>,
}

/// Why generation failed.
#[derive(Clone, Debug)]
pub enum GenerateError {
    /// The file could not be read or written.
    Io {
        /// The file.
        path: String,
        /// The OS error.
        source: Arc<std::io::Error>,
    },
    /// The `.ocp` file has errors.
    Diagnostics {
        /// The file.
        path: String,
        /// Its text.
        source: String,
        /// Every diagnostic.
        diagnostics: Vec<Diagnostic>,
    },
    /// The file has no model, or not the one asked for.
    NoModel {
        /// The file.
        path: String,
        /// What was asked for, if anything.
        wanted: Option<String>,
        /// The models present.
        available: Vec<String>,
    },
    /// The equations of a model could not be compiled.
    Kernels {
        /// The model.
        model: String,
        /// What went wrong.
        source: KernelError,
    },
}

impl GenerateError {
    /// An I/O failure on `path`.
    pub fn io(path: impl Into<String>, e: std::io::Error) -> GenerateError {
        GenerateError::Io { path: path.into(), source: Arc::new(e) }
    }
}

impl GenerateError {
    /// The first error diagnostic's (line, column), 1-based, for errors with diagnostics.
    pub fn first_location(&self) -> Option<(usize, usize)> {
        match self {
            GenerateError::Diagnostics { source, diagnostics, .. } => {
                let d = diagnostics.iter().find(|d| d.is_error())?;
                Some(line_col(source, d.span.start))
            }
            _ => None,
        }
    }
}

/// Diagnostics rendered as labelled snippets of `source` (shown as file `name`), colourless.
pub fn render_diagnostics(name: &str, source: &str, diagnostics: &[Diagnostic]) -> String {
    render(name, source, diagnostics)
}

/// 1-based line and column (in characters) of byte offset `at` in `text`.
pub fn line_col(text: &str, at: usize) -> (usize, usize) {
    let at = at.min(text.len());
    let mut at = at;
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

impl fmt::Display for GenerateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            GenerateError::Io { path, source } => write!(f, "cannot read or write {path}: {source}"),
            GenerateError::Diagnostics { path, source, diagnostics } => {
                let errors = diagnostics.iter().filter(|d| d.is_error()).count();
                write!(f, "{path} has {errors} error(s):\n{}", render(path, source, diagnostics))
            }
            GenerateError::NoModel { path, wanted: Some(w), available } => {
                write!(f, "{path} has no model `{w}` (models: {})", available.join(", "))
            }
            GenerateError::NoModel { path, wanted: None, .. } => write!(f, "{path} defines no model"),
            GenerateError::Kernels { model, source } => write!(f, "cannot compile model {model}: {source}"),
        }
    }
}

impl std::error::Error for GenerateError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            GenerateError::Io { source, .. } => Some(source.as_ref()),
            GenerateError::Kernels { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// A hash of the whole pipeline's source (CAS, language and mechanics, emitters; see build.rs):
/// part of every cache key, so any change of the derivation or the emitter regenerates.
const PIPELINE_FINGERPRINT: &str = env!("OCP_PIPELINE_FINGERPRINT");

/// What to generate from one `.ocp` file.
#[derive(Clone, Debug, Default)]
pub struct Request {
    /// `const` overrides (e.g. `n = 7` links).
    pub consts: Vec<(String, f64)>,
    /// Budget of the symbolic derivations above the elaborated program (`None`:
    /// [`ocp_dsl::DEFAULT_NODE_LIMIT`]); not part of the cache key, since it changes whether a
    /// model derives, not what it derives to.
    pub symbolic_nodes: Option<usize>,
    /// Only this model (default: every model of the file).
    pub model: Option<String>,
    /// Module name for the model (only with a single model; default: the model's name).
    pub module: Option<String>,
    /// Which kernels to build.
    pub kernels: KernelOptions,
    /// Emitter options.
    pub rust: RustOptions,
    /// Generated QP assembly for the model's `qp(...)` problems (see [`crate::qp_assembly`]).
    pub qp: QpOptions,
    /// Set by [`Builder::request`](crate::Builder::request): builder-wide options do not apply.
    pub fixed: bool,
    /// Only the model's own items: no modules for its problems (compiled costs, QP assembly),
    /// so the code needs `ocp_runtime` alone.
    pub model_only: bool,
}

impl Request {
    fn key(&self, source: &str) -> u64 {
        let mut h = Fnv::new();
        h.write(env!("CARGO_PKG_VERSION").as_bytes());
        h.write(PIPELINE_FINGERPRINT.as_bytes());
        h.write(source.as_bytes());
        for (name, v) in &self.consts {
            h.write(name.as_bytes());
            h.write(&v.to_bits().to_le_bytes());
        }
        h.write(
            format!(
                "{:?}|{:?}|{:?}|{:?}|{:?}|{}",
                self.model, self.module, self.kernels, self.rust, self.qp, self.model_only
            )
            .as_bytes(),
        );
        h.finish()
    }
}

/// The cache-key line of generated files.
pub fn key_line(key: u64) -> String {
    format!("// ocp-cache-key: {key:016x}")
}

/// Generates the Rust of the models of `source` (the text of the file `path`).
pub fn generate(path: &str, source: &str, request: &Request) -> Result<Vec<GeneratedModel>, GenerateError> {
    let checked = check_source_with(source, &request.consts);
    let Some(mut program) = checked.program else {
        return Err(GenerateError::Diagnostics {
            path: path.to_string(),
            source: source.to_string(),
            diagnostics: checked.diagnostics,
        });
    };
    if let Some(nodes) = request.symbolic_nodes {
        let limit = program.ctx.size().saturating_add(nodes);
        program.ctx.set_node_limit(Some(limit));
    }
    let available: Vec<String> = program.models.iter().map(|m| m.name.clone()).collect();
    let models: Vec<_> = match &request.model {
        Some(w) => program.models.iter().filter(|m| &m.name == w).cloned().collect(),
        None => program.models.clone(),
    };
    if models.is_empty() {
        return Err(GenerateError::NoModel { path: path.to_string(), wanted: request.model.clone(), available });
    }
    let key = key_line(request.key(source));
    let mut out = Vec::new();
    for m in &models {
        let kernels = model_kernels(&mut program.ctx, m, &request.kernels)
            .map_err(|e| GenerateError::Kernels { model: m.name.clone(), source: e })?;
        let module = module_name(request.module.as_deref(), &m.name, models.len() == 1);
        let mut rust = request.rust.clone();
        if rust.origin.is_empty() {
            rust.origin = format!("`{path}`");
        }
        let index = program.models.iter().position(|x| x.name == m.name).unwrap_or(usize::MAX);
        let (qp, costs) = if request.model_only {
            (String::new(), String::new())
        } else {
            (
                emit_problem_modules(&program, index, &kernels, &request.qp, &rust.controllers),
                emit_cost_modules(&program, index, &rust),
            )
        };
        let emitted = emit_model_with_parts(&kernels, &rust);
        let code = format!("{key}\n{}{qp}{costs}", emitted.model);
        let part_crates = emitted
            .part_crates
            .into_iter()
            .map(|c| crate::rust::PartCrate { source: format!("{key}\n{}", c.source), ..c })
            .collect();
        out.push(GeneratedModel { module, model: m.name.clone(), code, part_crates });
    }
    Ok(out)
}

/// Reads `path` and generates its models, reusing `cache_dir/<module>.rs` files whose cache key
/// matches. Returns the models and whether each was freshly generated.
pub fn generate_cached(
    path: &Path,
    request: &Request,
    cache_dir: Option<&Path>,
) -> Result<Vec<(GeneratedModel, bool)>, GenerateError> {
    let shown = path.display().to_string();
    let source = std::fs::read_to_string(path).map_err(|e| GenerateError::io(shown.clone(), e))?;
    let key = key_line(request.key(&source));
    if let (Some(dir), Some(names)) = (cache_dir, cached_modules(path, request, &source)) {
        let hits: Option<Vec<GeneratedModel>> = names
            .iter()
            .map(|(module, model)| {
                let code = std::fs::read_to_string(dir.join(format!("{module}.rs"))).ok()?;
                code.starts_with(&key).then(|| GeneratedModel {
                    module: module.clone(),
                    model: model.clone(),
                    code,
                    part_crates: Vec::new(),
                })
            })
            .collect();
        if let Some(hits) = hits {
            return Ok(hits.into_iter().map(|g| (g, false)).collect());
        }
    }
    Ok(generate(&shown, &source, request)?.into_iter().map(|g| (g, true)).collect())
}

/// Module and model names a request would produce, found cheaply (parse only, no derivation).
fn cached_modules(_path: &Path, request: &Request, source: &str) -> Option<Vec<(String, String)>> {
    let (file, diags) = ocp_dsl::parse::parse_file(source);
    if diags.iter().any(|d| d.is_error()) {
        return None;
    }
    let names: Vec<String> = file
        .items
        .iter()
        .filter_map(|i| match i {
            ocp_dsl::ast::Item::Model(m) => Some(m.name.name.clone()),
            _ => None,
        })
        .filter(|n| request.model.as_ref().is_none_or(|w| w == n))
        .collect();
    if names.is_empty() {
        return None;
    }
    let single = names.len() == 1;
    Some(names.into_iter().map(|n| (module_name(request.module.as_deref(), &n, single), n)).collect())
}

/// The Rust module of model `model`: the requested name (a prefix when the file has several
/// models) or the model's own; a name that is a Rust keyword (`match`, `type`, …) gets `_model`
/// appended, so every `.ocp` name gives a valid module.
fn module_name(requested: Option<&str>, model: &str, single: bool) -> String {
    let name = match (requested, single) {
        (Some(r), true) => r.to_string(),
        (Some(r), false) => format!("{r}_{model}"),
        (None, _) => model.to_string(),
    };
    if RUST_KEYWORDS.contains(&name.as_str()) {
        format!("{name}_model")
    } else {
        name
    }
}

/// Strict and reserved keywords of Rust 2021.
const RUST_KEYWORDS: [&str; 51] = [
    "as", "break", "const", "continue", "crate", "else", "enum", "extern", "false", "fn", "for", "if", "impl", "in",
    "let", "loop", "match", "mod", "move", "mut", "pub", "ref", "return", "self", "Self", "static", "struct", "super",
    "trait", "true", "type", "unsafe", "use", "where", "while", "async", "await", "dyn", "abstract", "become", "box",
    "do", "final", "macro", "override", "priv", "typeof", "unsized", "virtual", "yield", "try",
];

/// 64-bit FNV-1a (stable across platforms and Rust versions, unlike `DefaultHasher`).
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
        // A separator, so that ("ab", "c") and ("a", "bc") differ.
        self.0 ^= 0xff;
        self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
    }
    fn finish(&self) -> u64 {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_and_column_are_one_based() {
        assert_eq!(line_col("ab\ncd", 0), (1, 1));
        assert_eq!(line_col("ab\ncd", 4), (2, 2));
        assert_eq!(line_col("ab\ncd", 99), (2, 3));
    }

    #[test]
    fn keyword_model_names_become_valid_modules() {
        assert_eq!(module_name(None, "match", true), "match_model");
        assert_eq!(module_name(None, "arm", true), "arm");
        assert_eq!(module_name(Some("planar7"), "arm", true), "planar7");
        assert_eq!(module_name(Some("bot"), "arm", false), "bot_arm");
        let src = "model type { state x\n der x = -x }";
        let g = generate("k.ocp", src, &Request::default()).unwrap();
        assert_eq!(g[0].module, "type_model");
    }

    #[test]
    fn key_changes_with_source_and_consts() {
        let r = Request::default();
        let mut r7 = Request::default();
        r7.consts.push(("n".into(), 7.0));
        assert_ne!(r.key("a"), r.key("b"));
        assert_ne!(r.key("a"), r7.key("a"));
        assert_eq!(r.key("a"), Request::default().key("a"));
    }
}
