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

    /// The bordered system [[J, F_Ω], [rᵀ]] of a continuation step or a
    /// branch switch is singular: the branch and the extra row do not fix a
    /// step.
    #[error("singular bordered system at Ω = {omega:?} rad/s while {during}: the branch and its extra equation do not determine a step")]
    SingularBordered { omega: f64, during: &'static str },

    /// A branch being followed was lost: the corrector fell onto another
    /// branch or could not continue it.
    #[error("branch lost at Ω = {omega:?} rad/s: {reason}")]
    BranchLost { omega: f64, reason: String },

    /// A branch switch was asked for, but the traced branch passes no
    /// pitchfork or transcritical point in the range.
    #[error(
        "no pitchfork or transcritical point on the branch between {omega_min:?} and {omega_max:?} rad/s to switch at"
    )]
    NoBranchPoint { omega_min: f64, omega_max: f64 },

    /// A branch switch at a critical point through which no second branch
    /// passes (a fold or a singular configuration).
    #[error("the critical point at Ω = {omega:?} rad/s is a {kind}: no other branch passes through it")]
    NotABranchPoint { omega: f64, kind: &'static str },

    /// The branch emerging at a critical speed Ω_c lies on the other side
    /// of Ω_c from the requested speed (Ω − Ω_c ≈ c ε² with the sign of c).
    #[error("the branch emerging at Ω = {omega_c:?} rad/s exists on the other side: Ω − Ω_c ≈ {coefficient:e} ε², so not at {omega:?} rad/s")]
    NoEmergingBranch { omega_c: f64, omega: f64, coefficient: f64 },

    /// The linearized critical-speed problem K φ = Ω² G φ does not apply at
    /// the state (not an equilibrium at every Ω, not of that form, or
    /// unstable at rest).
    #[error("no linearized critical-speed problem at this state: {reason}")]
    NotARestState { reason: String },

    /// No equilibrium could be solved anywhere on the searched branch.
    #[error("no equilibrium found on the branch in [{omega_min:?}, {omega_max:?}] rad/s")]
    NoEquilibriumInRange { omega_min: f64, omega_max: f64 },

    /// A name that is not one of the model's parameters, coordinates or
    /// multipliers.
    #[error("model `{model}` has no {kind} `{name}`; expected one of {expected}")]
    UnknownName { model: &'static str, kind: &'static str, name: String, expected: String },

    /// An argument was out of its domain (a NaN parameter, a negative tolerance, ...).
    #[error("invalid input: {0}")]
    InvalidInput(String),
}

pub type Result<T> = std::result::Result<T, Error>;
