//! The model's items around its kernels: constants, the assembled `xdot`, the `Kernels`
//! implementation, `info()`, `model()` and `run()`.

use super::layout::{array_item, call, f64_expr, string_lit};
use ocp_dsl::kernels::ModelKernels;
use std::fmt::Write;

/// The head of the `PART_CRATES` item (what [`part_crates_of`] looks for).
pub(super) const PART_CRATES_ITEM: &str = "pub const PART_CRATES: &[&str] = &[";

/// `xdot` of a mechanical model: `dynamics_terms`, then the Cholesky solve of `ocp_runtime`
/// (`#[inline(always)]` with `lanes`, as they are then compiled inside `lanes::accelerated`).
pub(super) fn assembled_xdot(s: &mut String, lanes: bool) {
    let inline = if lanes { "#[inline(always)]\n" } else { "" };
    s.push_str(&format!(
        "/// `ẋ = [q̇, M⁻¹ b, ṙ]`: `dynamics_terms`, then `M q̈ = b` solved by Cholesky in fixed-size
/// arrays. Fails only when M is not positive definite at this state (or holds NaN).
{inline}pub fn xdot<R: Real>(
    x: &[R; NX],
    u: &[R; NU],
    p: &[R; NP],
    xdot: &mut [R; NX],
    w: &mut [R; WORKSPACE_LEN],
) -> Result<(), ModelError> {{
    let mut m = [R::ZERO; DOF * DOF];
    let mut b = [R::ZERO; DOF];
    let mut rates = [R::ZERO; NX - 2 * DOF];
    dynamics_terms(x, u, p, &mut m, &mut b, &mut rates, w);
    rt::assemble_xdot(x, &mut m, &mut b, &rates, xdot)
}}

/// [`xdot`] on slices (checked against the model's sizes), in any [`Real`].
{inline}pub fn xdot_checked<R: Real>(
    x: &[R],
    u: &[R],
    p: &[R],
    out: &mut [R],
    w: &mut [R],
) -> Result<(), ModelError> {{
    let w = rt::array_mut::<R, WORKSPACE_LEN>(\"workspace\", w)?;
    let (x, u, p) = (rt::array(\"x\", x)?, rt::array(\"u\", u)?, rt::array(\"p\", p)?);
    self::xdot(x, u, p, rt::array_mut(\"xdot\", out)?, w)
}}
"
    ));
}

/// The model's constants (`NAME`, `NX`, …, `KERNELS`, `PART_CRATES`).
pub(super) fn constants(s: &mut String, model: &ModelKernels, workspace_len: usize, part_crates: &[String]) {
    let item = |s: &mut String, doc: &str, head: &str, value: &str| {
        let _ = writeln!(s, "/// {doc}");
        let _ = writeln!(s, "{head} = {value};");
    };
    item(s, "Model name.", "pub const NAME: &str", &string_lit(&model.info.name));
    item(s, "Number of states.", "pub const NX: usize", &model.nx().to_string());
    item(s, "Number of inputs.", "pub const NU: usize", &model.nu().to_string());
    item(s, "Number of parameters.", "pub const NP: usize", &model.np().to_string());
    if let Some(n) = model.info.dof {
        item(
            s,
            "Joint coordinates (the states are q, then q̇, then actuator states).",
            "pub const DOF: usize",
            &n.to_string(),
        );
    }
    item(
        s,
        "Length of the scratch array `w` every kernel takes (values shared by the parts of a split kernel).",
        "pub const WORKSPACE_LEN: usize",
        &workspace_len.to_string(),
    );
    let strs = |v: &[String]| v.iter().map(|x| string_lit(x)).collect::<Vec<_>>();
    array_item(s, "State names in order.", "pub const STATES: &[&str] = &", &strs(&model.info.states));
    array_item(s, "Input names in order.", "pub const INPUTS: &[&str] = &", &strs(&model.info.inputs));
    array_item(s, "Parameter names in order.", "pub const PARAMS: &[&str] = &", &strs(&model.info.params));
    let defaults: Vec<String> = model.info.param_defaults.iter().map(|&x| f64_expr(x)).collect();
    array_item(s, "Default parameter values (SI units).", "pub const PARAM_DEFAULTS: [f64; NP] = ", &defaults);
    let bounds: Vec<String> =
        model.info.input_bounds.iter().map(|&(lo, hi)| format!("({}, {})", f64_expr(lo), f64_expr(hi))).collect();
    array_item(s, "Bounds of each input (±∞ where none).", "pub const INPUT_BOUNDS: [(f64, f64); NU] = ", &bounds);
    array_item(
        s,
        "Names of the regressor's columns (empty without a regressor).",
        "pub const REGRESSOR_COLUMNS: &[&str] = &",
        &strs(&model.info.regressor_columns),
    );
    let kinds: Vec<String> = model.kernels.iter().map(|k| format!("KernelKind::{:?}", k.kind)).collect();
    array_item(s, "The kernels this model provides.", "pub const KERNELS: &[KernelKind] = &", &kinds);
    if !part_crates.is_empty() {
        array_item(
            s,
            "The part crates that hold the parts of the split kernels (compiled there for `f64`).",
            &PART_CRATES_ITEM[..PART_CRATES_ITEM.len() - 1],
            &strs(part_crates),
        );
    }
}

/// `info()`, `model()`, the `Kernels` implementation and `run()` (with `xdot_lanes` when
/// `lanes`).
pub(super) fn kernels_impl(s: &mut String, model: &ModelKernels, rt: &str, assembled: bool, lanes: bool) {
    let dof = if model.info.dof.is_some() { "Some(DOF)" } else { "None" };
    let mut fast = String::new();
    if assembled {
        fast.push_str(
            "
    fn xdot(
        &self,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        xdot: &mut [f64],
        ws: &mut Vec<f64>,
    ) -> Option<Result<(), ModelError>> {
        Some(xdot_checked(x, u, p, xdot, ws))
    }
",
        );
    }
    if lanes {
        fast.push_str(
            "
    fn has_lanes(&self) -> bool {
        true
    }

    fn xdot_lanes(
        &self,
        x: &[Lanes],
        u: &[Lanes],
        p: &[Lanes],
        xdot: &mut [Lanes],
        ws: &mut Vec<Lanes>,
    ) -> Option<Result<(), ModelError>> {
        ws.resize(WORKSPACE_LEN, Lanes::ZERO);
        Some(lanes::accelerated(XdotLanes { x, u, p, xdot, ws }))
    }
",
        );
        s.push_str(
            "/// [`xdot_checked`] on lanes as work for `lanes::accelerated`, which compiles it with the
/// CPU's vector features (everything it calls is `#[inline(always)]`).
struct XdotLanes<'a> {
    x: &'a [Lanes],
    u: &'a [Lanes],
    p: &'a [Lanes],
    xdot: &'a mut [Lanes],
    ws: &'a mut [Lanes],
}

impl lanes::Job for XdotLanes<'_> {
    type Output = Result<(), ModelError>;

    #[inline(always)]
    fn run(self) -> Result<(), ModelError> {
        xdot_checked(self.x, self.u, self.p, self.xdot, self.ws)
    }
}

",
        );
    }
    let _ = write!(
        s,
        "/// Names, sizes and defaults of the model.
pub fn info() -> ModelInfo {{
    ModelInfo {{
        name: NAME.to_string(),
        states: rt::strings(STATES),
        inputs: rt::strings(INPUTS),
        params: rt::strings(PARAMS),
        param_defaults: PARAM_DEFAULTS.to_vec(),
        input_bounds: INPUT_BOUNDS.to_vec(),
        dof: {dof},
        regressor_columns: rt::strings(REGRESSOR_COLUMNS),
        kernels: KERNELS.to_vec(),
    }}
}}

/// The model, ready for every controller of `ocp_backends`.
pub fn model() -> CompiledModel<Kernels> {{
    CompiledModel::new(Kernels)
}}

/// The compiled kernels of the model, as `ocp_runtime::Kernels`.
#[derive(Clone, Copy, Debug, Default)]
pub struct Kernels;

impl {rt}::Kernels for Kernels {{
    type Workspace = Vec<f64>;

    fn info(&self) -> ModelInfo {{
        info()
    }}

    fn workspace(&self) -> Vec<f64> {{
        vec![0.0; WORKSPACE_LEN]
    }}
{fast}
    fn run(
        &self,
        kind: KernelKind,
        inputs: &[&[f64]],
        outputs: &mut [&mut [f64]],
        ws: &mut Vec<f64>,
    ) -> Result<(), ModelError> {{
        self::run::<f64>(kind, inputs, outputs, ws)
    }}
}}

/// Runs kernel `kind` on slices (checked against the kernel's argument sizes) in any [`Real`];
/// `w` must hold `WORKSPACE_LEN` scalars.
pub fn run<R: Real>(
    kind: KernelKind,
    inputs: &[&[R]],
    outputs: &mut [&mut [R]],
    w: &mut [R],
) -> Result<(), ModelError> {{
    let w = rt::array_mut::<R, WORKSPACE_LEN>(\"workspace\", w)?;
    match kind {{
"
    );
    for k in &model.kernels {
        let name = k.kind.name();
        let ins: Vec<String> = (0..k.inputs.len()).map(|i| format!("i{i}")).collect();
        let outs: Vec<String> = (0..k.outputs.len()).map(|i| format!("o{i}")).collect();
        let _ = writeln!(s, "        KernelKind::{:?} => {{", k.kind);
        for (names, what, n) in [(&ins, "inputs", ins.len()), (&outs, "outputs", outs.len())] {
            let _ = writeln!(s, "            let [{}] = {what} else {{", names.join(", "));
            let _ = writeln!(s, "                return Err(rt::arity({what}.len(), {n}));");
            let _ = writeln!(s, "            }};");
        }
        let mut args: Vec<String> = k
            .inputs
            .iter()
            .zip(&ins)
            .map(|(a, i)| format!("rt::array({:?}, {i})?", a.name))
            .chain(k.outputs.iter().zip(&outs).map(|(a, o)| format!("rt::array_mut({:?}, {o})?", a.name)))
            .collect();
        args.push("w".into());
        call(s, "            ", &format!("self::{name}::<R>"), &args);
        let _ = writeln!(s, "            Ok(())");
        let _ = writeln!(s, "        }}");
    }
    let _ = write!(
        s,
        "        _ => Err(ModelError::Unsupported {{
            model: NAME.to_string(),
            what: kind.name(),
        }}),
    }}
}}
"
    );
}
