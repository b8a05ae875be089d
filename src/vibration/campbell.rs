//! The Campbell diagram: the frequencies of a traced branch against Ω,
//! with excitation orders k·Ω and the speeds where a frequency meets an
//! order located exactly (Newton on ω_i(Ω) − kΩ with the exact dω/dΩ),
//! and the first-order σ of each crossing speed under the tolerances
//! (dΩ*/db = −(∂ω/∂b) / (dω/dΩ − k)).
//!
//! Modes are followed as tracks: at the first speed the oscillating modes
//! are numbered by ascending frequency; where a mode turns divergent (its
//! frequency falls to zero at a critical speed) its track ends and the
//! others keep their numbers, and a mode that comes back (from zero) starts
//! a new track. Between such speeds the tracks are the frequencies by rank
//! (where two frequencies cross each other the ranks swap, as the plotted
//! curves do). Orders are of the speed's size: ω = k |Ω|.

use super::derivatives::mode_sensitivities;
use super::modes::{modes, modes_at, Modes};
use crate::error::{Error, Result};
use crate::kinds::Stability;
use crate::model::{ModelInfo, ScalarResidual};
use crate::sensitivity::sensitivities;
use crate::solve::{solve, Settings};
use crate::stats::propagate::first_order_sigma;
use crate::stats::Tolerances;
use crate::sweep::BranchPoint;

/// Most orders a diagram takes, and most speeds it evaluates.
pub const MAX_ORDERS: usize = 64;

/// The frequencies at one speed of the diagram.
#[derive(Debug, Clone, PartialEq)]
pub struct CampbellPoint {
    /// The speed, rad/s.
    pub omega: f64,
    /// The frequencies of the oscillating and fluttering modes, ascending,
    /// rad/s (divergent modes have none); empty where the modes failed.
    pub frequencies: Vec<f64>,
    /// The track (mode number, from 1) of each frequency.
    pub tracks: Vec<usize>,
    /// First-order σ of each frequency under the tolerances, rad/s (None
    /// without tolerances, for a repeated frequency, or where it overflows).
    pub sigma: Vec<Option<f64>>,
    /// The complete stability verdict there.
    pub verdict: Stability,
    /// Why the modes could not be computed there, if they could not.
    pub error: Option<Error>,
}

/// A speed where mode `mode`'s frequency equals `order`·|Ω|.
#[derive(Debug, Clone, PartialEq)]
pub struct Crossing {
    /// The mode's track number (from 1, [`CampbellPoint::tracks`]).
    pub mode: usize,
    /// The excitation order k.
    pub order: f64,
    /// The crossing speed Ω*, rad/s (Newton to 10⁻¹² relative).
    pub omega: f64,
    /// The frequency there, k |Ω*|, rad/s.
    pub frequency: f64,
    /// dω/dΩ − k sign(Ω) at the crossing (the rate at which they separate).
    pub slope: f64,
    /// dΩ*/db_k, in the model's parameter order.
    pub d_db: Vec<f64>,
    /// First-order σ of Ω* under the tolerances, rad/s.
    pub sigma: f64,
}

/// A crossing seen between two grid speeds that could not be located.
#[derive(Debug, Clone, PartialEq)]
pub struct UnlocatedCrossing {
    /// The mode's track number.
    pub mode: usize,
    /// The order.
    pub order: f64,
    /// The grid speeds it lies between, rad/s.
    pub between: (f64, f64),
    /// Why.
    pub error: Error,
}

