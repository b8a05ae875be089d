//! Monte Carlo over the tolerances: draw b, re-solve the equilibrium for each
//! sample (warm-started from the nominal one, [`crate::solve::resolve`]),
//! and take sample statistics.
//!
//! Reproducible from the seed and independent of the number of threads: all
//! inputs are drawn up front in sample order, each sample's solve depends on
//! its inputs only, and results are reduced in sample order.
//!
//! Samplers:
//! - `Plain`: independent draws.
//! - `LatinHypercube`: each parameter's N draws stratified into N equal-probability cells.
//! - `Sobol`: 8 independently scrambled Sobol nets of N/8 points (N a power of
//!   two); σ is estimated from all points, its standard error from the spread
//!   of the 8 replicates.
//! - `ControlVariate`: plain draws, with the linear model X = g·(b − b̄) from the
//!   exact sensitivities as control variate, whose variance gᵀCg and mean 0 are
//!   known exactly: σ̂² = gᵀCg + (s²_Y − s²_X).
//!
//! Branch test: a sample that converged by the chord iteration with the
//! nominal factorization is on the nominal branch (see `resolve`). A sample
//! that needed full Newton counts as having jumped branch if the sign of
//! det J at its solution differs from the nominal one (a fold or bifurcation
//! lies between them), or if its coordinates lie farther from the first-order
//! predictor than the predictor lies from the nominal point, plus 10⁻³ in
//! units of (|q_i| + 1) (a distinct, e.g. mirror-image, solution). Failed and
//! jumped samples are counted and reported, and left out of the statistics.

use super::propagate::first_order_sigma;
use super::{probit, sobol, Tolerances};
use crate::error::{Error, Result};
use crate::linalg::cholesky;
use crate::model::{z_names, Model, ToleranceDistribution};
use crate::sensitivity::{second_order, Sensitivities};
use crate::solve::{Equilibrium, Settings, WarmPath, WarmStart};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sampler {
    Plain,
    LatinHypercube,
    Sobol,
    ControlVariate,
}

impl Sampler {
    pub fn name(&self) -> &'static str {
        match self {
            Sampler::Plain => "plain",
            Sampler::LatinHypercube => "lhs",
            Sampler::Sobol => "sobol",
            Sampler::ControlVariate => "control-variate",
        }
    }
}

/// Spec limits on one entry of z: the fraction of samples outside is reported.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpecLimit {
    pub index: usize,
    pub lower: Option<f64>,
    pub upper: Option<f64>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct McSettings {
    pub samples: usize,
    pub seed: u64,
    pub sampler: Sampler,
    /// Worker threads; 0 means all cores.
    pub threads: usize,
    pub spec_limits: Vec<SpecLimit>,
    pub newton: Settings,
    /// Accuracy of each sample's solution as a fraction of the output's
    /// first-order σ (default 1e-6: a bias at most 1e-6 σ per sample, far
    /// below the sampling error of any feasible N). 0 solves every sample to
    /// the Newton residual tolerance instead.
    pub sample_accuracy: f64,
}

impl McSettings {
    pub fn new(samples: usize, seed: u64, sampler: Sampler) -> McSettings {
        McSettings {
            samples,
            seed,
            sampler,
            threads: 0,
            spec_limits: Vec::new(),
            newton: Settings::default(),
            sample_accuracy: 1e-6,
        }
    }
}

/// Quantile levels reported: ±3σ, ±2σ (95 %) and the median of a normal.
pub const QUANTILES: [f64; 5] = [0.00135, 0.025, 0.5, 0.975, 0.99865];

