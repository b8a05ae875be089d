//! Zero-sensitivity speeds: the Ω at which ∂Y/∂b = 0 for an output Y (an
//! entry of z) and a parameter b, so that b's tolerance has no first-order
//! effect on Y there (its term (∂Y/∂b)² σ_b² of the first-order variance
//! vanishes). Bracketed on a sweep of the branch, then refined by Newton
//! with the exact derivative d(∂Y/∂b)/dΩ = ∂²Y/∂b∂Ω from the second-order
//! sensitivities (bisection keeps it inside the bracket). Also the speed
//! that minimizes the combined first-order σ of several parameters, from the
//! exact derivative d(gᵀCg)/dΩ = 2 gᵀ C ∂g/∂Ω.

use super::continuation::{continuation, ContinuationSettings, StopReason};
use crate::error::{Error, Result};
use crate::model::{Model, Response};
use crate::sensitivity::{
    response_size_at, response_value_at, second_order, sensitivities, SecondOrder, Sensitivities,
};
use crate::solve::{solve, Equilibrium, Settings};
use crate::stats::Tolerances;

/// A speed where ∂Y/∂b vanishes.
#[derive(Debug, Clone, PartialEq)]
pub struct ZeroSpeed<const NZ: usize> {
    /// The speed Ω where ∂Y/∂b = 0, rad/s.
    pub omega: f64,
    /// z = [q; λ] there.
    pub z: [f64; NZ],
    /// The response Y there (an entry of z, or the output's value).
    pub value: f64,
    /// ∂²Y/∂b∂Ω there (how fast the sensitivity grows away from it).
    pub slope: f64,
    /// Iterations of the safeguarded Newton refinement in Ω (Newton steps
    /// with bisection inside the bracket), each one an equilibrium solve.
    pub newton_iterations: usize,
}

/// The equilibrium near `guess` at (b, Ω = `w`) with its first-order
/// sensitivities and the second order for `params`.
pub(crate) fn sens_at<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    b: &[f64; NP],
    guess: &[f64; NZ],
    w: f64,
    params: &[usize],
    settings: &Settings,
) -> Result<(Equilibrium<NZ, NP>, Sensitivities<NZ, NP>, SecondOrder<NZ, NP>)> {
    let e = solve(m, guess, b, w, settings)?;
    let s = sensitivities(m, &e);
    let so = second_order(m, &e, &s, params);
    Ok((e, s, so))
}

/// A point of the branch with the sensitivity g = ∂Y/∂b and its Ω
/// derivative g' = ∂²Y/∂b∂Ω there.
#[derive(Clone, Copy)]
struct Sample<const NZ: usize> {
    omega: f64,
    z: [f64; NZ],
    /// The response's value there.
    y: f64,
    g: f64,
    dg: f64,
    /// The natural size of the sensitivity there: for an entry of z the
    /// largest sensitivity of any entry of z to the parameter, for an
    /// output the size of its terms over |b|.
    gmax: f64,
}

/// The sample at Ω = `w` from a nearby guess (None if the solve fails).
fn sample_at<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    b: &[f64; NP],
    guess: &[f64; NZ],
    w: f64,
    output: Response,
    param: usize,
    settings: &Settings,
) -> Option<Sample<NZ>> {
    let (e, s, so) = sens_at(m, b, guess, w, &[param], settings).ok()?;
    let gmax = match output {
        Response::Z(_) => (0..NZ).fold(0.0_f64, |a, r| a.max(s.dz_db[r][param].abs())),
        Response::Output(_) => {
            response_size_at(m, output, &e.z, b, w) / if b[param] != 0.0 { b[param].abs() } else { 1.0 }
        }
    };
    let (g, dg) = (s.gradient(output)[param], so.cross_omega(output)[param]);
    // An output without a derivative here (a radius on the axis) gives no
    // sample, as a failed solve does.
    let y = e.response_value(output).ok()?;
    (g.is_finite() && dg.is_finite()).then_some(Sample { omega: w, z: e.z, y, g, dg, gmax })
}

