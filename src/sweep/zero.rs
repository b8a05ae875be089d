//! Zero-sensitivity speeds (SPEC §1, item 4): the Ω at which ∂Y/∂b = 0 for
//! an output Y and a parameter b, so that b's tolerance has no first-order
//! effect on Y. Bracketed on a sweep of the branch, then refined by Newton
//! with the exact derivative d(∂Y/∂b)/dΩ = ∂²Y/∂b∂Ω from the second-order
//! sensitivities (bisection keeps it inside the bracket). Also the speed
//! that minimizes the combined first-order σ of several parameters, from the
//! exact derivative d(gᵀCg)/dΩ = 2 gᵀ C ∂g/∂Ω.

use crate::error::{Error, Result};
use crate::model::Model;
use crate::sensitivity::{second_order, sensitivities, SecondOrder, Sensitivities};
use crate::solve::{solve, Equilibrium, Settings};
use crate::stats::Tolerances;

/// The branch followed by natural continuation: the equilibrium at each Ω
/// in `omegas`, warm-started from the previous one with the tangent
/// predictor dz/dΩ. None where the solve failed (the sweep goes on from the
/// last good point).
pub fn natural_sweep<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    b: &[f64; NP],
    z0: &[f64; NZ],
    omegas: &[f64],
    settings: &Settings,
) -> Vec<Option<Equilibrium<NZ, NP>>> {
    let mut out = Vec::with_capacity(omegas.len());
    let mut last: Option<(Equilibrium<NZ, NP>, [f64; NZ])> = None;
    for &w in omegas {
        let guess = match &last {
            Some((e, dzdw)) => std::array::from_fn(|i| e.z[i] + dzdw[i] * (w - e.omega)),
            None => *z0,
        };
        let r = solve(m, w, b, &guess, settings).or_else(|_| match &last {
            Some((e, _)) => solve(m, w, b, &e.z, settings),
            None => Err(Error::InvalidInput("no start".into())),
        });
        match r {
            Ok(e) => {
                let s = sensitivities(m, &e);
                last = Some((e, s.dz_domega));
                out.push(Some(e));
            }
            Err(_) => out.push(None),
        }
    }
    out
}

/// A speed where ∂Y/∂b vanishes.
#[derive(Debug, Clone, PartialEq)]
pub struct ZeroSpeed<const NZ: usize> {
    pub omega: f64,
    pub z: [f64; NZ],
    /// ∂²Y/∂b∂Ω there (how fast the sensitivity grows away from it).
    pub slope: f64,
    pub newton_iterations: usize,
}

fn sens_at<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    b: &[f64; NP],
    guess: &[f64; NZ],
    w: f64,
    params: &[usize],
    settings: &Settings,
) -> Result<(Equilibrium<NZ, NP>, Sensitivities<NZ, NP>, SecondOrder<NZ, NP>)> {
    let e = solve(m, w, b, guess, settings)?;
    let s = sensitivities(m, &e);
    let so = second_order(m, &e, &s, params);
    Ok((e, s, so))
}

/// Every Ω in [lo, hi] where ∂z_output/∂b_param = 0 on the branch through
/// `z0` (solved at `lo`), found on a sweep of `samples` intervals.
pub fn zero_sensitivity_speeds<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    b: &[f64; NP],
    z0: &[f64; NZ],
    range: (f64, f64),
    output: usize,
    param: usize,
    samples: usize,
    settings: &Settings,
) -> Result<Vec<ZeroSpeed<NZ>>> {
    let (lo, hi) = range;
    if !(lo < hi) || samples < 2 || output >= NZ || param >= NP {
        return Err(Error::InvalidInput(format!("zero search needs lo < hi, at least 2 intervals and valid indices (got [{lo}, {hi}], {samples}, output {output}, parameter {param})")));
    }
    let omegas: Vec<f64> = (0..=samples).map(|i| lo + (hi - lo) * i as f64 / samples as f64).collect();
    let sweep = natural_sweep(m, b, z0, &omegas, settings);
    let ys: Vec<Option<(f64, [f64; NZ])>> =
        sweep.iter().map(|e| e.as_ref().map(|e| (sensitivities(m, e).dz_db[output][param], e.z))).collect();
    let mut out = Vec::new();
    for i in 0..samples {
        let (Some((ya, za)), Some((yb, _))) = (ys[i], ys[i + 1]) else { continue };
        if ya == 0.0 || ya.signum() == yb.signum() {
            continue;
        }
        let (mut a, mut bb) = (omegas[i], omegas[i + 1]);
        let mut fa = ya;
        let mut w = a - ya * (bb - a) / (yb - ya);
        let mut z = za;
        let mut found = None;
        for it in 1..=50 {
            let (e, s, so) = sens_at(m, b, &z, w, &[param], settings)?;
            let y = s.dz_db[output][param];
            let dy = so.d2z_db_domega[output][param];
            z = e.z;
            if y.signum() == fa.signum() {
                a = w;
                fa = y;
            } else {
                bb = w;
            }
            let scale = ya.abs().max(yb.abs());
            if y.abs() <= 1e-13 * scale || (bb - a) <= 1e-14 * w.abs() {
                found = Some(ZeroSpeed { omega: w, z, slope: dy, newton_iterations: it });
                break;
            }
            let newton = w - y / dy;
            w = if dy != 0.0 && newton > a && newton < bb { newton } else { 0.5 * (a + bb) };
        }
        if let Some(f) = found {
            out.push(f);
        }
    }
    Ok(out)
}

/// The speed in [lo, hi] minimizing the combined first-order σ of output
/// `output` under `tol`, with the σ there.
pub fn min_sigma_speed<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    b: &[f64; NP],
    z0: &[f64; NZ],
    range: (f64, f64),
    output: usize,
    tol: &Tolerances<NP>,
    samples: usize,
    settings: &Settings,
) -> Result<(f64, f64)> {
    let (lo, hi) = range;
    if !(lo < hi) || samples < 2 {
        return Err(Error::InvalidInput(format!(
            "σ minimization needs lo < hi and at least 2 intervals, got [{lo}, {hi}], {samples}"
        )));
    }
    let c = tol.covariance();
    let active = tol.active();
    let var_and_slope = |e: &Equilibrium<NZ, NP>| {
        let s = sensitivities(m, e);
        let so = second_order(m, e, &s, &active);
        let g = &s.dz_db[output];
        let dg = &so.d2z_db_domega[output];
        let (mut v, mut dv) = (0.0, 0.0);
        for &i in &active {
            for &j in &active {
                v += g[i] * c[i][j] * g[j];
                dv += 2.0 * g[i] * c[i][j] * dg[j];
            }
        }
        (v, dv)
    };
    let omegas: Vec<f64> = (0..=samples).map(|i| lo + (hi - lo) * i as f64 / samples as f64).collect();
    let sweep = natural_sweep(m, b, z0, &omegas, settings);
    let vals: Vec<Option<(f64, f64, [f64; NZ])>> = sweep
        .iter()
        .map(|e| {
            e.as_ref().map(|e| {
                let (v, dv) = var_and_slope(e);
                (v, dv, e.z)
            })
        })
        .collect();
    let mut best: Option<(f64, f64)> = None;
    let mut consider = |w: f64, v: f64| {
        if best.is_none_or(|(_, bv)| v < bv) {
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
            let e = solve(m, w, b, &z, settings)?;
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
    best.map(|(w, v)| (w, v.max(0.0).sqrt()))
        .ok_or_else(|| Error::InvalidInput("no equilibrium found in the Ω range".into()))
}
