//! Typed errors of the runtime. Every failure says what happened and where,
//! with the numbers that show it; nothing returns NaN as an answer.

use crate::kinds::{BifurcationKind, StateClass};
use std::fmt;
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
    #[error("non-finite {what}{at} at Ω = {omega:?} rad/s")]
    NonFinite {
        /// What was non-finite: "residual", "Jacobian", "Newton step", ...
        what: &'static str,
        /// Where: the first non-finite entry, or the whole quantity.
        at: NonFiniteAt,
        /// Spin rate, rad/s.
        omega: f64,
    },

    /// Too few Monte Carlo samples converged on the nominal branch for statistics.
    #[error("Monte Carlo has {valid} valid samples ({failed} failed, {branch_jumps} on another branch){}", first_failure_text(.first_failure))]
    MonteCarloFailed {
        /// Samples that converged on the nominal branch.
        valid: usize,
        /// Samples whose solve failed.
        failed: usize,
        /// Samples that converged on another branch (excluded).
        branch_jumps: usize,
        /// The first failure: the sample's index and its error (None if no
        /// sample failed, only jumped).
        first_failure: Option<(usize, Box<Error>)>,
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
        /// What happened.
        reason: BranchLostReason,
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
        /// Its kind: a fold or a singular configuration.
        kind: BifurcationKind,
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
        /// Which condition failed.
        reason: NotRestReason,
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
    #[error("no value of {} makes the sensitivity vanish: {reason}; closest found: {} with |∂Y/∂B| = {sensitivity:e}", closest.iter().map(|c| c.0).collect::<Vec<_>>().join(", "), closest_text(.closest))]
    NoPlacement {
        /// The closest design found: each adjusted parameter, by name, with
        /// its value there.
        closest: Vec<(&'static str, f64)>,
        /// |∂Y/∂B| there.
        sensitivity: f64,
        /// Why.
        reason: PlacementFailure,
    },

    /// No tolerances meet the spec within the bounds ([`crate::design::allocate`]).
    #[error("the spec cannot be met: {reason}")]
    InfeasibleAllocation {
        /// Why.
        reason: Infeasibility,
    },

    /// A derived speed's derivative is not defined there (a double root, a
    /// repeated eigenvalue).
    #[error("no derivative: {reason}")]
    NoDerivative {
        /// Why.
        reason: NoDerivativeReason,
    },

    /// No modal analysis at this equilibrium.
    #[error("no vibration modes at Ω = {omega:?} rad/s: {reason}")]
    NoModes {
        /// The equilibrium's spin rate, rad/s.
        omega: f64,
        /// Why.
        reason: NoModesReason,
    },

    /// No zero-sensitivity speed near the given one at these parameters.
    #[error("no zero-sensitivity speed near {omega:?} rad/s: {reason}")]
    NoZeroSpeedNear {
        /// The speed the search started from, rad/s.
        omega: f64,
        /// Why.
        reason: ZeroSpeedFailure,
    },

    /// A quantity computed from valid inputs overflows f64: the inputs
    /// (specs, tolerances, costs) are far from the model's scale.
    #[error("{quantity}{} overflows f64: expected inputs of a physical size", .parameter.map_or(String::new(), |p| format!(" of `{p}`")))]
    Overflow {
        /// What overflowed, in words: "the tolerance", "the cost model".
        quantity: &'static str,
        /// The parameter it belongs to, if one.
        parameter: Option<&'static str>,
    },

    /// No design point (most probable defect) of a spec limit was found
    /// (the defect rates of `Study::defect_rate`).
    #[error("no design point of `{response}` at the limit {limit:e}: {reason}")]
    NoDesignPoint {
        /// The response's name.
        response: String,
        /// The spec limit.
        limit: f64,
        /// Why.
        reason: DesignPointFailure,
    },

    /// An argument was out of its domain (a NaN parameter, a negative tolerance, ...).
    #[error("invalid input: {0}")]
    InvalidInput(String),
}

/// `Result` with the runtime's [`Error`](enum@Error).
pub type Result<T> = std::result::Result<T, Error>;

/// Where a non-finite value was found ([`Error::NonFinite`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NonFiniteAt {
    /// The first non-finite entry of a vector (an index into z, or the
    /// output of a statistic).
    Entry(usize),
    /// The first non-finite entry (row, column) of a matrix.
    Matrix(usize, usize),
    /// The spin rate of an iterate in (z, Ω).
    Omega,
    /// The quantity as a whole (a scalar, or an iterate as one).
    Whole,
    /// A model output, by name (a formula undefined at the equilibrium,
    /// such as the square root of a radius at zero in a derivative).
    Output(&'static str),
}

impl fmt::Display for NonFiniteAt {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NonFiniteAt::Entry(i) => write!(f, " (entry {i})"),
            NonFiniteAt::Matrix(i, j) => write!(f, " (entry ({i}, {j}))"),
            NonFiniteAt::Omega => write!(f, " (its Ω)"),
            NonFiniteAt::Whole => Ok(()),
            NonFiniteAt::Output(name) => write!(f, " (output `{name}`)"),
        }
    }
}

