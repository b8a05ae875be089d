//! A sweep over Ω as a user asks for it: from one speed to another on the
//! branch through a guess, with the grid points in sweep order, every event
//! passed, and optionally a switch onto the other branch at the first branch
//! point (pitchfork or transcritical), so that a sweep can leave a trivial
//! branch for the one born at a critical speed, or, sweeping down a branch
//! that ends at a pitchfork, continue on the branch that carries on.

use super::arclength::vec_of;
use super::bifurcation::{other_branch, Bifurcation, BifurcationKind};
use super::continuation::{grid_points, trace_from, BranchPoint, ContinuationSettings, GridSkip, StopReason};
use crate::error::{Error, NonFiniteAt, Result};
use crate::model::{Model, ModelInfo, Response};
use crate::sensitivity::sensitivities_to;
use crate::solve::{solve, Settings};
use crate::stats::monte_carlo::{McResult, McSettings};
use crate::stats::propagate::first_order_sigma;
use crate::stats::Tolerances;
use nalgebra::DVector;

/// What [`crate::Study::sweep`] computes besides the branch.
#[derive(Debug, Clone, PartialEq, Default)]
#[non_exhaustive]
pub struct SweepOptions {
    /// Report exact points at Ω = start + k · step (default: 20 intervals
    /// of the range when None).
    pub grid_step: Option<f64>,
    /// Leave the branch at the first pitchfork or transcritical point for
    /// the other branch through it (an error if there is none).
    pub switch_branch: bool,
    /// First-order σ of every entry of z at every grid point, under the
    /// study's tolerances.
    pub sigma: bool,
    /// A Monte Carlo at every grid point, under the study's tolerances.
    pub monte_carlo: Option<McSettings>,
}

impl SweepOptions {
    /// Grid points every `step` rad/s from the start.
    pub fn grid(step: f64) -> Self {
        SweepOptions { grid_step: Some(step), ..SweepOptions::default() }
    }

    /// Switch onto the other branch at the first branch point.
    pub fn switch_branch(mut self) -> Self {
        self.switch_branch = true;
        self
    }

    /// First-order σ along the branch.
    pub fn with_sigma(mut self) -> Self {
        self.sigma = true;
        self
    }

    /// A Monte Carlo with these settings at every grid point.
    pub fn with_monte_carlo(mut self, mc: McSettings) -> Self {
        self.monte_carlo = Some(mc);
        self
    }
}

/// The result of [`sweep`].
#[derive(Debug, Clone)]
pub struct Sweep<const NZ: usize> {
    /// Grid points in the order the sweep met them.
    pub points: Vec<BranchPoint<NZ>>,
    /// Critical points passed, in the same order.
    pub bifurcations: Vec<Bifurcation<NZ>>,
    /// The branch point where the sweep switched branches, if it did.
    pub switched_at: Option<Bifurcation<NZ>>,
    /// Why the (last traced) branch ended.
    pub stop: StopReason,
    /// Grid values that could not be solved, with the reason.
    pub skipped_grid: Vec<(f64, GridSkip)>,
    /// With [`SweepOptions::monte_carlo`], one result per grid point, in
    /// the order of `points` (empty otherwise).
    pub monte_carlo: Vec<Result<McResult>>,
    /// Each grid point's outputs (the model file's `outputs:`), in the
    /// order of `points`; None where an output is not finite. Filled by
    /// [`crate::Study::sweep`] ([`fill_outputs`]); empty for a model
    /// without outputs.
    pub outputs: Vec<Vec<Option<f64>>>,
    /// With σ, each grid point's first-order σ of the outputs, in the same
    /// order; None where an output has no derivative (a radius on the
    /// axis) or the point could not be re-solved. Empty without σ.
    pub output_sigmas: Vec<Vec<Option<f64>>>,
    /// The names of the model's z and outputs (read by [`Sweep::values`]).
    pub info: ModelInfo,
}

