//! Proc-macro that compiles a `.ocp` file at build time into allocation-free Rust, reporting
//! `.ocp` diagnostics as compile errors.
//!
//! Owns: the macro front end only; all work is delegated to `ocp-codegen` (the same generator as
//! the build.rs `Builder` and `ocp build`).

use ocp_codegen::{generate_cached, GenerateError, Request};
use proc_macro::{Delimiter, Literal, Span, TokenStream, TokenTree};
use std::path::{Path, PathBuf};

/// Compiles the models of a `.ocp` file into modules, one `pub mod <model>` each:
///
/// ```ignore
/// ocp_macros::model!("models/pendulum.ocp");
/// ocp_macros::model!("models/nlink_planar.ocp", module = "planar7", n = 7);
/// let m = pendulum::model();   // an ocp_backends::CompiledModel, ready for controllers
/// ```
///
/// The path is relative to the crate root (`CARGO_MANIFEST_DIR`), or else to the file holding the
/// macro call. Options after the path: `model = "NAME"` (only that model), `module = "NAME"`
/// (module name; with several models it becomes a prefix), and `NAME = NUMBER` to override a
/// `const` of the file. The crate using the macro must depend on `ocp-backends`. A file with
/// errors fails the build with its diagnostics, naming the `.ocp` file, line and column; the file
/// is tracked, so editing it recompiles the crate. With `OCP_CACHE_DIR` set, generated code is
/// cached there by a hash of the model and reused while the file is unchanged.
#[proc_macro]
pub fn model(input: TokenStream) -> TokenStream {
    match expand(input) {
        Ok(ts) => ts,
        Err(msg) => compile_error(&msg),
    }
}

fn compile_error(msg: &str) -> TokenStream {
    let lit = TokenTree::Literal(Literal::string(msg));
    let mut ts: TokenStream = "::core::compile_error!".parse().unwrap_or_default();
    ts.extend([TokenTree::Group(proc_macro::Group::new(Delimiter::Parenthesis, lit.into()))]);
    ts.extend("; ".parse::<TokenStream>().unwrap_or_default());
    ts
}

/// Parsed macro arguments.
struct Args {
    path: String,
    request: Request,
}

fn string_literal(t: &TokenTree) -> Option<String> {
    let TokenTree::Literal(l) = t else { return None };
    let s = l.to_string();
    let inner = s.strip_prefix('"')?.strip_suffix('"')?;
    (!inner.contains('\\')).then(|| inner.to_string())
}

fn parse_args(input: TokenStream) -> Result<Args, String> {
    let tokens: Vec<TokenTree> = input.into_iter().collect();
    let usage = "usage: model!(\"path/to/file.ocp\" [, model = \"NAME\"] [, module = \"NAME\"] [, CONST = NUMBER]…)";
    let path =
        tokens.first().and_then(string_literal).ok_or_else(|| format!("expected a string literal path; {usage}"))?;
    let mut request = Request::default();
    let mut rest = &tokens[1..];
    while !rest.is_empty() {
        let [TokenTree::Punct(comma), tail @ ..] = rest else { return Err(usage.to_string()) };
        if comma.as_char() != ',' {
            return Err(usage.to_string());
        }
        if tail.is_empty() {
            break;
        }
        let (key, value, after) = match tail {
            [TokenTree::Ident(k), TokenTree::Punct(eq), TokenTree::Punct(minus), v, after @ ..]
                if eq.as_char() == '=' && minus.as_char() == '-' =>
            {
                (k.to_string(), format!("-{v}"), after)
            }
            [TokenTree::Ident(k), TokenTree::Punct(eq), v, after @ ..] if eq.as_char() == '=' => {
                (k.to_string(), string_literal(v).unwrap_or_else(|| v.to_string()), after)
            }
            _ => return Err(usage.to_string()),
        };
        match key.as_str() {
            "model" => request.model = Some(value),
            "module" => request.module = Some(value),
            name => {
                let v: f64 = value
                    .trim_end_matches("f64")
                    .parse()
                    .map_err(|_| format!("`{name} = {value}`: a const override needs a number"))?;
                request.consts.push((name.to_string(), v));
            }
        }
        rest = after;
    }
    Ok(Args { path, request })
}

/// The `.ocp` file: relative to the crate root, or else to the file with the macro call.
fn resolve(path: &str) -> Result<PathBuf, String> {
    let p = Path::new(path);
    if p.is_absolute() {
        return Ok(p.to_path_buf());
    }
    let mut tried = Vec::new();
    if let Some(root) = std::env::var_os("CARGO_MANIFEST_DIR") {
        let c = PathBuf::from(root).join(p);
        if c.is_file() {
            return Ok(c);
        }
        tried.push(c);
    }
    if let Some(file) = Span::call_site().local_file() {
        let base = file.parent().map(Path::to_path_buf).unwrap_or_default();
        let base = if base.is_relative() {
            std::env::var_os("CARGO_MANIFEST_DIR").map(PathBuf::from).unwrap_or_default().join(base)
        } else {
            base
        };
        let c = base.join(p);
        if c.is_file() {
            return Ok(c);
        }
        tried.push(c);
    }
    let tried: Vec<String> = tried.iter().map(|t| t.display().to_string()).collect();
    Err(format!("cannot find `{path}` (looked for {})", tried.join(" and ")))
}

fn expand(input: TokenStream) -> Result<TokenStream, String> {
    let Args { path, request } = parse_args(input)?;
    let file = resolve(&path)?;
    let cache = std::env::var_os("OCP_CACHE_DIR").map(PathBuf::from);
    let models = generate_cached(&file, &request, cache.as_deref()).map_err(|e| describe(&path, e))?;
    let mut code = String::new();
    // Track the file: rustc records `include_bytes!` targets as dependencies of the crate.
    code.push_str(&format!("const _: &[u8] = include_bytes!({:?});\n", file.display().to_string()));
    for (g, fresh) in &models {
        if let (Some(dir), true) = (&cache, fresh) {
            let _ = std::fs::create_dir_all(dir);
            let _ = std::fs::write(dir.join(format!("{}.rs", g.module)), &g.code);
        }
        code.push_str(&format!(
            "/// Model `{}` compiled from `{path}`.\n#[allow(clippy::all)]\npub mod {} {{\n{}\n}}\n",
            g.model, g.module, g.code
        ));
    }
    code.parse::<TokenStream>().map_err(|e| format!("internal error: generated code does not parse: {e}"))
}

/// The error text: `.ocp` diagnostics first name the file, line and column of the first error.
fn describe(shown: &str, e: GenerateError) -> String {
    match &e {
        GenerateError::Diagnostics { source, diagnostics, .. } => {
            let first = diagnostics.iter().find(|d| d.is_error());
            let head = match (first, e.first_location()) {
                (Some(d), Some((line, col))) => format!("{shown}:{line}:{col}: {}", d.message),
                _ => format!("{shown}: errors"),
            };
            let rendered = ocp_dsl_render(shown, source, diagnostics);
            format!("{head}\n{rendered}")
        }
        _ => e.to_string(),
    }
}

fn ocp_dsl_render(shown: &str, source: &str, diagnostics: &[ocp_codegen::generate::Diagnostic]) -> String {
    ocp_codegen::generate::render_diagnostics(shown, source, diagnostics)
}
