//! Pseudo-arclength continuation of an equilibrium branch in Ω.
//!
//! The branch is traced in x = (z, Ω) with the tangent t (from
//! [J F_Ω] t = 0, oriented like the previous one), predictor x + Δs t and a
//! Newton corrector on the bordered system
//!
//! ```text
//! F(z, Ω) = 0,   tᵀ (x − x_pred) = 0,   Jacobian [[J, F_Ω], [t_zᵀ, t_Ω]]
//! ```
//!
//! which stays regular at folds, where natural continuation in Ω breaks
//! down. Every step is accepted only if it stays on the branch it left:
//!
//! - the corrector converges within half a step of the predictor, and the
//!   tangent turns by less than [`ContinuationSettings::max_turn`];
//! - the count of negative eigenvalues of the constrained Hessian changes by
//!   at most one, so that two critical points crossed in the same direction
//!   are never stepped over together (one eigenvalue crossing down while
//!   another crosses up within one step would go unseen; the step limit
//!   `ds_max` and, for `critical`, the linearized problem guard against it);
//! - every grid value the step crosses is solved directly (Newton, from the
//!   chord) and the solution lies near the chord.
//!
//! A step that fails a test is retried at half the length. Every event the
//! trace passes is located and reported with its Ω, whatever the direction:
//! a sign change of det J (a branch point, or a fold), a reversal of the
//! tangent's Ω component (a turning point: a fold, or a pitchfork passed
//! along its non-trivial branch, where det J keeps its sign), and a loss of
//! rank of Φᶜ_q (a singular configuration, where the trace ends). See
//! [`super::bifurcation`] for location and classification.

use super::arclength::{correct, split, tangent, vec_of};
use super::bifurcation::{classify, locate, locate_turn, refine_branch_point, Bifurcation, BifurcationKind};
use crate::error::{Error, Result};
use crate::model::Model;
use crate::solve::{check_inputs, solve, Settings, Stability};
use crate::stats::propagate::first_order_sigma;
use crate::stats::Tolerances;
use nalgebra::DVector;
use std::fmt;

/// Most grid points a sweep may request (the range divided by the step).
pub const MAX_GRID_POINTS: usize = 100_000;

/// Settings of a continuation trace. Arclength is measured in x = (z, Ω),
/// in the units of z (rad, m, N) and rad/s together.
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct ContinuationSettings<const NP: usize> {
    /// Ω range to stay in, rad/s; the trace stops where it leaves it.
    pub omega_min: f64,
    /// Upper end of the Ω range, rad/s.
    pub omega_max: f64,
    /// Report exact points at Ω = grid_start + k · grid_step (k any
    /// integer) inside the range.
    pub grid_step: Option<f64>,
    /// Origin of the grid (default `omega_min`; a sweep sets its start).
    pub grid_start: Option<f64>,
    /// Initial arclength step (default 1/50 of the Ω range).
    pub ds: f64,
    /// Smallest arclength step: a step that fails at this length ends the
    /// trace (default 10⁻⁹ of the Ω range).
    pub ds_min: f64,
    /// Largest arclength step (default 1/20 of the Ω range).
    pub ds_max: f64,
    /// Largest number of arclength steps (accepted or retried).
    pub max_steps: usize,
    /// Largest angle between the tangents at the two ends of a step, rad
    /// (default 0.35, 20°).
    pub max_turn: f64,
    /// End the trace where the branch turns back at a pitchfork (default
    /// true): beyond it lies the branch's mirror image, not a new one.
    pub stop_at_symmetric_turn: bool,
    /// Newton settings of the grid-point solves.
    pub newton: Settings,
    /// If given, first-order σ of every entry of z at every reported point.
    pub tolerances: Option<Tolerances<NP>>,
    /// The direction [`continuation`] leaves its start in (default
    /// increasing Ω).
    pub direction: Direction,
    /// If given, each step is also at most this fraction of max(|Ω|, 10⁻³
    /// rad/s) at its start: geometric steps in Ω, for ranges spanning
    /// decades, where steps sized by the whole range would jump over
    /// everything near the low end (default None).
    pub relative_step: Option<f64>,
}

/// Which way along Ω a continuation leaves its start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Direction {
    /// Towards larger Ω.
    #[default]
    Increasing,
    /// Towards smaller Ω.
    Decreasing,
}

impl<const NP: usize> ContinuationSettings<NP> {
    /// Settings for the range [`omega_min`, `omega_max`] (rad/s) with the
    /// defaults of each field: no grid, steps scaled to the range's width
    /// (1 rad/s if it is empty or not finite), at most 100 000 steps,
    /// increasing Ω first.
    pub fn new(omega_min: f64, omega_max: f64) -> Self {
        let span = (omega_max - omega_min).abs();
        let span = if span.is_finite() && span > 0.0 { span } else { 1.0 };
        ContinuationSettings {
            omega_min,
            omega_max,
            grid_step: None,
            grid_start: None,
            ds: span / 50.0,
            ds_min: span * 1e-9,
            ds_max: span / 20.0,
            max_steps: 100_000,
            max_turn: 0.35,
            stop_at_symmetric_turn: true,
            newton: Settings::default(),
            tolerances: None,
            direction: Direction::Increasing,
            relative_step: None,
        }
    }

