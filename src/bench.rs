//! Measurements of the library's own functions, medians of repeated
//! batches in one run (so that ratios between rows are meaningful): the
//! numbers behind `spintol bench` (per-model timings and their floors), its
//! `--peers` comparison (the peer implementations' tasks, spintol's side)
//! and `--accuracy` (speed against error of every way to get σ). Use a
//! release build; the criterion benches in benches/ are the careful
//! version.

use crate::error::{Error, Result};
use crate::model::ScalarResidual;
use crate::sensitivity::{sensitivities, sensitivities_to};
use crate::solve::{solve, Settings, WarmPath, WarmStart};
use crate::stats::monte_carlo::{monte_carlo, McSettings, Sampler};
use crate::stats::propagate::first_order_sigma;
use crate::stats::{Tolerance, Tolerances};
use crate::study::Study;
use crate::sweep::natural::natural_sweep;
use crate::sweep::{sweep, ContinuationSettings};
use std::hint::black_box;
use std::time::Instant;

/// Median over `reps` batches of the time per call of `f`, in seconds.
pub fn median_time(mut f: impl FnMut(), per_batch: usize, reps: usize) -> f64 {
    let mut t: Vec<f64> = (0..reps)
        .map(|_| {
            let s = Instant::now();
            for _ in 0..per_batch {
                f();
            }
            s.elapsed().as_secs_f64() / per_batch as f64
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

/// One model's timings, seconds per call (medians), with the floors the
/// generated code sets.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelTimings {
    /// The model.
    pub model: &'static str,
    /// The speed measured at, rad/s.
    pub omega: f64,
    /// The residual F.
    pub residual: f64,
    /// The Jacobian J.
    pub jacobian: f64,
    /// A cold solve from the model's initial guess.
    pub cold_solve: f64,
    /// First-order sensitivities to the toleranced parameters and σ.
    pub sensitivities_and_sigma: f64,
    /// A warm re-solve at perturbed parameters (the Monte Carlo's).
    pub warm_resolve: f64,
    /// 30 000 plain Monte Carlo samples on all cores.
    pub monte_carlo_30000: f64,
    /// Operations of the generated residual.
    pub residual_operations: u32,
    /// Operations of the generated Jacobian.
    pub jacobian_operations: u32,
    /// Newton iterations of the cold solve.
    pub cold_solve_iterations: usize,
    /// The generated evaluations a cold solve needs at least (F and J per
    /// iteration and at the returned point).
    pub cold_solve_floor: f64,
    /// The generated evaluations a warm re-solve needs at least (F per
    /// chord step).
    pub warm_resolve_floor: f64,
    /// F and J together.
    pub residual_jacobian: f64,
    /// Residual evaluations of the warm re-solve.
    pub warm_resolve_residuals: usize,
    /// A modal analysis at the equilibrium: modes, the complete verdict,
    /// every frequency's exact derivatives and σ (None without kinetic
    /// terms).
    pub modes: Option<f64>,
    /// The equilibrium traced by continuation over [Ω/2, Ω] with a
    /// 1 000-point grid.
    pub sweep_1000: f64,
    /// The Campbell diagram over the same branch (orders 1 and 2): the
    /// sweep, the modes at every grid point and the crossings located.
    pub campbell_1000: Option<f64>,
}

/// Timings of one model at a speed where its guess converges, with 1 %
/// normal tolerances on every parameter unless the model file gives some.
pub fn model_timings<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: M,
    omega: f64,
) -> Result<ModelTimings> {
    let set = Settings::default();
    let eq = solve(&m, &M::INITIAL_GUESS, &M::NOMINAL, omega, &set)?;
    let mut tol = Tolerances::from_model(&m);
    if tol.active().is_empty() {
        for k in 0..NP {
            tol.set(k, Some(Tolerance::normal(0.01 * M::NOMINAL[k].abs())));
        }
    }
    let cov = tol.covariance();
    let active = tol.active();
    let sens = sensitivities(&m, &eq);
    let mut f = [0.0; NZ];
    let mut j = [[0.0; NZ]; NZ];
    let residual = median_time(|| m.residual(black_box(&eq.z), black_box(&eq.b), black_box(omega), &mut f), 2000, 21);
    let jacobian = median_time(|| m.jacobian(black_box(&eq.z), black_box(&eq.b), black_box(omega), &mut j), 2000, 21);
    let cold =
        median_time(|| drop(black_box(solve(&m, &M::INITIAL_GUESS, &M::NOMINAL, black_box(omega), &set))), 200, 21);
    let sigma = median_time(
        || _ = black_box(first_order_sigma(&sensitivities_to(&m, black_box(&eq), &active).dz_db, &cov)),
        500,
        21,
    );
    let warm = WarmStart::new(&m, &eq, &sens.dz_db, &set);
    let mut bk = eq.b;
    for k in tol.active() {
        bk[k] += 0.5 * tol.sigma(k);
    }
    let resolve = median_time(|| drop(black_box(warm.solve(black_box(&bk)))), 500, 21);
    // The floors the generated code sets: the evaluations each task needs
    // at least (Newton: F and J per iteration plus F and J at the returned
    // point; a chord re-solve: one F per step plus the final check).
    let chord_residuals = match warm.solve(&bk).map(|w| w.path) {
        Ok(WarmPath::Chord(n)) => n + 1,
        _ => 0,
    };
    let rj = {
        let mut ff = [0.0; NZ];
        median_time(
            || m.residual_jacobian(black_box(&eq.z), black_box(&eq.b), black_box(omega), &mut ff, &mut j),
            2000,
            21,
        )
    };
    let cold_floor = (eq.iterations + 1) as f64 * rj;
    let resolve_floor = chord_residuals as f64 * residual;
    let mc = median_time(
        || drop(black_box(monte_carlo(&m, &eq, &sens, &tol, &McSettings::new(30_000, 1, Sampler::Plain), None))),
        1,
        5,
    );
    let modes = M::KINETIC.then(|| median_time(|| drop(black_box(crate::vibration::analyse(&m, &eq, &tol))), 200, 21));
    let (lo, hi) = (0.5 * omega, omega);
    let cs = ContinuationSettings::new(lo, hi).grid((hi - lo) / 999.0);
    let sweep_1000 = median_time(|| drop(black_box(sweep(&m, &eq.z, &eq.b, (hi, lo), cs.clone(), false))), 1, 5);
    let campbell_1000 = M::KINETIC.then(|| {
        median_time(
            || {
                if let Ok(s) = sweep(&m, &eq.z, &eq.b, (hi, lo), cs.clone(), false) {
                    drop(black_box(crate::vibration::campbell(&m, &eq.b, &s, lo, &[1.0, 2.0], &tol, &set)));
                }
            },
            1,
            5,
        )
    });
    Ok(ModelTimings {
        modes,
        sweep_1000,
        campbell_1000,
        model: M::NAME,
        omega,
        residual,
        jacobian,
        cold_solve: cold,
        sensitivities_and_sigma: sigma,
        warm_resolve: resolve,
        monte_carlo_30000: mc,
        residual_operations: op(M::OPS, "residual"),
        jacobian_operations: op(M::OPS, "jacobian"),
        cold_solve_iterations: eq.iterations,
        cold_solve_floor: cold_floor,
        warm_resolve_floor: resolve_floor,
        residual_jacobian: rj,
        warm_resolve_residuals: chord_residuals,
    })
}

fn op(ops: &[(&str, crate::model::OpCount)], name: &str) -> u32 {
    ops.iter().find(|(n, _)| *n == name).map_or(0, |(_, c)| c.total())
}

/// One method's row of [`speed_against_error`]: time and the spread of
/// |σ − σ_ref| / σ_ref.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The method, in words.
    pub method: String,
    /// Seconds per call (median).
    pub seconds: f64,
    /// Median over seeds (the error itself for deterministic methods).
    pub median_error: f64,
    /// Largest over seeds.
    pub max_error: f64,
}

