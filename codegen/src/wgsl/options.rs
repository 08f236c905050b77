//! What the WGSL emitter is asked for and what it returns: options, errors, the emitted
//! functions and module, extra Tapes to emit beside the kernels.

use ocp_cas::Tape;
use ocp_dsl::kernels::{Arg, KernelKind};
use std::fmt;

/// What to emit and how.
#[derive(Clone, Debug)]
pub struct WgslOptions {
    /// Kernels to emit; `None` means [`WgslOptions::DEFAULT_KINDS`] restricted to the kernels the
    /// model has. An explicit list must name kernels the model has (for mechanical models
    /// [`KernelKind::Xdot`] is the assembled right-hand side, which needs `dynamics_terms`).
    pub kinds: Option<Vec<KernelKind>>,
    /// Prefix of every emitted kernel function (helpers `ocp_*` are not prefixed), so that
    /// several models can share a shader module.
    pub prefix: String,
    /// Kernels with more instructions than this are split into parts (at least 1).
    pub max_ops_per_function: usize,
    /// Emit constants that overflow `f32` as ±∞ instead of failing.
    pub allow_overflow: bool,
    /// Tapes with more instructions than this are run by the Tape interpreter
    /// ([`crate::wgsl_interpreter`]) instead of being emitted as straight-line code
    /// (`usize::MAX`, the default: never). The module then needs its program and register
    /// buffers bound (see [`WgslModule::program`]).
    pub interpret_above_ops: usize,
    /// Bindings (group 0) of the interpreter's program and register buffers (7 and 8, those of
    /// the rollout shader, by default).
    pub interpreter_bindings: [u32; 2],
}

impl WgslOptions {
    /// The kernels emitted by default: everything the rollout needs, without the Jacobian
    /// terms and the regressor.
    pub const DEFAULT_KINDS: [KernelKind; 6] = [
        KernelKind::Xdot,
        KernelKind::Jacobians,
        KernelKind::MassMatrix,
        KernelKind::Coriolis,
        KernelKind::Gravity,
        KernelKind::DynamicsTerms,
    ];
}

impl Default for WgslOptions {
    fn default() -> Self {
        WgslOptions {
            kinds: None,
            prefix: String::new(),
            max_ops_per_function: 20_000,
            allow_overflow: false,
            interpret_above_ops: usize::MAX,
            interpreter_bindings: [7, 8],
        }
    }
}

/// Why WGSL could not be emitted.
#[derive(Clone, Debug, PartialEq)]
pub enum WgslError {
    /// A requested kernel is not among the model's kernels.
    MissingKernel(KernelKind),
    /// A constant is finite in `f64` but overflows `f32` (see [`WgslOptions::allow_overflow`]).
    ConstantOverflow {
        /// The kernel.
        kernel: KernelKind,
        /// The constant.
        value: f64,
    },
    /// The kernel's argument groups do not match its Tape.
    Shape(String),
    /// The prefix is not a valid start of a WGSL identifier.
    BadPrefix(String),
    /// A Stumpff function of an order above `ocp_cas::arc::STUMPFF_MAX_ORDER` (the WGSL helper
    /// loops over the order, and in `f32` such orders are beyond the range anyway).
    StumpffOrder {
        /// The kernel.
        kernel: KernelKind,
        /// The order.
        n: u32,
    },
    /// An extra function of [`emit_wgsl_with`](super::emit_wgsl_with) (e.g. a cost) cannot be
    /// emitted.
    Function {
        /// The function's name.
        function: String,
        /// What is wrong with it.
        message: String,
    },
}

impl fmt::Display for WgslError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            WgslError::MissingKernel(k) => write!(f, "the model has no `{}` kernel", k.name()),
            WgslError::ConstantOverflow { kernel, value } => {
                write!(f, "constant {value:e} of `{}` overflows f32", kernel.name())
            }
            WgslError::Shape(s) => write!(f, "inconsistent kernel: {s}"),
            WgslError::BadPrefix(s) => write!(f, "`{s}` is not a valid WGSL identifier prefix"),
            WgslError::StumpffOrder { kernel, n } => {
                write!(f, "`{}` uses the Stumpff function of order {n}, above the supported 64", kernel.name())
            }
            WgslError::Function { function, message } => write!(f, "function `{function}`: {message}"),
        }
    }
}

impl std::error::Error for WgslError {}

/// One emitted kernel function.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WgslFunction {
    /// What it computes.
    pub kind: KernelKind,
    /// The WGSL function name (prefix included).
    pub name: String,
    /// Input groups, in parameter order.
    pub inputs: Vec<Arg>,
    /// Output groups, in parameter order after the inputs.
    pub outputs: Vec<Arg>,
    /// Number of parts it was split into (1 when not split).
    pub parts: usize,
    /// Length of the work array between parts (0 when not split).
    pub work_len: usize,
    /// Whether it is run by the Tape interpreter (see [`WgslOptions::interpret_above_ops`]).
    pub interpreted: bool,
}

/// A WGSL module: source text and what it contains.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WgslModule {
    /// The WGSL source (helpers first, then the kernels).
    pub source: String,
    /// The kernel functions, in emission order.
    pub functions: Vec<WgslFunction>,
    /// The interpreter's program (every interpreted function's Tape, see
    /// [`crate::wgsl_interpreter`]), to be uploaded to the storage buffer at
    /// `interpreter_bindings[0]`; empty when nothing is interpreted.
    pub program: Vec<u32>,
    /// Registers per invocation the interpreted functions need (0 when nothing is interpreted):
    /// the buffer at `interpreter_bindings[1]` holds `registers × ocp_istride` floats, and every
    /// entry point sets `ocp_ireg` and `ocp_istride` first.
    pub registers: usize,
}

impl WgslModule {
    /// The emitted function of kind `k`, if any.
    pub fn function(&self, k: KernelKind) -> Option<&WgslFunction> {
        self.functions.iter().find(|f| f.kind == k)
    }
}

/// A function emitted next to a model's kernels by [`emit_wgsl_with`](super::emit_wgsl_with):
/// any Tape (e.g. a problem's stage or terminal cost) with the kernels' calling convention
/// (input groups by value, output groups through pointers, split into parts above
/// [`WgslOptions::max_ops_per_function`]).
#[derive(Clone, Copy, Debug)]
pub struct WgslTapeFunction<'a> {
    /// The WGSL function name, used as given ([`WgslOptions::prefix`] is not added).
    pub name: &'a str,
    /// Input groups; their lengths add up to the Tape's inputs.
    pub inputs: &'a [Arg],
    /// Output groups; their lengths add up to the Tape's outputs.
    pub outputs: &'a [Arg],
    /// The program.
    pub tape: &'a Tape,
}
