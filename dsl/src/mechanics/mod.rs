//! Equations of motion of mechanical chains, as CAS expressions.
//!
//! Owns: turning an elaborated [`Mechanism`](crate::ir::Mechanism) into expressions for the
//! mass matrix, Coriolis/centrifugal, gravity, damping and spring terms of
//! M(q) q̈ + C(q, q̇) q̇ + g(q) + b q̇ + k q = τ, and the kinematics they need.
//! Must not: evaluate anything numerically (apart from constant folding in the CAS), read files,
//! or know about controllers; nothing here panics on user input.
//!
//! * [`rigid`]: chains of DH joints (revolute, prismatic, fixed) by recursive algorithms on
//!   symbolic scalars (Newton–Euler for C q̇ and g, composite rigid bodies for M), so the
//!   expression DAG grows linearly with the chain (M: with its n² entries).
//!
//! * [`segment`]: one constant-curvature continuum joint as a body of a chain (chapter 3's disc
//!   integrals generalized to a moving base): its 8 × 8 inertia over the base twist and its own
//!   bending rates, and its tip pose and motion subspace, as exact power series in φ² (Horner
//!   form, exact at φ = 0, to rounding up to π), derivatives included.
//!
//! * [`recursive`]: any chain of continuum joints, rigid links and DH rows by a generalized
//!   composite-inertia recursion (M) and Newton–Euler pass (C q̇, g) over the segments: the
//!   default for every chain with a continuum joint.
//!
//! * [`continuum`]: one continuum joint on its own: M by the segment series, the trigonometric
//!   closed form guarded by a Taylor series, or Gauss–Legendre quadrature, C by Christoffel
//!   symbols, g from the centre of mass.
//!
//! * [`mixed`]: any chain by the energy method (poses composed along the chain, symbolic
//!   Jacobians, Gauss–Legendre discs): large, kept as the independent reference the recursive
//!   path is tested against, and used when a joint sets `quadrature = n`.
//! * [`spatial`]: the spatial algebra (3-vectors, rotations, poses, twists, wrenches, rigid-body
//!   inertias) the builders share.
//! * [`model_dynamics`] picks the builder for a model and adds damping, springs and actuation.

pub mod continuum;
pub mod mixed;
mod model;
pub mod recursive;
pub mod regressor;
pub mod rigid;
pub mod segment;
pub mod spatial;

pub use model::{model_dynamics, ModelDynamics, MIXED_CHAIN_NODES};

pub use rigid::{
    coriolis_matrix, forward_kinematics, potential_energy, rigid_dynamics, snapped_cos_sin, Frame, RigidDynamics,
};

use std::fmt;

/// Why equations of motion could not be built.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum MechanicsError {
    /// The chain holds an element this builder does not handle.
    Unsupported {
        /// Index of the element in [`Mechanism::elements`](crate::ir::Mechanism::elements).
        element: usize,
        /// What the element is (e.g. `"continuum joint"`).
        what: &'static str,
        /// The element's name, when it has one.
        name: Option<String>,
    },
    /// A slice passed in has the wrong length.
    Dimension {
        /// What was passed (`"q"`, `"qd"`, …).
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// A symbolic integration or series expansion of the disc integrals failed.
    Integration(String),
    /// The model is free-form (`der` equations), not a chain.
    NotMechanical(String),
    /// An argument that must be a bare symbol (to differentiate with respect to it) is not one.
    NotASymbol {
        /// Which argument (`"q"`).
        what: &'static str,
        /// Its index.
        index: usize,
    },
    /// The derivation went over the context's node limit.
    Budget(BudgetExceeded),
}

/// Approximate memory of one unit of [`ocp_cas::Context::size`] (a node or an operand) with its
/// share of hash table and compiled Tapes (measured: 1.16 GB at a size of 20.6 million for the
/// 50-link planar chain's kernels, 0.6 GB at 9.3 million for 40 links).
pub const BYTES_PER_UNIT: usize = 60;