    /// Leave the start towards smaller Ω.
    pub fn decreasing(mut self) -> Self {
        self.direction = Direction::Decreasing;
        self
    }

    /// Exact points at Ω = grid_start + k · `step` (rad/s).
    pub fn grid(mut self, step: f64) -> Self {
        self.grid_step = Some(step);
        self
    }

    /// Number of grid values in the range, if a grid is set (a value within
    /// 1e-9 steps of an end counts as inside).
    pub fn grid_points(&self) -> Option<f64> {
        // (Each end divided first: the width of ±1e308 overflows.)
        self.grid_step.map(|s| (self.omega_max / s - self.omega_min / s + 1e-9).floor() + 1.0)
    }

    /// The grid's origin.
    fn origin(&self) -> f64 {
        self.grid_start.unwrap_or(self.omega_min)
    }

    pub(crate) fn validate(&self) -> Result<()> {
        if let Some(r) = self.relative_step {
            if !(r > 0.0 && r.is_finite()) {
                return Err(Error::InvalidInput(format!("relative step {r} must be positive and finite")));
            }
        }
        let ok = self.omega_min.is_finite() && self.omega_max.is_finite() && self.omega_min < self.omega_max;
        if !ok {
            return Err(Error::InvalidInput(format!(
                "Ω range [{}, {}] is empty or not finite",
                self.omega_min, self.omega_max
            )));
        }
        if let Some(s) = self.grid_step {
            if !(s > 0.0 && s.is_finite()) {
                return Err(Error::InvalidInput(format!("grid step {s} must be positive and finite")));
            }
            let n = self.grid_points().unwrap_or(0.0);
            if !(n <= MAX_GRID_POINTS as f64) {
                return Err(Error::InvalidInput(format!(
                    "grid step {s:e} gives {} points in [{:?}, {:?}], expected at most {MAX_GRID_POINTS}",
                    if n < 1e15 { format!("{n:.0}") } else { format!("{n:.3e}") },
                    self.omega_min,
                    self.omega_max
                )));
            }
        }
        let positive = |x: f64| x > 0.0 && x.is_finite();
        if !(positive(self.ds) && positive(self.ds_min) && positive(self.ds_max) && self.ds_max >= self.ds_min) {
            return Err(Error::InvalidInput("arclength steps must be positive with ds_min ≤ ds_max".into()));
        }
        if !(self.max_turn > 0.0 && self.max_turn < std::f64::consts::FRAC_PI_2) {
            return Err(Error::InvalidInput(format!("max_turn {} must be in (0, π/2)", self.max_turn)));
        }
        if self.max_steps == 0 || self.max_steps > 10_000_000 {
            return Err(Error::InvalidInput(format!("max_steps {}: expected 1 to 10 000 000", self.max_steps)));
        }
        Ok(())
    }
}

/// One point of a branch.
#[derive(Debug, Clone, PartialEq)]
pub struct BranchPoint<const NZ: usize> {
    /// Spin rate Ω, rad/s.
    pub omega: f64,
    /// z = [q; λ] at that Ω.
    pub z: [f64; NZ],
    /// The stability verdict there.
    pub stability: Stability,
    /// Number of negative eigenvalues of the constrained Hessian.
    pub negative_modes: usize,
    /// Sign of det J (±1; 0 where J is singular to working precision).
    pub det_sign: f64,
    /// First-order σ of every entry of z, if tolerances were given.
    pub sigma: Option<[f64; NZ]>,
    /// True for the points on the requested Ω grid.
    pub on_grid: bool,
    /// The names of z, for reading the point by name.
    info: crate::model::ModelInfo,
}

impl<const NZ: usize> BranchPoint<NZ> {
    /// The value of a coordinate or multiplier by name (`"theta"`,
    /// `"lambda_link"`), or [`Error::UnknownName`].
    pub fn value(&self, name: &str) -> Result<f64> {
        Ok(self.z[self.info.z_index(name)?])
    }

    /// The first-order σ of a coordinate or multiplier by name (None if the
    /// trace computed no σ), or [`Error::UnknownName`].
    pub fn sigma_of(&self, name: &str) -> Result<Option<f64>> {
        let i = self.info.z_index(name)?;
        Ok(self.sigma.map(|s| s[i]))
    }
}