impl<const NZ: usize> Sweep<NZ> {
    /// (Ω, value) of one coordinate, multiplier or output at every grid
    /// point, by name: `sweep.values("theta")`, `sweep.values("r_ball")`
    /// (an output that is not finite at a point is an error).
    pub fn values(&self, name: &str) -> Result<Vec<(f64, f64)>> {
        match self.info.response(name)? {
            Response::Z(i) => Ok(self.points.iter().map(|p| (p.omega, p.z[i])).collect()),
            Response::Output(k) => self.output_column(&self.outputs, k, "output"),
        }
    }

    /// (Ω, first-order σ) of one response at every grid point, by name (an
    /// error if the sweep computed no σ, or an output has none at a point).
    pub fn sigmas(&self, name: &str) -> Result<Vec<(f64, f64)>> {
        let none = || Error::InvalidInput("this sweep computed no σ (ask for it with SweepOptions::with_sigma)".into());
        match self.info.response(name)? {
            Response::Z(i) => self.points.iter().map(|p| p.sigma.map(|s| (p.omega, s[i])).ok_or_else(none)).collect(),
            Response::Output(_) if self.output_sigmas.len() != self.points.len() => Err(none()),
            Response::Output(k) => self.output_column(&self.output_sigmas, k, "σ of an output"),
        }
    }

    /// Column `k` of a per-point table of the outputs, as (Ω, value).
    fn output_column(&self, rows: &[Vec<Option<f64>>], k: usize, what: &'static str) -> Result<Vec<(f64, f64)>> {
        self.points
            .iter()
            .zip(rows)
            .map(|(p, row)| {
                row.get(k).copied().flatten().map(|v| (p.omega, v)).ok_or(Error::NonFinite {
                    what,
                    at: NonFiniteAt::Output(self.info.outputs[k].name),
                    omega: p.omega,
                })
            })
            .collect()
    }
}

/// The outputs at every grid point of `sweep` into [`Sweep::outputs`] and,
/// with `tolerances`, their first-order σ into [`Sweep::output_sigmas`]
/// (each point re-solved from its own z, one Newton step, for the
/// factorization the sensitivities need). Nothing for a model without
/// outputs.
pub fn fill_outputs<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    sweep: &mut Sweep<NZ>,
    b: &[f64; NP],
    tolerances: Option<&Tolerances<NP>>,
    settings: &Settings,
) {
    let ny = M::OUTPUTS.len();
    if ny == 0 {
        return;
    }
    let finite = |v: f64| v.is_finite().then_some(v);
    sweep.outputs = sweep
        .points
        .iter()
        .map(|p| {
            let mut y = vec![0.0; ny];
            model.outputs(&p.z, b, p.omega, &mut y);
            y.into_iter().map(finite).collect()
        })
        .collect();
    let Some(tol) = tolerances else { return };
    let (active, cov) = (tol.active(), tol.covariance());
    sweep.output_sigmas = sweep
        .points
        .iter()
        .map(|p| match solve(model, &p.z, b, p.omega, settings) {
            Ok(eq) => {
                let s = sensitivities_to(model, &eq, &active);
                s.dy_db
                    .iter()
                    .map(|g| {
                        let ok = active.iter().all(|&k| g[k].is_finite());
                        ok.then(|| first_order_sigma::<1, NP>(&[*g], &cov)[0]).and_then(finite)
                    })
                    .collect()
            }
            Err(_) => vec![None; ny],
        })
        .collect();
}

