//! The settings of EMPC/NEMPC ([`EvolutionSettings`], checked by [`EvolutionSettings::validate`])
//! and their choices: crossover, the norm that scales the mutation noise, the dynamics.

use crate::control::MpcError;
use crate::lmpc::linearize::Discretization;
use crate::parameterize::InputParameterization;

/// How two (or more) parents make a child.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Crossover {
    /// Each input's knots from either of two parents with probability ½.
    #[default]
    Uniform,
    /// App. A: each input's knots from the best of `parents_per_child` consecutive parents.
    PerDof,
}

/// The norm of the distance to the goal that scales the mutation noise.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Norm {
    /// Σ |e_i|.
    L1,
    /// (Σ e_i²)^½ (the dissertation's choice).
    #[default]
    L2,
    /// max |e_i|.
    Inf,
}

/// Which dynamics the rollouts use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EvolutionDynamics {
    /// NEMPC: the model's nonlinear discrete step.
    Nonlinear,
    /// EMPC: the model linearized at the current state and last input, discretized so.
    Linearized(Discretization),
}

/// Settings of [`Evolution`](super::Evolution).
#[derive(Clone, Debug, PartialEq)]
pub struct EvolutionSettings {
    /// Individuals per generation.
    pub population: usize,
    /// Survivors per generation (the parents of the next).
    pub parents: usize,
    /// Generations per control step.
    pub generations: usize,
    /// Generations of a cold-started step (no parents yet: the first step and after a reset),
    /// where the whole plan is found from scratch (DDP's `cold_iterations`); at least
    /// `generations` are run.
    pub cold_generations: usize,
    /// Mutation scale per unit distance to the goal (relative to each input's half range).
    pub sigma: f64,
    /// Mutation scale added at the goal (relative to each input's half range).
    pub sigma_min: f64,
    /// Norm of the distance to the goal.
    pub norm: Norm,
    /// Probability that a knot is mutated.
    pub mutation_rate: f64,
    /// Crossover.
    pub crossover: Crossover,
    /// Parents per child for [`Crossover::PerDof`].
    pub parents_per_child: usize,
    /// Keep the parents unchanged in the next generation.
    pub elitism: bool,
    /// Shift the parents by one step when a new state arrives.
    pub shift: bool,
    /// A cold start also tries the last applied input held over the horizon (the "do nothing
    /// new" individual, as MPPI and DDP start from a held input), besides the uniform draws.
    pub hold_individual: bool,
    /// Seed of the random streams.
    pub seed: u64,
    /// The input parameterization (knots).
    pub parameterization: InputParameterization,
    /// NEMPC or EMPC.
    pub dynamics: EvolutionDynamics,
    /// NEMPC only: roll every individual out under time-varying feedback around the best
    /// parent, `u_k = clamp(ū_k + K_k (x_k − x̄_k))`, K from one iLQR backward pass along the
    /// best parent's trajectory (box-constrained, so no feedback on inputs at a bound). The
    /// best parent itself rolls out unchanged; perturbed children are held near its
    /// trajectory, which keeps their costs telling on unstable systems. Both engines (the GPU
    /// shader applies the gains in `f32`).
    pub feedback: bool,
    /// With `feedback`: this many individuals are the best parent moved along the iLQR step of
    /// the same backward pass, `U + α Φ⁺ k` for α = 1, ½, ¼, … (k projected onto the knots by
    /// least squares, clamped; under the feedback each is a trial of iLQR's line search). 0: none.
    pub ilqr_steps: usize,
}

impl Default for EvolutionSettings {
    fn default() -> Self {
        EvolutionSettings {
            population: 512,
            parents: 16,
            generations: 1,
            cold_generations: 1,
            sigma: 0.1,
            sigma_min: 0.02,
            norm: Norm::L2,
            mutation_rate: 1.0,
            crossover: Crossover::Uniform,
            parents_per_child: 3,
            elitism: true,
            shift: true,
            hold_individual: true,
            seed: 0,
            parameterization: InputParameterization::LinearKnots(3),
            dynamics: EvolutionDynamics::Nonlinear,
            feedback: false,
            ilqr_steps: 0,
        }
    }
}

impl EvolutionSettings {
    /// Checks the values.
    pub fn validate(&self) -> Result<(), MpcError> {
        let bad = |m: String| Err(MpcError::Setting(m));
        if self.population < 2 {
            return bad(format!("the population must be at least 2, not {}", self.population));
        }
        if self.parents == 0 || self.parents >= self.population {
            return bad(format!(
                "parents must be at least 1 and fewer than the population ({}), not {}",
                self.population, self.parents
            ));
        }
        if self.generations == 0 {
            return bad("generations must be at least 1".into());
        }
        for (name, v) in [("sigma", self.sigma), ("sigma_min", self.sigma_min)] {
            if !(v >= 0.0) || !v.is_finite() {
                return bad(format!("{name} must be finite and ≥ 0, not {v}"));
            }
        }
        if !(0.0..=1.0).contains(&self.mutation_rate) {
            return bad(format!("the mutation rate must be in [0, 1], not {}", self.mutation_rate));
        }
        if self.feedback && self.dynamics != EvolutionDynamics::Nonlinear {
            return bad("feedback rollouts are for NEMPC (nonlinear dynamics), not EMPC".into());
        }
        if self.ilqr_steps > 0 && !self.feedback {
            return bad("iLQR-step individuals need the feedback pass (set feedback)".into());
        }
        if self.crossover == Crossover::PerDof && (self.parents_per_child == 0 || self.parents_per_child > self.parents)
        {
            return bad(format!(
                "parents per child must be between 1 and the number of parents ({}), not {}",
                self.parents, self.parents_per_child
            ));
        }
        Ok(())
    }
}