/// Why a trace ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StopReason {
    /// The branch left the Ω range (at this Ω, just outside it).
    LeftRange {
        /// Ω of the first point outside the range, rad/s.
        omega: f64,
    },
    /// The branch turns back at a pitchfork: continuing would trace its
    /// mirror image (see [`ContinuationSettings::stop_at_symmetric_turn`]).
    TurnedAtPitchfork {
        /// Ω of the pitchfork, rad/s.
        omega: f64,
    },
    /// Φᶜ_q loses rank: the mechanism reaches a singular configuration.
    SingularConfiguration {
        /// Ω where the constraints lose rank, or of the last accepted point
        /// when no step of the smallest length got closer, rad/s.
        omega: f64,
    },
    /// The corrector or a continuity test failed even with the smallest step.
    StepFailed {
        /// Ω of the last accepted point, rad/s.
        omega: f64,
    },
    /// The step limit was reached.
    MaxSteps {
        /// Steps taken, accepted or retried.
        steps: usize,
        /// Ω of the last accepted point, rad/s.
        omega: f64,
    },
}

impl fmt::Display for StopReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // Speeds to 7 significant digits: where a trace stopped, not a
        // located event (the events carry their own accuracy).
        let w = |x: f64| {
            if x == 0.0 || !x.is_finite() {
                return format!("{x}");
            }
            if !(1e-4..1e7).contains(&x.abs()) {
                return format!("{x:.6e}");
            }
            let digits = (6 - (x.abs().log10().floor() as i32).clamp(-300, 300)).clamp(0, 12) as usize;
            format!("{x:.digits$}")
        };
        match self {
            StopReason::LeftRange { omega } => write!(f, "left the Ω range at {} rad/s", w(*omega)),
            StopReason::TurnedAtPitchfork { omega } => write!(f, "the branch turns back at the pitchfork at Ω = {} rad/s (beyond it lies its mirror image; another branch continues there)", w(*omega)),
            StopReason::SingularConfiguration { omega } => {
                write!(f, "the constraints lose rank at Ω = {} rad/s (a singular configuration)", w(*omega))
            }
            StopReason::StepFailed { omega } => {
                write!(f, "the branch could not be followed past Ω = {} rad/s with the smallest step", w(*omega))
            }
            StopReason::MaxSteps { steps, omega } => write!(f, "stopped after {steps} steps at Ω = {} rad/s", w(*omega)),
        }
    }
}

/// A traced branch: points in the order of the trace, the critical points
/// passed on the way, and why the trace ended.
#[derive(Debug, Clone)]
pub struct Branch<const NZ: usize> {
    /// Every accepted point inside the Ω range (grid points among them),
    /// in trace order.
    pub points: Vec<BranchPoint<NZ>>,
    /// The critical points passed, located and classified, in trace order.
    pub bifurcations: Vec<Bifurcation<NZ>>,
    /// For each bifurcation, the number of `points` traced before it.
    pub event_index: Vec<usize>,
    /// Why the trace ended.
    pub stop: StopReason,
    /// Grid values that could not be solved to the Newton tolerances (for
    /// instance a grid value exactly at a critical point), with the reason.
    pub skipped_grid: Vec<(f64, GridSkip)>,
}

/// Why a grid value of a trace has no point.
#[derive(Debug, Clone, PartialEq)]
pub enum GridSkip {
    /// The solve at this speed failed.
    Failed(Error),
    /// The solve at this speed lands off the traced branch even with the
    /// smallest step.
    OffBranch,
    /// Between a branch point and the start of the other branch's trace,
    /// the solve at this speed lands off the branch.
    OffBranchAfterSwitch,
}

impl fmt::Display for GridSkip {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            GridSkip::Failed(e) => e.fmt(f),
            GridSkip::OffBranch => {
                f.write_str("the solve at this speed lands off the traced branch even with the smallest step")
            }
            GridSkip::OffBranchAfterSwitch => f.write_str(
                "between the branch point and the start of the other branch's trace, the solve lands off the branch",
            ),
        }
    }
}

impl<const NZ: usize> Branch<NZ> {
    /// The grid points only, in trace order.
    pub fn grid(&self) -> impl Iterator<Item = &BranchPoint<NZ>> {
        self.points.iter().filter(|p| p.on_grid)
    }
}

/// Whether Φᶜ_q has (numerically) lost rank at (z, Ω).
fn constraints_lost_rank<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    w: f64,
) -> bool {
    !(constraint_rank_ratio(m, z, b, w) > 1e-6)
}

/// σ_min/σ_max of Φᶜ_q at (z, Ω) (1 without constraints).
fn constraint_rank_ratio<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    w: f64,
) -> f64 {
    let mut j = [[0.0; NZ]; NZ];
    m.jacobian(z, b, w, &mut j);
    crate::solve::constraint_singular_values(&j, M::NQ).map_or(1.0, |(lo, hi)| if hi > 0.0 { lo / hi } else { 0.0 })
}

