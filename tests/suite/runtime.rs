//! The runtime against independent computations: sensitivities against
//! finite differences of full re-solves, statistics against Monte Carlo,
//! determinism, and the typed failure paths.

use crate::common;

use common::{assert_close, assert_close_abs, richardson};
use spintol::models::{bead_on_hoop::BeadOnHoop, double_pendulum::DoublePendulum, governor::Governor};
use spintol::sensitivity::{second_order, sensitivities};
use spintol::solve::{solve, Settings, Stability};
use spintol::stats::monte_carlo::{monte_carlo, McSettings, Sampler};
use spintol::stats::propagate::propagate;
use spintol::stats::{Tolerance, Tolerances};
use spintol::{Error, Model, Study};

/// Seed of every Monte Carlo comparison in this file.
const SEED: u64 = 20261214;

fn solved<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: M,
    w: f64,
    b: &[f64; NP],
    guess: &[f64; NZ],
) -> [f64; NZ] {
    solve(&m, guess, b, w, &Settings::default()).expect("re-solve").z
}

/// dz/db and dz/dΩ against Richardson central differences of full re-solves,
/// and the exact second order against differences of the first order.
fn check_sensitivities<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(m: M, w: f64) {
    let eq = solve(&m, &M::INITIAL_GUESS, &M::NOMINAL, w, &Settings::default()).unwrap();
    let s = sensitivities(&m, &eq);
    let all: Vec<usize> = (0..NP).collect();
    let so = second_order(&m, &eq, &s, &all);
    let bump = |k: usize, t: f64| {
        let mut b = M::NOMINAL;
        b[k] += t;
        b
    };
    for k in 0..NP {
        let h = 1e-4 * M::NOMINAL[k].abs();
        let fd = richardson(|t| solved(m, w, &bump(k, t), &eq.z).to_vec(), h);
        let exact: Vec<f64> = (0..NZ).map(|r| s.dz_db[r][k]).collect();
        assert_close(&format!("{} dz/d{}", M::NAME, M::PARAMETERS[k].name), &exact, &fd, 1e-6, 1e-4);
        // Second order: d/db_k of dz/db_l for every l.
        let fd2 = richardson(
            |t| {
                let e = solve(&m, &eq.z, &bump(k, t), w, &Settings::default()).unwrap();
                let s2 = sensitivities(&m, &e);
                (0..NZ).flat_map(|r| (0..NP).map(move |l| s2.dz_db[r][l])).collect()
            },
            h,
        );
        let exact2: Vec<f64> =
            (0..NZ).flat_map(|r| (0..NP).map(move |l| (r, l))).map(|(r, l)| so.d2z_db2[r][l][k]).collect();
        // Round-off of differencing first-order sensitivities: ~ε max|dz/db| / h.
        let first_scale = s.dz_db.iter().flatten().fold(0.0_f64, |a, x| a.max(x.abs()));
        let noise = 1e3 * f64::EPSILON * first_scale / h;
        assert_close_abs(&format!("{} d²z/db d{}", M::NAME, M::PARAMETERS[k].name), &exact2, &fd2, 1e-6, 1e-4, noise);
    }
    let fd = richardson(|t| solved(m, w + t, &M::NOMINAL, &eq.z).to_vec(), 1e-4 * w);
    assert_close(&format!("{} dz/dΩ", M::NAME), &s.dz_domega, &fd, 1e-6, 1e-4);
    let fd2 = richardson(
        |t| {
            let e = solve(&m, &eq.z, &M::NOMINAL, w + t, &Settings::default()).unwrap();
            let s2 = sensitivities(&m, &e);
            let mut v: Vec<f64> = s2.dz_domega.to_vec();
            v.extend((0..NZ).flat_map(|r| (0..NP).map(move |l| s2.dz_db[r][l])));
            v
        },
        1e-4 * w,
    );
    let mut exact: Vec<f64> = so.d2z_domega2.to_vec();
    exact.extend((0..NZ).flat_map(|r| (0..NP).map(move |l| so.d2z_db_domega[r][l])));
    assert_close(&format!("{} d²z/dΩ²", M::NAME), &exact, &fd2, 1e-6, 1e-4);
}