/// Why a followed branch was lost ([`Error::BranchLost`]).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum BranchLostReason {
    /// The corrector from the branch point did not converge onto the other
    /// branch.
    SwitchDidNotConverge,
    /// The branch switch fell back onto the traced branch.
    FellBack,
    /// The fixed-amplitude iteration onto the emerging branch did not
    /// converge in `steps` steps.
    AmplitudeDiverged {
        /// Iterations taken.
        steps: usize,
        /// max |F| at the last iterate.
        residual: f64,
        /// Size of the last correction.
        last_step: f64,
    },
    /// Newton left the emerging branch: its amplitude φᵀ(z − z_c) is far
    /// from the one expected.
    LeftEmergingBranch {
        /// The amplitude reached.
        amplitude: f64,
        /// The amplitude expected.
        expected: f64,
    },
    /// The emerging branch could not be followed past this speed.
    NotFollowedPast,
    /// There are no speeds between the switch and the target.
    NoSpeedsToTarget,
    /// Continuation left the emerging branch before the target speed.
    LeftBeforeTarget,
}

impl fmt::Display for BranchLostReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BranchLostReason::SwitchDidNotConverge => {
                f.write_str("the corrector did not converge onto the other branch from the branch point")
            }
            BranchLostReason::FellBack => f.write_str("the branch switch fell back onto the traced branch"),
            BranchLostReason::AmplitudeDiverged { steps, residual, last_step } => write!(
                f,
                "the fixed-amplitude iteration onto the emerging branch did not converge in {steps} steps (max |F| {residual:e}, last step {last_step:e})"
            ),
            BranchLostReason::LeftEmergingBranch { amplitude, expected } => {
                write!(f, "Newton left the emerging branch (amplitude {amplitude:e}, expected about {expected:e})")
            }
            BranchLostReason::NotFollowedPast => f.write_str("the emerging branch could not be followed past this speed"),
            BranchLostReason::NoSpeedsToTarget => f.write_str("no speeds between the switch and the target"),
            BranchLostReason::LeftBeforeTarget => f.write_str("continuation left the emerging branch before this speed"),
        }
    }
}

/// Why the linearized critical-speed problem does not apply at a state
/// ([`Error::NotARestState`]).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum NotRestReason {
    /// The state is not an equilibrium at this speed, so not one at every
    /// speed.
    NotAnEquilibrium {
        /// The speed checked, rad/s.
        omega: f64,
        /// The residual of the equation that fails.
        residual: f64,
        /// That equation's index.
        equation: usize,
    },
    /// The KKT matrix at Ω = 0 is singular: the rest state's dependence on
    /// the parameters is not defined.
    SingularAtRest,
    /// The Jacobian has a term linear in Ω (a rate not proportional to Ω).
    LinearInOmega {
        /// The largest |∂J/∂Ω| at Ω = 0.
        value: f64,
    },
    /// The Jacobian is not of the form K − Ω² G at the state.
    NotQuadratic,
    /// The stiffness K is not positive definite: the state is unstable at
    /// rest.
    UnstableAtRest,
    /// The reduced stiffness K is singular.
    SingularStiffness,
}