/// A branch point at (z, Ω) with its stability and det J sign, and the
/// first-order σ of every entry of z under the covariance `cov`, if given.
pub(crate) fn point<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    b: &[f64; NP],
    z: [f64; NZ],
    w: f64,
    cov: Option<&[[f64; NP]; NP]>,
    on_grid: bool,
) -> BranchPoint<NZ> {
    let mut j = [[0.0; NZ]; NZ];
    m.jacobian(&z, b, w, &mut j);
    // The verdict from the KKT matrix's inertia (one LDLᵀ) where it is
    // clearly nonsingular, else from the constrained Hessian's eigenvalues.
    let (verdict, negative_modes) = crate::solve::stability_fast_verdict(&j, M::NQ).unwrap_or_else(|| {
        let report = crate::solve::stability_report(&j, M::NQ);
        let n = report.eigenvalues.iter().filter(|&&e| e < 0.0).count();
        (report.verdict, n)
    });
    let lu = crate::linalg::Lu::factor(&j);
    let det_sign = lu.as_ref().map_or(0.0, |l| l.determinant_sign());
    let sigma = match (cov, &lu) {
        (Some(c), Ok(lu)) => {
            let mut fb = [[0.0; NP]; NZ];
            m.d_params(&z, b, w, &mut fb);
            let mut dz = [[0.0; NP]; NZ];
            for k in 0..NP {
                let col = lu.solve(&std::array::from_fn(|i| -fb[i][k]));
                for i in 0..NZ {
                    dz[i][k] = col[i];
                }
            }
            Some(first_order_sigma(&dz, c))
        }
        _ => None,
    };
    BranchPoint { omega: w, z, stability: verdict, negative_modes, det_sign, sigma, on_grid, info: M::INFO }
}

/// Traces the branch through the equilibrium near `z0` at Ω = `omega0`,
/// leaving in the settings' [`Direction`] of Ω, until it leaves the range.
pub fn continuation<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    z0: &[f64; NZ],
    b: &[f64; NP],
    omega0: f64,
    settings: &ContinuationSettings<NP>,
) -> Result<Branch<NZ>> {
    let mut dir = DVector::zeros(NZ + 1);
    dir[NZ] = match settings.direction {
        Direction::Increasing => 1.0,
        Direction::Decreasing => -1.0,
    };
    trace_from(model, z0, b, omega0, &dir, settings)
}

/// What one trial step found.
enum Step<const NZ: usize> {
    /// Shrink the step and try again (a continuity test failed).
    Retry,
    Accept {
        x: DVector<f64>,
        t: DVector<f64>,
        point: BranchPoint<NZ>,
        its: usize,
    },
}

/// One trial step of length `ds` from (x, t), with the continuity tests.
fn trial<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    b: &[f64; NP],
    x: &DVector<f64>,
    t: &DVector<f64>,
    last: &BranchPoint<NZ>,
    ds: f64,
    settings: &ContinuationSettings<NP>,
) -> Step<NZ> {
    let x_pred = x + t * ds;
    let Some((x_new, its)) = correct(model, b, &x_pred, t) else { return Step::Retry };
    if (&x_new - &x_pred).norm() > 0.5 * ds {
        return Step::Retry;
    }
    let (z_new, w_new) = split::<NZ>(&x_new);
    let Some(t_new) = tangent(model, &z_new, b, w_new, t) else { return Step::Retry };
    if t.dot(&t_new) < settings.max_turn.cos() || (&x_new - x).dot(t) <= 0.0 {
        return Step::Retry;
    }
    let p = point(model, b, z_new, w_new, None, false);
    if p.negative_modes.abs_diff(last.negative_modes) >= 2 {
        return Step::Retry;
    }
    Step::Accept { x: x_new, t: t_new, point: p, its }
}

/// Traces the branch through the equilibrium near (`z0`, `omega0`), leaving
/// in the direction `orient` in (z, Ω), NZ + 1 entries (for a branch
/// switch: the direction of the emerging branch, away from the bifurcation).
pub fn trace<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    z0: &[f64; NZ],
    b: &[f64; NP],
    omega0: f64,
    orient: &[f64],
    settings: &ContinuationSettings<NP>,
) -> Result<Branch<NZ>> {
    trace_from(model, z0, b, omega0, &DVector::from_column_slice(orient), settings)
}