/// The rows of [`speed_against_error`] with their reference.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedAgainstError {
    /// The reference σ (control-variate Monte Carlo, 2²⁰ samples).
    pub sigma_ref: f64,
    /// Its standard error.
    pub sigma_ref_se: f64,
    /// One row per method.
    pub rows: Vec<Row>,
}

/// Speed against error of every way to get σ of `output` under `param`
/// ± `percent` % (normal) at Ω = 4 rad/s: analytic first and second order,
/// dual numbers, finite differences of re-solves at four steps, and Monte
/// Carlo with four samplers at four sizes (`seeds` seeds each), against a
/// control-variate Monte Carlo with 2²⁰ samples. Every method is timed from
/// the solved nominal equilibrium.
pub fn speed_against_error<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: M,
    output: &str,
    param: &str,
    percent: f64,
    seeds: u64,
) -> Result<SpeedAgainstError> {
    let fail = |e: Error| e;
    let st = Study::new(m, 4.0).tolerance_percent(param, percent).map_err(fail)?;
    let r = M::INFO.z_index(output).map_err(fail)?;
    let k = M::INFO.param_index(param).map_err(fail)?;
    let mut reference = McSettings::new(1 << 20, 7, Sampler::ControlVariate);
    reference.threads = 0;
    let refr = st.monte_carlo(&reference).map_err(fail)?;
    let (sigma_ref, sigma_ref_se) = (refr.outputs[r].sigma, refr.outputs[r].sigma_standard_error);
    let err = |s: f64| ((s - sigma_ref) / sigma_ref).abs();
    let mut rows: Vec<Row> = Vec::new();
    let p = st.propagate().map_err(fail)?;
    let first = p.responses[r].sigma_first_order;
    let second = p.responses[r].sigma_second_order.unwrap_or(f64::NAN);
    // Every method is timed from the solved nominal equilibrium, as Monte
    // Carlo is (its `seconds` exclude the nominal solve).
    let eq = st.equilibrium().map_err(fail)?;
    let cov = st.tolerances().covariance();
    let t_first = median_time(
        || {
            let s = crate::sensitivity::sensitivities_to(st.model(), black_box(&eq), &[k]);
            black_box(crate::stats::propagate::first_order_sigma(&s.dz_db, &cov));
        },
        200,
        11,
    );
    let t_second = median_time(
        || drop(black_box(crate::stats::propagate::propagate(st.model(), black_box(&eq), st.tolerances()))),
        50,
        11,
    );
    rows.push(Row {
        method: "analytic, first order".into(),
        seconds: t_first,
        median_error: err(first),
        max_error: err(first),
    });
    rows.push(Row {
        method: "analytic, second order".into(),
        seconds: t_second,
        median_error: err(second),
        max_error: err(second),
    });
    // First order from dual numbers: Newton's iteration in dual numbers
    // from the equilibrium (every parameter and Ω seeded at once), no
    // generated derivative function.
    let dual = || {
        crate::sensitivity::by_dual_numbers(st.model(), black_box(&eq))
            .map(|s| crate::stats::propagate::first_order_sigma(&s.dz_db, &cov)[r])
    };
    // (A row only where the dual-number iteration settles.)
    if let Ok(sd) = dual() {
        rows.push(Row {
            method: format!("dual numbers, first order ({NP} parameters + Ω)"),
            seconds: median_time(|| _ = black_box(dual()), 50, 11),
            median_error: err(sd),
            max_error: err(sd),
        });
    }
    // First-order σ from central differences of re-solves, relative step h.
    let sigma_k = st.tolerances().sigma(k);
    for h in [1e-2, 1e-4, 1e-6, 1e-8] {
        let fd = || -> Option<f64> {
            let e = &eq;
            let dh = h * st.params()[k].abs();
            let at = |d: f64| {
                let mut b = *st.params();
                b[k] += d;
                solve(st.model(), &e.z, &b, st.omega(), &Settings::default()).ok().map(|x| x.z[r])
            };
            Some(((at(dh)? - at(-dh)?) / (2.0 * dh)).abs() * sigma_k)
        };
        let Some(s) = fd() else { continue };
        let t = median_time(|| _ = black_box(fd()), 20, 11);
        rows.push(Row {
            method: format!("finite differences, h = {h:e}"),
            seconds: t,
            median_error: err(s),
            max_error: err(s),
        });
    }
    for (sampler, sizes) in [
        (Sampler::Plain, [1000, 5000, 30_000, 100_000]),
        (Sampler::LatinHypercube, [1000, 5000, 30_000, 100_000]),
        (Sampler::Sobol, [1024, 4096, 32_768, 131_072]),
        (Sampler::ControlVariate, [1000, 5000, 30_000, 100_000]),
    ] {
        for n in sizes {
            let mut errs = Vec::new();
            let mut times = Vec::new();
            for seed in 0..seeds {
                let res = st.monte_carlo(&McSettings::new(n, 1000 + seed, sampler)).map_err(fail)?;
                errs.push(err(res.outputs[r].sigma));
                times.push(res.seconds);
            }
            errs.sort_by(f64::total_cmp);
            times.sort_by(f64::total_cmp);
            rows.push(Row {
                method: format!("Monte Carlo {}, N = {n}", sampler.name()),
                seconds: times[times.len() / 2],
                median_error: errs[errs.len() / 2],
                max_error: *errs.last().unwrap_or(&f64::NAN),
            });
        }
    }
    Ok(SpeedAgainstError { sigma_ref, sigma_ref_se, rows })
}