impl fmt::Display for NotRestReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NotRestReason::NotAnEquilibrium { omega, residual, equation } => write!(
                f,
                "the state is not an equilibrium at Ω = {omega} rad/s (residual {residual:e} in equation {equation}); critical speeds need an Ω-independent equilibrium"
            ),
            NotRestReason::SingularAtRest => f.write_str(
                "the KKT matrix at Ω = 0 is singular, so the rest state's dependence on the parameters is not defined",
            ),
            NotRestReason::LinearInOmega { value } => write!(
                f,
                "the Jacobian at z0 has a term linear in Ω (∂J/∂Ω = {value:e} at Ω = 0): a rate is not proportional to Ω, so the critical speeds are not those of K φ = Ω² G φ"
            ),
            NotRestReason::NotQuadratic => f.write_str("the Jacobian is not of the form K − Ω² G at z0"),
            NotRestReason::UnstableAtRest => f.write_str(
                "the stiffness K at z0 is not positive definite: z0 is unstable at rest, so it has no critical speeds",
            ),
            NotRestReason::SingularStiffness => f.write_str("the reduced stiffness K is singular"),
        }
    }
}

/// Why no design makes the sensitivity vanish ([`Error::NoPlacement`]).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum PlacementFailure {
    /// ∂Y/∂B vanishes at the speed and ±10 % of it, and so does its
    /// derivative in the adjusted parameters: there is no zero to place.
    VanishesIdentically {
        /// The state the branch is made of.
        state: StateClass,
        /// The speed, rad/s.
        omega: f64,
    },
    /// The zero reached is where an adjusted parameter vanishes or changes
    /// sign: the trivial zero, not a design.
    TrivialZero {
        /// The parameter.
        parameter: &'static str,
        /// Its value there.
        value: f64,
    },
    /// The iteration heads for an adjusted parameter of zero: the trivial
    /// zero.
    HeadsForZero {
        /// The parameter.
        parameter: &'static str,
        /// Its value when the iteration stopped.
        value: f64,
    },
    /// The design found violates the model's parameter domain.
    OutsideDomain {
        /// The condition that does not hold.
        condition: &'static str,
        /// The guarded quantity's value there.
        value: f64,
    },
    /// ∂²Y/∂B∂P vanishes: the adjusted parameters do not act on the
    /// sensitivity.
    NoLeverage,
    /// The branch the design started on ends before ∂Y/∂B vanishes.
    BranchEnds {
        /// The state of the starting branch.
        state: StateClass,
        /// The (first) adjusted parameter.
        parameter: &'static str,
        /// Its value where the branch ends.
        value: f64,
        /// The state found beyond.
        beyond: StateClass,
    },
    /// No equilibrium near the design reached.
    NoEquilibriumNear {
        /// Iterations taken.
        iterations: usize,
    },
    /// Newton did not converge (a search range brackets the zero instead).
    NoConvergence {
        /// Iterations taken.
        iterations: usize,
    },
    /// No scan value of the range has an equilibrium.
    NoEquilibriumInScan {
        /// Scan values tried.
        values: usize,
        /// The range.
        range: (f64, f64),
    },
    /// The scan of the range found no usable zero of ∂Y/∂B.
    NoZeroInScan(Box<ScanFailure>),
}

/// What the scan of a placement's range found ([`PlacementFailure::NoZeroInScan`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ScanFailure {
    /// The adjusted parameter.
    pub parameter: &'static str,
    /// The range.
    pub range: (f64, f64),
    /// Brackets of a sign change that the refinement could not solve in.
    pub unrefined: Vec<(f64, f64)>,
    /// Whether the only zeros found are the trivial one or outside the
    /// model's domain.
    pub only_excluded: bool,
    /// The state of the starting branch.
    pub state: StateClass,
    /// Scan values on the branch.
    pub on_branch: usize,
    /// Scan values in all.
    pub values: usize,
    /// Solves that reached another kind of state.
    pub elsewhere: usize,
    /// Scan values without an equilibrium of this kind.
    pub unsolved: usize,
}

