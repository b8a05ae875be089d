//! The Campbell diagram: the frequencies of a traced branch against Ω,
//! with excitation orders k·Ω and the speeds where a frequency meets an
//! order located exactly (Newton on ω_i(Ω) − kΩ with the exact dω/dΩ),
//! and the first-order σ of each crossing speed under the tolerances
//! (dΩ*/db = −(∂ω/∂b) / (dω/dΩ − k)).
//!
//! Modes are followed by rank: mode i is the i-th lowest frequency of the
//! oscillating modes at each speed (where two frequencies cross each other
//! the ranks swap, as the plotted curves do).

use super::derivatives::mode_sensitivities;
use super::modes::{kinetic_matrices, modes, modes_of, ModeKind, Modes};
use crate::error::{Error, Result};
use crate::kinds::Stability;
use crate::model::{ModelInfo, ScalarResidual};
use crate::sensitivity::sensitivities;
use crate::solve::stability::classify;
use crate::solve::{solve, Settings};
use crate::stats::propagate::first_order_sigma;
use crate::stats::Tolerances;
use crate::sweep::BranchPoint;
use nalgebra::DMatrix;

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
    /// The complete stability verdict there.
    pub verdict: Stability,
    /// Why the modes could not be computed there, if they could not.
    pub error: Option<Error>,
}

/// A speed where mode `mode`'s frequency equals `order`·Ω.
#[derive(Debug, Clone, PartialEq)]
pub struct Crossing {
    /// The mode's rank (0: the lowest frequency).
    pub mode: usize,
    /// The excitation order k.
    pub order: f64,
    /// The crossing speed Ω*, rad/s (Newton to 10⁻¹² relative).
    pub omega: f64,
    /// The frequency there, k Ω*, rad/s.
    pub frequency: f64,
    /// dω/dΩ − k at the crossing (the rate at which they separate).
    pub slope: f64,
    /// dΩ*/db_k, in the model's parameter order.
    pub d_db: Vec<f64>,
    /// First-order σ of Ω* under the tolerances, rad/s.
    pub sigma: f64,
}

/// A crossing seen between two grid speeds that could not be located.
#[derive(Debug, Clone, PartialEq)]
pub struct UnlocatedCrossing {
    /// The mode's rank.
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
    /// One entry per grid speed of the branch, in trace order.
    pub points: Vec<CampbellPoint>,
    /// The excitation orders.
    pub orders: Vec<f64>,
    /// Every crossing of a frequency with an order, by speed.
    pub crossings: Vec<Crossing>,
    /// Crossings bracketed by the grid but not located (each is reported).
    pub unlocated: Vec<UnlocatedCrossing>,
    /// (mode rank, order) pairs where the mode runs on the order line at
    /// every speed (to 10⁻⁹): a tuned absorber, not a crossing.
    pub tuned: Vec<(usize, f64)>,
    /// The model's names.
    pub info: ModelInfo,
}

impl Campbell {
    /// Where the number of oscillating modes changes between two grid
    /// speeds (a mode turns divergent, or comes back, at a critical speed):
    /// (from, to, count before, count after). Ranks are not followed across
    /// them, so a crossing inside such an interval is not located; each is
    /// reported.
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

/// The modes at a branch point (z, Ω) at parameters `b`.
fn modes_at_point<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    omega: f64,
) -> Result<Modes> {
    let (m, g) = kinetic_matrices(model, z, b, omega)?;
    let mut jac = Box::new([[0.0; NZ]; NZ]);
    model.jacobian(z, b, omega, &mut jac);
    let verdict = classify(&jac, M::INFO.nq()).verdict;
    let j = DMatrix::from_fn(NZ, NZ, |r, c| jac[r][c]);
    modes_of(&m, &g, &j, M::INFO.nq(), omega, verdict, M::INFO)
}

fn oscillating(md: &Modes) -> Vec<f64> {
    md.modes
        .iter()
        .filter(|m| matches!(m.kind, ModeKind::Oscillation | ModeKind::Flutter))
        .map(|m| m.frequency)
        .collect()
}