/// Traces the branch through the equilibrium near (`z0`, `omega0`), leaving
/// in the direction of `orient` in (z, Ω) (for a branch switch: the
/// direction of the emerging branch, away from the bifurcation).
pub(crate) fn trace_from<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    z0: &[f64; NZ],
    b: &[f64; NP],
    omega0: f64,
    orient: &DVector<f64>,
    settings: &ContinuationSettings<NP>,
) -> Result<Branch<NZ>> {
    settings.validate()?;
    if let Some(t) = &settings.tolerances {
        t.validate(&M::INFO.param_names())?;
    }
    check_inputs(z0, b, omega0)?;
    if orient.len() != NZ + 1 || !orient.iter().all(|v| v.is_finite()) || orient.norm() == 0.0 {
        return Err(Error::InvalidInput(format!(
            "the trace direction must be a non-zero vector of {} entries",
            NZ + 1
        )));
    }
    let eq = solve(model, z0, b, omega0, &settings.newton)?;
    let on_grid0 = settings.grid_step.is_some_and(|s| {
        let k = ((omega0 - settings.origin()) / s).round();
        (settings.origin() + k * s - omega0).abs() <= 1e-9 * s
    });
    // The covariance once, for σ at the reported points.
    let cov = settings.tolerances.as_ref().map(|t| t.covariance());
    let cov = cov.as_deref();
    let first = point(model, b, eq.z, omega0, cov, on_grid0);
    let branch = Branch {
        points: vec![first],
        bifurcations: Vec::new(),
        event_index: Vec::new(),
        stop: StopReason::MaxSteps { steps: 0, omega: omega0 },
        skipped_grid: Vec::new(),
    };
    // A range narrower than the corrector resolves (it converges to 1e-13
    // relative, so steps of about 1e-12 of the state's size cannot be
    // told from its error): over it the branch is a graph over Ω and no
    // event can be located.
    let span = settings.omega_max - settings.omega_min;
    let size = eq.z.iter().fold(1.0_f64, |m, v| m.max(v.abs())).max(omega0.abs());
    if span < 1e-8 * size {
        return Ok(narrow_range(model, &eq.z, b, omega0, orient[NZ] >= 0.0, settings, cov, branch));
    }
    let Some(t) = tangent(model, &eq.z, b, omega0, orient) else {
        return Err(Error::SingularBordered { omega: omega0, during: "computing the tangent at the start" });
    };
    let mut tracer = Tracer::new(model, b, settings, cov, branch, vec_of(&eq.z, omega0), t);
    while tracer.step() {}
    let mut branch = tracer.branch;
    clip_to_range(&mut branch, settings);
    Ok(branch)
}

/// The trace over a range too narrow to step in: the grid values on the
/// side the trace leaves towards, each solved directly from the previous
/// one.
#[allow(clippy::too_many_arguments)]
fn narrow_range<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    z0: &[f64; NZ],
    b: &[f64; NP],
    omega0: f64,
    forward: bool,
    settings: &ContinuationSettings<NP>,
    cov: Option<&[[f64; NP]; NP]>,
    mut branch: Branch<NZ>,
) -> Branch<NZ> {
    if let Some(step) = settings.grid_step {
        let origin = settings.origin();
        let kmin = ((settings.omega_min - origin) / step - 1e-9).ceil() as i64;
        let kmax = ((settings.omega_max - origin) / step + 1e-9).floor() as i64;
        let mut ks: Vec<i64> = (kmin..=kmax).collect();
        if !forward {
            ks.reverse();
        }
        let mut z = *z0;
        for k in ks {
            let w = origin + k as f64 * step;
            if (w - omega0) * if forward { 1.0 } else { -1.0 } <= 1e-9 * step {
                continue;
            }
            match solve(model, &z, b, w, &settings.newton) {
                Ok(e) => {
                    z = e.z;
                    branch.points.push(point(model, b, e.z, w, cov, true));
                }
                Err(e) => branch.skipped_grid.push((w, GridSkip::Failed(e))),
            }
        }
    }
    let end = if forward { settings.omega_max } else { settings.omega_min };
    branch.stop = StopReason::LeftRange { omega: end };
    branch
}

/// Drops the points past the range (and the events there, such as a turn
/// outside it): they are not part of the result.
fn clip_to_range<const NZ: usize, const NP: usize>(branch: &mut Branch<NZ>, settings: &ContinuationSettings<NP>) {
    let inside = |w: f64| w >= settings.omega_min - 1e-12 && w <= settings.omega_max + 1e-12;
    let mut kept = Vec::with_capacity(branch.points.len());
    let mut removed_before = vec![0usize; branch.points.len() + 1];
    for (i, p) in branch.points.drain(..).enumerate() {
        removed_before[i + 1] = removed_before[i] + usize::from(!inside(p.omega));
        if inside(p.omega) {
            kept.push(p);
        }
    }
    branch.points = kept;
    let events: Vec<(Bifurcation<NZ>, usize)> = branch
        .bifurcations
        .drain(..)
        .zip(branch.event_index.drain(..))
        .filter(|(e, _)| inside(e.omega))
        .map(|(e, i)| (e, i - removed_before[i]))
        .collect();
    for (e, i) in events {
        branch.bifurcations.push(e);
        branch.event_index.push(i);
    }
}

/// The state of a pseudo-arclength trace between steps: the branch so far,
/// the current point x = (z, Ω) and tangent t, the step length, and the
/// last point with a regular J (the anchor of det J sign changes).
struct Tracer<'a, M: Model<NZ, NP>, const NZ: usize, const NP: usize> {
    model: &'a M,
    b: &'a [f64; NP],
    settings: &'a ContinuationSettings<NP>,
    cov: Option<&'a [[f64; NP]; NP]>,
    branch: Branch<NZ>,
    x: DVector<f64>,
    t: DVector<f64>,
    /// The last accepted point.
    last: BranchPoint<NZ>,
    /// The last accepted point with a regular J and its det sign: a point
    /// where J is singular to working precision compares with nothing, so
    /// the anchor skips it.
    anchor: (DVector<f64>, f64),
    ds: f64,
    steps: usize,
    /// The step as a fraction of |Ω|, for ranges that contain Ω = 0 or span
    /// decades.
    relative: Option<f64>,
    /// Width of the range, rad/s.
    span: f64,
}