impl fmt::Display for PlacementFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlacementFailure::VanishesIdentically { state, omega } => write!(
                f,
                "∂Y/∂B vanishes identically on this branch ({state}): at Ω = {omega:?} rad/s and ±10 % of it, and so does its derivative in the adjusted parameters, so there is no zero to place"
            ),
            PlacementFailure::TrivialZero { parameter, value } => write!(
                f,
                "the zero reached is at {parameter} = {value:?}, where the parameter vanishes or changes sign: a trivial zero, not a design (bracket the real one with a search range that excludes it)"
            ),
            PlacementFailure::HeadsForZero { parameter, value } => write!(
                f,
                "the design heads for {parameter} = {value:?}, where the parameter vanishes: a trivial zero, not a design (bracket the real one with a range that excludes it)"
            ),
            PlacementFailure::OutsideDomain { condition, value } => {
                write!(f, "the design found violates the model's domain: {condition} does not hold (value {value:?})")
            }
            PlacementFailure::NoLeverage => {
                f.write_str("∂²Y/∂B∂P vanishes: the adjusted parameters do not act on the sensitivity there")
            }
            PlacementFailure::BranchEnds { state, parameter, value, beyond } => write!(
                f,
                "the branch the design started on ({state}) ends near {parameter} = {value:?} before ∂Y/∂B vanishes: beyond it the equilibrium is another state ({beyond})"
            ),
            PlacementFailure::NoEquilibriumNear { iterations } => {
                write!(f, "no equilibrium near the design reached after {iterations} iterations")
            }
            PlacementFailure::NoConvergence { iterations } => {
                write!(f, "Newton did not converge in {iterations} iterations (a search range brackets the zero)")
            }
            PlacementFailure::NoEquilibriumInScan { values, range: (lo, hi) } => {
                write!(f, "no equilibrium at any of the {values} scan values in [{lo:?}, {hi:?}]")
            }
            PlacementFailure::NoZeroInScan(scan) => {
                let ScanFailure {
                    parameter,
                    range: (lo, hi),
                    unrefined,
                    only_excluded,
                    state,
                    on_branch,
                    values,
                    elsewhere,
                    unsolved,
                } = &**scan;
                if !unrefined.is_empty() {
                    let list: Vec<String> = unrefined.iter().map(|(x, y)| format!("[{x:?}, {y:?}]")).collect();
                    write!(f, "∂Y/∂B changes sign in {} but the refinement could not solve there", list.join(", "))?;
                } else if *only_excluded {
                    write!(
                        f,
                        "the only zeros in [{lo:?}, {hi:?}] are at {parameter} = 0 (trivial) or outside the model's domain"
                    )?;
                } else {
                    write!(f, "∂Y/∂B keeps its sign over [{lo:?}, {hi:?}]")?;
                }
                write!(f, " on the branch the design started on ({state}) ({on_branch} of {values} scan values on it")?;
                if *elsewhere > 0 {
                    write!(f, "; {elsewhere} solves reached another kind of state, which is not this branch")?;
                }
                if *unsolved > 0 {
                    f.write_str(
                        "; the others have no equilibrium of this kind near their neighbours', so a zero may lie between",
                    )?;
                }
                f.write_str(")")
            }
        }
    }
}

/// Which measure of the output's spread an allocation bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpreadMeasure {
    /// The first-order σ (statistical or root-sum-square allocation).
    Sigma,
    /// The worst-case deviation Σ |∂Y/∂b_i| T_i.
    WorstCase,
}

/// Why no tolerances meet the spec ([`Error::InfeasibleAllocation`]).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Infeasibility {
    /// The spec is below the output's resolution at its value (64 ε |Y|).
    BelowResolution {
        /// The spec half-width.
        spec: f64,
        /// 64 ε |Y|.
        resolution: f64,
    },
    /// A lower bound is above the largest half-width inside the model's
    /// parameter domain.
    LowerBoundOutsideDomain {
        /// The parameter.
        parameter: &'static str,
        /// Its lower bound.
        lower: f64,
        /// The largest half-width inside the domain.
        largest: f64,
    },
    /// The tolerances held already use up the spec.
    HeldExceed {
        /// The held (toleranced, not allocated) parameters.
        held: Vec<&'static str>,
        /// The measure bounded.
        measure: SpreadMeasure,
        /// Its value from the held tolerances.
        value: f64,
        /// What the spec allows.
        allowed: f64,
    },
    /// Even at the lower bounds the spread is above what the spec leaves.
    LowerBoundsExceed {
        /// The measure bounded.
        measure: SpreadMeasure,
        /// Its value at the lower bounds.
        value: f64,
        /// What the spec leaves the allocated parameters.
        allowed: f64,
    },
    /// The search for the multiplier did not meet the target (costs of very
    /// different scales or exponents).
    MultiplierSearchFailed {
        /// The measure reached.
        reached: f64,
        /// The target.
        target: f64,
    },
    /// The second-order σ stays above the allowed one even with a
    /// first-order target 10⁹ times smaller.
    SecondOrderAbove {
        /// The allowed σ.
        allowed: f64,
    },
    /// The tolerances that meet the spec reach beyond the second-order
    /// expansion: only a Monte Carlo describes the spread there.
    BeyondExpansion {
        /// The spec half-width.
        spec: f64,
        /// The expansion's higher terms relative to the first-order σ.
        nonlinearity: f64,
    },
}