/// A Campbell diagram over a traced branch.
#[derive(Debug, Clone, PartialEq)]
pub struct Campbell {
    /// One entry per grid speed of the branch and its end, in trace order.
    pub points: Vec<CampbellPoint>,
    /// Grid speeds the trace could not solve, with the reason (no modes
    /// there).
    pub skipped: Vec<(f64, crate::sweep::GridSkip)>,
    /// Why the trace ended.
    pub stop: crate::sweep::StopReason,
    /// The excitation orders.
    pub orders: Vec<f64>,
    /// Every crossing of a frequency with an order, by speed.
    pub crossings: Vec<Crossing>,
    /// Crossings bracketed by the grid but not located (each is reported).
    pub unlocated: Vec<UnlocatedCrossing>,
    /// (mode track, order) pairs where the mode runs on the order line at
    /// every speed it has (to 10⁻⁹): a tuned absorber, not a crossing.
    pub tuned: Vec<(usize, f64)>,
    /// For each mode (track) under tolerances, the speed in the range at
    /// which its frequency's first-order σ is least.
    pub least_sigma: Vec<LeastSigmaFrequency>,
    /// The model's names.
    pub info: ModelInfo,
}

/// The speed at which a mode's frequency is least sensitive to the
/// tolerances ([`Campbell::least_sigma`]).
#[derive(Debug, Clone, PartialEq)]
pub struct LeastSigmaFrequency {
    /// The mode's track number.
    pub mode: usize,
    /// The speed, rad/s.
    pub omega: f64,
    /// The frequency there, rad/s.
    pub frequency: f64,
    /// Its first-order σ there, rad/s.
    pub sigma: f64,
    /// Whether the least σ lies inside the mode's stretch of the range
    /// (located by golden-section search between grid speeds, with
    /// re-solves, to 10⁻⁸ of the grid step), or at one of its ends.
    pub interior: bool,
}

impl Campbell {
    /// Where the number of oscillating modes changes between two grid
    /// speeds (a mode turns divergent, or comes back, at a critical speed):
    /// (from, to, count before, count after). The tracks follow the
    /// rule of the module docs across them.
    pub fn mode_count_changes(&self) -> Vec<(f64, f64, usize, usize)> {
        self.points
            .windows(2)
            .filter(|w| {
                w[0].error.is_none() && w[1].error.is_none() && w[0].frequencies.len() != w[1].frequencies.len()
            })
            .map(|w| (w[0].omega, w[1].omega, w[0].frequencies.len(), w[1].frequencies.len()))
            .collect()
    }
}

fn oscillating(md: &Modes) -> Vec<f64> {
    md.oscillating().into_iter().map(|i| md.modes[i].frequency).collect()
}

