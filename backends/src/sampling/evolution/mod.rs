//! Evolutionary MPC: EMPC (Algorithm 1 of chapter 5, the model linearized at the current state)
//! and NEMPC (Algorithm 2 of chapter 6, the model's own nonlinear discrete step).
//!
//! Each individual is a knot-parameterized input trajectory `U` (`knots × nu`), the inputs over
//! the horizon are `u_k = clamp(Σ_j Φ_kj U_j)`. One generation:
//!
//! * **cold start** (no parents yet): every knot uniform within the input bounds (Algorithm 2,
//!   line 3; N(0, σ) where a bound is infinite);
//! * **warm start**: the parents of the last generation, shifted by one control step when a new
//!   state arrives (each knot takes the old plan's input one step later), are kept unchanged
//!   (elitism, optional); every other child mates two parents drawn uniformly —
//!   [`Crossover::Uniform`] takes each input's knots from either parent with probability ½
//!   (section 6.2.3), [`Crossover::PerDof`] takes for each input the knots of the parent whose
//!   cost is lowest among `parents_per_child` consecutive parents (App. A.2.2, with the total cost
//!   standing in for the per-DoF costs) — and is mutated by Gaussian noise of standard deviation
//!   `σ_l = (sigma · ‖x − x_goal‖ + sigma_min) · r_l` on each knot with probability
//!   `mutation_rate` (r_l: half the range of input l, or 1 when unbounded; the norm is
//!   configurable, section 5.5);
//! * App. A's **step-to-goal** individual: all knots at a given goal input (e.g. the commanded
//!   positions of an impedance-controlled arm), in warm and cold starts;
//! * every child is clamped into the input bounds, evaluated by the [`RolloutEngine`](super::RolloutEngine), and the
//!   `parents` lowest costs survive. The best individual's first input is applied.
//!
//! **Feedback rollouts** (NEMPC, [`EvolutionSettings::feedback`], either engine): open-loop plans
//! cannot hold an unstable equilibrium under sampling — near the upright 3-link arm almost every
//! perturbed plan falls within the horizon, so the population's costs say little and NEMPC lets
//! the arm fall (3.9× the DDP anchor's closed-loop cost). With feedback, each step first runs one
//! iLQR backward pass (the DDP baseline's, box-constrained) along the best parent's trajectory x̄
//! and every individual is rolled out as `u_k = clamp(ū_k + K_k (x_k − x̄_k))`; after selection
//! the parents keep the closed-loop inputs they were scored with (projected onto the knots by
//! least squares, exact with one knot per step), so the plan that is applied and shifted is the
//! one that was scored. [`EvolutionSettings::ilqr_steps`] adds the best parent moved along the
//! same pass's step `α Φ⁺ k` (iLQR's line-search trials) as individuals, and
//! [`EvolutionSettings::cold_generations`] gives the first step (no parents) more generations.
//!
//! All random numbers come from [`Stream`](super::rng::Stream) keyed by (seed, generation, individual), so a run is
//! reproducible and independent of threads and devices.
//!
//! Files: `settings.rs` ([`EvolutionSettings`] and its choices), `breed.rs` (one child of a
//! generation; the least-squares projection onto the knots), `controller.rs` ([`Evolution`]:
//! generations, selection, the feedback pass, the [`Controller`](crate::control::Controller)
//! interface).

mod breed;
mod controller;
mod settings;

pub use controller::Evolution;
pub use settings::{Crossover, EvolutionDynamics, EvolutionSettings, Norm};
