//! Typed errors of the runtime. Every failure says what happened and where,
//! with the numbers that show it; nothing returns NaN as an answer.

use thiserror::Error;

/// Every way a runtime computation can fail, with the numbers that show it.
/// Every `omega` field is a spin rate in rad/s; a scaled residual is
/// ‖D F‖∞ with D the inverse row ∞-norms of J, as in
/// [`crate::solve::Settings`].
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum Error {
    /// The KKT matrix J = ∂F/∂z is singular to working precision at an
    /// iterate that does not yet solve F = 0: a bifurcation point, a fold,
    /// or a model with a free rigid-body motion.
    ///
    /// LU with partial pivoting counts a pivot as zero when it is at most
    /// 64 · NZ · ε · `scale` (ε = 2.2 · 10⁻¹⁶); the same test gives
    /// [`Error::CriticalPoint`] at a point that solves F = 0.
    #[error("singular KKT matrix at Ω = {omega:?} rad/s: pivot {pivot:e} in column {index} (relative to the largest entry {scale:e})")]
    Singular {
        /// Spin rate, rad/s.
        omega: f64,
        /// Largest absolute entry left in column `index` at that elimination
        /// step, the best pivot there was.
        pivot: f64,
        /// Column of J (0-based index into z) whose pivot vanished.
        index: usize,
        /// What the pivot is judged against: the largest |J_ij|.
        scale: f64,
    },

    /// The point solves F = 0 but its KKT matrix is singular: a bifurcation
    /// point or a fold, where the equilibrium exists but has no sensitivities.
    #[error("Ω = {omega:?} rad/s is a critical point of this equilibrium: F = 0 holds (scaled residual {residual:e}) but the KKT matrix is singular (pivot {pivot:e} in column {index}, relative to {scale:e}), so it is a bifurcation or fold without sensitivities")]
    CriticalPoint {
        /// Spin rate, rad/s.
        omega: f64,
        /// Scaled residual ‖D F‖∞ at the point (D = inverse row ∞-norms of
        /// J), which met its tolerance.
        residual: f64,
        /// Largest absolute entry left in column `index`, the best pivot.
        pivot: f64,
        /// Column of J (0-based index into z) whose pivot vanished.
        index: usize,
        /// What the pivot is judged against: the larger of the largest
        /// |J_ij| and the largest magnitude of the terms summed into J's
        /// entries (so that entries that cancel to round-off count as zero).
        scale: f64,
    },

    /// The parameters violate a condition the model file implies (a mass
    /// or a length positive, a stiffness not negative).
    #[error("parameters outside the model's domain: {condition} does not hold (value {value:e})")]
    OutsideDomain {
        /// The condition, in words: "mass of body `pendulum2` > 0".
        condition: &'static str,
        /// Value of the guarded quantity at the given parameters, in its
        /// own unit (kg for a mass, m for a length, ...).
        value: f64,
    },

    /// The constraint Jacobian Φᶜ_q = ∂Φᶜ/∂q lost rank (a link straightening
    /// out): σ_min ≤ 10⁻⁶ σ_max, where a KKT pivot, which vanishes like
    /// σ_min², is zero to working precision.
    #[error("constraints lose rank at Ω = {omega:?} rad/s: smallest singular value of Φ_q is {smallest_singular_value:e} (largest {largest_singular_value:e})")]
    ConstraintRankLoss {
        /// Spin rate, rad/s.
        omega: f64,
        /// Smallest singular value σ_min of Φᶜ_q.
        smallest_singular_value: f64,
        /// Largest singular value σ_max of Φᶜ_q.
        largest_singular_value: f64,
    },

    /// Newton ran out of iterations ([`crate::solve::solve`]); the numbers
    /// are those of its convergence test. (The fixed-amplitude iteration of
    /// a branch switch reports its failure as [`Error::BranchLost`].)
    #[error("no convergence after {iterations} Newton iterations at Ω = {omega:?} rad/s: scaled residual {residual:e} (tolerance {tolerance:e}), Newton correction {correction:e} (tolerance {correction_tolerance:e})")]
    NoConvergence {
        /// Spin rate, rad/s.
        omega: f64,
        /// Iterations taken.
        iterations: usize,
        /// Scaled residual ‖D F‖∞ at the last iterate.
        residual: f64,
        /// The residual tolerance it had to meet: the setting times
        /// max(1, largest length coordinate in m).
        tolerance: f64,
        /// Size of the Newton correction at the last iterate (scaled, see
        /// [`crate::solve::Settings::correction_tolerance`]).
        correction: f64,
        /// The correction tolerance it had to meet.
        correction_tolerance: f64,
    },

    /// The line search could not reduce the residual: no equilibrium near the guess.
    #[error("line search failed at Ω = {omega:?} rad/s after {iterations} Newton iteration(s): the scaled residual is stuck at {residual:e}")]
    LineSearchFailed {
        /// Spin rate, rad/s.
        omega: f64,
        /// Newton iterations including the failed one.
        iterations: usize,
        /// Scaled residual ‖D F‖∞ (D frozen at the start) that no trial step
        /// α Δz, α halved up to `max_backtracks` times, reduced to
        /// (1 − 10⁻⁴ α) ‖D F‖∞.
        residual: f64,
    },

    /// A generated function, or a statistic computed from its values,
    /// gave a non-finite value (NaN or ±∞).
    #[error("non-finite {what} (entry {index}) at Ω = {omega:?} rad/s")]
    NonFinite {
        /// What was non-finite: "residual", "Jacobian", "Newton step", ...
        what: &'static str,
        /// The first non-finite entry: an index into z for vectors and
        /// statistics of one output, i · NZ + j for the Jacobian entry
        /// (i, j); 0 when the whole iterate of a branch switch is meant.
        index: usize,
        /// Spin rate, rad/s.
        omega: f64,
    },

    /// Too few Monte Carlo samples converged on the nominal branch for statistics.
    #[error("Monte Carlo has {valid} valid samples ({failed} failed, {branch_jumps} on another branch); first failure: {first_failure}")]
    MonteCarloFailed {
        /// Samples that converged on the nominal branch.
        valid: usize,
        /// Samples whose solve failed.
        failed: usize,
        /// Samples that converged on another branch (excluded).
        branch_jumps: usize,
        /// The first failure, as `sample N: message` (empty if none failed).
        first_failure: String,
    },

    /// The bordered system `[J, F_Ω; rᵀ]` of a continuation step or a
    /// branch switch is singular: the branch and the extra row r do not fix
    /// a step.
    #[error("singular bordered system at Ω = {omega:?} rad/s while {during}: the branch and its extra equation do not determine a step")]
    SingularBordered {
        /// Spin rate, rad/s.
        omega: f64,
        /// What was being computed, in words.
        during: &'static str,
    },

    /// A branch being followed was lost: the corrector fell onto another
    /// branch or could not continue it.
    #[error("branch lost at Ω = {omega:?} rad/s: {reason}")]
    BranchLost {
        /// Spin rate, rad/s, where the branch was lost.
        omega: f64,
        /// What happened, in words.
        reason: String,
    },

    /// A branch switch was asked for, but the traced branch passes no
    /// pitchfork or transcritical point in the range.
    #[error(
        "no pitchfork or transcritical point on the branch between {omega_min:?} and {omega_max:?} rad/s to switch at"
    )]
    NoBranchPoint {
        /// Lower end of the traced range, rad/s.
        omega_min: f64,
        /// Upper end of the traced range, rad/s.
        omega_max: f64,
    },

    /// A branch switch at a critical point through which no second branch
    /// passes (a fold or a singular configuration).
    #[error("the critical point at Ω = {omega:?} rad/s is a {kind}: no other branch passes through it")]
    NotABranchPoint {
        /// Spin rate of the critical point, rad/s.
        omega: f64,
        /// Its kind ("fold" or "singular configuration").
        kind: &'static str,
    },

    /// The branch emerging at a critical speed Ω_c lies on the other side
    /// of Ω_c from the requested speed: near Ω_c it follows
    /// Ω − Ω_c ≈ c ε², with ε the amplitude φᵀ(z − z_c) along the null
    /// vector φ, so it exists only where Ω − Ω_c has the sign of c.
    #[error("the branch emerging at Ω = {omega_c:?} rad/s exists on the other side: Ω − Ω_c ≈ {coefficient:e} ε², so not at {omega:?} rad/s")]
    NoEmergingBranch {
        /// The critical speed Ω_c, rad/s.
        omega_c: f64,
        /// The requested speed Ω, rad/s.
        omega: f64,
        /// The measured c of Ω − Ω_c ≈ c ε², in rad/s per unit of ε².
        coefficient: f64,
    },

    /// The linearized critical-speed problem K φ = Ω² G φ does not apply at
    /// the state (not an equilibrium at every Ω, not of that form, or
    /// unstable at rest).
    #[error("no linearized critical-speed problem at this state: {reason}")]
    NotARestState {
        /// Which condition failed, in words.
        reason: String,
    },

    /// The equilibrium found is unstable and descending along its unstable
    /// modes reached no stable one.
    #[error("the equilibrium at Ω = {omega:?} rad/s is unstable ({negative} negative modes) and descending along them reaches no stable equilibrium")]
    NoStableEquilibrium {
        /// Spin rate, rad/s.
        omega: f64,
        /// Negative eigenvalues of the constrained Hessian at the unstable state.
        negative: usize,
    },

    /// No equilibrium could be solved anywhere on the searched branch.
    #[error("no equilibrium found on the branch in [{omega_min:?}, {omega_max:?}] rad/s")]
    NoEquilibriumInRange {
        /// Lower end of the searched range, rad/s.
        omega_min: f64,
        /// Upper end of the searched range, rad/s (equal to `omega_min`
        /// when a single speed was tried).
        omega_max: f64,
    },

    /// A name that is not one of the model's parameters, coordinates or
    /// multipliers.
    #[error("model `{model}` has no {kind} `{name}`; expected one of {expected}")]
    UnknownName {
        /// The model's name.
        model: &'static str,
        /// What was looked up: "parameter" or "coordinate or multiplier".
        kind: &'static str,
        /// The name given.
        name: String,
        /// The names the model has, comma-separated.
        expected: String,
    },

    /// No design makes the sensitivity vanish ([`crate::design::place`]).
    #[error("no value of {adjust} makes the sensitivity vanish: {reason}; closest found: {closest:?} with |∂Y/∂B| = {sensitivity:e}")]
    NoPlacement {
        /// The adjusted parameters, comma-separated.
        adjust: String,
        /// The closest value of the (first) adjusted parameter found.
        closest: f64,
        /// |∂Y/∂B| there.
        sensitivity: f64,
        /// Why, in words.
        reason: String,
    },

    /// No tolerances meet the spec within the bounds ([`crate::design::allocate`]).
    #[error("the spec cannot be met: {reason}")]
    InfeasibleAllocation {
        /// Why, in words.
        reason: String,
    },

    /// A derived speed's derivative is not defined there (a double root, a
    /// repeated eigenvalue).
    #[error("no derivative: {reason}")]
    NoDerivative {
        /// Why, in words.
        reason: String,
    },

    /// No zero-sensitivity speed near the given one at these parameters.
    #[error("no zero-sensitivity speed near {omega:?} rad/s: {reason}")]
    NoZeroSpeedNear {
        /// The speed the search started from, rad/s.
        omega: f64,
        /// Why, in words.
        reason: String,
    },

    /// An argument was out of its domain (a NaN parameter, a negative tolerance, ...).
    #[error("invalid input: {0}")]
    InvalidInput(String),
}

/// `Result` with the runtime's [`Error`](enum@Error).
pub type Result<T> = std::result::Result<T, Error>;