/// spintol's times of the peers' tasks for one mechanism, seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tasks {
    /// One cold solve at Ω = 4 rad/s from the model's initial guess.
    pub nominal_solve: f64,
    /// Solve + first-order sensitivity + σ for the one toleranced parameter.
    pub solve_sens_sigma: f64,
    /// 1 000 Ω values, warm-started (natural continuation), σ at each.
    pub sweep_1000_natural: f64,
    /// The same 1 000 values as grid points of a pseudo-arclength sweep
    /// (which also detects and classifies every critical point).
    pub sweep_1000_arclength: f64,
    /// 30 000 plain Monte Carlo samples at Ω = 4 rad/s, all cores.
    pub mc_30000: f64,
    /// The same on one core.
    pub mc_30000_one_core: f64,
}

/// The peers' tasks for model `m` with a 0.3 % normal tolerance (T = 3σ) on
/// parameter `param`, sweeping [`lo`, `hi`].
pub fn peer_tasks<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: M,
    param: &str,
    (lo, hi): (f64, f64),
) -> Result<Tasks> {
    let fail = |e: Error| e;
    let set = Settings::default();
    let k = M::INFO.param_index(param).map_err(fail)?;
    let tol = Tolerances::single(k, Tolerance::normal(0.003 * M::NOMINAL[k].abs()));
    let cov = tol.covariance();
    let active = [k];
    let (z0, b, w) = (M::INITIAL_GUESS, M::NOMINAL, 4.0);
    let eq = solve(&m, &z0, &b, w, &set).map_err(fail)?;
    let nominal_solve = median_time(|| drop(black_box(solve(&m, &z0, &b, black_box(w), &set))), 200, 21);
    let solve_sens_sigma = median_time(
        || {
            if let Ok(e) = solve(&m, &z0, &b, black_box(w), &set) {
                black_box(first_order_sigma(&sensitivities_to(&m, &e, &active).dz_db, &cov));
            }
        },
        200,
        21,
    );
    let omegas: Vec<f64> = (0..1000).map(|i| lo + (hi - lo) * i as f64 / 999.0).collect();
    let sweep_1000_natural = median_time(
        || {
            for e in natural_sweep(&m, &z0, &b, &omegas, &set).into_iter().flatten() {
                black_box(first_order_sigma(&sensitivities_to(&m, &e, &active).dz_db, &cov));
            }
        },
        1,
        11,
    );
    let mut cs = ContinuationSettings::new(lo, hi).grid((hi - lo) / 999.0);
    cs.tolerances = Some(tol.clone());
    let sweep_1000_arclength = median_time(|| drop(black_box(sweep(&m, &z0, &b, (lo, hi), cs.clone(), false))), 1, 11);
    let sens = sensitivities(&m, &eq);
    let mc = |threads: usize| {
        let mut s = McSettings::new(30_000, 1, Sampler::Plain);
        s.threads = threads;
        median_time(|| drop(black_box(monte_carlo(&m, &eq, &sens, &tol, &s, None))), 1, 7)
    };
    Ok(Tasks {
        nominal_solve,
        solve_sens_sigma,
        sweep_1000_natural,
        sweep_1000_arclength,
        mc_30000: mc(0),
        mc_30000_one_core: mc(1),
    })
}