/// The Campbell diagram of a traced branch (its grid points, and the
/// speed `to` where the trace ends past it off the grid), with the
/// crossings of every mode with every order located.
pub fn campbell<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    b: &[f64; NP],
    branch: &crate::sweep::Sweep<NZ>,
    to: f64,
    orders: &[f64],
    tolerances: &Tolerances<NP>,
    settings: &Settings,
) -> Result<Campbell> {
    let distinct = orders.iter().enumerate().all(|(i, k)| !orders[..i].contains(k));
    if orders.is_empty()
        || orders.len() > MAX_ORDERS
        || !distinct
        || orders.iter().any(|k| !(k.is_finite() && *k > 0.0))
    {
        let what =
            if orders.len() > MAX_ORDERS { format!("{} orders", orders.len()) } else { format!("orders {orders:?}") };
        return Err(Error::InvalidInput(format!("{what}: expected 1 to {MAX_ORDERS} distinct positive finite orders")));
    }
    let grid: Vec<&BranchPoint<NZ>> = branch.points.iter().filter(|p| p.on_grid).collect();
    let mut states: Vec<([f64; NZ], f64, Stability)> = grid.iter().map(|p| (p.z, p.omega, p.stability)).collect();
    // The range's end, where the grid does not reach it (a range that is
    // not a whole number of steps) and the trace went past it.
    let reached = matches!(branch.stop, crate::sweep::StopReason::LeftRange { .. });
    if let Some(&(z, w, _)) = states.last() {
        if reached && (w - to).abs() > 1e-12 * to.abs().max(1.0) {
            if let Ok(e) = solve(model, &z, b, to, settings) {
                states.push((e.z, to, e.stability().verdict));
            }
        }
    }
    let mut points: Vec<CampbellPoint> = states
        .iter()
        .map(|(z, w, verdict)| match modes_at(model, z, b, *w) {
            Ok(md) => CampbellPoint {
                omega: *w,
                sigma: frequency_sigmas(model, z, b, *w, tolerances, settings),
                frequencies: oscillating(&md),
                tracks: Vec::new(),
                verdict: md.verdict,
                error: None,
            },
            Err(e) => CampbellPoint {
                omega: *w,
                frequencies: Vec::new(),
                tracks: Vec::new(),
                sigma: Vec::new(),
                verdict: *verdict,
                error: Some(e),
            },
        })
        .collect();
    assign_tracks(&mut points);
    let cov = tolerances.covariance();
    let (mut crossings, mut unlocated) = (Vec::new(), Vec::new());
    let last_track = points.iter().flat_map(|p| p.tracks.iter().copied()).max().unwrap_or(0);
    for t in 1..=last_track {
        for &k in orders {
            for w in 0..points.len().saturating_sub(1) {
                let (p, q) = (&points[w], &points[w + 1]);
                let (Some(ip), Some(iq)) = (p.track(t), q.track(t)) else { continue };
                let (sp, sq) = (side(p, ip, k), side(q, iq, k));
                // A crossing at a grid speed is counted once: in the
                // interval that ends there, or the first one.
                // The first later side that is off the line.
                let next = (w + 2..points.len())
                    .filter_map(|x| points[x].track(t).map(|i| side(&points[x], i, k)))
                    .find(|&s| s != 0);
                let crosses = (sp != 0 && sq == -sp)
                    || (sp != 0 && sq == 0 && (next == Some(-sp) || next.is_none()))
                    || (w == 0 && sp == 0 && sq != 0);
                if !crosses {
                    continue;
                }
                let h = |pt: &CampbellPoint, i: usize| pt.frequencies[i] - k * pt.omega.abs();
                // The track's place counted from the highest frequency is
                // the same on both sides (tracks end and start at the bottom).
                let from_top = p.frequencies.len() - 1 - ip;
                match locate(model, b, &states[w].0, (p.omega, q.omega), (h(p, ip), h(q, iq)), from_top, k, settings) {
                    Ok((omega, frequency, slope, d_db)) => {
                        let g: [[f64; NP]; 1] = [std::array::from_fn(|l| d_db[l])];
                        let sigma = first_order_sigma(&g, &cov)[0];
                        crossings.push(Crossing { mode: t, order: k, omega, frequency, slope, d_db, sigma });
                    }
                    Err(error) => {
                        unlocated.push(UnlocatedCrossing { mode: t, order: k, between: (p.omega, q.omega), error })
                    }
                }
            }
        }
    }
    crate::linalg::sort_by_f64(&mut crossings, |c| c.omega);
    let tuned = (1..=last_track)
        .flat_map(|t| orders.iter().map(move |&k| (t, k)))
        .filter(|&(t, k)| {
            let on: Vec<i32> = points.iter().filter_map(|p| p.track(t).map(|i| side(p, i, k))).collect();
            on.len() > 1 && on.iter().all(|&s| s == 0)
        })
        .collect();
    let least_sigma = if tolerances.active().is_empty() {
        Vec::new()
    } else {
        (1..=last_track).filter_map(|t| least_sigma_of(model, b, &states, &points, t, tolerances, settings)).collect()
    };
    Ok(Campbell {
        least_sigma,
        points,
        skipped: branch.skipped_grid.clone(),
        stop: branch.stop,
        orders: orders.to_vec(),
        crossings,
        unlocated,
        tuned,
        info: M::INFO,
    })
}