impl fmt::Display for Infeasibility {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Infeasibility::BelowResolution { spec, resolution } => write!(
                f,
                "the spec ±{spec:e} is below the resolution of the output at its value ({resolution:.2e} = 64 ε |Y|): a spread that small cannot be told from round-off, expected a larger spec"
            ),
            Infeasibility::LowerBoundOutsideDomain { parameter, lower, largest } => write!(
                f,
                "the lower bound {lower} of `{parameter}` is above {largest:.4e}, the largest half-width inside the model's parameter domain"
            ),
            Infeasibility::HeldExceed { held, measure, value, allowed } => write!(
                f,
                "the tolerances held ({}) already give {} {value:.4e}, at or above the {allowed:.4e} the spec allows",
                held.join(", "),
                match measure {
                    SpreadMeasure::WorstCase => "a worst-case deviation of",
                    SpreadMeasure::Sigma => "σ =",
                }
            ),
            Infeasibility::LowerBoundsExceed { measure, value, allowed } => write!(
                f,
                "even at the lower bounds the {} is {value:.4e}, above the {allowed:.4e} the spec leaves them",
                match measure {
                    SpreadMeasure::WorstCase => "worst-case deviation",
                    SpreadMeasure::Sigma => "first-order σ",
                }
            ),
            Infeasibility::MultiplierSearchFailed { reached, target } => write!(
                f,
                "the multiplier search did not meet the target (measure {reached:.4e} against {target:.4e}): costs of very different scales or exponents"
            ),
            Infeasibility::SecondOrderAbove { allowed } => write!(
                f,
                "the second-order σ stays above the allowed {allowed:e} even with the first-order target 10⁹ times smaller"
            ),
            Infeasibility::BeyondExpansion { spec, nonlinearity } => write!(
                f,
                "the tolerances that meet ±{spec:e} reach beyond the second-order expansion (its terms are {nonlinearity:.3e} times the first-order σ): only a Monte Carlo describes the spread there; expected a tighter spec or upper bounds on the tolerances"
            ),
        }
    }
}

/// Why a derived speed, or a dual-number sensitivity, has no derivative
/// ([`Error::NoDerivative`]).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum NoDerivativeReason {
    /// ∂²Y/∂B∂Ω vanishes at the zero-sensitivity speed: a double zero,
    /// whose position is not differentiable.
    DoubleZero {
        /// ∂²Y/∂B∂Ω there.
        slope: f64,
        /// The speed, rad/s.
        omega: f64,
    },
    /// vᵀ ∂J/∂Ω v vanishes at the critical speed: the eigenvalue does not
    /// cross zero there.
    NoCrossing {
        /// vᵀ ∂J/∂Ω v.
        slope: f64,
        /// The speed, rad/s.
        omega: f64,
    },
    /// vᵀ ∂F/∂Ω vanishes: a pitchfork or transcritical point, not a fold.
    NotAFold {
        /// The speed, rad/s.
        omega: f64,
    },
    /// J is not singular at the speed: not a critical speed of this state.
    NotSingular {
        /// The speed, rad/s.
        omega: f64,
        /// The smallest |eigenvalue|.
        smallest: f64,
        /// What it is judged against.
        scale: f64,
    },
    /// J has a repeated zero eigenvalue (two critical speeds coincide).
    RepeatedZero {
        /// The speed, rad/s.
        omega: f64,
    },
    /// The eigenvalue nearest zero does not change with Ω.
    FlatEigenvalue {
        /// The speed, rad/s.
        omega: f64,
        /// vᵀ ∂J/∂Ω v.
        slope: f64,
    },
    /// Newton on the critical eigenvalue did not settle.
    EigenvalueUnsettled {
        /// The speed it started from, rad/s.
        omega: f64,
    },
    /// The frequency is repeated (two modes with the same eigenvalue, as in
    /// a symmetric mechanism): its derivative is not defined mode by mode.
    RepeatedFrequency {
        /// The speed, rad/s.
        omega: f64,
        /// The repeated frequency, rad/s.
        frequency: f64,
    },
    /// The dual-number Newton iteration of a sensitivity did not settle.
    DualUnsettled {
        /// Iterations taken.
        iterations: usize,
        /// The last change.
        change: f64,
        /// What it is judged against.
        scale: f64,
    },
}