/// The Campbell diagram of the grid points of a traced branch, with the
/// crossings of every mode with every order located.
pub fn campbell<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    b: &[f64; NP],
    branch: &[BranchPoint<NZ>],
    orders: &[f64],
    tolerances: &Tolerances<NP>,
    settings: &Settings,
) -> Result<Campbell> {
    if orders.len() > MAX_ORDERS || orders.iter().any(|k| !(k.is_finite() && *k > 0.0)) {
        return Err(Error::InvalidInput(format!(
            "orders {orders:?}: expected at most {MAX_ORDERS} positive finite orders"
        )));
    }
    let grid: Vec<&BranchPoint<NZ>> = branch.iter().filter(|p| p.on_grid).collect();
    let points: Vec<CampbellPoint> = grid
        .iter()
        .map(|p| match modes_at_point(model, &p.z, b, p.omega) {
            Ok(md) => CampbellPoint { omega: p.omega, frequencies: oscillating(&md), verdict: md.verdict, error: None },
            Err(e) => CampbellPoint { omega: p.omega, frequencies: Vec::new(), verdict: p.stability, error: Some(e) },
        })
        .collect();
    let cov = tolerances.covariance();
    let (mut crossings, mut unlocated) = (Vec::new(), Vec::new());
    for w in 0..points.len().saturating_sub(1) {
        let (p, q) = (&points[w], &points[w + 1]);
        for i in 0..p.frequencies.len().min(q.frequencies.len()) {
            for &k in orders {
                let (hp, hq) = (p.frequencies[i] - k * p.omega, q.frequencies[i] - k * q.omega);
                let (sp, sq) = (side(p, i, k), side(q, i, k));
                // A mode on an order line (an absorber tuned to it) does
                // not cross it; a crossing at a grid speed is counted in
                // the interval that ends there.
                let next = (w + 2..points.len()).map(|x| side(&points[x], i, k)).find(|&s| s != 0);
                if sp == 0 || !(sq == -sp || (sq == 0 && next == Some(-sp))) {
                    continue;
                }
                if p.frequencies.len() != q.frequencies.len() {
                    // Ranks are not the same modes on both sides: reported
                    // by `mode_count_changes`.
                    continue;
                }
                match locate(model, b, &grid[w].z, (p.omega, q.omega), (hp, hq), i, k, settings) {
                    Ok((omega, frequency, slope, d_db)) => {
                        let g: [[f64; NP]; 1] = [std::array::from_fn(|l| d_db[l])];
                        let sigma = first_order_sigma(&g, &cov)[0];
                        crossings.push(Crossing { mode: i, order: k, omega, frequency, slope, d_db, sigma });
                    }
                    Err(error) => {
                        unlocated.push(UnlocatedCrossing { mode: i, order: k, between: (p.omega, q.omega), error })
                    }
                }
            }
        }
    }
    crate::linalg::sort_by_f64(&mut crossings, |c| c.omega);
    let tuned = (0..points.iter().map(|p| p.frequencies.len()).max().unwrap_or(0))
        .flat_map(|i| orders.iter().map(move |&k| (i, k)))
        .filter(|&(i, k)| points.len() > 1 && points.iter().all(|p| p.frequencies.len() > i && side(p, i, k) == 0))
        .collect();
    Ok(Campbell { points, orders: orders.to_vec(), crossings, unlocated, tuned, info: M::INFO })
}

/// The side of order line k that mode i is on at a point: ±1, or 0 within
/// 10⁻⁹ of it (or without that mode).
fn side(p: &CampbellPoint, i: usize, k: f64) -> i32 {
    let Some(&f) = p.frequencies.get(i) else { return 0 };
    let h = f - k * p.omega;
    if h.abs() <= 1e-9 * f.max(k * p.omega.abs()) {
        0
    } else if h > 0.0 {
        1
    } else {
        -1
    }
}

/// Newton on h(Ω) = ω_i(Ω) − kΩ inside the bracket, safeguarded by
/// bisection: (Ω*, ω there, dh/dΩ, dΩ*/db).
#[allow(clippy::type_complexity)]
fn locate<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    b: &[f64; NP],
    z0: &[f64; NZ],
    (mut lo, mut hi): (f64, f64),
    (h_lo, h_hi): (f64, f64),
    i: usize,
    k: f64,
    settings: &Settings,
) -> Result<(f64, f64, f64, Vec<f64>)> {
    let mut z = *z0;
    // The secant of the bracket first.
    let mut w = lo - h_lo * (hi - lo) / (h_hi - h_lo);
    let lo_sign = h_lo.signum();
    for _ in 0..60 {
        if !(w > lo.min(hi) && w < lo.max(hi)) {
            w = 0.5 * (lo + hi);
        }
        let eq = solve(model, &z, b, w, settings)?;
        z = eq.z;
        let md = modes(model, &eq)?;
        let osc: Vec<usize> = (0..md.modes.len())
            .filter(|&m| matches!(md.modes[m].kind, ModeKind::Oscillation | ModeKind::Flutter))
            .collect();
        let Some(&idx) = osc.get(i) else {
            return Err(Error::InvalidInput(format!("mode {} has no frequency at {w} rad/s", i + 1)));
        };
        let sens = sensitivities(model, &eq);
        let d = mode_sensitivities(model, &eq, &sens, &md)?.swap_remove(idx)?;
        let h = md.modes[idx].frequency - k * w;
        let slope = d.d_domega - k;
        if h.signum() == lo_sign {
            lo = w;
        } else {
            hi = w;
        }
        let step = h / slope;
        if step.abs() <= 1e-12 * w.abs().max(1e-300) || h == 0.0 {
            let d_db = d.d_db.iter().map(|x| -x / slope).collect();
            return Ok((w, md.modes[idx].frequency, slope, d_db));
        }
        w -= step;
    }
    Err(Error::InvalidInput(format!(
        "the crossing of mode {} with order {k} between {lo} and {hi} rad/s did not settle",
        i + 1
    )))
}