#[test]
fn sensitivities_match_finite_differences_of_re_solves() {
    check_sensitivities(DoublePendulum, 4.0);
    check_sensitivities(Governor, 4.0);
    check_sensitivities(BeadOnHoop, 6.0);
}

/// SPEC §4 study A and §5 study B1 at Ω = 4 rad/s: analytic first-order σ
/// against Monte Carlo (N = 30 000, seed SEED), within 4 standard errors.
#[test]
fn first_order_sigma_agrees_with_monte_carlo() {
    let a = Study::new(DoublePendulum, 4.0).tolerance("L1", Tolerance::normal(0.003 * 1.0)).unwrap();
    let b1 = Study::new(Governor, 4.0).tolerance("k", Tolerance::normal(0.003 * 1000.0)).unwrap();
    let mc = McSettings::new(30_000, SEED, Sampler::Plain);
    let (pa, ma) = (a.propagate().unwrap(), a.monte_carlo(&mc).unwrap());
    let (pb, mb) = (b1.propagate().unwrap(), b1.monte_carlo(&mc).unwrap());
    for (p, m, idx) in [(&pa.responses, &ma, vec![0, 1]), (&pb.responses, &mb, vec![0, 1, 3])] {
        assert_eq!(m.valid, 30_000, "no sample may fail or jump at 0.3 %");
        for r in idx {
            let (an, o) = (p[r].sigma_first_order, &m.outputs[r]);
            assert!(an > 0.0);
            assert!(
                (an - o.sigma).abs() <= 4.0 * o.sigma_standard_error,
                "{}: analytic {an:e}, Monte Carlo {:e} ± {:e}",
                o.name,
                o.sigma,
                o.sigma_standard_error
            );
            // The standard error is the textbook one for normal output, 1/√(2N).
            assert!((o.sigma_standard_error / o.sigma - 1.0 / (2.0 * 30_000f64).sqrt()).abs() < 2e-4);
        }
    }
}

/// Correlated normal inputs: k and the ball mass with ρ = 0.8. The
/// correlation changes σ(d) by more than 20 %, and gᵀCg follows it.
#[test]
fn correlated_inputs_agree_with_monte_carlo() {
    let base = Study::new(Governor, 4.0)
        .tolerance("k", Tolerance::normal(30.0))
        .unwrap()
        .tolerance("m_ball", Tolerance::normal(0.03))
        .unwrap();
    let corr = base.clone().correlate("k", "m_ball", 0.8).unwrap();
    let s_ind = base.propagate().unwrap().responses[0].sigma_first_order;
    let p = corr.propagate().unwrap();
    let s_cor = p.responses[0].sigma_first_order;
    assert!((s_cor / s_ind - 1.0).abs() > 0.2, "correlation should change σ(d) by > 20 %: {s_ind:e} → {s_cor:e}");
    let mc = corr.monte_carlo(&McSettings::new(30_000, SEED, Sampler::Plain)).unwrap();
    for r in [0, 1, 3] {
        let o = &mc.outputs[r];
        let an = p.responses[r].sigma_first_order;
        assert!(
            (an - o.sigma).abs() <= 4.0 * o.sigma_standard_error,
            "{}: analytic {an:e}, MC {:e} ± {:e}",
            o.name,
            o.sigma,
            o.sigma_standard_error
        );
    }
    // Contributions: two variances and one signed covariance term, summing to one.
    let c = &p.responses[0].contributions;
    assert_eq!(c.len(), 3);
    assert!(c.iter().any(|x| x.label == "cov(k, m_ball)"));
    assert!((c.iter().map(|x| x.share).sum::<f64>() - 1.0).abs() < 1e-12);
}