impl fmt::Display for NoDerivativeReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NoDerivativeReason::DoubleZero { slope, omega } => write!(
                f,
                "∂²Y/∂B∂Ω = {slope:e} vanishes at Ω₀ = {omega:?} rad/s: a double zero, whose position is not differentiable"
            ),
            NoDerivativeReason::NoCrossing { slope, omega } => {
                write!(f, "vᵀ ∂J/∂Ω v = {slope:e} at Ω = {omega:?} rad/s: the eigenvalue does not cross zero there")
            }
            NoDerivativeReason::NotAFold { omega } => {
                write!(f, "vᵀ ∂F/∂Ω vanishes at Ω = {omega:?} rad/s: a pitchfork or transcritical point, not a fold")
            }
            NoDerivativeReason::NotSingular { omega, smallest, scale } => write!(
                f,
                "J is not singular at Ω = {omega:?} rad/s (smallest eigenvalue {smallest:e} of {scale:e}): not a critical speed of this state"
            ),
            NoDerivativeReason::RepeatedZero { omega } => write!(
                f,
                "J has a repeated zero eigenvalue at Ω = {omega:?} rad/s (two critical speeds coincide): their derivatives are not defined one by one"
            ),
            NoDerivativeReason::FlatEigenvalue { omega, slope } => write!(
                f,
                "the eigenvalue nearest zero does not change with Ω at {omega} rad/s (vᵀ ∂J/∂Ω v = {slope:e})"
            ),
            NoDerivativeReason::RepeatedFrequency { omega, frequency } => write!(
                f,
                "the frequency {frequency:?} rad/s is repeated at Ω = {omega:?} rad/s (two modes share it): its derivative is not defined mode by mode"
            ),
            NoDerivativeReason::EigenvalueUnsettled { omega } => {
                write!(f, "Newton on the critical eigenvalue did not settle near {omega:?} rad/s")
            }
            NoDerivativeReason::DualUnsettled { iterations, change, scale } => write!(
                f,
                "the dual-number Newton iteration did not settle in {iterations} iterations (last change {change:e} of {scale:e})"
            ),
        }
    }
}

/// Why no zero-sensitivity speed was found near a speed
/// ([`Error::NoZeroSpeedNear`]).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum ZeroSpeedFailure {
    /// ∂²Y/∂B∂Ω vanishes at an iterate: no Newton step.
    NoStep {
        /// ∂²Y/∂B∂Ω there.
        slope: f64,
        /// The iterate, rad/s.
        omega: f64,
    },
    /// Newton in Ω did not settle.
    Unsettled {
        /// Iterations taken.
        iterations: usize,
        /// The last iterate, rad/s.
        last: f64,
    },
}

impl fmt::Display for ZeroSpeedFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ZeroSpeedFailure::NoStep { slope, omega } => {
                write!(f, "∂²Y/∂B∂Ω = {slope:e} at {omega} rad/s: no Newton step")
            }
            ZeroSpeedFailure::Unsettled { iterations, last } => {
                write!(f, "Newton in Ω did not settle in {iterations} iterations (last at {last} rad/s)")
            }
        }
    }
}

/// `; first failure: sample N: message`, or nothing.
fn first_failure_text(first: &Option<(usize, Box<Error>)>) -> String {
    first.as_ref().map_or(String::new(), |(s, e)| format!("; first failure: sample {s}: {e}"))
}

