//! The elaborated program: models, problems and scenarios with every name resolved, every shape
//! checked, and every equation a CAS expression in one shared [`Context`].
//!
//! Vectors are flattened to scalars: a state `q[3]` becomes the symbols `q[0]`, `q[1]`, `q[2]`,
//! recorded together as a [`Group`] so that printers and the CLI can show them by name.
//! State order of a mechanical model is `[q, qd, actuator states]` (issue #4 builds its
//! equations of motion; here the structure is checked and recorded).

use crate::ast::Span;
use ocp_cas::{Context, ExprId, SymId};

/// An elaborated `.ocp` file.
#[derive(Clone, Debug)]
pub struct Program {
    /// The arena holding every expression of the program.
    pub ctx: Context,
    /// Models in file order.
    pub models: Vec<Model>,
    /// Problems in file order.
    pub problems: Vec<Problem>,
    /// Scenarios in file order.
    pub scenarios: Vec<Scenario>,
}

impl Program {
    /// The model called `name`.
    pub fn model(&self, name: &str) -> Option<&Model> {
        self.models.iter().find(|m| m.name == name)
    }

    /// The problem called `name`.
    pub fn problem(&self, name: &str) -> Option<&Problem> {
        self.problems.iter().find(|p| p.name == name)
    }

    /// The scenario called `name`.
    pub fn scenario(&self, name: &str) -> Option<&Scenario> {
        self.scenarios.iter().find(|s| s.name == name)
    }
}

/// One scalar variable (a state, input, parameter or reference element).
#[derive(Clone, Debug, PartialEq)]
pub struct Var {
    /// Printable name: `q` for a scalar, `q[1]` for an element of a vector.
    pub name: String,
    /// Its symbol in [`Program::ctx`].
    pub sym: SymId,
}

/// A named run of consecutive scalars: a declared scalar (`len == None`) or vector.
#[derive(Clone, Debug, PartialEq)]
pub struct Group {
    /// Declared name.
    pub name: String,
    /// First index in the flattened vector.
    pub start: usize,
    /// Vector length, or `None` for a scalar.
    pub len: Option<usize>,
    /// Declaration site.
    pub span: Span,
}

impl Group {
    /// Number of scalars.
    pub fn size(&self) -> usize {
        self.len.unwrap_or(1)
    }

    /// Index range in the flattened vector.
    pub fn range(&self) -> std::ops::Range<usize> {
        self.start..self.start + self.size()
    }
}

/// A runtime parameter (or a problem's reference) with its default value.
#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    /// The scalar.
    pub var: Var,
    /// Default value in SI units (the written unit's scale applied).
    pub default: f64,
    /// The unit as written, if any.
    pub unit: Option<String>,
    /// Marked `adaptive`: a column of the regressor for adaptive control.
    pub adaptive: bool,
}

/// A named, ordered list of scalars (states, inputs, parameters).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct VarList {
    /// Scalars in order.
    pub vars: Vec<Var>,
    /// Their declared groups.
    pub groups: Vec<Group>,
}

impl VarList {
    /// Number of scalars.
    pub fn len(&self) -> usize {
        self.vars.len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.vars.is_empty()
    }

    /// The symbols in order.
    pub fn syms(&self) -> Vec<SymId> {
        self.vars.iter().map(|v| v.sym).collect()
    }

    /// The group called `name`.
    pub fn group(&self, name: &str) -> Option<&Group> {
        self.groups.iter().find(|g| g.name == name)
    }

    /// Index of the scalar with printable name `name` (`q` or `q[1]`).
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.vars.iter().position(|v| v.name == name)
    }
}

/// An elaborated model.
#[derive(Clone, Debug)]
pub struct Model {
    /// Name.
    pub name: String,
    /// The `model` block.
    pub span: Span,
    /// States x in order.
    pub states: VarList,
    /// Inputs u in order.
    pub inputs: VarList,
    /// Bounds of each input (±∞ where none is given).
    pub input_bounds: Vec<(f64, f64)>,
    /// Runtime parameters p in order, with defaults.
    pub params: Vec<Param>,
    /// Parameter groups (for vector or matrix parameters).
    pub param_groups: Vec<Group>,
    /// How ẋ is defined.
    pub dynamics: Dynamics,
}