/// At 10 % on L1 the first-order mean of the double pendulum is visibly off
/// (more than 4 standard errors of the Monte Carlo mean); the second-order
/// mean Y + ½ tr(HC) is within 3, and the second-order σ within 4 standard
/// errors of Monte Carlo.
#[test]
fn second_order_mean_at_large_tolerance() {
    for w in [3.0, 3.5] {
        let s = Study::new(DoublePendulum, w).tolerance("L1", Tolerance::normal(0.1)).unwrap();
        let p = s.propagate().unwrap();
        let mc = s.monte_carlo(&McSettings::new(30_000, SEED, Sampler::Plain)).unwrap();
        assert_eq!(mc.failed + mc.branch_jumps, 0);
        for r in 0..2 {
            let (an, o) = (&p.responses[r], &mc.outputs[r]);
            let se_mean = o.sigma / (mc.valid as f64).sqrt();
            assert!((an.nominal - o.mean).abs() > 4.0 * se_mean, "{} first-order mean should be off at Ω={w}", o.name);
            assert!(
                (an.mean_second_order.unwrap() - o.mean).abs() < 3.0 * se_mean,
                "{} second-order mean {} vs MC {} ± {se_mean}",
                o.name,
                an.mean_second_order.unwrap(),
                o.mean
            );
            assert!((an.sigma_second_order.unwrap() - o.sigma).abs() < 4.0 * o.sigma_standard_error);
        }
    }
}

/// Where σ is of second order: at the speed where ∂d/∂a = 0 the first-order
/// σ(d) vanishes, yet d still varies through ∂²d/∂a². There the first-order
/// σ is off by orders of magnitude and the second-order σ = |H| σ_a²/√2
/// agrees with Monte Carlo at 3 %. (At 10 % Monte Carlo is 4–5 % above it:
/// the cubic and quartic terms add O(σ_a²) relative, beyond a quadratic model.)
#[test]
fn second_order_sigma_where_first_order_vanishes() {
    let a = Governor::PARAMETERS.iter().position(|p| p.name == "a").unwrap();
    let zs = spintol::sweep::zero::zero_sensitivity_speeds(
        &Governor,
        &Governor::INITIAL_GUESS,
        &Governor::NOMINAL,
        (0.5, 14.0),
        spintol::Response::Z(0),
        a,
        200,
        &Settings::default(),
    )
    .unwrap()
    .speeds;
    let s = Study::new(Governor, zs[0].omega).tolerance("a", Tolerance::normal(0.03 * Governor::NOMINAL[a])).unwrap();
    let p = s.propagate().unwrap();
    let mc = s.monte_carlo(&McSettings::new(30_000, SEED, Sampler::Plain)).unwrap();
    let (an, o) = (&p.responses[0], &mc.outputs[0]);
    assert!(
        an.sigma_first_order < 1e-3 * o.sigma,
        "first order {} should vanish against {}",
        an.sigma_first_order,
        o.sigma
    );
    let s2 = an.sigma_second_order.unwrap();
    assert!(
        (s2 - o.sigma).abs() < 4.0 * o.sigma_standard_error,
        "second order {s2:e} vs MC {:e} ± {:e}",
        o.sigma,
        o.sigma_standard_error
    );
    let se_mean = o.sigma / (mc.valid as f64).sqrt();
    assert!(
        (an.nominal - o.mean).abs() > 10.0 * se_mean && (an.mean_second_order.unwrap() - o.mean).abs() < 3.0 * se_mean
    );
}

