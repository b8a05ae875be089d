//! Typed errors of the runtime. Every failure says what happened and where,
//! with the numbers that show it; nothing returns NaN as an answer.

use thiserror::Error;

#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum Error {
    /// The KKT matrix is singular to working precision: a bifurcation point,
    /// a fold, or a model with a free rigid-body motion.
    #[error("singular KKT matrix at Ω = {omega:?} rad/s: pivot {pivot:e} in column {index} (relative to the largest entry {scale:e})")]
    Singular { omega: f64, pivot: f64, index: usize, scale: f64 },

    /// The point solves F = 0 but its KKT matrix is singular: a bifurcation
    /// point or a fold, where the equilibrium exists but has no sensitivities.
    #[error("Ω = {omega:?} rad/s is a critical point of this equilibrium: F = 0 holds (scaled residual {residual:e}) but the KKT matrix is singular (pivot {pivot:e} in column {index}, relative to {scale:e}), so it is a bifurcation or fold without sensitivities")]
    CriticalPoint { omega: f64, residual: f64, pivot: f64, index: usize, scale: f64 },

    /// The parameters violate a condition the model file implies (a mass
    /// or a length positive, a stiffness not negative).
    #[error("parameters outside the model's domain: {condition} does not hold (value {value:e})")]
    OutsideDomain { condition: &'static str, value: f64 },

    /// The constraint Jacobian Φᶜ_q lost rank (a link straightening out).
    #[error("constraints lose rank at Ω = {omega:?} rad/s: smallest singular value of Φ_q is {smallest_singular_value:e} (largest {largest_singular_value:e})")]
    ConstraintRankLoss { omega: f64, smallest_singular_value: f64, largest_singular_value: f64 },

    /// Newton ran out of iterations.
    #[error("no convergence after {iterations} Newton iterations at Ω = {omega:?} rad/s: scaled residual {residual:e} (tolerance {tolerance:e}), Newton correction {correction:e} (tolerance {correction_tolerance:e})")]
    NoConvergence {
        omega: f64,
        iterations: usize,
        residual: f64,
        tolerance: f64,
        /// Size of the Newton correction at the last iterate (scaled, see
        /// [`crate::solve::Settings::correction_tolerance`]).
        correction: f64,
        correction_tolerance: f64,
    },

    /// The line search could not reduce the residual: no equilibrium near the guess.
    #[error("line search failed at Ω = {omega:?} rad/s after {iterations} iterations: scaled residual stuck at {residual:e}; no equilibrium near the initial guess")]
    LineSearchFailed { omega: f64, iterations: usize, residual: f64 },

    /// A generated function returned a non-finite value.
    #[error("non-finite {what} (entry {index}) at Ω = {omega:?} rad/s")]
    NonFinite { what: &'static str, index: usize, omega: f64 },

    /// Too few Monte Carlo samples converged on the nominal branch for statistics.
    #[error("Monte Carlo has {valid} valid samples ({failed} failed, {branch_jumps} on another branch); first failure: {first_failure}")]
    MonteCarloFailed { valid: usize, failed: usize, branch_jumps: usize, first_failure: String },

    /// An argument was out of its domain (a NaN parameter, a negative tolerance, ...).
    #[error("invalid input: {0}")]
    InvalidInput(String),
}

pub type Result<T> = std::result::Result<T, Error>;