#[derive(Debug, Clone, PartialEq)]
pub struct McOutput {
    pub name: String,
    pub mean: f64,
    pub sigma: f64,
    /// Standard error of `sigma` (see the module doc for each sampler).
    pub sigma_standard_error: f64,
    /// (level, value) at [`QUANTILES`].
    pub quantiles: Vec<(f64, f64)>,
    /// Fraction of the valid samples outside the spec limits, if any were given.
    pub outside_fraction: Option<f64>,
    /// Accuracy of each sample's solution in this output: a σ below about
    /// this is solver noise, not spread.
    pub resolution: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct McResult {
    pub sampler: Sampler,
    pub samples: usize,
    /// Samples that converged on the nominal branch (used in the statistics).
    pub valid: usize,
    /// Samples whose solve failed.
    pub failed: usize,
    /// Samples that converged on another branch.
    pub branch_jumps: usize,
    /// Samples that needed full Newton (the chord iteration did not contract).
    pub newton_fallbacks: usize,
    /// The first few failure messages.
    pub failure_messages: Vec<String>,
    pub outputs: Vec<McOutput>,
    pub seconds: f64,
}

#[derive(Clone, Copy)]
struct SampleOut<const NZ: usize> {
    z: [f64; NZ],
    /// The first-order prediction (dz/db)·Δb: the control variate, and the
    /// yardstick of the branch test.
    linear: [f64; NZ],
    status: Status,
    fallback: bool,
}

/// Samples per block of work (and per plain-sampling seed).
const BLOCK: usize = 256;

/// The seed of one block of plain draws (SplitMix64 of the run's seed and
/// the block index).
fn block_seed(seed: u64, block: usize) -> u64 {
    let mut z = seed ^ (block as u64).wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Status {
    Valid,
    Failed,
    Jumped,
}

/// Independent scramblings in a Sobol run (for its standard error).
const SOBOL_REPLICATES: usize = 8;

/// Progress callback: (samples done, samples in all).
pub type Progress<'a> = &'a (dyn Fn(usize, usize) + Sync);

/// Runs the Monte Carlo study around a solved nominal equilibrium.
pub fn monte_carlo<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    nominal: &Equilibrium<NZ, NP>,
    sens: &Sensitivities<NZ, NP>,
    tol: &Tolerances<NP>,
    settings: &McSettings,
    progress: Option<Progress>,
) -> Result<McResult> {
    let start = Instant::now();
    let names: Vec<&str> = M::PARAMETERS.iter().map(|p| p.name).collect();
    tol.validate(&names)?;
    let n = settings.samples;
    if n < 2 {
        return Err(Error::InvalidInput(format!("Monte Carlo needs at least 2 samples, got {n}")));
    }
    if settings.sampler == Sampler::Sobol && (!n.is_power_of_two() || n < 8 * SOBOL_REPLICATES) {
        return Err(Error::InvalidInput(format!(
            "Sobol sampling needs N a power of two and at least {}, got {n}",
            8 * SOBOL_REPLICATES
        )));
    }
    let active = tol.active();
    let d = active.len();
    if settings.sampler == Sampler::Sobol && d > sobol::MAX_DIMENSION {
        return Err(Error::InvalidInput(format!(
            "Sobol sampling supports at most {} toleranced parameters, got {d}",
            sobol::MAX_DIMENSION
        )));
    }

    // Standardized inputs: ξ ~ N(0, R) for normal parameters, u ~ U(−1, 1) for uniform ones.
    let uniform_dims: Vec<bool> = active
        .iter()
        .map(|&k| matches!(tol.entries[k].map(|t| t.distribution), Some(ToleranceDistribution::Uniform)))
        .collect();
    // Stratified and quasi-random designs are drawn up front (they are
    // global); plain draws are made per block inside the workers, each block
    // from its own seed, so that the numbers do not depend on the threads.
    let designed = match settings.sampler {
        Sampler::LatinHypercube | Sampler::Sobol => Some(standard_inputs(settings, n, &uniform_dims)),
        Sampler::Plain | Sampler::ControlVariate => None,
    };
    let correlated = tol.is_correlated();
    let mut chol = vec![0.0; d * d];
    if correlated {
        let mut r = [[0.0; NP]; NP];
        for k in 0..NP {
            r[k][k] = 1.0;
        }
        for (a, &i) in active.iter().enumerate() {
            for (c, &j) in active.iter().enumerate() {
                r[a][c] = tol.correlation[i][j];
            }
        }
        let l = cholesky(&r).map_err(|_| Error::InvalidInput("correlation matrix is not positive definite".into()))?;
        for a in 0..d {
            for c in 0..d {
                chol[a * d + c] = l[a][c];
            }
        }
    }
    let scale: Vec<f64> = active
        .iter()
        .enumerate()
        .map(|(a, &k)| {
            let t = tol.entries[k].expect("active parameters are toleranced");
            if uniform_dims[a] {
                t.half_width
            } else {
                t.sigma()
            }
        })
        .collect();
    // Parameters of one sample from its standardized draws.
    let params_of = |xi: &[f64]| -> [f64; NP] {
        let mut b = nominal.b;
        for (a, &k) in active.iter().enumerate() {
            let x = if correlated { (0..=a).map(|c| chol[a * d + c] * xi[c]).sum::<f64>() } else { xi[a] };
            b[k] += scale[a] * x;
        }
        b
    };

    // Per-sample accuracy: the step tolerance (a fraction of each output's
    // first-order σ), never finer than the Newton residual tolerance allows.
    let sig_lin = first_order_sigma(&sens.dz_db, &tol.covariance());
    let step_tol: [f64; NZ] =
        std::array::from_fn(|i| (settings.sample_accuracy * sig_lin[i]).max(1e-14 * (nominal.z[i].abs() + 1.0)));
    let zscale = nominal.z[..M::NQ].iter().fold(1.0_f64, |m, x| m.max(x.abs()));
    let resolution: [f64; NZ] = std::array::from_fn(|i| step_tol[i].max(settings.newton.residual_tolerance * zscale));

    // The second-order predictor for the toleranced parameters (exact
    // second-order sensitivities, computed once).
    let second = second_order(model, nominal, sens, &active);

    // Solve in parallel, deterministic per sample.
    let mut out = vec![SampleOut { z: [0.0; NZ], linear: [0.0; NZ], status: Status::Failed, fallback: false }; n];
    let messages: Mutex<Vec<(usize, String)>> = Mutex::new(Vec::new());
    let threads = if settings.threads == 0 {
        std::thread::available_parallelism().map_or(1, |t| t.get())
    } else {
        settings.threads
    };
    let done = AtomicUsize::new(0);
    {
        let queue = Mutex::new(out.chunks_mut(BLOCK).enumerate());
        let det0 = nominal.lu.determinant_sign();
        let mut warm =
            WarmStart::new(model, nominal, &sens.dz_db, &settings.newton).with_second_order(&active, &second.d2z_db2);
        if settings.sample_accuracy > 0.0 {
            warm = warm.with_step_tolerance(step_tol);
        }
        std::thread::scope(|scope| {
            for _ in 0..threads.max(1) {
                scope.spawn(|| {
                    let mut xi = vec![0.0; d];
                    loop {
                        let next = queue.lock().expect("queue lock").next();
                        let Some((block, chunk)) = next else { break };
                        let mut rng = StdRng::seed_from_u64(block_seed(settings.seed, block));
                        for (o, slot) in chunk.iter_mut().enumerate() {
                            let s = block * BLOCK + o;
                            match &designed {
                                Some(u) => xi.copy_from_slice(&u[s * d..(s + 1) * d]),
                                None => {
                                    for (a, x) in xi.iter_mut().enumerate() {
                                        *x = if uniform_dims[a] {
                                            rng.gen_range(-1.0..1.0)
                                        } else {
                                            rng.sample(StandardNormal)
                                        };
                                    }
                                }
                            }
                            let b = params_of(&xi);
                            // The first-order change serves three times: predictor,
                            // control variate and branch test.
                            slot.linear = warm.linear(&b);
                            match warm.solve_from(&b, warm.predict_from_linear(&b, &slot.linear)) {
                                Ok(w) => {
                                    slot.z = w.z;
                                    slot.fallback = matches!(w.path, WarmPath::Newton(_));
                                    let jump = slot.fallback
                                        && jumped::<M, NZ, NP>(nominal, &slot.linear, &w.z, w.det_sign, det0);
                                    slot.status = if jump { Status::Jumped } else { Status::Valid };
                                }
                                Err(e) => {
                                    slot.status = Status::Failed;
                                    let mut m = messages.lock().expect("message lock");
                                    if m.len() < 64 {
                                        m.push((s, e.to_string()));
                                    }
                                }
                            }
                        }
                        let now = done.fetch_add(chunk.len(), Ordering::Relaxed) + chunk.len();
                        if let Some(p) = progress {
                            p(now, n);
                        }
                    }
                });
            }
        });
    }
    let mut failure_messages = messages.into_inner().expect("message lock");
    failure_messages.sort_by_key(|m| m.0);
    let failure_messages: Vec<String> =
        failure_messages.into_iter().take(5).map(|(s, m)| format!("sample {s}: {m}")).collect();

    let status: Vec<Status> = out.iter().map(|o| o.status).collect();
    let valid_idx: Vec<usize> = (0..n).filter(|&s| status[s] == Status::Valid).collect();
    let nv = valid_idx.len();
    let failed = status.iter().filter(|&&s| s == Status::Failed).count();
    let branch_jumps = status.iter().filter(|&&s| s == Status::Jumped).count();
    if nv < 2 {
        let first_failure = failure_messages.first().cloned().unwrap_or_default();
        return Err(Error::MonteCarloFailed { valid: nv, failed, branch_jumps, first_failure });
    }
    // Statistics of each output, the outputs spread over the threads.
    let names = z_names::<M, NZ, NP>();
    let stats_of = |r: usize| -> McOutput {
        let y: Vec<f64> = valid_idx.iter().map(|&s| out[s].z[r]).collect();
        let (mean, var) = mean_var(&y);
        let m4 = y.iter().map(|v| (v - mean).powi(4)).sum::<f64>() / nv as f64;
        let m2 = var * (nv as f64 - 1.0) / nv as f64;
        let kurt = if m2 > 0.0 { m4 / (m2 * m2) } else { 3.0 };
        let iid_se = var.sqrt() * ((kurt - 1.0).max(0.0) / (4.0 * nv as f64)).sqrt();
        let (mean, sigma, se) = match settings.sampler {
            Sampler::Plain | Sampler::LatinHypercube => (mean, var.sqrt(), iid_se),
            Sampler::Sobol => {
                let per = n / SOBOL_REPLICATES;
                let mut reps = Vec::new();
                for rep in 0..SOBOL_REPLICATES {
                    let ys: Vec<f64> = (rep * per..(rep + 1) * per)
                        .filter(|&s| status[s] == Status::Valid)
                        .map(|s| out[s].z[r])
                        .collect();
                    if ys.len() >= 2 {
                        reps.push(mean_var(&ys).1.sqrt());
                    }
                }
                let (_, rv) = if reps.len() >= 2 { mean_var(&reps) } else { (0.0, f64::NAN) };
                (mean, var.sqrt(), (rv / reps.len() as f64).sqrt())
            }
            Sampler::ControlVariate => {
                let x: Vec<f64> = valid_idx.iter().map(|&s| out[s].linear[r]).collect();
                let (xm, xv) = mean_var(&x);
                let var_cv = (sig_lin[r].powi(2) + var - xv).max(0.0);
                let dev: Vec<f64> = y.iter().zip(&x).map(|(yi, xi)| (yi - mean).powi(2) - (xi - xm).powi(2)).collect();
                let (_, dvar) = mean_var(&dev);
                let se_var = (dvar / nv as f64).sqrt();
                let sigma = var_cv.sqrt();
                (mean - xm, sigma, if sigma > 0.0 { se_var / (2.0 * sigma) } else { 0.0 })
            }
        };
        let quantiles = quantiles(&y, &QUANTILES);
        let limits: Vec<&SpecLimit> = settings.spec_limits.iter().filter(|l| l.index == r).collect();
        let outside_fraction = (!limits.is_empty()).then(|| {
            let outside = y
                .iter()
                .filter(|&&v| {
                    limits.iter().any(|l| l.lower.is_some_and(|lo| v < lo) || l.upper.is_some_and(|hi| v > hi))
                })
                .count();
            outside as f64 / nv as f64
        });
        McOutput {
            name: names[r].clone(),
            mean,
            sigma,
            sigma_standard_error: se,
            quantiles,
            outside_fraction,
            resolution: resolution[r],
        }
    };
    let next = AtomicUsize::new(0);
    let slots: Vec<Mutex<Option<McOutput>>> = (0..NZ).map(|_| Mutex::new(None)).collect();
    std::thread::scope(|scope| {
        for _ in 0..threads.clamp(1, NZ.max(1)) {
            scope.spawn(|| loop {
                let r = next.fetch_add(1, Ordering::Relaxed);
                if r >= NZ {
                    break;
                }
                *slots[r].lock().expect("slot lock") = Some(stats_of(r));
            });
        }
    });
    let outputs: Vec<McOutput> =
        slots.into_iter().map(|m| m.into_inner().expect("slot lock").expect("every output computed")).collect();
    Ok(McResult {
        sampler: settings.sampler,
        samples: n,
        valid: nv,
        failed,
        branch_jumps,
        newton_fallbacks: out.iter().filter(|o| o.fallback).count(),
        failure_messages,
        outputs,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Standardized draws for every sample and dimension, row-major: N(0, 1)
/// for normal parameters, U(−1, 1) for uniform ones. Plain draws come from
/// rand_distr directly; stratified and quasi-random ones are uniforms in
/// (0, 1) mapped through the inverse normal CDF.
fn standard_inputs(settings: &McSettings, n: usize, uniform_dims: &[bool]) -> Vec<f64> {
    let d = uniform_dims.len();
    let mut rng = StdRng::seed_from_u64(settings.seed);
    let map = |u: Vec<f64>| -> Vec<f64> {
        u.iter().enumerate().map(|(i, &u)| if uniform_dims[i % d] { 2.0 * u - 1.0 } else { probit(u) }).collect()
    };
    match settings.sampler {
        Sampler::Plain | Sampler::ControlVariate => (0..n * d)
            .map(|i| if uniform_dims[i % d] { rng.gen_range(-1.0..1.0) } else { rng.sample(StandardNormal) })
            .collect(),
        Sampler::LatinHypercube => {
            let mut u = vec![0.0; n * d];
            for a in 0..d {
                let mut perm: Vec<usize> = (0..n).collect();
                for i in (1..n).rev() {
                    let j = rng.gen_range(0..=i);
                    perm.swap(i, j);
                }
                for s in 0..n {
                    u[s * d + a] = (perm[s] as f64 + rng.gen::<f64>().clamp(1e-12, 1.0 - 1e-12)) / n as f64;
                }
            }
            map(u)
        }
        Sampler::Sobol => {
            let per = n / SOBOL_REPLICATES;
            let mut u = Vec::with_capacity(n * d);
            for _ in 0..SOBOL_REPLICATES {
                u.extend(sobol::scrambled_points(per, d, &mut rng));
            }
            map(u)
        }
    }
}

fn jumped<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    nominal: &Equilibrium<NZ, NP>,
    linear: &[f64; NZ],
    z: &[f64; NZ],
    det_sign: Option<f64>,
    det0: f64,
) -> bool {
    if det_sign.is_some_and(|s| s != det0) {
        return true;
    }
    (0..M::NQ).any(|i| {
        let pred = nominal.z[i] + linear[i];
        (z[i] - pred).abs() > linear[i].abs() + 1e-3 * (nominal.z[i].abs() + 1.0)
    })
}

fn mean_var(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var)
}

/// Quantiles at ascending `levels` by linear interpolation between order
/// statistics (type 7), by successive selection in the part of the data not
/// yet partitioned: O(N) in all rather than a sort. Selection runs on integer
/// keys that order like the floats (IEEE 754 total order), which compare
/// faster than `f64::total_cmp`.
fn quantiles(x: &[f64], levels: &[f64]) -> Vec<(f64, f64)> {
    let key = |v: f64| {
        let b = v.to_bits() as i64;
        b ^ ((((b >> 63) as u64) >> 1) as i64)
    };
    let unkey = |k: i64| f64::from_bits((k ^ ((((k >> 63) as u64) >> 1) as i64)) as u64);
    let mut keys: Vec<i64> = x.iter().map(|&v| key(v)).collect();
    let n = keys.len();
    let mut out = Vec::with_capacity(levels.len());
    let mut start = 0;
    for &p in levels {
        let h = (n - 1) as f64 * p;
        let lo = (h.floor() as usize).max(start);
        let (_, &mut a, rest) = keys[start..].select_nth_unstable(lo - start);
        let a = unkey(a);
        let frac = h - lo as f64;
        let v = if frac > 0.0 && !rest.is_empty() {
            a + frac * (unkey(*rest.iter().min().expect("non-empty")) - a)
        } else {
            a
        };
        out.push((p, v));
        start = lo;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::quantiles;

    #[test]
    fn quantiles_interpolate_order_statistics() {
        let x: Vec<f64> = (0..101).rev().map(|i| f64::from(i) - 50.0).collect();
        let q = quantiles(&x, &[0.0, 0.025, 0.5, 0.975, 1.0]);
        assert_eq!(q.iter().map(|p| p.1).collect::<Vec<_>>(), vec![-50.0, -47.5, 0.0, 47.5, 50.0]);
    }
}