/// The quadratic part of the second-order variance (gᵀCg + ½ tr(HCHC) for
/// correlated normal inputs, the kurtosis form for independent uniform
/// ones) against the mean and spread of the quadratic model g·x + ½ xᵀHx
/// itself, integrated by tensor Gauss rules (three-point Gauss–Hermite for
/// the normals, Gauss–Legendre for the uniforms; exact for the degree-4
/// integrand y²): an exact check of the algebra, whatever the mechanism's
/// higher orders (the cubic term is checked on its own below).
#[test]
fn second_order_variance_formulas_match_the_quadratic_model() {
    let eq = Study::new(Governor, 4.0).equilibrium().unwrap();
    let (ik, ia, im) = (3, 1, 5);
    let (tk, ta, tm) = (0.2 * 1000.0, 0.2 * 0.08, 0.2);
    // Three-point rules for E[f(e)]: e standard normal, and u uniform on [-1, 1].
    let hermite = [(-3f64.sqrt(), 1.0 / 6.0), (0.0, 2.0 / 3.0), (3f64.sqrt(), 1.0 / 6.0)];
    let legendre = [(-0.6f64.sqrt(), 5.0 / 18.0), (0.0, 8.0 / 18.0), (0.6f64.sqrt(), 5.0 / 18.0)];
    // Correlated normals; independent uniforms; correlated normals with an
    // independent uniform beside them.
    for case in ["normal", "uniform", "mixed"] {
        let mut tol = Tolerances::<8>::none();
        if case == "uniform" {
            tol.set(ik, Some(Tolerance::uniform(tk)));
            tol.set(ia, Some(Tolerance::uniform(ta)));
        } else {
            tol.set(ik, Some(Tolerance::normal(tk)));
            tol.set(ia, Some(Tolerance::normal(ta)));
            tol.correlate(ik, ia, 0.6).unwrap();
        }
        if case == "mixed" {
            tol.set(im, Some(Tolerance::uniform(tm)));
        }
        let p = propagate(&Governor, &eq, &tol).unwrap();
        let (sk, sa) = (tol.sigma(ik), tol.sigma(ia));
        let first = if case == "uniform" { legendre } else { hermite };
        let third = if case == "mixed" { legendre } else { [(0.0, 1.0), (0.0, 0.0), (0.0, 0.0)] };
        let idx = [ik, ia, im];
        for r in [0, 1] {
            let g = &p.first.dz_db[r];
            let h = &p.second.d2z_db2[r];
            let (mut m1, mut m2) = (0.0, 0.0);
            for &(e1, w1) in &first {
                for &(e2, w2) in &first {
                    for &(u, w3) in &third {
                        let (xk, xa) =
                            if case == "uniform" { (tk * e1, ta * e2) } else { (sk * e1, sa * (0.6 * e1 + 0.8 * e2)) };
                        let x = [xk, xa, tm * u];
                        let mut y = 0.0;
                        for a in 0..3 {
                            y += g[idx[a]] * x[a];
                            for c in 0..3 {
                                y += 0.5 * h[idx[a]][idx[c]] * x[a] * x[c];
                            }
                        }
                        let w = w1 * w2 * w3;
                        m1 += w * y;
                        m2 += w * y * y;
                    }
                }
            }
            let sd = (m2 - m1 * m1).sqrt();
            let pr = &p.responses[r];
            let formula = (pr.sigma_first_order.powi(2) + pr.variance_quadratic).sqrt();
            assert!(
                (sd / formula - 1.0).abs() < 1e-10,
                "{case}, output {r}: quadratic model σ {sd:e} vs formula {formula:e}"
            );
            let shift = pr.mean_second_order.unwrap() - eq.z[r];
            assert!((shift - m1).abs() < 1e-10 * sd, "{case}, output {r}: mean shift {shift:e} vs {m1:e}");
        }
    }
}

/// Uniform inputs: Var = T²/3 per input, and the kurtosis-corrected second
/// order against Monte Carlo.
#[test]
fn uniform_tolerances_agree_with_monte_carlo() {
    let s = Study::new(Governor, 4.0)
        .tolerance("k", Tolerance::uniform(30.0))
        .unwrap()
        .tolerance("a", Tolerance::uniform(0.0008))
        .unwrap();
    let p = s.propagate().unwrap();
    let mc = s.monte_carlo(&McSettings::new(30_000, SEED, Sampler::Plain)).unwrap();
    for r in [0, 1] {
        let o = &mc.outputs[r];
        let an = p.responses[r].sigma_second_order.unwrap();
        assert!(
            (an - o.sigma).abs() <= 4.0 * o.sigma_standard_error,
            "{}: analytic {an:e}, MC {:e} ± {:e}",
            o.name,
            o.sigma,
            o.sigma_standard_error
        );
    }
}