/// An accepted step: the new point, its tangent, the point as reported and
/// the corrector's iterations.
struct Accepted<const NZ: usize> {
    x: DVector<f64>,
    t: DVector<f64>,
    point: BranchPoint<NZ>,
    its: usize,
}

impl<'a, M: Model<NZ, NP>, const NZ: usize, const NP: usize> Tracer<'a, M, NZ, NP> {
    fn new(
        model: &'a M,
        b: &'a [f64; NP],
        settings: &'a ContinuationSettings<NP>,
        cov: Option<&'a [[f64; NP]; NP]>,
        branch: Branch<NZ>,
        x: DVector<f64>,
        t: DVector<f64>,
    ) -> Self {
        let span = settings.omega_max - settings.omega_min;
        // A range that contains Ω = 0 or spans more than two decades is
        // traced in steps of at most a quarter of |Ω| (10⁻³ rad/s near
        // zero), unless the settings give their own fraction: steps sized by
        // the whole range would step over the events near the low end (the
        // critical speeds of a pendulum at a few rad/s in a range to 10⁴
        // rad/s), and pairs of them in one step go unseen.
        let wide = settings.omega_min <= 0.0 && settings.omega_max >= 0.0
            || span >= 100.0 * settings.omega_min.abs().min(settings.omega_max.abs());
        let relative = settings.relative_step.or(wide.then_some(0.25));
        let last = branch.points[0].clone();
        let anchor = (x.clone(), last.det_sign);
        let ds = settings.ds.min(settings.ds_max);
        Tracer { model, b, settings, cov, branch, x, t, last, anchor, ds, steps: 0, relative, span }
    }

    /// The smallest step here, and the step limited by the relative step and
    /// the end of the range.
    fn limit_step(&mut self, w: f64) -> f64 {
        let s = self.settings;
        // With relative steps the smallest step is relative too: the
        // range's ds_min would forbid the small steps a wide range needs
        // near Ω = 0.
        let ds_min = match self.relative {
            Some(_) => s.ds_min.min(1e-9 * w.abs().max(1e-3)),
            None => s.ds_min,
        };
        if let Some(r) = self.relative {
            self.ds = self.ds.min((r * w.abs().max(1e-3)).max(ds_min));
        }
        // No step far past the end of the range: a last step that overshoots
        // by a twentieth of the range may cross events beyond it that cancel
        // those inside (an eigenvalue crossing up inside, another down
        // outside: the det J sign and the count of negative modes unchanged).
        let to_end = if self.t[NZ] > 0.0 { s.omega_max - w } else { w - s.omega_min };
        if self.t[NZ].abs() > 1e-12 && to_end > 0.0 {
            let reach = (1.02 * to_end + 1e-9 * self.span.max(1e-300)) / self.t[NZ].abs();
            if reach < self.ds {
                self.ds = reach.max(ds_min);
            }
        }
        ds_min
    }

    /// Ends the trace with `stop`; false, for `step` to return.
    fn stop(&mut self, stop: StopReason) -> bool {
        self.branch.stop = stop;
        false
    }

    /// One step of the trace: true to go on, false when it has ended (its
    /// stop reason set).
    fn step(&mut self) -> bool {
        let (model, b, settings) = (self.model, self.b, self.settings);
        let (_, w) = split::<NZ>(&self.x);
        if self.steps >= settings.max_steps {
            return self.stop(StopReason::MaxSteps { steps: self.steps, omega: w });
        }
        self.steps += 1;
        let ds_min = self.limit_step(w);
        let new = match trial(model, b, &self.x, &self.t, &self.last, self.ds, settings) {
            Step::Accept { x, t, point, its } => Accepted { x, t, point, its },
            Step::Retry if self.ds > ds_min => {
                self.ds = (self.ds * 0.5).max(ds_min);
                return true;
            }
            Step::Retry => {
                // No step of even the smallest length stays on the branch:
                // a singular configuration ahead if the constraints are
                // already close to losing rank here.
                let singular = constraint_rank_ratio(model, &split::<NZ>(&self.x).0, b, w) < 1e-3;
                return self.stop(if singular {
                    StopReason::SingularConfiguration { omega: w }
                } else {
                    StopReason::StepFailed { omega: w }
                });
            }
        };
        let mut new = new;
        if let Some(c) = self.cov {
            new.point = point(model, b, new.point.z, new.point.omega, Some(c), false);
        }
        let (mut event, turn_at) = self.event_between(&new);
        // An event where the constraints nearly lose rank (σ_min/σ_max of
        // Φᶜ_q below 1e-3: a linkage straightening out or folding) is a
        // singular configuration, not a bifurcation: the branch ends there.
        let singular_at =
            event.as_ref().filter(|e| constraint_rank_ratio(model, &e.z, b, e.omega) < 1e-3).map(|e| e.omega);
        if let Some((w, e)) = singular_at.and_then(|w| event.take().map(|e| (w, e))) {
            // Keep the grid values before the singular point only.
            let xc = turn_at.clone().unwrap_or_else(|| vec_of(&e.z, e.omega));
            match grid_points(model, b, &self.x, &xc, settings, self.cov, &mut self.branch.skipped_grid) {
                Ok(g) => self.branch.points.extend(g),
                Err(values) => off_branch(values, &mut self.branch.skipped_grid),
            }
            self.branch.event_index.push(self.branch.points.len());
            self.branch.bifurcations.push(e.with_kind(BifurcationKind::SingularConfiguration));
            return self.stop(StopReason::SingularConfiguration { omega: w });
        }
        // A branch that turns back at a pitchfork ends there: beyond it
        // lies its mirror image.
        let stop_here = settings.stop_at_symmetric_turn
            && turn_at.is_some()
            && event.as_ref().is_some_and(|e| e.kind != BifurcationKind::Fold);
        if !self.record_grid_and_event(&new, event, turn_at.as_ref(), stop_here, ds_min) {
            return true;
        }
        let (z_new, w_new) = split::<NZ>(&new.x);
        if stop_here {
            let w = self.branch.bifurcations.last().map_or(w_new, |b| b.omega);
            return self.stop(StopReason::TurnedAtPitchfork { omega: w });
        }
        if constraints_lost_rank(model, &z_new, b, w_new) {
            self.branch.points.push(new.point);
            self.branch.event_index.push(self.branch.points.len());
            let e = classify(model, &z_new, b, w_new).with_kind(BifurcationKind::SingularConfiguration);
            self.branch.bifurcations.push(e);
            return self.stop(StopReason::SingularConfiguration { omega: w_new });
        }
        self.advance(new, ds_min);
        if w_new > settings.omega_max || w_new < settings.omega_min {
            return self.stop(StopReason::LeftRange { omega: w_new });
        }
        true
    }

