//! Linear MPC (chapter 5): linearize and discretize a model, formulate eq. 5.3 as a QP in one of
//! three ways, solve it, and run it in a receding horizon.
//!
//! * [`linearize`]: Jacobians from the model traits, zero-order hold or Euler (eqs. 4.7–4.10,
//!   5.2), and the chapter-4 form for models given as a discrete step (eqs. 4.12–4.18).
//! * [`problem`]: the data of one solve ([`MpcProblem`]: affine dynamics, [`QuadraticCost`],
//!   bounds, parameterization).
//! * Formulations ([`Formulation`]): [`condensed`] (small dense, eqs. 5.15–5.18 and 5.24) and
//!   [`blocks`] (large sparse, eqs. 5.10–5.14 and 5.23, and partial condensing between the two).
//! * [`controller`]: the receding-horizon controller with integral action (eq. 4.22) and a safe
//!   fallback.

#![allow(clippy::needless_range_loop)] // index loops read like the formulas

pub mod blocks;
pub mod condensed;
pub mod controller;
pub mod cost;
mod formulation;
pub mod linearize;
pub mod problem;
pub mod scaling;

pub use crate::control::{ControlStep, MpcError, MpcSolution, MpcStatus};
pub use controller::{LinearMpc, LinearMpcController, LinearMpcSettings};
pub use formulation::{solve, BuiltQp, Formulation, Formulator};
pub use problem::{diagonal, AffineDynamics, MpcProblem, QuadraticCost, TrackingWeights};