/// Spec limits at ±2σ of a nearly linear, normal output leave 4.55 % of the
/// parts outside; quantiles sit where the normal distribution puts them.
#[test]
fn spec_limits_and_quantiles() {
    use spintol::stats::monte_carlo::SpecLimit;
    let s = Study::new(Governor, 4.0).tolerance("k", Tolerance::normal(3.0)).unwrap();
    let eq = s.equilibrium().unwrap();
    let sigma = s.propagate().unwrap().responses[0].sigma_first_order;
    let mc = McSettings::new(30_000, SEED, Sampler::Plain).with_spec_limits(vec![SpecLimit {
        index: 0,
        lower: Some(eq.z[0] - 2.0 * sigma),
        upper: Some(eq.z[0] + 2.0 * sigma),
    }]);
    let r = s.monte_carlo(&mc).unwrap();
    let out = r.outputs[0].outside_fraction.unwrap();
    let p = 0.0455;
    let se = (p * (1.0 - p) / 30_000f64).sqrt();
    assert!((out - p).abs() < 4.0 * se, "outside fraction {out} vs {p} ± {se}");
    let q = &r.outputs[0].quantiles;
    assert_eq!(r.outputs[0].quantile_resolution, 0.0, "exact order statistics at this N");
    let median = q.iter().find(|(l, _)| *l == 0.5).unwrap().1.unwrap();
    assert!((median - eq.z[0]).abs() < 4.0 * 1.2533 * sigma / (30_000f64).sqrt());
    let upper = q.iter().find(|(l, _)| *l == 0.975).unwrap().1.unwrap();
    assert!(((upper - eq.z[0]) / sigma - 1.96).abs() < 0.05);
    assert!(r.outputs[1].outside_fraction.is_none());
}

/// The same seed gives bit-identical statistics with one and two threads,
/// for every sampler.
#[test]
fn monte_carlo_is_independent_of_thread_count() {
    let m = Governor;
    let eq = solve(&m, &Governor::INITIAL_GUESS, &Governor::NOMINAL, 4.0, &Settings::default()).unwrap();
    let s = sensitivities(&m, &eq);
    let tol = Tolerances::from_model(&Governor);
    for sampler in [Sampler::Plain, Sampler::LatinHypercube, Sampler::Sobol, Sampler::ControlVariate] {
        let one = McSettings::new(4096, SEED, sampler).with_threads(1).unwrap();
        let two = one.clone().with_threads(2).unwrap();
        let (a, b) =
            (monte_carlo(&m, &eq, &s, &tol, &one, None).unwrap(), monte_carlo(&m, &eq, &s, &tol, &two, None).unwrap());
        assert_eq!(a.outputs, b.outputs, "{sampler:?}");
        assert_eq!((a.valid, a.failed, a.branch_jumps), (b.valid, b.failed, b.branch_jumps));
    }
}

/// Scrambled Sobol and the control variate estimate σ with a far smaller
/// standard error than plain sampling at the same N (the measured ratios are
/// in the benchmark report; here, at least a factor of 5 in standard error,
/// i.e. 25 in samples).
#[test]
fn variance_reduction_reduces_the_standard_error() {
    let s = Study::new(Governor, 4.0).model_tolerances();
    let se = |sampler| {
        let n = 8192;
        s.monte_carlo(&McSettings::new(n, SEED, sampler)).unwrap().outputs[0].sigma_standard_error
    };
    let plain = se(Sampler::Plain);
    assert!(se(Sampler::Sobol) * 5.0 < plain, "Sobol {} vs plain {plain}", se(Sampler::Sobol));
    assert!(se(Sampler::ControlVariate) * 5.0 < plain, "CV {} vs plain {plain}", se(Sampler::ControlVariate));
}

#[test]
fn stability_verdicts() {
    let eq = Study::new(Governor, 4.0).equilibrium().unwrap();
    assert_eq!(eq.stability().verdict, Stability::Stable);
    let eq = Study::new(DoublePendulum, 4.0).equilibrium().unwrap();
    assert_eq!(eq.stability().verdict, Stability::Stable);
    // The hanging pendulum above its first critical speed is unstable.
    let trivial = solve(&DoublePendulum, &[0.0, 0.0], &DoublePendulum::NOMINAL, 4.0, &Settings::default()).unwrap();
    assert_eq!(trivial.stability().verdict, Stability::Unstable { negative: 1 });
}