/// Whether the cubic Hermite interpolant of g on [a, c] (values and Ω
/// derivatives at both ends) changes sign or comes near zero inside: a
/// pair of roots (or a double root) may hide between samples of equal sign.
fn hermite_suspect<const NZ: usize>(a: &Sample<NZ>, c: &Sample<NZ>) -> bool {
    let h = c.omega - a.omega;
    let scale = a.g.abs().max(c.g.abs());
    (1..32).any(|k| {
        let t = k as f64 / 32.0;
        let (t2, t3) = (t * t, t * t * t);
        let v = (2.0 * t3 - 3.0 * t2 + 1.0) * a.g
            + (t3 - 2.0 * t2 + t) * h * a.dg
            + (-2.0 * t3 + 3.0 * t2) * c.g
            + (t3 - t2) * h * c.dg;
        v.signum() != a.g.signum() || v.abs() < 1e-3 * scale
    })
}

/// Samples of g along the branch through `z0` from `lo` to `hi`: the points
/// of a pseudo-arclength trace (at least `samples` intervals, more where the
/// branch bends), each interval between samples of equal sign subdivided
/// while the Hermite interpolant suggests hidden roots. Pairs of samples
/// separated by a turning point of the branch are not bracketed across.
fn branch_samples<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z0: &[f64; NZ],
    b: &[f64; NP],
    (lo, hi): (f64, f64),
    output: Response,
    param: usize,
    samples: usize,
    settings: &Settings,
) -> Result<(Vec<Vec<Sample<NZ>>>, StopReason)> {
    let mut cs = ContinuationSettings::new(lo, hi);
    cs.ds_max = (hi - lo) / samples as f64;
    cs.ds = cs.ds.min(cs.ds_max);
    cs.max_steps = 4 * samples + 10_000;
    cs.newton = *settings;
    // Steps of at most half the speed: a range spanning decades is traced
    // geometrically at its low end, not in steps of the whole range's size.
    cs.relative_step = Some(0.5);
    let branch = continuation(m, z0, b, lo, &cs)?;
    // Split the trace into pieces that are monotone in Ω.
    let mut pieces: Vec<Vec<Sample<NZ>>> = vec![Vec::new()];
    let mut dir = 0.0;
    for p in &branch.points {
        let Some(s) = sample_at(m, b, &p.z, p.omega, output, param, settings) else { continue };
        let cur = pieces.last_mut().expect("one piece");
        if let Some(last) = cur.last() {
            let d = (s.omega - last.omega).signum();
            if d == 0.0 {
                continue;
            }
            if dir != 0.0 && d != dir {
                // A turn of the branch lies between `last` and `s`: never
                // pair samples across it (Ω is not a coordinate there).
                pieces.push(Vec::new());
            }
            dir = d;
        }
        pieces.last_mut().expect("one piece").push(s);
    }
    let pieces: Vec<Vec<Sample<NZ>>> =
        pieces.into_iter().map(|p| widen(m, b, p, (lo, hi), output, param, settings)).collect();
    // Subdivide suspicious intervals (bounded: at most 20 levels, 10 000
    // samples per piece).
    let mut out = Vec::new();
    for piece in pieces {
        let mut refined: Vec<Sample<NZ>> = Vec::with_capacity(piece.len());
        let mut budget = 10_000usize;
        for pair in piece.windows(2) {
            let mut stack = vec![(pair[0], pair[1], 0u32)];
            let mut local = Vec::new();
            while let Some((a, c, depth)) = stack.pop() {
                if a.g.signum() != c.g.signum() || depth >= 20 || budget == 0 || !hermite_suspect(&a, &c) {
                    local.push((a, c));
                    continue;
                }
                budget -= 1;
                let w = 0.5 * (a.omega + c.omega);
                let guess: [f64; NZ] = std::array::from_fn(|i| 0.5 * (a.z[i] + c.z[i]));
                match sample_at(m, b, &guess, w, output, param, settings) {
                    Some(mid) if continuous(&a, &mid, &c) => {
                        stack.push((mid, c, depth + 1));
                        stack.push((a, mid, depth + 1));
                    }
                    _ => local.push((a, c)),
                }
            }
            crate::linalg::sort_by_f64(&mut local, |x| x.0.omega);
            if pair[1].omega < pair[0].omega {
                local.reverse();
            }
            for (a, _) in local {
                refined.push(a);
            }
        }
        if let Some(last) = piece.last() {
            refined.push(*last);
        }
        out.push(refined);
    }
    Ok((out, branch.stop))
}