    /// The critical point between the current point and `new`, located and
    /// classified, and the turning point of the branch in Ω if it turned.
    /// A turning point where det J changes sign is a fold; one where it
    /// keeps its sign is a pitchfork passed along the branch born there (the
    /// critical eigenvalue touches zero without crossing). A sign change
    /// without a turn is a branch point crossed transversally.
    fn event_between(&self, new: &Accepted<NZ>) -> (Option<Bifurcation<NZ>>, Option<DVector<f64>>) {
        let (model, b, settings) = (self.model, self.b, self.settings);
        let turned = self.t[NZ] * new.t[NZ] < 0.0;
        let det_known = new.point.det_sign != 0.0 && self.anchor.1 != 0.0;
        let det_changed = det_known && new.point.det_sign != self.anchor.1;
        if turned {
            let Some((bif, xc)) = locate_turn(model, b, &self.x, &self.t, &new.x, &new.t) else {
                return (None, None);
            };
            let event = if !det_known {
                // Without a det J sign on both sides, the null vectors decide.
                bif
            } else if det_changed {
                bif.with_kind(BifurcationKind::Fold)
            } else {
                let precise = refine_branch_point(model, b, &bif, &(&new.x - &self.x), &settings.newton)
                    .filter(|p| p.omega_error <= bif.omega_error);
                precise.unwrap_or(bif).with_kind(BifurcationKind::Pitchfork)
            };
            return (Some(event), Some(xc));
        }
        if !det_changed {
            return (None, None);
        }
        let (za, wa) = split::<NZ>(&self.anchor.0);
        let (z_new, w_new) = split::<NZ>(&new.x);
        let event = locate(model, b, (&za, wa), (&z_new, w_new), &settings.newton).map(|e| {
            let kind =
                if e.quadratic_indicator > 1e-6 { BifurcationKind::Transcritical } else { BifurcationKind::Pitchfork };
            e.with_kind(kind)
        });
        (event, None)
    }

    /// Solves the grid values the step crosses (each directly, checked
    /// against the chord) and records them with the event in Ω order; false
    /// (with the step halved) when a grid value lands off the branch and the
    /// step can still shrink.
    fn record_grid_and_event(
        &mut self,
        new: &Accepted<NZ>,
        event: Option<Bifurcation<NZ>>,
        turn_at: Option<&DVector<f64>>,
        stop_here: bool,
        ds_min: f64,
    ) -> bool {
        let pieces: Vec<(DVector<f64>, DVector<f64>)> = match turn_at {
            Some(xc) if stop_here => vec![(self.x.clone(), xc.clone())],
            Some(xc) => vec![(self.x.clone(), xc.clone()), (xc.clone(), new.x.clone())],
            None => vec![(self.x.clone(), new.x.clone())],
        };
        let mut grid: Vec<BranchPoint<NZ>> = Vec::new();
        let mut off: Vec<f64> = Vec::new();
        let mut before_event = 0;
        for (i, (a, c)) in pieces.iter().enumerate() {
            match grid_points(self.model, self.b, a, c, self.settings, self.cov, &mut self.branch.skipped_grid) {
                Ok(g) => grid.extend(g),
                Err(values) => off.extend(values),
            }
            if i == 0 {
                before_event = grid.len();
            }
        }
        if !off.is_empty() {
            if self.ds > ds_min {
                self.ds = (self.ds * 0.5).max(ds_min);
                return false;
            }
            off_branch(off, &mut self.branch.skipped_grid);
        }
        if turn_at.is_none() {
            // A det J change inside a monotone segment: the grid values
            // before the event's Ω come first.
            before_event = match &event {
                Some(e) => {
                    let forward = new.x[NZ] > self.x[NZ];
                    grid.iter().filter(|p| if forward { p.omega < e.omega } else { p.omega > e.omega }).count()
                }
                None => grid.len(),
            };
        }
        let after: Vec<BranchPoint<NZ>> = grid.split_off(before_event);
        self.branch.points.extend(grid);
        if let Some(e) = event {
            self.branch.event_index.push(self.branch.points.len());
            self.branch.bifurcations.push(e);
        }
        self.branch.points.extend(after);
        true
    }