/// First-order σ of the oscillating frequencies (by rank) at (z, Ω): the
/// equilibrium re-solved there (no iteration from a branch point), its
/// modal analysis under `tolerances`.
fn frequency_sigmas<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    w: f64,
    tolerances: &Tolerances<NP>,
    settings: &Settings,
) -> Vec<Option<f64>> {
    if tolerances.active().is_empty() {
        return Vec::new();
    }
    let Ok(eq) = solve(model, z, b, w, settings) else { return Vec::new() };
    let Ok(a) = super::analysis::analyse(model, &eq, tolerances) else { return Vec::new() };
    a.modes.modes.iter().zip(&a.sigma).filter(|(m, _)| m.oscillates()).map(|(_, s)| *s).collect()
}

/// The least σ of track `t`'s frequency: the smallest at the grid, then a
/// golden-section search on the two intervals beside it (σ re-computed at
/// re-solved equilibria) when it is not at the end of the track's stretch.
fn least_sigma_of<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    b: &[f64; NP],
    states: &[([f64; NZ], f64, Stability)],
    points: &[CampbellPoint],
    t: usize,
    tolerances: &Tolerances<NP>,
    settings: &Settings,
) -> Option<LeastSigmaFrequency> {
    let on: Vec<(usize, usize, f64)> = (0..points.len())
        .filter_map(|x| {
            let i = points[x].track(t)?;
            Some((x, i, (*points[x].sigma.get(i)?)?))
        })
        .collect();
    let &(x, i, s) = on.iter().min_by(|a, c| a.2.total_cmp(&c.2))?;
    let at_grid = LeastSigmaFrequency {
        mode: t,
        omega: points[x].omega,
        frequency: points[x].frequencies[i],
        sigma: s,
        interior: false,
    };
    let pos = on.iter().position(|o| o.0 == x)?;
    if pos == 0 || pos + 1 == on.len() || on[pos - 1].0 + 1 != x || on[pos + 1].0 != x + 1 {
        return Some(at_grid);
    }
    let from_top = points[x].frequencies.len() - 1 - i;
    let z0 = states[x].0;
    // σ and ω of the track at Ω, from the grid point's state.
    let eval = |w: f64| -> Option<(f64, f64)> {
        let eq = solve(model, &z0, b, w, settings).ok()?;
        let a = super::analysis::analyse(model, &eq, tolerances).ok()?;
        let osc = a.modes.oscillating();
        let idx = *osc.get(osc.len().checked_sub(1 + from_top)?)?;
        Some((a.sigma[idx]?, a.modes.modes[idx].frequency))
    };
    let (mut lo, mut hi) = (points[x - 1].omega, points[x + 1].omega);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let tol = 1e-8 * (hi - lo).abs();
    let (mut c, mut d) = (hi - g * (hi - lo), lo + g * (hi - lo));
    let (Some((mut fc, _)), Some((mut fd, _))) = (eval(c), eval(d)) else { return Some(at_grid) };
    // A floor at the spacing of floats there, and a bound on the steps.
    let tol = tol.max(8.0 * f64::EPSILON * lo.abs().max(hi.abs()));
    let mut steps = 0;
    while (hi - lo).abs() > tol && steps < 200 {
        steps += 1;
        if fc < fd {
            hi = d;
            d = c;
            fd = fc;
            c = hi - g * (hi - lo);
            let Some((f, _)) = eval(c) else { return Some(at_grid) };
            fc = f;
        } else {
            lo = c;
            c = d;
            fc = fd;
            d = lo + g * (hi - lo);
            let Some((f, _)) = eval(d) else { return Some(at_grid) };
            fd = f;
        }
    }
    let w = 0.5 * (lo + hi);
    let Some((sigma, frequency)) = eval(w) else { return Some(at_grid) };
    if sigma > s {
        return Some(at_grid);
    }
    Some(LeastSigmaFrequency { mode: t, omega: w, frequency, sigma, interior: true })
}