/// Speeds to insert between two samples at `a` and `c` so that no interval
/// is wide against the speeds it spans (each at most half of the smaller
/// |Ω| at its ends, or of a floor of max(10⁻³, 10⁻⁷ · range) rad/s): a
/// branch traced with 500 rad/s steps from 0.5 rad/s says nothing about the
/// speeds from 1 to 50. Geometric steps of at most ×1.5, at most 64.
pub(crate) fn widening_speeds(a: f64, c: f64, (lo, hi): (f64, f64)) -> Vec<f64> {
    let floor = 1e-3_f64.max(1e-7 * (hi - lo));
    let dir = (c - a).signum();
    let mut x = a;
    let mut out = Vec::new();
    for _ in 0..64 {
        let gap = (c - x).abs();
        if gap <= 0.5 * x.abs().min(c.abs()).max(floor) {
            break;
        }
        x += dir * (0.5 * gap).min(0.5 * x.abs().max(floor));
        out.push(x);
    }
    out
}

/// A piece of the branch (a graph over Ω) with samples inserted where its
/// intervals are wide ([`widening_speeds`]), each solved from the previous
/// sample (natural continuation); a failed solve leaves the interval as it
/// was.
fn widen<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    b: &[f64; NP],
    piece: Vec<Sample<NZ>>,
    range: (f64, f64),
    output: Response,
    param: usize,
    settings: &Settings,
) -> Vec<Sample<NZ>> {
    let mut out: Vec<Sample<NZ>> = Vec::with_capacity(piece.len());
    for s in piece {
        if let Some(&prev) = out.last() {
            let mut last = prev;
            for w in widening_speeds(prev.omega, s.omega, range) {
                match sample_at(m, b, &last.z, w, output, param, settings) {
                    Some(x) => {
                        out.push(x);
                        last = x;
                    }
                    None => break,
                }
            }
        }
        out.push(s);
    }
    out
}

/// A midpoint solve stayed on the branch between its neighbours.
fn continuous<const NZ: usize>(a: &Sample<NZ>, mid: &Sample<NZ>, c: &Sample<NZ>) -> bool {
    let span = (0..NZ).fold(0.0_f64, |m, i| m.max((a.z[i] - c.z[i]).abs()));
    (0..NZ).all(|i| (mid.z[i] - 0.5 * (a.z[i] + c.z[i])).abs() <= 0.5 * span + 1e-9 * (1.0 + mid.z[i].abs()))
}

/// The result of a zero-sensitivity search.
#[derive(Debug, Clone, PartialEq)]
pub struct ZeroSearch<const NZ: usize> {
    /// The speeds found, ascending.
    pub speeds: Vec<ZeroSpeed<NZ>>,
    /// ∂Y/∂b vanishes all along the searched branch (below 1e-12 of its
    /// natural size, Y's unit over |b|, at every sample): no isolated speeds
    /// to report, b does not act on Y there at all.
    pub identically_zero: bool,
    /// Why the trace of the branch ended; anything but leaving the range
    /// means the search covered only part of it.
    pub stop: StopReason,
    /// Ω intervals where ∂Y/∂b changes sign without vanishing (a pole: it
    /// grows without bound at a critical point) or where the refinement
    /// could not solve: not zero speeds, but reported.
    pub poles: Vec<(f64, f64)>,
}