impl Model {
    /// Parameter symbols in order.
    pub fn param_syms(&self) -> Vec<SymId> {
        self.params.iter().map(|p| p.var.sym).collect()
    }

    /// Default parameter values in order.
    pub fn param_defaults(&self) -> Vec<f64> {
        self.params.iter().map(|p| p.default).collect()
    }

    /// The parameter whose printable name is `name`.
    pub fn param(&self, name: &str) -> Option<(usize, &Param)> {
        self.params.iter().enumerate().find(|(_, p)| p.var.name == name)
    }

    /// ẋ = f(x, u, p) as expressions, when the model is free-form.
    pub fn rhs(&self) -> Option<&[ExprId]> {
        match &self.dynamics {
            Dynamics::FreeForm { rhs } => Some(rhs),
            Dynamics::Mechanical(_) => None,
        }
    }
}

/// How a model's dynamics are given.
#[derive(Clone, Debug)]
pub enum Dynamics {
    /// `der x = …` for every state: `rhs[i]` is ẋ_i.
    FreeForm {
        /// Right-hand sides in state order.
        rhs: Vec<ExprId>,
    },
    /// A mechanical chain; the equations of motion are derived by the mechanics module (#4).
    Mechanical(Box<Mechanism>),
}

/// DH convention of a chain.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DhConvention {
    /// T = Rz(θ) Tz(d) Tx(a) Rx(α), link frame at the distal end.
    Standard,
    /// Craig's: T = Rx(α) Tx(a) Rz(θ) Tz(d).
    Modified,
}

/// Mass properties of a body in its own frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    /// Mass.
    pub mass: ExprId,
    /// Centre of mass in the body frame.
    pub com: [ExprId; 3],
    /// Inertia tensor about the centre of mass, row-major 3×3.
    pub inertia: [ExprId; 9],
}

/// A DH row.
#[derive(Clone, Debug, PartialEq)]
pub struct DhRow {
    /// Link length a.
    pub a: ExprId,
    /// Link twist α.
    pub alpha: ExprId,
    /// Offset d (the joint variable is added for prismatic joints).
    pub d: ExprId,
    /// Angle offset θ (the joint variable is added for revolute joints).
    pub theta: ExprId,
}

/// Kind of a DH joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about z.
    Revolute,
    /// Translation along z.
    Prismatic,
    /// No joint variable.
    Fixed,
}

/// One element of a chain, base to tip.
#[derive(Clone, Debug, PartialEq)]
pub enum Element {
    /// A DH joint and the body attached to it.
    Dh {
        /// Optional name.
        name: Option<String>,
        /// Joint kind.
        kind: JointKind,
        /// Geometry.
        row: DhRow,
        /// Attached body.
        body: Body,
        /// Viscous damping coefficient.
        damping: ExprId,
        /// Joint spring stiffness.
        spring: ExprId,
    },
    /// A constant-curvature continuum joint with coordinates (u, v) (chapter 3).
    Continuum {
        /// Optional name.
        name: Option<String>,
        /// Spine length h.
        height: ExprId,
        /// Disc radius r.
        radius: ExprId,
        /// Mass m, uniformly distributed.
        mass: ExprId,
        /// Linear spring stiffness (on u and v).
        spring: ExprId,
        /// Viscous damping (on u̇ and v̇).
        damping: ExprId,
        /// Gauss–Legendre nodes for the disc integrals when the model asks for quadrature
        /// (`quadrature = n`); `None` uses the exact closed form where one exists.
        quadrature: Option<usize>,
    },
    /// A rigid link between continuum joints: translation `length` along the local z axis.
    Rigid {
        /// Optional name.
        name: Option<String>,
        /// Length.
        length: ExprId,
        /// Mass properties (a uniform cylinder unless given).
        body: Body,
    },
}