/// `0.39` for one adjusted parameter, `a = 0.39, b = 2` for several.
fn closest_text(closest: &[(&'static str, f64)]) -> String {
    match closest {
        [(_, one)] => format!("{one:?}"),
        _ => closest.iter().map(|(n, v)| format!("{n} = {v:?}")).collect::<Vec<_>>().join(", "),
    }
}

/// Why an equilibrium has no modal analysis ([`Error::NoModes`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NoModesReason {
    /// The generator did not write the model's kinetic terms (more than 40
    /// free coordinates, or kinetic terms larger than its `tape_above`).
    NotGenerated,
    /// The mass matrix, the gyroscopic matrix or an eigenvalue is not
    /// finite there.
    NonFinite,
    /// No direction on the constraint manifold carries mass.
    Massless,
    /// A massless direction is coupled gyroscopically to the others, so it
    /// cannot be condensed statically.
    MasslessGyroscopic,
    /// A massless direction has no positive stiffness (its static
    /// condensation divides by zero, or it runs away at once).
    MasslessUnstiff,
    /// The eigenvalue refinement did not settle (a defective eigenvalue).
    Unsettled {
        /// The eigenvalue's imaginary part, rad/s.
        frequency: f64,
    },
}

impl fmt::Display for NoModesReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NoModesReason::NotGenerated => write!(f, "the model's kinetic terms were not generated (more than 40 free coordinates, or larger than its tape_above)"),
            NoModesReason::NonFinite => write!(f, "the mass or gyroscopic matrix, or an eigenvalue, is not finite (a speed or parameters far outside f64's range for the squares involved)"),
            NoModesReason::Massless => write!(f, "no direction on the constraint manifold carries mass"),
            NoModesReason::MasslessGyroscopic => write!(f, "a massless direction is coupled gyroscopically to the others and cannot be condensed"),
            NoModesReason::MasslessUnstiff => write!(f, "a massless direction has no positive stiffness: without mass it is undetermined, or runs away at once"),
            NoModesReason::Unsettled { frequency } if frequency.is_nan() => write!(f, "the eigenvalue iteration did not settle"),
            NoModesReason::Unsettled { frequency } => write!(f, "the refinement of the eigenvalue near {frequency:?} rad/s did not settle (a defective eigenvalue)"),
        }
    }
}

/// Why no design point was found.
#[derive(Debug, Clone, PartialEq)]
pub enum DesignPointFailure {
    /// The iteration did not settle: the last |g| (relative to |g(0)|) and
    /// the distance of u from the gradient's line.
    NoConvergence {
        /// Iterations made.
        iterations: usize,
        /// |g(u)| / |g(0)| at the last iterate.
        residual: f64,
        /// |u − (u·n)n| / max(1, |u|), n = ∇g/|∇g|.
        misalignment: f64,
    },
    /// ∇g vanished (or is not finite) at an iterate: the limit state does
    /// not depend on the inputs there.
    FlatLimitState {
        /// |u| at that iterate.
        at: f64,
    },
    /// The search passed |u| = 37.5 (`stats::reliability::MAX_BETA`): the limit lies farther from
    /// the nominal design than any probability a double holds (Φ(−37.5) ≈
    /// 5·10⁻³⁰⁸), or is not reached at all.
    BeyondReach {
        /// |u| of the iterate.
        at: f64,
        /// Whether the nominal design (u = 0) is itself a defect: then the
        /// rate is 1 to within 5·10⁻³⁰⁸, else 0.
        origin_defective: bool,
    },
    /// The equilibrium left the nominal branch on the way to the limit (a
    /// fold or bifurcation lies between the nominal design and the defect).
    LeftBranch {
        /// |u| where it did.
        at: f64,
    },
    /// The limit state could not be evaluated at an iterate.
    Evaluation {
        /// |u| at that iterate.
        at: f64,
        /// The evaluation's error.
        error: String,
    },
}

impl std::fmt::Display for DesignPointFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DesignPointFailure::NoConvergence { iterations, residual, misalignment } => write!(
                f,
                "no convergence after {iterations} iterations (|g|/|g(0)| = {residual:e}, misalignment {misalignment:e})"
            ),
            DesignPointFailure::FlatLimitState { at } => {
                write!(f, "the limit state's gradient vanishes at |u| = {at:.4}: the response does not depend on the toleranced parameters there")
            }
            DesignPointFailure::BeyondReach { at, origin_defective: false } => write!(
                f,
                "the search passed |u| = {at:.1} standard deviations: the limit is farther than any defect rate a double holds (Φ(−37.5) ≈ 5e-308), or is not reached at all"
            ),
            DesignPointFailure::BeyondReach { at, origin_defective: true } => write!(
                f,
                "the nominal design is a defect and the search passed |u| = {at:.1} standard deviations without reaching the limit: practically every part is a defect"
            ),
            DesignPointFailure::LeftBranch { at } => write!(
                f,
                "the equilibrium left the nominal branch at |u| = {at:.3} (a fold or bifurcation lies between the nominal design and the defect)"
            ),
            DesignPointFailure::Evaluation { at, error } => write!(f, "at |u| = {at:.4}: {error}"),
        }
    }
}