    /// Moves to the accepted point `new` and adapts the step to the
    /// corrector's iterations.
    fn advance(&mut self, new: Accepted<NZ>, ds_min: f64) {
        if new.point.det_sign != 0.0 {
            self.anchor = (new.x.clone(), new.point.det_sign);
        }
        self.branch.points.push(new.point.clone());
        self.last = new.point;
        self.x = new.x;
        self.t = new.t;
        self.ds = if new.its <= 3 {
            (self.ds * 1.5).min(self.settings.ds_max)
        } else if new.its >= 7 {
            (self.ds * 0.5).max(ds_min)
        } else {
            self.ds
        };
    }
}

/// The grid values strictly after `a` and up to `c` in Ω (a segment that is
/// monotone in Ω), each solved by Newton from the chord. None if a solution
/// lies far from the chord (the segment is too long to tell which branch it
/// is on); a grid value whose solve fails is recorded in `skipped`.
pub(crate) fn grid_points<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    b: &[f64; NP],
    a: &DVector<f64>,
    c: &DVector<f64>,
    settings: &ContinuationSettings<NP>,
    cov: Option<&[[f64; NP]; NP]>,
    skipped: &mut Vec<(f64, GridSkip)>,
) -> std::result::Result<Vec<BranchPoint<NZ>>, Vec<f64>> {
    let Some(step) = settings.grid_step else { return Ok(Vec::new()) };
    let (za, wa) = split::<NZ>(a);
    let (zc, wc) = split::<NZ>(c);
    if wc == wa {
        return Ok(Vec::new());
    }
    // The grid values in (wa, wc] along the segment, with a tolerance of
    // 1e-9 steps that is the same for the segment's end and the next
    // segment's start, so no value is lost or counted twice.
    let eps = 1e-9 * step;
    let dir = (wc - wa).signum();
    let len = (wc - wa).abs();
    let origin = settings.origin();
    let (lo, hi) = (wa.min(wc), wa.max(wc));
    // Within the range's grid values only (at most MAX_GRID_POINTS of them).
    let kmin = ((settings.omega_min - origin) / step - 1e-9).ceil();
    let kmax = ((settings.omega_max - origin) / step + 1e-9).floor();
    let k0 = (((lo - origin) / step).floor() - 1.0).max(kmin) as i64;
    let k1 = (((hi - origin) / step).ceil() + 1.0).min(kmax) as i64;
    let mut ks: Vec<i64> = (k0..=k1)
        .filter(|&k| {
            let w = origin + k as f64 * step;
            let p = (w - wa) * dir;
            p > eps && p <= len + eps && w >= settings.omega_min - eps && w <= settings.omega_max + eps
        })
        .collect();
    if dir < 0.0 {
        ks.reverse();
    }
    let chord = (c - a).amax();
    let mut out = Vec::new();
    let values: Vec<f64> = ks
        .iter()
        .map(|&k| {
            let w = origin + k as f64 * step;
            // The range's ends exactly, not origin + k·step's rounding of them.
            [settings.omega_min, settings.omega_max].into_iter().find(|e| (w - e).abs() <= eps).unwrap_or(w)
        })
        .collect();
    for &wg in &values {
        let s = (wg - wa) / (wc - wa);
        let guess: [f64; NZ] = std::array::from_fn(|i| za[i] + s * (zc[i] - za[i]));
        match solve(model, &guess, b, wg, &settings.newton) {
            Ok(e) => {
                let off = (0..NZ).fold(0.0_f64, |m, i| m.max((e.z[i] - guess[i]).abs()));
                if off > 0.25 * chord + 1e-9 * (1.0 + a.amax()) {
                    return Err(values);
                }
                out.push(point(model, b, e.z, wg, cov, true));
            }
            Err(e) => skipped.push((wg, GridSkip::Failed(e))),
        }
    }
    Ok(out)
}

/// Records grid values that could not be placed on the branch.
fn off_branch(values: Vec<f64>, skipped: &mut Vec<(f64, GridSkip)>) {
    skipped.extend(values.into_iter().map(|w| (w, GridSkip::OffBranch)));
}