impl Element {
    /// Number of joint coordinates it contributes.
    pub fn dof(&self) -> usize {
        match self {
            Element::Dh { kind: JointKind::Fixed, .. } | Element::Rigid { .. } => 0,
            Element::Dh { .. } => 1,
            Element::Continuum { .. } => 2,
        }
    }
}

/// How the chain is driven.
#[derive(Clone, Debug, PartialEq)]
pub enum Actuation {
    /// Inputs are joint torques (index range into the inputs).
    Torque {
        /// The input group.
        input: Group,
    },
    /// `τ = Kp (q_cmd − q) − Kd q̇` with the inputs as `q_cmd` (App. A, eq. A.3).
    Impedance {
        /// The input group.
        input: Group,
        /// Diagonal stiffness gains, one per coordinate.
        kp: Vec<ExprId>,
        /// Diagonal damping gains, one per coordinate.
        kd: Vec<ExprId>,
    },
    /// `ṗ = α (p_ref − p)`, `τ = K_prs p` (eqs. 4.1–4.2), with the inputs as `p_ref`.
    Pressure {
        /// The input group (`p_ref`).
        input: Group,
        /// The pressure states' group.
        state: Group,
        /// Fill rate α per chamber.
        fill_rate: Vec<ExprId>,
        /// `K_prs`, `dof × chambers`, row-major.
        torque_map: Vec<ExprId>,
        /// Admissible pressure range.
        range: (f64, f64),
    },
}

/// A mechanical model's structure.
#[derive(Clone, Debug, PartialEq)]
pub struct Mechanism {
    /// DH convention of the DH rows.
    pub convention: DhConvention,
    /// Elements base to tip.
    pub elements: Vec<Element>,
    /// Gravity vector in the base frame.
    pub gravity: [ExprId; 3],
    /// Total number of joint coordinates.
    pub dof: usize,
    /// Actuation.
    pub actuation: Actuation,
}

/// Input trajectory parameterization over the horizon (chapter 5).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputParameterization {
    /// One free input vector per step.
    Full,
    /// `count` knots with linear interpolation (eq. 5.19).
    LinearKnots(usize),
    /// `count` knots of a cubic spline (App. A).
    CubicKnots(usize),
    /// Move blocking into `count` blocks of held inputs.
    Hold(usize),
}

impl InputParameterization {
    /// `Φ` (row-major `T × p`, `u_k = Σ_j Φ_kj U_j`) of the piecewise-linear parameterizations —
    /// full, linear knots, hold — over `horizon` steps; `None` for cubic knots or a count that does
    /// not fit. The one implementation of these rows: the runtime's
    /// `ocp_backends::parameterize::interpolation_matrix` (which adds cubic knots and error
    /// messages) and the code generators both call it. Linear knots follow eqs. 5.19–5.21 with one
    /// knot at the first and one at the last step; `p = T` gives exactly I.
    pub fn piecewise_linear_matrix(self, horizon: usize) -> Option<Vec<f64>> {
        let t = horizon;
        let p = match self {
            InputParameterization::Full => t,
            InputParameterization::LinearKnots(p) | InputParameterization::Hold(p) => p,
            InputParameterization::CubicKnots(_) => return None,
        };
        let linear = matches!(self, InputParameterization::LinearKnots(_));
        if t == 0 || p == 0 || p > t || (linear && p == 1 && t > 1) {
            return None;
        }
        let mut phi = vec![0.0; t * p];
        for k in 0..t {
            match self {
                InputParameterization::Full => phi[k * p + k] = 1.0,
                InputParameterization::Hold(_) => phi[k * p + ((k + 1) * p - 1) / t] = 1.0,
                _ if p == 1 => phi[k] = 1.0,
                _ => {
                    // k (p − 1) / (T − 1) = i + rem / (T − 1), in integers so knot rows are exact
                    let (i, rem) = (k * (p - 1) / (t - 1), k * (p - 1) % (t - 1));
                    if rem == 0 {
                        phi[k * p + i] = 1.0;
                    } else {
                        let c = rem as f64 / (t - 1) as f64;
                        phi[k * p + i] = 1.0 - c;
                        phi[k * p + i + 1] = c;
                    }
                }
            }
        }
        Some(phi)
    }
}