/// A derivation stopped because the CAS arena went over its node limit
/// ([`ocp_cas::Context::set_node_limit`]): what was being derived, how far it got, and a lower
/// estimate of what finishing it would take.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BudgetExceeded {
    /// What was being derived (`"the mass matrix"`, `"∂r/∂x of jacobian_terms"`, …).
    pub stage: String,
    /// Steps of the stage done when it stopped.
    pub done: usize,
    /// Steps of the stage in all; 0 when it was refused before it began, from the size of its
    /// result (then `nodes` is the size it would need at least).
    pub of: usize,
    /// What a step is (`"links"`, `"rows"`, `"columns"`).
    pub unit: &'static str,
    /// The arena's [`ocp_cas::Context::size`] (nodes and operands) when the stage began.
    pub start: usize,
    /// Its size when the stage stopped.
    pub nodes: usize,
    /// The size limit.
    pub limit: usize,
}

impl BudgetExceeded {
    /// The size the whole stage would need if the remaining steps cost what the done ones did on
    /// average: a lower estimate where steps grow along a chain.
    pub fn estimate(&self) -> usize {
        let grown = self.nodes.saturating_sub(self.start);
        let steps = self.done.max(1);
        self.start.saturating_add(grown.saturating_mul(self.of.max(steps)) / steps)
    }
}

impl fmt::Display for BudgetExceeded {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mb = |n: usize| n.saturating_mul(BYTES_PER_UNIT) / 1_000_000;
        if self.of == 0 {
            // Refused up front, from the size of its result.
            write!(
                f,
                "deriving {} needs at least {} expression nodes and operands, over the symbolic budget of {} \
                 (about {} MB)",
                self.stage,
                self.nodes,
                self.limit,
                mb(self.limit),
            )?;
        } else {
            write!(
                f,
                "deriving {} went over the symbolic budget after {} of {} {}: {} expression nodes and operands \
                 against a limit of {} (about {} MB); finishing it needs at least about {} (about {} MB)",
                self.stage,
                self.done,
                self.of,
                self.unit,
                self.nodes,
                self.limit,
                mb(self.limit),
                self.estimate(),
                mb(self.estimate()),
            )?;
        }
        write!(
            f,
            ". Raise the budget with `--symbolic-nodes N` on the command line (`Context::set_node_limit` in \
             Rust) or make the model smaller"
        )
    }
}

impl std::error::Error for BudgetExceeded {}

/// `Err` when `ctx` is over its node limit, describing the stage: `done` of `of` steps, begun with
/// `start` nodes in the arena.
pub fn check_budget(
    ctx: &ocp_cas::Context,
    stage: &str,
    (done, of, unit): (usize, usize, &'static str),
    start: usize,
) -> Result<(), BudgetExceeded> {
    ctx.check_node_limit().map_err(|e| BudgetExceeded {
        stage: stage.to_string(),
        done,
        of,
        unit,
        start,
        nodes: e.nodes,
        limit: e.limit,
    })
}

impl From<BudgetExceeded> for MechanicsError {
    fn from(e: BudgetExceeded) -> Self {
        MechanicsError::Budget(e)
    }
}

impl fmt::Display for MechanicsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MechanicsError::Unsupported { element, what, name } => {
                let name = name.as_ref().map_or(String::new(), |n| format!(" `{n}`"));
                write!(
                    f,
                    "element {element}{name} is a {what}: rigid-chain dynamics handle only DH joints \
                     (revolute, prismatic, fixed)"
                )
            }
            MechanicsError::Dimension { what, expected, got } => {
                write!(f, "`{what}` has {got} element(s), expected {expected}")
            }
            MechanicsError::Integration(e) => write!(f, "disc integrals of a continuum joint: {e}"),
            MechanicsError::NotMechanical(m) => write!(f, "model `{m}` has no chain (it is given by `der` equations)"),
            MechanicsError::NotASymbol { what, index } => {
                write!(f, "`{what}[{index}]` must be a symbol (it is differentiated with respect to)")
            }
            MechanicsError::Budget(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for MechanicsError {}