/// Every Ω in [lo, hi] where ∂Y/∂b_param = 0 for the response `output` (an
/// entry of z or an output of the model) on the branch through
/// `z0` (solved at `lo`). `samples` is the least number of intervals of the
/// bracketing trace; the trace refines itself where the branch bends and
/// wherever the cubic interpolant of the sensitivity (from its exact Ω
/// derivative) hints at roots between samples, so a coarse `samples` costs
/// time, not roots. Each bracket is refined by Newton on the exact
/// ∂²Y/∂b∂Ω, safeguarded by bisection.
pub fn zero_sensitivity_speeds<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z0: &[f64; NZ],
    b: &[f64; NP],
    range: (f64, f64),
    output: Response,
    param: usize,
    samples: usize,
    settings: &Settings,
) -> Result<ZeroSearch<NZ>> {
    let (lo, hi) = range;
    let valid = match output {
        Response::Z(i) => i < NZ,
        Response::Output(k) => k < M::OUTPUTS.len(),
    };
    if !(lo < hi && lo.is_finite() && hi.is_finite()) || samples == 0 || samples > 1_000_000 || !valid || param >= NP {
        return Err(Error::InvalidInput(format!("zero search needs finite lo < hi, 1 to 1 000 000 intervals and valid indices (got [{lo:?}, {hi:?}], {samples}, output {output:?}, parameter {param})")));
    }
    let (pieces, stop) = branch_samples(m, z0, b, range, output, param, samples, settings)?;
    // The sensitivity's size along the whole branch (for the test that it
    // vanishes identically).
    let scale = pieces.iter().flatten().fold(0.0_f64, |s, p| s.max(p.g.abs()));
    // The natural size of ∂Y/∂b: Y's unit (1 rad for an angle, the largest
    // |Y| along the branch for a length or a force, at least the largest
    // sensitivity of any coordinate) over |b|.
    let y_max = pieces.iter().flatten().fold(0.0_f64, |s, p| s.max(p.y.abs()));
    let unit = match output {
        Response::Z(i) => M::INFO.natural_size(i, y_max),
        Response::Output(_) => y_max,
    };
    let b_size = if b[param] != 0.0 { b[param].abs() } else { 1.0 };
    let reference = (unit / b_size).max(pieces.iter().flatten().fold(0.0_f64, |s, p| s.max(p.gmax)));
    if pieces.iter().flatten().count() > 0 && !(scale > 1e-12 * reference) {
        return Ok(ZeroSearch { speeds: Vec::new(), identically_zero: true, stop, poles: Vec::new() });
    }
    let mut out: Vec<ZeroSpeed<NZ>> = Vec::new();
    let mut unresolved = Vec::new();
    for piece in &pieces {
        for pair in piece.windows(2) {
            let (sa, sb) = (pair[0], pair[1]);
            if sa.g == 0.0 {
                out.push(ZeroSpeed { omega: sa.omega, z: sa.z, value: sa.y, slope: sa.dg, newton_iterations: 0 });
                continue;
            }
            if sa.g.signum() == sb.g.signum() {
                continue;
            }
            // Convergence is judged against the natural size of the
            // sensitivities at the bracket (the largest of any entry of z),
            // not along the whole branch, which may pass near a critical
            // speed where they grow without bound.
            let local = sa.gmax.max(sb.gmax).min(scale).max(1e-300);
            match refine_zero(m, b, &sa, &sb, output, param, local, settings)? {
                Some(z) => out.push(z),
                None => unresolved.push((sa.omega.min(sb.omega), sa.omega.max(sb.omega))),
            }
        }
    }
    crate::linalg::sort_by_f64(&mut out, |x| x.omega);
    out.dedup_by(|x, y| (x.omega - y.omega).abs() <= 1e-12 * x.omega.abs().max(1.0));
    Ok(ZeroSearch { speeds: out, identically_zero: false, stop, poles: unresolved })
}

/// Safeguarded Newton on g(Ω) = 0 inside the bracket [a, c].
fn refine_zero<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    b: &[f64; NP],
    sa: &Sample<NZ>,
    sc: &Sample<NZ>,
    output: Response,
    param: usize,
    scale: f64,
    settings: &Settings,
) -> Result<Option<ZeroSpeed<NZ>>> {
    let (mut a, mut c) = if sa.omega < sc.omega { (sa.omega, sc.omega) } else { (sc.omega, sa.omega) };
    let fa0 = if sa.omega < sc.omega { sa.g } else { sc.g };
    let mut fa = fa0;
    let mut w = a - fa * (c - a) / (if sa.omega < sc.omega { sc.g - sa.g } else { sa.g - sc.g });
    let mut z = sa.z;
    for it in 1..=60 {
        let Ok((e, s, so)) = sens_at(m, b, &z, w, &[param], settings) else { return Ok(None) };
        let (y, dy) = (s.gradient(output)[param], so.cross_omega(output)[param]);
        let Ok(value) = e.response_value(output) else { return Ok(None) };
        if !(y.is_finite() && dy.is_finite()) {
            return Ok(None);
        }
        z = e.z;
        if y.abs() <= 1e-13 * scale {
            return Ok(Some(ZeroSpeed { omega: w, z, value, slope: dy, newton_iterations: it }));
        }
        if (c - a) <= 1e-14 * w.abs() {
            // The bracket collapsed: a root only if the sensitivity is small
            // there, else a sign change through a pole (a critical point).
            return Ok((y.abs() <= 1e-8 * scale).then_some(ZeroSpeed {
                omega: w,
                z,
                value,
                slope: dy,
                newton_iterations: it,
            }));
        }
        if y.signum() == fa.signum() {
            a = w;
            fa = y;
        } else {
            c = w;
        }
        let newton = w - y / dy;
        let next = if dy != 0.0 && newton > a && newton < c { newton } else { 0.5 * (a + c) };
        if (next - w).abs() <= 1e-15 * w.abs() {
            // Newton stagnates at the round-off of the sensitivity.
            return Ok((y.abs() <= 1e-8 * scale).then_some(ZeroSpeed {
                omega: w,
                z,
                value,
                slope: dy,
                newton_iterations: it,
            }));
        }
        w = next;
    }
    Ok(None)
}