/// A scalar value or word given to a solver setting.
#[derive(Clone, Debug, PartialEq)]
pub enum SettingValue {
    /// A number.
    Number(f64),
    /// A keyword.
    Word(String),
}

/// Solver choice and settings.
#[derive(Clone, Debug, PartialEq)]
pub struct SolverSpec {
    /// `qp`, `empc`, `nempc`, `mppi` or `ddp`.
    pub kind: String,
    /// Positional options (e.g. `dense`, `clarabel`).
    pub args: Vec<String>,
    /// Named settings in order.
    pub settings: Vec<(String, SettingValue)>,
}

/// A general constraint `lo ≤ expr ≤ hi`.
#[derive(Clone, Debug, PartialEq)]
pub struct GeneralConstraint {
    /// The constrained expression of states, inputs and parameters.
    pub expr: ExprId,
    /// Lower bound (may be −∞).
    pub lo: f64,
    /// Upper bound (may be +∞).
    pub hi: f64,
}

/// An elaborated problem.
#[derive(Clone, Debug)]
pub struct Problem {
    /// Name.
    pub name: String,
    /// The `problem` block.
    pub span: Span,
    /// Index of its model in [`Program::models`].
    pub model: usize,
    /// Number of steps T.
    pub horizon: usize,
    /// Step length in seconds.
    pub step: f64,
    /// Reference (goal) symbols with defaults.
    pub references: Vec<Param>,
    /// Reference groups.
    pub reference_groups: Vec<Group>,
    /// Symbols standing for the previous step's inputs (`prev(u)`), one per model input.
    pub prev_inputs: Vec<Var>,
    /// Stage cost ℓ(x, u, u_prev, p, r), summed over the horizon.
    pub stage_cost: ExprId,
    /// Terminal cost of x_T.
    pub terminal_cost: ExprId,
    /// Bounds on each state (±∞ where none).
    pub state_bounds: Vec<(f64, f64)>,
    /// Bounds on each input (the model's, tightened by the problem's).
    pub input_bounds: Vec<(f64, f64)>,
    /// Other constraints.
    pub constraints: Vec<GeneralConstraint>,
    /// Input parameterization.
    pub parameterization: InputParameterization,
    /// Solver.
    pub solver: SolverSpec,
}

/// An elaborated scenario.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// Name.
    pub name: String,
    /// The `scenario` block.
    pub span: Span,
    /// Index of its problem in [`Program::problems`].
    pub problem: usize,
    /// Simulated time in seconds.
    pub duration: f64,
    /// Initial state (zeros where not given).
    pub initial_state: Vec<f64>,
    /// Goal schedule: at time t, set these references (index into the problem's references).
    pub schedule: Vec<(f64, Vec<(usize, f64)>)>,
    /// Plant-model mismatch: multiply the plant's parameter (index into the model's) by a factor.
    pub mismatch: Vec<(usize, f64)>,
    /// Additive input disturbances: input index and an expression of time `t`.
    pub disturbances: Vec<(usize, ExprId)>,
    /// Generalized-force disturbances on the joints of a mechanical model (`disturbance q = …`):
    /// joint index and an expression of time `t` (an offset torque, or k·q₀ for a spring whose
    /// equilibrium is offset by q₀).
    pub joint_torques: Vec<(usize, ExprId)>,
    /// The symbol `t` used in disturbance expressions.
    pub time: SymId,
    /// Measurement noise standard deviation per state index.
    pub noise: Vec<(usize, f64)>,
    /// Controller rate in Hz (default: 1/step).
    pub control_rate: f64,
    /// Plant integration rate in Hz (default 1000).
    pub plant_rate: f64,
    /// Random seed.
    pub seed: u64,
}
