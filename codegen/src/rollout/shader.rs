//! The WGSL text of the rollout shader beyond the model's and the costs' functions, from the
//! templates in `templates/` (see [`crate::template`]): the module's constants, bindings and
//! `ocp_rollout_*` functions (`common.wgsl`), the cost of a looped rollout with its entry point
//! (`looped_entry.wgsl`) and the multi-pass model step (`pass_entry.wgsl`). Pieces that two of
//! them share are in `templates/parts/`.

use super::layout::DataLayout;
use crate::template::fill;

const COMMON: &str = include_str!("templates/common.wgsl");
const LOOPED_ENTRY: &str = include_str!("templates/looped_entry.wgsl");
const PASS_ENTRY: &str = include_str!("templates/pass_entry.wgsl");

const LOAD_START: &str = include_str!("templates/parts/load_start.wgsl");
const LOAD_PARAMS: &str = include_str!("templates/parts/load_params.wgsl");
const STAGE_COST: &str = include_str!("templates/parts/stage_cost.wgsl");
const TERMINAL_COST: &str = include_str!("templates/parts/terminal_cost.wgsl");
const RK4_POINT: &str = include_str!("templates/parts/rk4_point.wgsl");
const RK4_ACCUMULATE: &str = include_str!("templates/parts/rk4_accumulate.wgsl");
const RK4_UPDATE: &str = include_str!("templates/parts/rk4_update.wgsl");
const ENTRY_HEAD: &str = include_str!("templates/parts/entry_head.wgsl");

/// The WGSL array lengths of the groups x, u, p and r.
#[derive(Clone, Copy, Debug)]
pub(super) struct Widths {
    /// States.
    pub(super) x: usize,
    /// Inputs.
    pub(super) u: usize,
    /// Model parameters.
    pub(super) p: usize,
    /// References.
    pub(super) r: usize,
}

/// The functions a rollout calls: the model's right-hand side, the stage and the terminal cost.
#[derive(Clone, Copy, Debug)]
pub(super) struct Callees<'a> {
    /// `xdot(x, u, p, xd)`.
    pub(super) xdot: &'a str,
    /// `stage(x, u, up, p, r, l)`.
    pub(super) stage: &'a str,
    /// `terminal(x, p, r, l)`.
    pub(super) terminal: &'a str,
}

/// Constants, config, bindings and the shared functions (input, clamp, violation, model and
/// affine step); sizes `(nx, nu, np, nr, dof)`.
pub(super) fn common(
    (nx, nu, np, nr, dof): (usize, usize, usize, usize, usize),
    lay: &DataLayout,
    w: Widths,
    xdot: &str,
    loops_cut_bits: u32,
) -> String {
    let rk4_accumulate = fill(RK4_ACCUMULATE, &[("xdot", xdot)]);
    let rk4_update = fill(RK4_UPDATE, &[("x", "xn")]);
    let n = |v: usize| v.to_string();
    fill(
        COMMON,
        &[
            ("nx", &n(nx)),
            ("nu", &n(nu)),
            ("np", &n(np)),
            ("nr", &n(nr)),
            ("dof", &n(dof)),
            ("x0", &n(lay.x0)),
            ("uprev", &n(lay.u_prev)),
            ("op", &n(lay.params)),
            ("or", &n(lay.references)),
            ("ulo", &n(lay.u_lo)),
            ("uhi", &n(lay.u_hi)),
            ("xlo", &n(lay.x_lo)),
            ("xhi", &n(lay.x_hi)),
            ("oa", &n(lay.a)),
            ("ob", &n(lay.b)),
            ("ow", &n(lay.w)),
            ("ofb", &n(lay.len)),
            ("cut", &format!("{loops_cut_bits:#010x}")),
            ("wx", &n(w.x)),
            ("wu", &n(w.u)),
            ("wp", &n(w.p)),
            ("rk4_point", RK4_POINT),
            ("rk4_accumulate", &rk4_accumulate),
            ("rk4_update", &rk4_update),
        ],
    )
}

/// The head of the entry point `entry` (its invocation's index `i`, the interpreter's registers
/// placed by `set_registers`).
fn entry_head(entry: &str, workgroup_size: u32, set_registers: &str) -> String {
    fill(ENTRY_HEAD, &[("wg", &workgroup_size.to_string()), ("entry", entry), ("set_registers", set_registers)])
}

/// The cost of one individual's rollout with `step` as the discrete step, and its entry point
/// `entry`.
pub(super) fn looped_entry(
    entry: &str,
    step: &str,
    f: Callees<'_>,
    workgroup_size: u32,
    w: Widths,
    set_registers: &str,
) -> String {
    let n = |v: usize| v.to_string();
    fill(
        LOOPED_ENTRY,
        &[
            ("entry", entry),
            ("step", step),
            ("wx", &n(w.x)),
            ("wu", &n(w.u)),
            ("wp", &n(w.p)),
            ("wr", &n(w.r)),
            ("load_start", LOAD_START),
            ("load_params", LOAD_PARAMS),
            ("stage_cost", &fill(STAGE_COST, &[("stage", f.stage)])),
            ("terminal_cost", &fill(TERMINAL_COST, &[("terminal", f.terminal)])),
            ("entry_head", &entry_head(entry, workgroup_size, set_registers)),
        ],
    )
}

/// The multi-pass model step: one dispatch per `xdot` evaluation, state kept per individual in
/// `ocp_state` (binding 5), the pass in `ocp_phase` (binding 6, a uniform at a dynamic offset).
pub(super) fn pass_entry(entry: &str, f: Callees<'_>, workgroup_size: u32, w: Widths, set_registers: &str) -> String {
    let n = |v: usize| v.to_string();
    fill(
        PASS_ENTRY,
        &[
            ("wx", &n(w.x)),
            ("wu", &n(w.u)),
            ("wp", &n(w.p)),
            ("wr", &n(w.r)),
            ("entry_head", &entry_head(entry, workgroup_size, set_registers)),
            ("load_params", LOAD_PARAMS),
            ("load_start", LOAD_START),
            ("stage_cost", &fill(STAGE_COST, &[("stage", f.stage)])),
            ("rk4_point", RK4_POINT),
            ("rk4_accumulate", &fill(RK4_ACCUMULATE, &[("xdot", f.xdot)])),
            ("rk4_update", &fill(RK4_UPDATE, &[("x", "x")])),
            ("terminal_cost", &fill(TERMINAL_COST, &[("terminal", f.terminal)])),
        ],
    )
}