impl CampbellPoint {
    /// The index into [`CampbellPoint::frequencies`] of track `t`.
    pub fn track(&self, t: usize) -> Option<usize> {
        self.tracks.iter().position(|&x| x == t)
    }
}

/// Numbers the frequencies as tracks (module docs): where the count falls
/// by d the d lowest tracks end, where it rises by d, d new tracks start
/// below the others. A point without modes keeps no track; the next point
/// with modes continues the tracks of the last one that had them.
fn assign_tracks(points: &mut [CampbellPoint]) {
    let mut current: Vec<usize> = Vec::new();
    let mut next_id = 1;
    for p in points.iter_mut() {
        if p.error.is_some() {
            continue;
        }
        let n = p.frequencies.len();
        if n < current.len() {
            current.drain(..current.len() - n);
        } else if n > current.len() {
            let new: Vec<usize> = (0..n - current.len()).map(|i| next_id + i).collect();
            next_id += new.len();
            current = new.into_iter().chain(current).collect();
        }
        p.tracks = current.clone();
    }
}

/// The side of order line k that frequency i is on at a point: ±1, or 0
/// within 10⁻⁹ of it (or without that frequency).
fn side(p: &CampbellPoint, i: usize, k: f64) -> i32 {
    let Some(&f) = p.frequencies.get(i) else { return 0 };
    let h = f - k * p.omega.abs();
    if h.abs() <= 1e-9 * f.max(k * p.omega.abs()) {
        0
    } else if h > 0.0 {
        1
    } else {
        -1
    }
}

/// Newton on h(Ω) = ω(Ω) − k|Ω| of the oscillating frequency `from_top`
/// places below the highest, inside the bracket, safeguarded by
/// bisection: (Ω*, ω there, dh/dΩ, dΩ*/db).
#[allow(clippy::type_complexity)]
fn locate<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    b: &[f64; NP],
    z0: &[f64; NZ],
    (mut lo, mut hi): (f64, f64),
    (h_lo, h_hi): (f64, f64),
    from_top: usize,
    k: f64,
    settings: &Settings,
) -> Result<(f64, f64, f64, Vec<f64>)> {
    let mut z = *z0;
    // The secant of the bracket first.
    let mut w = lo - h_lo * (hi - lo) / (h_hi - h_lo);
    let lo_sign = h_lo.signum();
    for _ in 0..60 {
        if !(w >= lo.min(hi) && w <= lo.max(hi)) {
            w = 0.5 * (lo + hi);
        }
        let eq = solve(model, &z, b, w, settings)?;
        z = eq.z;
        let md = modes(model, &eq)?;
        let osc = md.oscillating();
        let Some(&idx) = osc.len().checked_sub(1 + from_top).and_then(|r| osc.get(r)) else {
            return Err(Error::InvalidInput(format!("the mode being located has no frequency at {w} rad/s")));
        };
        let sens = sensitivities(model, &eq);
        let d = mode_sensitivities(model, &eq, &sens, &md)?.swap_remove(idx)?;
        let h = md.modes[idx].frequency - k * w.abs();
        let slope = d.d_domega - k * w.signum();
        if h.signum() == lo_sign {
            lo = w;
        } else {
            hi = w;
        }
        if !(slope.abs() > 1e-12 * (d.d_domega.abs() + k)) {
            return Err(Error::InvalidInput(format!(
                "the frequency runs along order {k} at {w} rad/s (dω/dΩ − k = {slope:e}): a touch, not a crossing that can be located"
            )));
        }
        let step = h / slope;
        if step.abs() <= 1e-12 * w.abs().max(1e-300) || h == 0.0 {
            let d_db = d.d_db.iter().map(|x| -x / slope).collect();
            return Ok((w, md.modes[idx].frequency, slope, d_db));
        }
        w -= step;
    }
    Err(Error::InvalidInput(format!("the crossing with order {k} between {lo} and {hi} rad/s did not settle")))
}