/// Sweeps from `from` to `to` (either order) on the branch through the
/// equilibrium near `z0` at Ω = `from`, reporting grid points at
/// `grid_step` from `from`. With `switch`, leaves the branch at the first
/// pitchfork or transcritical point for the other branch through it (along
/// the part of the two-dimensional null space of `[J, F_Ω]` there that is
/// orthogonal to the incoming tangent, towards the sweep's direction in Ω
/// where it has an Ω component);
/// it is an error ([`crate::Error::NoBranchPoint`]) if the traced branch has
/// none.
pub fn sweep<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    z0: &[f64; NZ],
    b: &[f64; NP],
    (from, to): (f64, f64),
    mut settings: ContinuationSettings<NP>,
    switch: bool,
) -> Result<Sweep<NZ>> {
    if !(from.is_finite() && to.is_finite() && from != to) {
        return Err(Error::InvalidInput(format!(
            "sweep from {from} to {to} rad/s: expected two different finite speeds"
        )));
    }
    let increasing = to > from;
    settings.omega_min = from.min(to);
    settings.omega_max = from.max(to);
    settings.grid_start = Some(from);
    let mut dir = DVector::zeros(NZ + 1);
    dir[NZ] = if increasing { 1.0 } else { -1.0 };
    let first = trace_from(model, z0, b, from, &dir, &settings)?;
    let branch_point = first
        .bifurcations
        .iter()
        .position(|b| matches!(b.kind, BifurcationKind::Pitchfork | BifurcationKind::Transcritical));
    if !switch {
        return Ok(Sweep {
            points: first.grid().cloned().collect(),
            bifurcations: first.bifurcations,
            switched_at: None,
            stop: first.stop,
            skipped_grid: first.skipped_grid,
            monte_carlo: Vec::new(),
            outputs: Vec::new(),
            output_sigmas: Vec::new(),
            info: M::INFO,
        });
    }
    let Some(k) = branch_point else {
        return Err(Error::NoBranchPoint { omega_min: settings.omega_min, omega_max: settings.omega_max });
    };
    let bif = first.bifurcations[k].clone();
    let before = first.event_index[k];
    // The traced branch's direction at the branch point: the chord of the
    // trace points around it.
    let trace_points: Vec<&BranchPoint<NZ>> = first.points.iter().collect();
    let incoming = match (before.checked_sub(1).and_then(|i| trace_points.get(i)), trace_points.get(before)) {
        (Some(p), Some(q)) => {
            DVector::from_iterator(NZ + 1, (0..NZ).map(|r| q.z[r] - p.z[r]).chain(std::iter::once(q.omega - p.omega)))
        }
        (Some(p), None) => DVector::from_iterator(
            NZ + 1,
            (0..NZ).map(|r| bif.z[r] - p.z[r]).chain(std::iter::once(bif.omega - p.omega)),
        ),
        _ => dir.clone(),
    };
    let (z, w, orient) = other_branch(model, b, &bif, &incoming, increasing)?;
    let second = trace_from(model, &z, b, w, &orient, &settings)?;
    // The first branch's grid points up to the switch, those between the
    // branch point and where the second trace starts, then the second's.
    let mut points: Vec<BranchPoint<NZ>> = first.points[..before].iter().filter(|p| p.on_grid).cloned().collect();
    let mut skipped = first.skipped_grid;
    let cov = settings.tolerances.as_ref().map(|t| t.covariance());
    match grid_points(model, b, &vec_of(&bif.z, bif.omega), &vec_of(&z, w), &settings, cov.as_deref(), &mut skipped) {
        Ok(gap) => points.extend(gap),
        Err(values) => skipped.extend(values.into_iter().map(|w| (w, GridSkip::OffBranchAfterSwitch))),
    }
    points.extend(second.grid().cloned());
    let mut bifurcations: Vec<Bifurcation<NZ>> = first.bifurcations[..=k].to_vec();
    let tiny = 1e-9 * bif.omega.abs().max(1.0);
    bifurcations.extend(second.bifurcations.into_iter().filter(|b| (b.omega - bif.omega).abs() > tiny));
    skipped.extend(second.skipped_grid);
    Ok(Sweep {
        points,
        bifurcations,
        switched_at: Some(bif),
        stop: second.stop,
        skipped_grid: skipped,
        monte_carlo: Vec::new(),
        outputs: Vec::new(),
        output_sigmas: Vec::new(),
        info: M::INFO,
    })
}
