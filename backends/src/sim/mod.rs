//! Closed-loop simulation: a [`Plant`] (a model integrated with RK4 at a fine step, with its own
//! — possibly wrong — parameters and additive input disturbances) driven by a
//! [`Controller`](crate::control::Controller) that runs at its own rate on noisy measurements
//! ([`simulate`] over a [`Scenario`]), and the performance [`metrics`] of the result.
//!
//! Timing: the controller is called at t_k = k · `control_period` with the measured state
//! y_k = x(t_k) + noise; its input is held (zero-order) over [t_k, t_{k+1}) while the plant takes
//! steps of `plant_step` (the last one shortened to land on t_{k+1}). Every solve is timed with a
//! wall clock; a controller slower than its period is *reported* ([`SimResult::overruns`]) but
//! the simulation pretends it was on time, as the dissertation's chapter 5 does.
//!
//! The actual cost (eq. 5.4) of a run is Σ_k ℓ(x_k, u_k, u_{k−1}, p, r_k) over the control steps,
//! with the true states, the applied inputs and the references in force at each step
//! ([`SimResult::actual_cost`]).

mod error;
pub mod metrics;
mod plant;
mod run;

pub use error::SimError;
pub use plant::{Disturbance, Plant};
pub use run::{simulate, Progress, Scenario, ScheduleEntry, SimResult};