/// Iteration counts of cold solves from the model's guess: a regression in
/// the solver would show here.
#[test]
fn solver_statistics() {
    let g = Study::new(Governor, 4.0).equilibrium().unwrap();
    assert!(g.iterations <= 6, "governor took {} iterations", g.iterations);
    assert!(g.residual <= 1e-12 && g.max_abs_residual < 1e-10);
    let d = Study::new(DoublePendulum, 4.0).equilibrium().unwrap();
    assert!(d.iterations <= 6, "double pendulum took {} iterations", d.iterations);
}

#[test]
fn singular_point_is_a_typed_error() {
    // The bead at the bottom of the hoop exactly at Ω_c = √(g/R): J = mR(g − Ω²R) = 0.
    let b = BeadOnHoop::NOMINAL;
    let wc = (b[2] / b[0]).sqrt();
    // The guess is the exact solution: the error says it is a critical point
    // (F = 0 holds), not that there is no equilibrium near the guess.
    match solve(&BeadOnHoop, &[0.0], &b, wc, &Settings::default()) {
        Err(Error::CriticalPoint { pivot, residual, .. }) => assert!(pivot < 1e-12 && residual <= 1e-12),
        other => panic!("expected a critical-point error, got {other:?}"),
    }
    // The double pendulum's hanging equilibrium at its first critical speed,
    // from the closed-form generalized eigenvalue of (K, G).
    let (k1, k2): (f64, f64) = (9.81 * 4.5, 9.81 * 1.5);
    let (g11, g12, g22): (f64, f64, f64) = (4.0, 1.5, 1.0);
    let (qa, qb, qc) = (g11 * g22 - g12 * g12, -(k1 * g22 + k2 * g11), k1 * k2);
    let w2 = (-qb - (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
    match solve(&DoublePendulum, &[0.0, 0.0], &DoublePendulum::NOMINAL, w2.sqrt(), &Settings::default()) {
        Err(e @ Error::CriticalPoint { .. }) => assert!(e.to_string().contains("is a critical point")),
        other => panic!("expected a critical-point error, got {other:?}"),
    }
}

#[test]
fn failures_are_typed_errors() {
    let mut b = Governor::NOMINAL;
    b[3] = f64::NAN;
    assert!(matches!(
        solve(&Governor, &Governor::INITIAL_GUESS, &b, 4.0, &Settings::default()),
        Err(Error::InvalidInput(_))
    ));
    assert!(matches!(
        solve(&Governor, &Governor::INITIAL_GUESS, &Governor::NOMINAL, f64::INFINITY, &Settings::default()),
        Err(Error::InvalidInput(_))
    ));
    // Too few iterations from the guess: no convergence, with the residual.
    let few = Settings::default().with_max_iterations(1).unwrap();
    match solve(&Governor, &Governor::INITIAL_GUESS, &Governor::NOMINAL, 4.0, &few) {
        Err(Error::NoConvergence { iterations: 1, residual, .. }) => assert!(residual > 0.0 && residual.is_finite()),
        other => panic!("expected no convergence, got {other:?}"),
    }
    // A collar far below the reach of the links: no equilibrium near the guess.
    let far = [1.0, 0.0, 0.0, 0.0, 0.0];
    let r = solve(&Governor, &far, &Governor::NOMINAL, 4.0, &Settings::default());
    match r {
        Err(
            Error::LineSearchFailed { .. }
            | Error::NoConvergence { .. }
            | Error::Singular { .. }
            | Error::ConstraintRankLoss { .. },
        ) => {}
        Ok(eq) => panic!("expected a failure from an unreachable guess, converged to {:?}", eq.z),
        Err(e) => panic!("unexpected error {e}"),
    }
    assert!(Settings::default().with_max_iterations(0).is_err());
    assert!(Settings::default().with_residual_tolerance(f64::NAN).is_err());
    let study = Study::new(Governor, 4.0);
    assert!(matches!(study.clone().set("nope", 1.0), Err(Error::UnknownName { ref name, .. }) if name == "nope"));
    assert!(study.clone().set("nope", 1.0).unwrap_err().to_string().contains("expected one of L, a, ell"));
    let mut tol = Tolerances::<8>::none();
    assert!(tol.correlate(0, 0, 0.5).is_err());
    assert!(tol.correlate(0, 1, 1.5).is_err());
    assert!(matches!(Study::new(Governor, 4.0).tolerance("k", Tolerance::normal(-1.0)), Err(Error::InvalidInput(_))));
    let mut bad = Tolerances::<8>::none();
    bad.set(3, Some(Tolerance::normal(-1.0)));
    assert!(matches!(Study::new(Governor, 4.0).with_tolerances(bad.clone()), Err(Error::InvalidInput(_))));
    let at4 = Study::new(Governor, 4.0).equilibrium().unwrap();
    assert!(matches!(propagate(&Governor, &at4, &bad), Err(Error::InvalidInput(_))));
    let eq = study.equilibrium().unwrap();
    let s = sensitivities(&Governor, &eq);
    assert!(matches!(
        monte_carlo(&Governor, &eq, &s, &Tolerances::from_model(&Governor), &McSettings::new(1000, 1, Sampler::Sobol), None),
        Err(Error::InvalidInput(m)) if m.contains("power of two")
    ));
    // No tolerances: a valid study with zero spread, not an error.
    let none = propagate(&Governor, &eq, &Tolerances::none()).unwrap();
    assert!(none
        .responses
        .iter()
        .all(|r| r.sigma_first_order == 0.0 && r.contributions.is_empty() && r.mean_second_order == Some(r.nominal)));
}

/// Gauss–Hermite nodes and weights for the standard normal (probabilists'
/// Hermite polynomials, Golub–Welsch: the eigenvalues of the Jacobi matrix
/// with off-diagonal √k, weights the squared first components).
fn gauss_hermite(n: usize) -> Vec<(f64, f64)> {
    let j = nalgebra::DMatrix::from_fn(n, n, |r, c| if r.abs_diff(c) == 1 { (r.max(c) as f64).sqrt() } else { 0.0 });
    let e = nalgebra::SymmetricEigen::new(j);
    (0..n).map(|k| (e.eigenvalues[k], e.eigenvectors[(0, k)].powi(2))).collect()
}

/// σ of every entry of z by tensor Gauss–Hermite quadrature over the
/// toleranced parameters (independent normals), each node a full re-solve
/// warm-started from the nominal equilibrium: the exact σ to quadrature
/// accuracy.
fn quadrature_sigma<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    eq: &spintol::solve::Equilibrium<NZ, NP>,
    tol: &Tolerances<NP>,
    n: usize,
) -> [f64; NZ] {
    let rule = gauss_hermite(n);
    let act = tol.active();
    let (mut s1, mut s2) = ([0.0; NZ], [0.0; NZ]);
    let mut idx = vec![0usize; act.len()];
    loop {
        let mut b = eq.b;
        let mut w = 1.0;
        for (d, &k) in act.iter().enumerate() {
            b[k] += tol.sigma(k) * rule[idx[d]].0;
            w *= rule[idx[d]].1;
        }
        let z = solved(*m, eq.omega, &b, &eq.z);
        for r in 0..NZ {
            s1[r] += w * z[r];
            s2[r] += w * z[r] * z[r];
        }
        // Next multi-index.
        let mut d = 0;
        while d < idx.len() {
            idx[d] += 1;
            if idx[d] < n {
                break;
            }
            idx[d] = 0;
            d += 1;
        }
        if d == idx.len() {
            break;
        }
    }
    std::array::from_fn(|r| (s2[r] - s1[r] * s1[r]).max(0.0).sqrt())
}

/// Issue 19, item 6: the second-order σ is consistent at its order. For the
/// one-arm Porter governor at 10 rad/s with the file's five tolerances,
/// σ(θ) = 6.826245e-3 at first order and 6.832177e-3 exactly (Gauss–Hermite
/// quadrature, the same to 1e-10 with 8 and 10 points per parameter);
/// without the third-derivative term the second order gave 6.827174e-3
/// (7.3e-4 short), with it 6.832151e-3 (3.8e-6 short: the next order).
#[test]
fn the_second_order_sigma_includes_the_third_derivative_term() {
    use spintol::test_models::porter::Porter;
    let st = Porter::study(10.0).model_tolerances();
    assert_eq!(st.tolerances().active().len(), 5);
    let eq = st.equilibrium().unwrap();
    let p = st.propagate().unwrap();
    let q8 = quadrature_sigma(&Porter, &eq, st.tolerances(), 8);
    let q10 = quadrature_sigma(&Porter, &eq, st.tolerances(), 10);
    for (r, name) in ["theta", "lift"].iter().enumerate() {
        let y = p.response(name).unwrap();
        let exact = q10[r];
        assert!((q8[r] - exact).abs() <= 1e-9 * exact, "{name}: quadrature not converged: {} vs {exact}", q8[r]);
        let s2 = y.sigma_second_order.unwrap();
        let quadratic_only = (y.sigma_first_order.powi(2) + y.variance_quadratic).sqrt();
        let err = (s2 / exact - 1.0).abs();
        let err_quadratic = (quadratic_only / exact - 1.0).abs();
        assert!(err < 1e-5, "{name}: second order {s2:e} vs quadrature {exact:e}");
        assert!(err < 0.05 * err_quadratic, "{name}: {err:e} against {err_quadratic:e} without the cubic term");
    }
    let th = p.response("theta").unwrap();
    assert!((th.sigma_first_order - 6.826245e-3).abs() < 1e-9);
    assert!((q10[0] - 6.832177e-3).abs() < 1e-9, "{}", q10[0]);
    assert!((th.sigma_second_order.unwrap() - 6.832151e-3).abs() < 1e-9);
}

/// The third derivatives behind the cubic term against differences of the
/// exact second-order sensitivities: along a direction v, D³z[v, v, v] is
/// the derivative of D²z[v, v] along v, and Σ_m T[u, l_m, l_m] that of
/// tr(H C) (Richardson central differences of re-solved second orders).
#[test]
fn third_derivatives_match_differences_of_the_exact_second_order() {
    use spintol::sensitivity::third_along;
    use spintol::test_models::porter::{Porter, NP};
    let st = Porter::study(10.0).model_tolerances();
    let act = st.tolerances().active();
    let eq = st.equilibrium().unwrap();
    let d2_along = |b: &[f64; NP], v: &[f64; NP]| -> Vec<f64> {
        let e = solve(&Porter, &eq.z, b, 10.0, &Settings::default()).unwrap();
        let first = sensitivities(&Porter, &e);
        let so = second_order(&Porter, &e, &first, &act);
        (0..Porter::NQ + 1)
            .map(|r| act.iter().map(|&k| act.iter().map(|&l| so.d2z_db2[r][k][l] * v[k] * v[l]).sum::<f64>()).sum())
            .collect()
    };
    for dir in 0..3 {
        // A direction in every toleranced parameter, of the size of their σ.
        let v: [f64; NP] = std::array::from_fn(|k| {
            if act.contains(&k) {
                st.tolerances().sigma(k)
                    * (1.0 + 0.3 * ((k + dir) % 3) as f64)
                    * if (k + dir) % 2 == 0 { 1.0 } else { -1.0 }
            } else {
                0.0
            }
        });
        let first = sensitivities(&Porter, &eq);
        let so = second_order(&Porter, &eq, &first, &act);
        let exact = third_along(&Porter, &eq, &first, &so, &v);
        let fd = richardson(|t| d2_along(&std::array::from_fn(|k| eq.b[k] + t * v[k]), &v), 0.1);
        assert_close(&format!("D³z along direction {dir}"), &exact[..fd.len()], &fd, 1e-6, 1e-6);
    }
}