/// The speed of least combined σ (see [`min_sigma_speed`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MinSigma {
    /// The speed Ω of least σ, rad/s.
    pub omega: f64,
    /// The combined first-order σ there.
    pub sigma: f64,
    /// Why the trace ended. The search covers the part of the branch from
    /// `lo` that is a graph over Ω, up to the first turn or this stop.
    pub stop: StopReason,
    /// The Ω at which the branch first turned back (a fold), if it did:
    /// the search covered the part of the branch before it only.
    pub turned_at: Option<f64>,
    /// σ is zero at every sample: the tolerances do not act
    /// on the output anywhere on the branch, so `omega` is not a preferred
    /// speed.
    pub identically_zero: bool,
}

/// The speed in [lo, hi] minimizing the combined first-order σ of the
/// response `output` (an entry of z or an output of the model) under `tol`
/// on the branch through `z0`, with the σ there.
pub fn min_sigma_speed<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z0: &[f64; NZ],
    b: &[f64; NP],
    range: (f64, f64),
    output: Response,
    tol: &Tolerances<NP>,
    samples: usize,
    settings: &Settings,
) -> Result<MinSigma> {
    let (lo, hi) = range;
    if !(lo < hi && lo.is_finite() && hi.is_finite()) || samples == 0 || samples > 1_000_000 {
        return Err(Error::InvalidInput(format!(
            "σ minimization needs finite lo < hi and 1 to 1 000 000 intervals, got [{lo:?}, {hi:?}], {samples}"
        )));
    }
    tol.validate(&M::INFO.param_names())?;
    let c = tol.covariance();
    let active = tol.active();
    if active.is_empty() {
        return Err(Error::InvalidInput(
            "σ minimization needs at least one toleranced parameter, expected tolerances".into(),
        ));
    }
    let var_and_slope = |e: &Equilibrium<NZ, NP>| {
        let s = sensitivities(m, e);
        let so = second_order(m, e, &s, &active);
        let g = s.gradient(output);
        let dg = so.cross_omega(output);
        let (mut v, mut dv) = (0.0, 0.0);
        for &i in &active {
            for &j in &active {
                v += g[i] * c[i][j] * g[j];
                dv += 2.0 * g[i] * c[i][j] * dg[j];
            }
        }
        (v, dv)
    };
    // The branch's points from a pseudo-arclength trace (at least
    // `samples` intervals), each re-solved for its sensitivities.
    let mut cs = ContinuationSettings::new(lo, hi);
    cs.ds_max = (hi - lo) / samples as f64;
    cs.ds = cs.ds.min(cs.ds_max);
    cs.max_steps = 4 * samples + 10_000;
    cs.newton = *settings;
    // Steps of at most half the speed: a range spanning decades is traced
    // geometrically at its low end, not in steps of the whole range's size.
    cs.relative_step = Some(0.5);
    let branch = continuation(m, z0, b, lo, &cs)?;
    let (trace, turned_at) = graph_part(&branch, (lo, hi));
    // Intervals wide against the speeds they span are split
    // ([`widening_speeds`]).
    let mut omegas = Vec::new();
    let mut guesses: Vec<[f64; NZ]> = Vec::new();
    for (k, &(w, z)) in trace.iter().enumerate() {
        if k > 0 {
            for x in widening_speeds(trace[k - 1].0, w, (lo, hi)) {
                omegas.push(x);
                guesses.push(trace[k - 1].1);
            }
        }
        omegas.push(w);
        guesses.push(z);
    }
    let mut vals: Vec<Option<(f64, f64, [f64; NZ])>> = Vec::with_capacity(omegas.len());
    let mut last_z: Option<[f64; NZ]> = None;
    for (w, g) in omegas.iter().zip(&guesses) {
        // A trace point from its own z; an inserted one from the previous
        // solution (its guess is the interval's start), checked to stay near.
        let start = if trace.iter().any(|(tw, _)| tw == w) { *g } else { last_z.unwrap_or(*g) };
        let r = solve(m, &start, b, *w, settings).or_else(|_| solve(m, g, b, *w, settings));
        vals.push(r.ok().map(|e| {
            let (v, dv) = var_and_slope(&e);
            last_z = Some(e.z);
            (v, dv, e.z)
        }));
    }
    let samples = omegas.len().saturating_sub(1);
    let mut best: Option<(f64, f64)> = None;
    let mut consider = |w: f64, v: f64| {
        if v.is_finite() && best.is_none_or(|(_, bv)| v < bv) {
            best = Some((w, v));
        }
    };
    for (i, v) in vals.iter().enumerate() {
        if let Some((var, _, _)) = v {
            consider(omegas[i], *var);
        }
    }
    for i in 0..samples {
        let (Some((_, da, za)), Some((_, db, _))) = (vals[i], vals[i + 1]) else { continue };
        if !(da < 0.0 && db > 0.0) {
            continue;
        }
        // Bisection with secant steps on the exact derivative.
        let (mut a, mut bb, mut fa, mut fb) = (omegas[i], omegas[i + 1], da, db);
        let mut z = za;
        for _ in 0..60 {
            let w = if fb != fa {
                (a - fa * (bb - a) / (fb - fa)).clamp(a + 0.01 * (bb - a), bb - 0.01 * (bb - a))
            } else {
                0.5 * (a + bb)
            };
            // A failed solve ends this bracket; the best point so far stays.
            let Ok(e) = solve(m, &z, b, w, settings) else { break };
            z = e.z;
            let (v, dv) = var_and_slope(&e);
            consider(w, v);
            if dv < 0.0 {
                a = w;
                fa = dv;
            } else {
                bb = w;
                fb = dv;
            }
            if bb - a <= 1e-12 * w.abs() {
                break;
            }
        }
    }
    let stop = branch.stop;
    // σ of natural size: each σ_k times Y's unit (1 rad for an angle, the
    // largest |Y| on the branch otherwise) over |b_k|. Below 1e-12 of it
    // everywhere, σ is round-off: the tolerances do not act on Y.
    let y_max = vals
        .iter()
        .zip(&omegas)
        .filter_map(|(v, w)| v.map(|(_, _, z)| response_value_at(m, output, &z, b, *w)))
        .fold(0.0_f64, |a, y| if y.is_finite() { a.max(y.abs()) } else { a });
    let unit = match output {
        Response::Z(i) => M::INFO.natural_size(i, y_max),
        Response::Output(_) => y_max,
    };
    let reference: f64 = active.iter().map(|&k| unit / if b[k] != 0.0 { b[k].abs() } else { 1.0 } * tol.sigma(k)).sum();
    let identically_zero = vals.iter().flatten().count() >= 2
        && vals.iter().flatten().all(|(v, _, _)| !(v.max(0.0).sqrt() > 1e-12 * reference));
    best.map(|(omega, v)| MinSigma { omega, sigma: v.max(0.0).sqrt(), stop, turned_at, identically_zero })
        .ok_or(Error::NoEquilibriumInRange { omega_min: lo, omega_max: hi })
}

/// The part of a traced branch that is a graph over Ω inside [lo, hi], up
/// to its first turn (whose Ω is returned), with `hi` itself when the branch
/// left the range there without turning.
fn graph_part<const NZ: usize>(
    branch: &super::continuation::Branch<NZ>,
    (lo, hi): (f64, f64),
) -> (Vec<(f64, [f64; NZ])>, Option<f64>) {
    let mut trace: Vec<(f64, [f64; NZ])> = Vec::new();
    let mut turned = false;
    let mut turned_at = None;
    for p in &branch.points {
        if let Some(&(w, _)) = trace.last().filter(|&&(w, _)| p.omega <= w) {
            turned = true;
            turned_at = Some(w);
            break;
        }
        if p.omega >= lo && p.omega <= hi {
            trace.push((p.omega, p.z));
        }
    }
    // The range's end, only when the branch left the range there without
    // turning first (past a turn, `hi` would lie on another part of it).
    if let Some(&(w, z)) = trace.last() {
        if !turned && w < hi && matches!(branch.stop, StopReason::LeftRange { omega } if omega > hi) {
            trace.push((hi, z));
        }
    }
    (trace, turned_at)
}
